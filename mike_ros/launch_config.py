"""What the launch files and ``mike-ros demo`` start, decided in one place (no ROS import: tested here
without ``launch``, which has no wheels).

The rule for the clock: ``use_sim_time`` is a launch argument passed to every node; its default,
``auto``, means true exactly when the simulator runs in lockstep. A lockstep sim is the clock of the
graph (it publishes ``/clock`` and holds time while it waits for an answer), so a controller on the wall
clock there would measure the sim's waits as foot-switch silence: its watchdog trips under load.
"""

TRUE = ("true", "1", "yes", "on")
FALSE = ("false", "0", "no", "off")
TIME_MODES = ("realtime", "lockstep")

# launch argument -> (default, description): sim.launch.py declares exactly these
SIM_ARGUMENTS = {
    "time_mode": ("realtime", "realtime or lockstep"),
    "use_sim_time": ("auto", "true, false or auto (= true for time_mode:=lockstep); passed to every node"),
    "model": ("mike", "mike or simplest"),
    "pressure_mpa": ("0.55", "regulator pressure [MPa]"),
}
HARDWARE_ARGUMENTS = {
    "use_sim_time": ("false", "true or false: the controller's node clock (the robot's driver stamps on the "
                              "wall clock)"),
}


def use_sim_time_for(time_mode, use_sim_time="auto"):
    """The ``use_sim_time`` every node of a graph gets: ``auto`` -> lockstep; else the boolean given.
    ValueError (one line) for anything else."""
    mode = str(time_mode).strip()
    if mode not in TIME_MODES:
        raise ValueError(f"time_mode must be one of {', '.join(TIME_MODES)}, got {time_mode!r}")
    if isinstance(use_sim_time, bool):
        return use_sim_time
    value = str(use_sim_time).strip().lower()
    if value == "auto":
        return mode == "lockstep"
    if value in TRUE:
        return True
    if value in FALSE:
        return False
    raise ValueError(f"use_sim_time must be true, false or auto, got {use_sim_time!r}")


def sim_graph(config_dir, time_mode="realtime", use_sim_time="auto", model="mike", pressure_mpa="0.55"):
    """The nodes of ``sim.launch.py``: [dict(executable, name, parameters)], ``parameters`` as
    launch_ros.actions.Node takes them (params files, then one dict of overrides)."""
    import os

    sim_time = use_sim_time_for(time_mode, use_sim_time)
    return [
        dict(executable="sim", name="mike_sim",
             parameters=[os.path.join(config_dir, "sim.yaml"),
                         {"time_mode": str(time_mode).strip(), "model": str(model), "pressure_mpa": float(pressure_mpa),
                          "use_sim_time": sim_time}]),
        dict(executable="controller", name="mike_controller",
             parameters=[os.path.join(config_dir, "controller.yaml"), os.path.join(config_dir, "topics_sim.yaml"),
                         {"use_sim_time": sim_time}]),
    ]


def hardware_graph(config_dir, use_sim_time="false"):
    """The nodes of ``hardware.launch.py`` (the controller alone, on the hardware topic profile)."""
    import os

    return [dict(executable="controller", name="mike_controller",
                 parameters=[os.path.join(config_dir, "controller.yaml"),
                             os.path.join(config_dir, "topics_hardware.yaml"),
                             {"use_sim_time": use_sim_time_for("realtime", use_sim_time)}])]


def ros_params(params):
    """``-p name:=value`` arguments for a dict of parameters (for nodes started without launch)."""
    out = []
    for name, value in params.items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        elif isinstance(value, (list, tuple)):
            value = "[" + ",".join(str(v) for v in value) + "]"
        out += ["-p", f"{name}:={value}"]
    return out
