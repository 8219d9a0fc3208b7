"""Experiment protocols as pure code (never imports rclpy) and the in-process rig.

- :mod:`mike_ros.experiments.protocols`: the launch, step-down and step-down-sweep protocols driving a
  :class:`Rig`; :func:`run_protocol` gives what the experiment node writes to ``results.json``.
- :mod:`mike_ros.experiments.rigs`: :class:`InProcessRig` (plant + controller core, no ROS). The ROS
  graph rig lives in the node layer: :class:`mike_ros.nodes.experiment_rig.RosRig`.
"""

from mike_ros.experiments.protocols import (PROTOCOLS, FallEvent, HeelStrikeEvent, Observation, Rig, Settings,
                                            bisect_step_down, edge_position, json_ready, launch, run_protocol, run_trial, step_down,
                                            step_down_sweep, trial_name)

__all__ = ["PROTOCOLS", "FallEvent", "HeelStrikeEvent", "Observation", "Rig", "Settings", "InProcessRig",
           "bisect_step_down", "edge_position", "json_ready", "launch", "run_protocol", "run_trial", "step_down", "step_down_sweep",
           "trial_name"]


def __getattr__(name):  # the rig imports the simulation (numba): only when asked for
    if name == "InProcessRig":
        from mike_ros.experiments.rigs import InProcessRig

        return InProcessRig
    raise AttributeError(name)
