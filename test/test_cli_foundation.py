"""The `mike-ros` console entry and the setup script's prerequisite checks."""

import os
import stat

from conftest import MIKE_ROS, PYTHON, REPO, run

SETUP = os.path.join(REPO, "tools", "setup.sh")


def test_help_lists_every_command_with_a_description():
    from mike_ros.cli import COMMANDS

    r = run([MIKE_ROS, "--help"])
    assert r.returncode == 0
    lines = r.stdout.splitlines()
    for name, (_, description) in COMMANDS.items():
        assert any(line.split()[:1] == [name] and description in line for line in lines), name
    for required in ("sim", "controller", "experiment", "record", "replay", "analyze", "basin", "fixed-point"):
        assert required in COMMANDS


def test_version_comes_from_package_xml():
    import re

    with open(os.path.join(REPO, "package.xml")) as f:
        version = re.search(r"<version>(.*)</version>", f.read()).group(1)
    r = run([MIKE_ROS, "--version"])
    assert r.stdout.strip() == f"mike_ros {version}"


def test_unknown_command_is_one_line():
    r = run([MIKE_ROS, "no-such-command"])
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "unknown command" in r.stderr
    assert "Traceback" not in r.stderr


def test_pending_command_fails_and_says_so():
    from mike_ros.commands._pending import pending
    from mike_ros.errors import NotImplementedYet

    main = pending(99, "something later")
    try:
        main([])
    except NotImplementedYet as exc:
        assert "not implemented yet" in str(exc)
    else:
        raise AssertionError("a pending command must fail")


def test_user_error_is_one_line_without_traceback(tmp_path):
    code = ("import sys; from mike_ros.cli import run_command, COMMANDS; import types; "
            "from mike_ros.errors import UserError\n"
            "m = types.ModuleType('x')\n"
            "def main(argv, prog):\n    raise UserError('gamma must be > 0; pass --gamma 0.004')\n"
            "m.main = main; sys.modules['x'] = m; COMMANDS['x'] = ('x', 'test')\n"
            "sys.exit(run_command('x', []))")
    r = run([PYTHON, "-c", code])
    assert r.returncode == 2
    assert r.stderr == "mike-ros x: error: gamma must be > 0; pass --gamma 0.004\n"


def _fake(bindir, name, script):
    path = bindir / name
    path.write_text("#!/bin/sh\n" + script + "\n")
    path.chmod(path.stat().st_mode | stat.S_IEXEC)


def _setup_with_path(bindir, env=None):
    e = {"PATH": str(bindir)}
    e.update(env or {})
    return run(["/bin/bash", SETUP], env=e, timeout=60)


def _toolbox(tmp_path, skip=()):
    """A PATH holding only the basic tools the script needs plus the real python/cmake/gcc/g++/make."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    for tool in ("dirname", "sed", "sort", "head", "cat", "sha256sum", "cut", "nproc", "env", "rm",
                 "mkdir", "tail", "touch", "grep", "bash", "python3", "cmake", "gcc", "g++", "make"):
        if tool in skip:
            continue
        if tool == "python3":  # the real interpreter behind any shim (pyenv), not the .venv one
            path = [d for d in os.environ["PATH"].split(os.pathsep) if ".venv" not in d]
            real = run(["python3", "-c", "import os, sys; print(os.path.realpath(sys._base_executable))"],
                       env={"PATH": os.pathsep.join(path)}).stdout.strip()
            os.symlink(real, bindir / tool)
            continue
        for d in os.environ["PATH"].split(os.pathsep) + ["/usr/bin", "/bin"]:
            p = os.path.join(d, tool)
            if os.path.isfile(p) and os.access(p, os.X_OK) and ".venv" not in d:
                os.symlink(p, bindir / tool)
                break
    return bindir


def test_missing_cmake_is_named(tmp_path):
    r = _setup_with_path(_toolbox(tmp_path, skip=("cmake",)))
    assert r.returncode != 0
    assert r.stderr.strip().count("\n") == 0, r.stderr
    assert "cmake" in r.stderr and "install" in r.stderr


def test_old_cmake_is_named(tmp_path):
    bindir = _toolbox(tmp_path, skip=("cmake",))
    _fake(bindir, "cmake", 'echo "cmake version 3.10.2"')
    r = _setup_with_path(bindir)
    assert r.returncode != 0 and "too old" in r.stderr and "3.16" in r.stderr
    assert r.stderr.strip().count("\n") == 0, r.stderr


def test_missing_compiler_is_named(tmp_path):
    r = _setup_with_path(_toolbox(tmp_path, skip=("g++",)))
    assert r.returncode != 0 and "g++" in r.stderr and "install" in r.stderr
    assert r.stderr.strip().count("\n") == 0, r.stderr


def test_missing_or_old_python_is_named(tmp_path):
    bindir = _toolbox(tmp_path, skip=("python3",))
    r = _setup_with_path(bindir)
    assert r.returncode != 0 and "Python 3.10-3.13" in r.stderr
    assert r.stderr.strip().count("\n") == 0, r.stderr
    _fake(bindir, "python3", 'if [ "$1" = "-c" ]; then echo 3.8.10; exit 0; fi; exit 1')
    r = _setup_with_path(bindir)
    assert r.returncode != 0 and "3.8.10" in r.stderr and "Python 3.10-3.13" in r.stderr
    assert r.stderr.strip().count("\n") == 0, r.stderr
