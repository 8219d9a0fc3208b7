"""The launch files' logic without ``launch`` (it has no wheels here), the demo's clock, and the node
idiom: module-level ``Node`` subclasses, rclpy imported only when a node command runs.

The launch files are run against stand-ins of ``launch``/``launch_ros`` that record what they are given;
the API they use (DeclareLaunchArgument(name, default_value=, description=), OpaqueFunction(function=)
calling function(context) with ``context.launch_configurations``, launch_ros.actions.Node(package=,
executable=, name=, output=, parameters=[files..., dict])) was checked against the jazzy branches of
ros2/launch and ros2/launch_ros.
"""

import importlib.util
import inspect
import os
import sys
import types

import pytest

from conftest import PYTHON, REPO, run

LAUNCH_DIR = os.path.join(REPO, "launch")


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def fake_launch(monkeypatch):
    """Stand-ins for launch, launch.actions, launch_ros.actions and ament_index_python.packages."""
    mods = {}
    for name in ("launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions",
                 "ament_index_python", "ament_index_python.packages"):
        mods[name] = types.ModuleType(name)
        monkeypatch.setitem(sys.modules, name, mods[name])

    class LaunchDescription(_Recorded):
        pass

    class DeclareLaunchArgument(_Recorded):
        pass

    class OpaqueFunction(_Recorded):
        pass

    class Node(_Recorded):
        pass

    class LaunchConfiguration(_Recorded):
        pass

    mods["launch"].LaunchDescription = LaunchDescription
    mods["launch.actions"].DeclareLaunchArgument = DeclareLaunchArgument
    mods["launch.actions"].OpaqueFunction = OpaqueFunction
    mods["launch_ros.actions"].Node = Node
    mods["launch.substitutions"].LaunchConfiguration = LaunchConfiguration
    mods["ament_index_python.packages"].get_package_share_directory = lambda pkg: f"/opt/share/{pkg}"
    return mods


def _load(name):
    spec = importlib.util.spec_from_file_location(name.replace(".", "_"), os.path.join(LAUNCH_DIR, name))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _launch(name, **given):
    """Run a launch file's description with the given launch arguments (defaults for the rest) and return
    (declared {name: default}, [Node kwargs]), LaunchConfiguration substitutions resolved as launch
    resolves them (to the argument's text; launch_ros then reads a parameter's text as YAML)."""
    import yaml

    ld = _load(name).generate_launch_description()
    entities = ld.args[0]
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    unknown = set(given) - set(declared)
    assert not unknown, f"not launch arguments of {name}: {unknown}"
    config = {**declared, **given}
    context = types.SimpleNamespace(launch_configurations=config)
    nodes = [e for e in entities if type(e).__name__ == "Node"]
    for e in entities:
        if type(e).__name__ == "OpaqueFunction":
            nodes += e.kwargs["function"](context)

    def resolve(value):
        if type(value).__name__ == "LaunchConfiguration":
            return yaml.safe_load(config[value.args[0]])
        return value

    out = []
    for n in nodes:
        kw = dict(n.kwargs)
        kw["parameters"] = [{k: resolve(v) for k, v in p.items()} if isinstance(p, dict) else p
                            for p in kw.get("parameters", [])]
        out.append(kw)
    return declared, out


def _overrides(node):
    """The node's parameter overrides (its dicts merged, later ones win)."""
    out = {}
    for p in node["parameters"]:
        if isinstance(p, dict):
            out.update(p)
    return out


@pytest.mark.parametrize("given,expect", [
    ({}, False),
    ({"time_mode": "lockstep"}, True),  # issue 12 item 2: lockstep puts every node on the sim clock
    ({"time_mode": "lockstep", "use_sim_time": "false"}, False),  # an explicit choice wins
    ({"time_mode": "realtime", "use_sim_time": "true"}, True),
])
def test_sim_launch_passes_use_sim_time_to_every_node(fake_launch, given, expect):
    declared, nodes = _launch("sim.launch.py", **given)
    assert declared["use_sim_time"] == "auto" and declared["time_mode"] == "realtime"
    assert [n["executable"] for n in nodes] == ["sim", "controller"]
    for n in nodes:
        assert n["package"] == "mike_ros"
        assert _overrides(n).get("use_sim_time") is expect, n
    sim = _overrides(nodes[0])
    assert sim["time_mode"] == given.get("time_mode", "realtime") and sim["pressure_mpa"] == 0.55
    files = [os.path.basename(p) for p in nodes[1]["parameters"] if isinstance(p, str)]
    assert files == ["controller.yaml", "topics_sim.yaml"]
    assert all(p.startswith("/opt/share/mike_ros/config/") for n in nodes for p in n["parameters"]
               if isinstance(p, str))


def test_hardware_launch_has_use_sim_time(fake_launch):
    declared, (ctl,) = _launch("hardware.launch.py")
    assert declared == {"use_sim_time": "false"} and _overrides(ctl).get("use_sim_time") is False
    _, (ctl,) = _launch("hardware.launch.py", use_sim_time="true")
    assert _overrides(ctl)["use_sim_time"] is True


def test_launch_files_import_launch_only_when_run():
    """Loading a launch file (what ros2 launch does first) needs no launch package: the tests above
    can check them here, and the imports are those of a Jazzy install."""
    for name in ("sim.launch.py", "hardware.launch.py"):
        mod = _load(name)
        assert callable(mod.generate_launch_description)


def test_use_sim_time_rule():
    from mike_ros.launch_config import ros_params, use_sim_time_for

    assert use_sim_time_for("lockstep") is True and use_sim_time_for("realtime") is False
    assert use_sim_time_for("lockstep", "False") is False and use_sim_time_for("realtime", True) is True
    for bad in (("fast", "auto"), ("lockstep", "maybe")):
        with pytest.raises(ValueError):
            use_sim_time_for(*bad)
    assert ros_params({"use_sim_time": True, "wait_for_subscribers": ["sim/heel_strike"]}) == [
        "-p", "use_sim_time:=true", "-p", "wait_for_subscribers:=[sim/heel_strike]"]


def test_demo_starts_every_node_of_its_lockstep_graph_on_sim_time(monkeypatch, tmp_path):
    """mike-ros demo (issue 12 item 2): the controller and the experiments get use_sim_time:=true beside
    the lockstep sim, and the sim waits for the experiment's subscription (item 14). The processes are
    replaced by stand-ins that record their command lines."""
    import subprocess

    from mike_ros.commands import demo

    started = []

    class FakePopen:
        def __init__(self, argv, **kw):
            started.append(list(argv))
            # the sim and controller stay up (the sim prints the ready line the demo waits for); the
            # experiment fails at once, which ends the demo
            alive = argv[3] in ("sim", "controller")
            if argv[3] == "sim":
                kw["stdout"].write("[INFO] [sim]: waiting for valve commands\n")
                kw["stdout"].flush()
            self.pid, self.returncode = 2**22 + 4321, None if alive else 1  # no such process
            self.stderr = iter(["boom\n"])

        def poll(self):
            return self.returncode

        def wait(self, timeout=None):  # the demo's stop: a stand-in ends when it is waited for
            if self.returncode is None:
                self.returncode = -2
            return self.returncode

    monkeypatch.setattr(subprocess, "Popen", FakePopen)
    monkeypatch.setenv("ROS_DOMAIN_ID", "0")
    from mike_ros.errors import UserError

    with pytest.raises(UserError, match="experiment"):
        demo.main(["--quick", "--runs", str(tmp_path)])
    by_cmd = {argv[3]: argv for argv in started}
    assert set(by_cmd) == {"controller", "sim", "experiment"}
    for name in ("controller", "sim", "experiment"):
        argv = by_cmd[name]
        assert "--ros-args" in argv and "use_sim_time:=true" in argv, argv
    assert "time_mode:=lockstep" in by_cmd["sim"] and "wait_for_subscribers:=[sim/heel_strike]" in by_cmd["sim"]


# ------------------------------------------------------------------------------------------ the idiom
NODE_MODULES = {"sim": "SimNode", "controller": "ControllerNode", "record": "RecorderNode", "replay": "ReplayNode"}


@pytest.mark.parametrize("command,cls", NODE_MODULES.items())
def test_node_modules_define_module_level_node_subclasses(command, cls):
    """issue 14 item 5: as ros2/examples (rclpy/topics, rclpy/services) and demo_nodes_py: a module-level
    rclpy Node subclass and main(args=None)."""
    from rclpy.node import Node

    mod = importlib.import_module(f"mike_ros.nodes.{command}")
    node_cls = getattr(mod, cls)
    assert inspect.isclass(node_cls) and issubclass(node_cls, Node) and node_cls.__module__ == mod.__name__
    assert not hasattr(mod, "make_node")
    sig = inspect.signature(mod.main)
    assert list(sig.parameters)[0] == "args" and sig.parameters["args"].default is None


def test_cli_imports_rclpy_only_for_node_commands():
    """The CLI stays ROS-free for the other commands; a node command imports its module (and rclpy)."""
    code = ("import sys, mike_ros.cli as c\ntry:\n rc = c.main(sys.argv[1:])\nexcept SystemExit as e:\n rc = e.code\n"
            "print('RCLPY' if 'rclpy' in sys.modules else 'NO-RCLPY', rc)")
    r = run([PYTHON, "-c", code, "--help"], env={"PYTHONPATH": REPO})
    assert r.stdout.strip().endswith("NO-RCLPY 0"), r.stdout + r.stderr
    r = run([PYTHON, "-c", code, "fixed-point", "--help"], env={"PYTHONPATH": REPO})
    assert "NO-RCLPY 0" in r.stdout, r.stdout + r.stderr
    r = run([PYTHON, "-c", code, "controller", "--help"], env={"PYTHONPATH": REPO})
    assert "RCLPY 0" in r.stdout.replace("NO-RCLPY", ""), r.stdout + r.stderr
