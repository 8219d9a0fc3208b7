"""Hostile input (issue 12, items 9-12): every bad value is one line ``mike-ros <cmd>: error: ...``, exit 2,
no traceback, no hang, and nothing recorded is lost.

Two parts:

- explicit regression tests, one per case listed in the issue (each failed on the main of issue 12's
  filing: a traceback, a hang, a bad value run, or a bag overwritten);
- a property-based suite (Hypothesis): malformed values for every CLI option, node parameter (``-p``) and
  params-file key, generated from the commands' own rule tables, each run through the real entry point
  (:func:`mike_ros.cli.run_command`) in a worker process with a timeout per case (test/helpers/hostile.py).
  A case that does not answer in time is a hang -- or a bad value that was accepted and started running.

The suite's tally (cases, tracebacks, hangs, time) is printed by the last test and written to
``$MIKE_ROS_HOSTILE_REPORT`` when that is set.
"""

import json
import math
import os
import resource
import stat
import subprocess
import sys
import threading
import time

import pytest
import yaml

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "helpers"))

from hostile import TALLY, Runner  # noqa: E402

from conftest import PYTHON, REPO  # noqa: E402

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402  (pinned in requirements/python.txt)
from hypothesis import strategies as st  # noqa: E402

T0 = time.monotonic()
ROOT = os.geteuid() == 0
# a directory nobody (root included) can create files in: procfs
UNWRITABLE_DIR = "/proc"


@pytest.fixture(scope="module")
def runner():
    r = Runner(python=PYTHON)
    yield r
    r.close()


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A scratch directory with the files the cases point at: a real bag, a FIFO, a non-MCAP file, ..."""
    d = tmp_path_factory.mktemp("hostile")
    from mike_ros.bag import BagWriter

    bag = d / "good.mcap"
    w = BagWriter(str(bag))
    w.add_topic("/chatter", "std_msgs/msg/String")
    for i in range(5):
        text = f"hello {i}".encode() + b"\0"
        data = b"\x00\x01\x00\x00" + len(text).to_bytes(4, "little") + text
        w.write("/chatter", data, 1_000_000_000 + i * 100_000_000)
    w.close()
    os.mkfifo(d / "fifo.mcap")
    (d / "notmcap.mcap").write_bytes(b"this is not an MCAP file\n" * 10)
    (d / "empty.mcap").write_bytes(b"")
    (d / "adir").mkdir()
    (d / "adir.mcap").mkdir()
    (d / "nonutf8.yaml").write_bytes(b"mass:\n  total_kg: \xff\xfe 7\n")
    (d / "list.yaml").write_text("- 1\n- 2\n")
    (d / "plain.txt").write_text("x\n")
    cfg = yaml.safe_load(open(os.path.join(REPO, "config", "mike.yaml")))
    cfg["mass"]["total_kg"] = True
    (d / "bool_mass.yaml").write_text(yaml.safe_dump(cfg))
    cfg["mass"]["total_kg"] = -3.0
    (d / "neg_mass.yaml").write_text(yaml.safe_dump(cfg))
    return d


def refused(res, *must_contain):
    """Assert a proper refusal; ``must_contain``: words the one line must name (case-insensitive)."""
    why = res.problem()
    assert why is None, why
    line = res.lines()[0].lower()
    for word in must_contain:
        assert word.lower() in line, f"'{word}' not in: {res.lines()[0]}"
    return res.lines()[0]


def params_file(tmp, values, node="/**"):
    p = tmp / f"params_{abs(hash(json.dumps(values, sort_keys=True, default=str)))}.yaml"
    p.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
    return str(p)


# ------------------------------------------------------------------------------------------------ item 9
# tracebacks


@pytest.mark.parametrize("argv", [
    ["fixed-point", "--plot", "{w}/missing/fp.png"],
    ["fixed-point", "--plot", UNWRITABLE_DIR + "/fp.png"],
    ["basin", "--grid", "8", "--quiet", "--plot", "{w}/missing/b.png"],
    ["walk", "--steps", "1", "--plot", "{w}/missing/walk.png"],
    ["analyze", "{w}/good.mcap", "--plot", UNWRITABLE_DIR + "/plots"],
    ["analyze", "{w}/good.mcap", "--plot", "{w}/plain.txt"],
])
def test_plot_into_missing_or_unwritable_directory(runner, work, argv):
    argv = [a.format(w=work) for a in argv]
    refused(runner.run(argv[0], argv[1:], cwd=str(work), timeout=180), "--plot")


@pytest.mark.skipif(ROOT, reason="root writes into a mode-0555 directory (the /proc cases above cover root)")
def test_plot_into_read_only_directory(runner, work):
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        refused(runner.run("fixed-point", ["--plot", str(ro / "fp.png")], timeout=120), "--plot")
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("cmd,argv", [
    ("walk", ["--config", "{w}/adir"]),
    ("walk", ["--config", "{w}/nonutf8.yaml"]),
    ("walk", ["--config", "/proc/self/mem"]),  # a regular file whose read fails (EIO), also as root
    ("walk", ["--config", "{w}/list.yaml"]),
    ("fixed-point", ["--model", "mike", "--config", "{w}/adir"]),
    ("sim", ["--ros-args", "-p", "config:={w}/adir"]),
    ("sim", ["--ros-args", "-p", "config:={w}/nonutf8.yaml"]),
])
def test_config_directory_unreadable_or_not_utf8(runner, work, cmd, argv):
    argv = [a.format(w=work) for a in argv]
    refused(runner.run(cmd, argv, cwd=str(work), timeout=120), "config")


@pytest.mark.skipif(ROOT, reason="root reads a mode-0000 file (/proc/self/mem covers an unreadable file)")
def test_config_unreadable_file(runner, work):
    f = work / "secret.yaml"
    f.write_text("mass: {}\n")
    f.chmod(0)
    refused(runner.run("walk", ["--config", str(f)]), "config")


@pytest.mark.parametrize("cmd,argv,word", [
    ("sim", ["--ros-args", "-p", "foot_switch_topic:=bad topic!"], "foot_switch_topic"),
    ("controller", ["--ros-args", "-p", "valve_command_topic:=bad topic!"], "valve_command_topic"),
    ("record", ["--topics", ""], "topic"),
    ("record", ["--topics", "ok", "bad topic!"], "topic"),
    ("replay", ["{w}/good.mcap", "-m", "/clock:=bad topic!"], "remap"),
    ("replay", ["{w}/good.mcap", "--topics", "/chat ter"], "topic"),
])
def test_invalid_topic_names(runner, work, cmd, argv, word):
    argv = [a.format(w=work) for a in argv]
    refused(runner.run(cmd, argv, cwd=str(work), timeout=120), word)


@pytest.mark.parametrize("cmd", ["sim", "controller", "experiment", "record", "replay"])
def test_use_sim_time_maybe(runner, work, cmd):
    pre = {"record": ["--topics", "/x", "-o", str(work / "st.mcap")], "replay": [str(work / "good.mcap")]}.get(cmd, [])
    refused(runner.run(cmd, pre + ["--ros-args", "-p", "use_sim_time:=maybe"], cwd=str(work), timeout=120),
            "use_sim_time")


@pytest.mark.parametrize("cmd,argv,word", [
    ("controller", ["--ros-args", "-p", "watchdog_timeout_s:=.inf"], "watchdog_timeout_s"),
    ("controller", ["--ros-args", "-p", "watchdog_timeout_s:=.nan"], "watchdog_timeout_s"),
    ("record", ["--topics", "/x", "--max-bag-duration", "inf"], "--max-bag-duration"),
    ("record", ["--topics", "/x", "--max-bag-duration", "nan"], "--max-bag-duration"),
    ("replay", ["{w}/good.mcap", "--start-offset", "nan"], "--start-offset"),
    ("replay", ["{w}/good.mcap", "--start-offset", "inf"], "--start-offset"),
])
def test_inf_and_nan(runner, work, cmd, argv, word):
    argv = [a.format(w=work) for a in argv]
    refused(runner.run(cmd, argv, cwd=str(work), timeout=120), word)


@pytest.mark.parametrize("cmd,argv,word", [
    ("experiment", ["--out", UNWRITABLE_DIR + "/exp"], "--out"),
    ("experiment", ["--out", "{w}/plain.txt"], "--out"),
    ("figures", ["--only", "3", "--out", UNWRITABLE_DIR + "/figs"], "--out"),
    ("figures", ["--only", "3", "--out", "{w}/plain.txt"], "--out"),
    ("demo", ["--runs", UNWRITABLE_DIR + "/runs"], "--runs"),
    ("demo", ["--runs", "{w}/plain.txt"], "--runs"),
])
def test_unusable_out_and_runs_directories(runner, work, cmd, argv, word):
    argv = [a.format(w=work) for a in argv]
    refused(runner.run(cmd, argv, cwd=str(work), timeout=120), word)


def test_grid_under_address_space_limit(tmp_path):
    """`prlimit --as`: the guard must see the process's limit, not only the machine's free RAM."""
    limit = 3 << 30  # 3 GiB of address space; --grid 4000 needs ~3.2 GB
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (%d, %d)); "
            "from mike_ros.cli import main; sys.exit(main(['basin', '--grid', '4000', '--quiet']))" % (limit, limit))
    r = subprocess.run([PYTHON, "-c", code], capture_output=True, text=True, timeout=300, cwd=str(tmp_path),
                       env=dict(os.environ, PYTHONPATH=REPO))
    assert r.returncode == 2, r.stderr[-3000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("mike-ros basin: error: grid 4000x4000"), r.stderr
    assert "Traceback" not in r.stderr


def test_available_memory_respects_rlimit_as(monkeypatch):
    from mike_ros.analysis import cellmap

    monkeypatch.setattr(resource, "getrlimit", lambda which: (cellmap._mapped_bytes() + (100 << 20), -1)
                        if which == resource.RLIMIT_AS else (-1, -1))
    assert cellmap._available_memory() <= 100 << 20
    from mike_ros.errors import UserError

    with pytest.raises(UserError, match="address-space limit"):
        cellmap.make_grid(1000)


# ------------------------------------------------------------------------------------------------ item 10
# hangs


@pytest.mark.parametrize("cmd,argv,word", [
    ("walk", ["--theta-dot=1e155"], "--theta-dot"),
    ("walk", ["--theta-dot=-50"], "--theta-dot"),
    ("walk", ["--swing-rate=1e155"], "--swing-rate"),
    ("bifurcation", ["--orbit-points", "100000000"], "--orbit-points"),
    ("bifurcation", ["--orbit-points", "-5"], "--orbit-points"),
    ("experiment", ["--ros-args", "-p", "startup_timeout_s:=.nan"], "startup_timeout_s"),
    ("analyze", ["{w}/fifo.mcap"], "fifo"),
    ("replay", ["{w}/fifo.mcap"], "fifo"),
])
def test_no_hang(runner, work, cmd, argv, word):
    argv = [a.format(w=work) for a in argv]
    refused(runner.run(cmd, argv, cwd=str(work), timeout=120), word)


def test_bag_reader_refuses_fifo(work):
    from mike_ros.bag import BagReader
    from mike_ros.errors import UserError

    out = {}

    def read():
        try:
            BagReader(str(work / "fifo.mcap"))
            out["ok"] = True
        except UserError as e:
            out["error"] = str(e)

    th = threading.Thread(target=read, daemon=True)
    th.start()
    th.join(60)
    if th.is_alive():  # blocked in open(): release it by opening the write end, then fail
        fd = os.open(work / "fifo.mcap", os.O_WRONLY | os.O_NONBLOCK)
        os.close(fd)
        pytest.fail("BagReader blocked on a FIFO named .mcap")
    assert "FIFO" in out.get("error", ""), out


def test_fsutil_regular_file_kinds(work):
    from mike_ros.errors import UserError
    from mike_ros.fsutil import require_regular_file

    assert require_regular_file(str(work / "good.mcap")) == str(work / "good.mcap")
    for path, word in [(work / "fifo.mcap", "FIFO"), (work / "adir", "directory"), ("/dev/null", "device"),
                       (work / "missing.mcap", "does not exist")]:
        with pytest.raises(UserError, match=word):
            require_regular_file(str(path), "bag")


# ------------------------------------------------------------------------------------------------ item 11
# bad values accepted


@pytest.mark.parametrize("node,values,word", [
    ("/**", {"pressure_mpa": "high"}, "pressure_mpa"),
    ("mike_sim", {"pressure_mpa": "high"}, "pressure_mpa"),
    ("/**", {"pressure_mpa": 0.9}, "pressure_mpa"),
    ("/**", {"stop_after_steps": "many"}, "stop_after_steps"),
    ("/**", {"time_mode": 3}, "time_mode"),
    ("/**", {"exit_on_fall": "perhaps"}, "exit_on_fall"),
])
def test_params_file_checked_like_p(runner, work, node, values, word):
    pf = params_file(work, values, node)
    refused(runner.run("sim", ["--ros-args", "--params-file", pf], cwd=str(work), timeout=120), word)


def test_params_file_same_refusal_as_p(runner, work):
    """The same value, given with -p or in a params file, gets the same one-line answer."""
    by_p = runner.run("controller", ["--ros-args", "-p", "watchdog_timeout_s:=1e-12"], timeout=120)
    by_file = runner.run("controller", ["--ros-args", "--params-file",
                                        params_file(work, {"watchdog_timeout_s": 1e-12})], timeout=120)
    assert refused(by_p, "watchdog_timeout_s") == refused(by_file, "watchdog_timeout_s")


@pytest.mark.parametrize("cmd,argv,word", [
    ("controller", ["-p", "watchdog_timeout_s:=1e-12"], "watchdog_timeout_s"),
    ("sim", ["-p", "real_time_factor:=1e9"], "real_time_factor"),
    ("sim", ["-p", "stop_after_s:=.nan"], "stop_after_s"),
    ("sim", ["-p", "stats_file:={w}/missing/stats.json"], "stats_file"),
    ("sim", ["-p", "stats_file:={w}/adir"], "stats_file"),
    ("experiment", ["-p", "launch_pressure_mpa:=0.9"], "launch_pressure_mpa"),
    ("experiment", ["-p", "pressures_mpa:=[0.05]"], "pressures_mpa"),
    ("experiment", ["-p", "compression:=bogus"], "compression"),
    ("experiment", ["-p", "service_timeout_s:=-1.0"], "service_timeout_s"),
])
def test_bad_parameter_values_refused(runner, work, cmd, argv, word):
    argv = ["--ros-args"] + [a.format(w=work) for a in argv]
    refused(runner.run(cmd, argv, cwd=str(work), timeout=120), word)


def test_unwritable_stats_file_at_exit_fails(procs, tmp_path):
    """The stats directory vanishes during the run: the sim's exit must say the results are lost."""
    d = tmp_path / "stats"
    d.mkdir()
    p = procs.start([PYTHON, "-m", "mike_ros.cli", "sim", "--ros-args", "-p", f"stats_file:={d}/s.json",
                     "-p", "marker_rate_hz:=0.0"], env={"PYTHONPATH": REPO})
    for line in p.stderr:  # the node is spinning once it waits for a controller
        if "holding the walker" in line:
            break
    else:
        pytest.fail("the sim did not start: " + p.stderr.read())
    d.rmdir()
    _, err = procs.stop(p)
    assert p.returncode == 2, err
    assert "mike-ros sim: error: -p stats_file:=" in err and "Traceback" not in err


@pytest.mark.parametrize("key", ["total_kg"])
def test_total_kg_true_is_not_one_kg(runner, work, key):
    line = refused(runner.run("walk", ["--config", str(work / "bool_mass.yaml")], timeout=120), "total_kg")
    assert "bool_mass.yaml" in line


def test_params_from_config_rejects_bools():
    from mike_ros.config import load_yaml
    from mike_ros.errors import UserError
    from mike_ros.models.mike import params_from_config

    cfg = load_yaml("mike.yaml")
    cfg["geometry"]["leg_length_m"] = True
    with pytest.raises(UserError, match="leg_length_m' must be a number, got True"):
        params_from_config(cfg, source="x.yaml")
    cfg = load_yaml("mike.yaml")
    cfg["knee"]["stance_knee_can_buckle"] = 1
    with pytest.raises(UserError, match="true or false"):
        params_from_config(cfg)


def test_config_error_names_the_file_given(runner, work):
    line = refused(runner.run("walk", ["--config", str(work / "neg_mass.yaml")], timeout=120), "total_kg")
    assert "neg_mass.yaml" in line and "config/mike.yaml" not in line


@pytest.mark.parametrize("cmd", ["fixed-point", "walk", "basin", "bifurcation"])
def test_plot_existing_dir_writes_nothing_beside_it(runner, work, cmd):
    d = work / f"plotdir_{cmd}"
    d.mkdir()
    refused(runner.run(cmd, ["--plot", str(d)], timeout=120), "--plot", "directory")
    assert not os.path.exists(str(d) + ".png")


def test_plot_without_png_suffix_refused(runner, work):
    refused(runner.run("fixed-point", ["--plot", str(work / "fig")], timeout=120), ".png")
    assert not os.path.exists(str(work / "fig.png"))


def test_record_dev_null(runner, work):
    before = os.path.exists("/dev/null.mcap")
    refused(runner.run("record", ["-o", "/dev/null", "--topics", "/x"], cwd=str(work), timeout=60), "/dev/null")
    assert os.path.exists("/dev/null.mcap") == before
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_record_existing_output_refused(runner, work):
    refused(runner.run("record", ["-o", str(work / "good.mcap"), "--topics", "/x"], timeout=60), "exists")


def test_argparse_errors_are_one_line(runner):
    for cmd, argv in [("walk", ["--steps", "many"]), ("analyze", []), ("record", ["--compression", "xz"]),
                      ("replay", []), ("experiment", ["--steps", "x"]), ("demo", ["--bogus"])]:
        refused(runner.run(cmd, argv, timeout=60))


# ------------------------------------------------------------------------------------------------ item 12
# lost data


def test_experiment_resolution_too_fine_refused(runner, work):
    line = refused(runner.run("experiment", ["--protocol", "step-down-sweep", "--resolution", "1e-300", "--out",
                                             str(work / "exp"), "--ros-args", "-p", "startup_timeout_s:=1.0"],
                              timeout=120), "--resolution")
    assert "1e-06" in line or "um" in line


def test_experiment_resolution_parameter_too_fine_refused(runner, work):
    refused(runner.run("experiment", ["--out", str(work / "exp2"), "--ros-args", "-p", "resolution_m:=1e-300",
                                      "-p", "startup_timeout_s:=1.0"], timeout=120), "resolution_m")


def test_bisection_bag_names_unique_at_finest_resolution():
    """Every height a bisection at the finest allowed resolution can try has its own bag name."""
    from mike_ros.nodes.experiment import MIN_RESOLUTION_M, RULES, bag_name

    hi_max = RULES["max_height_m"].hi
    for max_h in (hi_max, 0.004, 0.0123):
        names = {bag_name("step-down-sweep", 0.55, 0.0), bag_name("step-down-sweep", 0.55, max_h)}
        tried = 2

        def walk(lo, hi, depth):
            nonlocal tried
            if hi - lo <= MIN_RESOLUTION_M * (1 + 1e-9):
                return
            mid = 0.5 * (lo + hi)
            names.add(bag_name("step-down-sweep", 0.55, mid))
            tried += 1
            if depth < 12:  # both branches near the top, then one path to the bottom
                walk(lo, mid, depth + 1)
                walk(mid, hi, depth + 1)
            else:
                walk(lo, mid, depth + 1)

        walk(0.0, max_h, 0)
        assert len(names) == tried


def test_experiment_refuses_to_overwrite_bags(runner, work):
    out = work / "exp_old"
    out.mkdir()
    old = out / "launch_0.550MPa.mcap"
    old.write_bytes(b"recorded earlier")
    refused(runner.run("experiment", ["--protocol", "launch", "--out", str(out), "--ros-args", "-p",
                                      "startup_timeout_s:=1.0"], timeout=120), "never overwritten")
    assert old.read_bytes() == b"recorded earlier"


def test_duplicate_pressures_refused(runner, work):
    refused(runner.run("experiment", ["--pressures", "0.30,0.3001", "--out", str(work / "dup")], timeout=60),
            "more than once")


# ------------------------------------------------------------------------------------------------ rules
# the declarative tables themselves (in-process, many examples)


def _tables():
    from mike_ros.nodes import controller, experiment, sim

    return {"sim": (sim.PARAMS, sim.RULES), "controller": (controller.PARAMS, controller.RULES),
            "experiment": (experiment.PARAMS, experiment.RULES)}


def test_every_default_passes_its_rule():
    from mike_ros.nodes._common import check_params

    for node, (params, rules) in _tables().items():
        assert set(rules) <= set(params), node
        check_params({k: d for k, (d, _desc) in params.items()}, rules)


def test_config_files_pass_the_rules():
    from mike_ros.nodes._common import check_params

    for node, (params, rules) in _tables().items():
        f = os.path.join(REPO, "config", f"{node}.yaml")
        if not os.path.exists(f):
            continue
        data = yaml.safe_load(open(f)) or {}
        for _name, section in data.items():
            vals = dict({k: d for k, (d, _desc) in params.items()}, **(section or {}).get("ros__parameters", {}))
            check_params(vals, rules)


# ------------------------------------------------------------------------------------------------ Hypothesis
# malformed values generated from the rule tables

# Reproducible in CI: a fixed seed per test (HYPOTHESIS_RANDOM=1 draws new cases each run).
SETTINGS = dict(deadline=None, database=None, suppress_health_check=list(HealthCheck))


def fixed_seed(n):
    return (lambda f: f) if os.environ.get("HYPOTHESIS_RANDOM") == "1" else seed(n)
TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",), exclude_characters="\0"), min_size=1,
               max_size=12)
NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])


def bad_number(rng):
    """Numbers the Range ``rng`` refuses: outside it, non-finite, or not numbers at all."""
    outs = [NONFINITE]
    if rng.lo is not None:
        outs.append(st.floats(max_value=rng.lo, exclude_max=not rng.lo_open, allow_nan=False, allow_infinity=False,
                              min_value=-1e300))
    if rng.hi is not None:
        outs.append(st.floats(min_value=rng.hi, exclude_min=not rng.hi_open, allow_nan=False, allow_infinity=False,
                              max_value=1e300))
    outs.append(TEXT.filter(lambda s: not _yaml_number(s)))
    outs.append(st.booleans())
    outs.append(st.lists(st.integers(-5, 5), min_size=0, max_size=3))
    if rng.integer:
        outs.append(st.floats(-1e6, 1e6).filter(lambda x: x != int(x)))
    return st.one_of(outs)


def _yaml_number(s):
    try:
        v = yaml.safe_load(s)
    except yaml.YAMLError:
        return False
    return isinstance(v, (int, float)) and not isinstance(v, bool)


BAD_TOPICS = st.one_of(
    st.sampled_from(["bad topic!", "", "/", "//x", "x/", "1abc", "a b", "~x~", "x//y", "{x}", "a.b", "-x", "/x/"]),
    st.builds(lambda a, c, b: a + c + b, st.sampled_from(["foot", "/mike/", "x"]), st.sampled_from(list(" !@#$%^&*()=+,;:'\"<>?\\|")),
              st.sampled_from(["", "switches", "/y"])))


def bad_value(rule, default):
    """A strategy of values the rule (or the parameter's type) refuses."""
    from mike_ros.nodes._common import Each, OneOf, OutputFile, Range, TopicName

    if isinstance(rule, Range):
        return bad_number(rule)
    if isinstance(rule, OneOf):
        if all(isinstance(c, bool) for c in rule.choices):
            return st.one_of(TEXT.filter(lambda s: not isinstance(_yaml(s), bool)),
                             st.floats(allow_nan=False, allow_infinity=False))
        return st.one_of(TEXT.filter(lambda s: _yaml(s) not in rule.choices), st.integers(-10, 10), st.booleans())
    if isinstance(rule, Each):
        return st.one_of(st.just([]), st.lists(bad_value(rule.rule, None), min_size=1, max_size=3)
                         .filter(lambda xs: all(isinstance(x, type(xs[0])) for x in xs)),
                         TEXT.filter(lambda s: not isinstance(_yaml(s), list)))
    if isinstance(rule, TopicName):
        return st.one_of(BAD_TOPICS, st.integers(), st.booleans())
    if isinstance(rule, OutputFile):
        return st.one_of(st.sampled_from([UNWRITABLE_DIR + "/nope/s.json", "/nonexistent_dir_xyz/s.json", "/tmp",
                                          "/dev/null"]), st.integers(1, 9), st.booleans())
    # no rule: only the type is checked
    if isinstance(default, bool):
        return st.one_of(TEXT.filter(lambda s: not isinstance(_yaml(s), bool)), st.integers(2, 99), st.floats(0.5, 9))
    if isinstance(default, str):
        return st.one_of(st.integers(-99, 99), st.floats(allow_nan=False), st.booleans(),
                         st.lists(st.integers(0, 3), min_size=1, max_size=2))
    if isinstance(default, list):
        return st.one_of(TEXT.filter(lambda s: not isinstance(_yaml(s), list)), st.integers())
    return st.one_of(TEXT.filter(lambda s: not _yaml_number(s)), st.booleans())


def _yaml(s):
    try:
        return yaml.safe_load(s)
    except yaml.YAMLError:
        return object()


def as_p_value(v):
    """A value as it would be typed after ``-p name:=`` (rcl parses it as YAML)."""
    if isinstance(v, str):
        return v
    if isinstance(v, float) and math.isnan(v):
        return ".nan"
    if isinstance(v, float) and math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()


# parameters a test run must not exercise with a *valid* value by accident: the node would run
NO_RULE_SKIP = {"out_dir", "config"}  # strings whose any text is a valid path/name; type errors only


def node_param_cases(node):
    params, rules = _tables()[node]
    params = dict(params, use_sim_time=(False, "rclpy's own"))  # every node has it

    @st.composite
    def case(draw):
        name = draw(st.sampled_from(sorted(params)))
        default = params[name][0]
        rule = rules.get(name)
        value = draw(bad_value(rule, default) if (rule is not None or name not in NO_RULE_SKIP)
                     else st.one_of(st.integers(), st.booleans(), st.floats(allow_nan=False)))
        how = draw(st.sampled_from(["-p", "params-file"]))
        return name, value, how

    return case()


@pytest.mark.parametrize("node,examples", [("sim", 90), ("controller", 70), ("experiment", 80)])
def test_hypothesis_node_parameters(runner, tmp_path_factory, node, examples):
    d = tmp_path_factory.mktemp(f"hyp_{node}")
    failures = []

    @fixed_seed(sum(map(ord, node)))
    @settings(max_examples=examples, **SETTINGS)
    @given(node_param_cases(node))
    def prop(c):
        name, value, how = c
        extra = ["-p", "startup_timeout_s:=1.0"] if node == "experiment" and name != "startup_timeout_s" else []
        if how == "-p":
            argv = ["--ros-args", "-p", f"{name}:={as_p_value(value)}"] + extra
        else:
            if isinstance(value, str) and node == "experiment" and name == "out_dir":
                return
            argv = ["--ros-args", "--params-file", params_file(d, {name: value})] + extra
        if node == "experiment":
            argv = ["--out", str(d / "out")] + argv
        res = runner.run(node, argv, cwd=str(d), timeout=90, generated=True)
        why = res.problem()
        if why:
            failures.append(why)
        assert why is None, why

    prop()


def cli_cases():
    """(command, argv) with exactly one malformed option, for every option of every command."""
    def opt(cmd, flag, values, pre=()):
        def argv(v):
            if not flag:
                return list(pre) + [v]
            # '--x=-inf': argparse would take a separate '-inf' for an option of its own
            return list(pre) + ([f"{flag}={v}"] if v.startswith("-") else [flag, v])
        return st.builds(lambda v: (cmd, argv(v)), values)

    def f2s(xs):
        return xs.map(lambda x: repr(x) if isinstance(x, float) else str(x))

    out_of = lambda lo, hi: st.one_of(st.floats(max_value=lo, exclude_max=True, allow_nan=False, allow_infinity=False),  # noqa
                                      st.floats(min_value=hi, exclude_min=True, allow_nan=False, allow_infinity=False),
                                      NONFINITE)
    not_number = TEXT.filter(lambda s: _float_or_none(s) is None)
    not_int = st.one_of(TEXT.filter(lambda s: _int_or_none(s) is None),
                        f2s(st.floats(0.5, 1e6).filter(lambda x: x != int(x))))
    bad_path = st.sampled_from(["{w}/missing/x.png", "{w}/adir", UNWRITABLE_DIR, "/dev/null", "{w}/plain.txt"])
    bad_png = st.sampled_from(["{w}/missing/x.png", "{w}/adir", "{w}/x.jpg", "{w}/noext", "/dev/null"])
    bad_cfg = st.sampled_from(["{w}/missing.yaml", "{w}/adir", "{w}/nonutf8.yaml", "{w}/list.yaml",
                               "{w}/bool_mass.yaml", "{w}/neg_mass.yaml", "/proc/self/mem", "{w}/fifo.mcap"])
    bad_bag = st.sampled_from(["{w}/missing.mcap", "{w}/fifo.mcap", "{w}/notmcap.mcap", "{w}/empty.mcap",
                               "{w}/adir", "/dev/null"])
    bad_dir = st.sampled_from([UNWRITABLE_DIR + "/x", "{w}/plain.txt", "/dev/null", "{w}/plain.txt/sub"])
    bag = "{w}/good.mcap"
    pos = lambda hi: st.one_of(f2s(out_of(0.0, hi)), not_number)  # noqa: E731
    return st.one_of(
        # walk / fixed-point --model mike (Mike, SI)
        opt("walk", "--steps", st.one_of(st.integers(max_value=0).map(str), st.integers(100001, 10**12).map(str),
                                         not_int)),
        opt("walk", "--pressure", st.one_of(f2s(out_of(0.1 - 1e-9, 0.6 + 1e-9)), not_number)),  # 1e-12 tolerance
        opt("walk", "--theta", st.one_of(f2s(st.floats(max_value=0.0, allow_nan=False)),
                                         f2s(st.floats(min_value=0.8, allow_nan=False)), f2s(NONFINITE), not_number)),
        opt("walk", "--theta-dot", st.one_of(f2s(out_of(-3.7, 3.7).filter(lambda x: not abs(x) < 3.8)), not_number)),
        opt("walk", "--swing-rate", st.one_of(f2s(out_of(-10, 10)), not_number)),
        opt("walk", "--gamma", st.one_of(f2s(out_of(-0.2, 0.2).filter(lambda x: not abs(x) < 0.2)), not_number)),
        opt("walk", "--step-down", st.one_of(TEXT.filter(lambda s: "@" not in s or s.count("@") > 1),
                                             st.sampled_from(["0.01@nan", "inf@1", "-0.01@1", "5@1", "x@y"]))),
        opt("walk", "--config", bad_cfg),
        opt("walk", "--plot", bad_png),
        opt("walk", "--model", TEXT.filter(lambda s: s != "mike")),
        opt("fixed-point", "--pressure", st.one_of(f2s(out_of(0.1 - 1e-9, 0.6 + 1e-9)), not_number),
            pre=["--model", "mike"]),
        opt("fixed-point", "--config", bad_cfg, pre=["--model", "mike"]),
        # fixed-point / basin / bifurcation / figures (simplest walker, dimensionless)
        opt("fixed-point", "--gamma", st.one_of(f2s(st.floats(max_value=0.0, allow_nan=False, allow_infinity=False)),
                                                f2s(NONFINITE), not_number)),
        opt("fixed-point", "--k", st.one_of(f2s(st.floats(max_value=-1e-9, allow_nan=False)), f2s(NONFINITE),
                                            not_number)),
        opt("fixed-point", "--phi-sp", st.one_of(f2s(NONFINITE), not_number)),
        opt("fixed-point", "--c", st.one_of(f2s(NONFINITE), not_number)),
        opt("fixed-point", "--gait", TEXT.filter(lambda s: s not in ("long", "short"))),
        opt("fixed-point", "--alpha", st.one_of(f2s(NONFINITE), not_number), pre=["--model", "rimless"]),
        opt("fixed-point", "--plot", bad_png),
        opt("basin", "--grid", st.one_of(st.integers(max_value=3).map(str), st.integers(20001, 10**9).map(str),
                                         not_int)),
        st.builds(lambda w: ("basin", ["--grid", "8", "--quiet", "--window"] + w.split()),
                  st.sampled_from(["1 0 -1 0", "0 1 0 -1", "nan 1 -1 0", "0 inf -1 0", "0 0 0 0", "0 1 -1"])),
        opt("basin", "--gamma", st.one_of(f2s(NONFINITE), not_number), pre=["--grid", "8"]),
        opt("basin", "--k", st.one_of(f2s(st.floats(max_value=-1e-9, allow_nan=False)), not_number),
            pre=["--grid", "8"]),
        opt("basin", "--plot", bad_png, pre=["--grid", "8"]),
        opt("basin", "--model", TEXT.filter(lambda s: s not in ("simplest", "rimless"))),
        opt("bifurcation", "--orbit-points", st.one_of(st.integers(max_value=-1).map(str),
                                                       st.integers(2001, 10**12).map(str), not_int)),
        opt("bifurcation", "--points", st.one_of(st.integers(max_value=2).map(str), st.integers(5001, 10**12).map(str),
                                                 not_int)),
        opt("bifurcation", "--gamma-min", st.one_of(f2s(st.floats(max_value=0.0, allow_nan=False)), f2s(NONFINITE),
                                                    not_number)),
        opt("bifurcation", "--gamma-max", st.one_of(f2s(st.floats(min_value=0.02, allow_nan=False)), f2s(NONFINITE),
                                                    not_number)),
        opt("bifurcation", "--plot", bad_png),
        opt("figures", "--grid", st.one_of(st.integers(max_value=3).map(str), not_int), pre=["--only", "3"]),
        opt("figures", "--out", bad_dir, pre=["--only", "3"]),
        opt("figures", "--only", TEXT.filter(lambda s: s not in list("34567"))),
        # analyze
        opt("analyze", None, bad_bag),
        opt("analyze", "--plot", bad_dir, pre=[bag]),
        # record (validation happens before ROS starts)
        opt("record", "-o", st.sampled_from(["/dev/null", bag, "{w}/adir", "{w}/plain.txt", "{w}/plain.txt/x.mcap"]),
            pre=["--topics", "/x"]),
        opt("record", "--topics", BAD_TOPICS.filter(lambda s: not s.startswith("-"))),
        opt("record", "--max-bag-size", st.one_of(st.integers(max_value=1023).map(str), not_int),
            pre=["--topics", "/x"]),
        opt("record", "--max-bag-duration", pos(7 * 24 * 3600.0), pre=["--topics", "/x"]),
        opt("record", "--queue-depth", st.one_of(st.integers(max_value=0).map(str), not_int), pre=["--topics", "/x"]),
        opt("record", "--compression", TEXT.filter(lambda s: s not in ("zstd", "lz4", "none"))),
        # replay
        opt("replay", None, bad_bag),
        opt("replay", "--rate", pos(1000.0), pre=[bag]),
        opt("replay", "--start-offset", st.one_of(f2s(st.floats(max_value=-1e-9, allow_nan=False)), f2s(NONFINITE),
                                                  f2s(st.floats(10.0, 1e8)), not_number), pre=[bag]),
        opt("replay", "--clock", pos(10000.0), pre=[bag]),
        opt("replay", "--read-ahead", st.one_of(st.integers(max_value=0).map(str), not_int), pre=[bag]),
        opt("replay", "--wait-for-subscribers", st.one_of(f2s(st.floats(max_value=-1e-9, allow_nan=False)),
                                                          f2s(NONFINITE), not_number), pre=[bag]),
        opt("replay", "--topics", BAD_TOPICS.filter(lambda s: not s.startswith("-") and s.strip()), pre=[bag]),
        opt("replay", "--remap", st.one_of(BAD_TOPICS.filter(lambda s: not s.startswith("-")).map(lambda s: "/chatter:=" + s),
                                           st.sampled_from(["nosep", ":=x", "/chatter:="])), pre=[bag]),
        # experiment (checked before ROS starts)
        opt("experiment", "--protocol", TEXT.filter(lambda s: s not in ("launch", "step-down", "step-down-sweep"))),
        opt("experiment", "--pressures", st.one_of(
            st.lists(st.floats(0.6001, 1e7), min_size=1, max_size=3).map(lambda xs: ",".join(map(repr, xs))),
            st.lists(st.floats(-1e3, 0.0999), min_size=1, max_size=3).map(lambda xs: ",".join(map(repr, xs))),
            st.sampled_from(["", ",", "nan", "0.3,inf", "0.3,0.3", "high", "0.3;0.4"]))),
        opt("experiment", "--height", st.one_of(f2s(out_of(0.0, 0.1)), not_number)),
        opt("experiment", "--max-height", st.one_of(f2s(out_of(1e-12, 0.1)), not_number)),
        opt("experiment", "--resolution", st.one_of(f2s(out_of(1e-6, 0.01)), not_number)),
        opt("experiment", "--steps", st.one_of(st.integers(max_value=0).map(str), st.integers(10001, 10**9).map(str),
                                               not_int)),
        opt("experiment", "--out", bad_dir),
        # demo (checked before anything starts)
        opt("demo", "--runs", bad_dir),
        opt("demo", "--pressures", st.sampled_from(["0.9", "nan", "x", "0.3,0.3", ""])),
    )


_MIKE = {}


def _mike_cfg():
    """config/mike.yaml parsed once, and its numeric keys that the model's loader reads (deleting one is
    refused; keys only documented there, e.g. geometry.width_m, are not read)."""
    if not _MIKE:
        import copy

        from mike_ros.config import load_yaml
        from mike_ros.errors import UserError
        from mike_ros.models.mike import params_from_config

        cfg = load_yaml("mike.yaml")

        def walk(d, prefix=""):
            for k, v in d.items():
                if isinstance(v, dict):
                    yield from walk(v, f"{prefix}{k}.")
                elif isinstance(v, (int, float)) and not isinstance(v, bool):
                    yield f"{prefix}{k}"

        read = []
        for key in sorted(walk(cfg)):
            c = copy.deepcopy(cfg)
            *path, last = key.split(".")
            d = c
            for k in path:
                d = d[k]
            del d[last]
            try:
                params_from_config(c)
            except UserError:
                read.append(key)
        _MIKE.update(cfg=cfg, keys=read)
    return _MIKE


@fixed_seed(77)
@settings(max_examples=300, **SETTINGS)
@given(st.data())
def test_hypothesis_mike_config_keys(data):
    """Every number of config/mike.yaml, replaced by a non-number (a YAML bool, text, null, a list, NaN,
    inf) or deleted: one UserError naming the key and the file given, nothing else (in-process: the model's
    own loader; `walk --config` and `sim -p config:=` call it)."""
    import copy

    from mike_ros.errors import UserError
    from mike_ros.models.mike import params_from_config

    m = _mike_cfg()
    assert len(m["keys"]) > 40
    key = data.draw(st.sampled_from(m["keys"]))
    bad = data.draw(st.one_of(st.booleans(), TEXT, st.none(), st.lists(st.floats(0, 1), max_size=2), NONFINITE,
                              st.just("<deleted>")))
    cfg = copy.deepcopy(m["cfg"])
    *path, last = key.split(".")
    d = cfg
    for k in path:
        d = d[k]
    if bad == "<deleted>":
        del d[last]
    else:
        d[last] = bad
    with pytest.raises(UserError) as e:
        params_from_config(cfg, source="given.yaml")
    # an estimate written {value, range} is named by its key (the message says what its value must be)
    assert str(e.value).startswith("given.yaml: ") and key.removesuffix(".value") in str(e.value), str(e.value)


def _float_or_none(s):
    try:
        return float(s)
    except ValueError:
        return None


def _int_or_none(s):
    try:
        return int(s)
    except ValueError:
        return None


@pytest.mark.parametrize("part", range(4))
def test_hypothesis_cli_options(runner, work, part):
    """Four runs of 100 examples (four seeds), so that a failure names a smaller batch."""
    @fixed_seed(1000 + part)
    @settings(max_examples=100, **SETTINGS)
    @given(cli_cases())
    def prop(case):
        cmd, argv = case
        argv = [a.replace("{w}", str(work)) for a in argv]
        res = runner.run(cmd, argv, cwd=str(work), timeout=120, generated=True)
        why = res.problem()
        assert why is None, why

    prop()


def test_zz_hostile_tally():
    """The suite's count: at least 300 generated cases, zero tracebacks, zero hangs (when it all ran)."""
    t = TALLY.as_dict()
    t["suite_wall_s"] = round(time.monotonic() - T0, 1)
    print("\nhostile-input tally: " + json.dumps({k: v for k, v in t.items() if k != "lines"}))
    if os.environ.get("MIKE_ROS_HOSTILE_REPORT"):
        with open(os.environ["MIKE_ROS_HOSTILE_REPORT"], "w") as f:
            json.dump(t, f, indent=1)
    assert t["tracebacks"] == 0 and t["hangs"] == 0 and t["other_failures"] == 0, t
    if t["generated_cases"] < 300:
        pytest.skip(f"only {t['generated_cases']} generated cases ran (a subset of the suite was selected)")
