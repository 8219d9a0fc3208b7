# Hardware contract: Mike's two foot switches (paper Section IV-B), published by the robot's I/O
# driver or by the simulator on every sample and on every change.
# header.stamp: time of the sample (node clock: wall time on hardware, /clock in simulation).
std_msgs/Header header

# true = the switch under that leg pair's feet is closed (foot in contact with the floor).
bool inner
bool outer

# Sample counter of the publisher, +1 per message [1]; a controller echoes the last one it processed in
# ValveCommand.foot_switch_seq (the simulator's lockstep mode waits for that echo; hardware ignores it).
uint32 seq
