"""ROS-free CLI commands (``mike-ros <command>``); each module has ``main(argv, prog) -> int``."""
