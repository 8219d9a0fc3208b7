"""The real-ROS path: `colcon build` of a workspace holding this repository on a ROS 2 Jazzy underlay
(here the .venv prefix) installs `lib/mike_ros/<exe>` for every command, where `ros2 run` looks; with
and without `--symlink-install` (which installs symlinks to the build tree's files, so those must be
executable themselves)."""

import json
import os
import shutil
import subprocess

import pytest

from conftest import REPO, VENV_BIN, run

VENV = os.path.dirname(VENV_BIN)


def _tracked_files():
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout.split("\n")
    return [f for f in out if f and os.path.isfile(os.path.join(REPO, f))]


@pytest.fixture(scope="module", params=["copy", "symlink"])
def workspace(tmp_path_factory, request):
    if not os.path.exists(os.path.join(VENV_BIN, "colcon")):
        pytest.fail("colcon is not installed in .venv: run 'make setup'")
    ws = tmp_path_factory.mktemp(f"colcon_ws_{request.param}")
    src = ws / "src" / "mike_ros"
    for f in _tracked_files():
        dst = src / f
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(os.path.join(REPO, f), dst)
    env = {
        "AMENT_PREFIX_PATH": VENV,
        "CMAKE_PREFIX_PATH": VENV,
        "PATH": VENV_BIN + os.pathsep + os.environ["PATH"],
    }
    symlink = ["--symlink-install"] if request.param == "symlink" else []
    r = run([os.path.join(VENV_BIN, "colcon"), "build", *symlink, "--event-handlers", "console_direct-",
             "--cmake-args", f"-DPython3_EXECUTABLE={VENV_BIN}/python", "-DBUILD_TESTING=OFF"],
            cwd=ws, env=env, timeout=1800)  # a hang guard: rosidl generation takes minutes on a loaded machine
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return ws


def _sourced(ws, command, timeout=120):
    """Run `command` in a clean shell that sourced the workspace, as a ROS user would."""
    script = f"export AMENT_PREFIX_PATH={VENV}; . {ws}/install/setup.sh; {command}"
    return run(["bash", "-c", script], env={"PYTHONPATH": "", "AMENT_PREFIX_PATH": ""}, timeout=timeout, cwd=ws)


def test_every_command_is_a_ros2_run_executable(workspace):
    from mike_ros.cli import COMMANDS

    prefix = workspace / "install" / "mike_ros"
    # `ros2 run` resolves a package through the ament index, then runs <prefix>/lib/<pkg>/<exe>
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "mike_ros").exists()
    lib = prefix / "lib" / "mike_ros"
    assert sorted(os.listdir(lib)) == sorted(COMMANDS)
    # what `ros2 run` / `ros2 pkg executables` / launch_ros accept: a regular file (symlinks followed)
    # with an execute bit
    runnable = sorted(n for n in os.listdir(lib) if os.path.isfile(lib / n) and os.access(lib / n, os.X_OK))
    assert runnable == sorted(COMMANDS), [(n, oct(os.stat(lib / n).st_mode)) for n in os.listdir(lib)]
    bin_exe = prefix / "bin" / "mike-ros"
    assert os.path.isfile(bin_exe) and os.access(bin_exe, os.X_OK)
    for name in COMMANDS:
        exe = lib / name
        r = _sourced(workspace, f"{exe} --help")
        assert r.returncode == 0, (name, r.stderr)
        assert "usage:" in r.stdout, (name, r.stdout)


def test_generated_interfaces_from_the_workspace(workspace):
    code = ("import mike_ros.msg, mike_ros.srv; from rclpy.serialization import serialize_message as s; "
            "m = mike_ros.msg.ValveCommand(hip_b=True, foot_switch_seq=7); "
            "print(mike_ros.msg.__file__); print(len(s(m)))")
    r = _sourced(workspace, f"{VENV_BIN}/python -c '{code}'")
    assert r.returncode == 0, r.stderr
    path, size = r.stdout.split()
    assert path.startswith(str(workspace / "install")), path
    assert int(size) > 20
    assert (workspace / "install" / "mike_ros" / "share" / "mike_ros" / "msg" / "ValveCommand.msg").exists()


def test_colcon_built_sim_and_controller_walk_in_lockstep(workspace, tmp_path):
    lib = workspace / "install" / "mike_ros" / "lib" / "mike_ros"
    stats = tmp_path / "colcon_walk.json"
    script = (f"{lib}/controller --ros-args -p use_sim_time:=true & CTL=$!; "
              f"{lib}/sim --ros-args -p time_mode:=lockstep -p stop_after_steps:=100 -p exit_on_fall:=true "
              f"-p stats_file:={stats}; RC=$?; kill -INT $CTL; wait $CTL; exit $RC")
    r = _sourced(workspace, script, timeout=900)  # a hang guard; the walk is slow beside other test runs
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(stats.read_text())
    assert s["steps"] == 100 and s["fall"] is None, (s, r.stderr[-3000:])
