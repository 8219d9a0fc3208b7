"""Benches and tests leave no process behind (issue 12 item 16): process groups, SIGINT -> SIGTERM ->
SIGKILL, cleanup at exit and on SIGTERM; and ``make test-stress`` kills its CPU hogs whatever happens."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from conftest import MIKE_ROS, REPO, run
from observe import Lines

# a child that ignores SIGINT and SIGTERM (as a wedged node does) and has a grandchild in its group
STUBBORN = textwrap.dedent("""
    import os, signal, subprocess, sys, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    g = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                          "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('grandchild', flush=True); time.sleep(600)"],
                         stdout=subprocess.PIPE, text=True)
    g.stdout.readline()
    print(g.pid, flush=True)
    time.sleep(600)
""")


def alive(pid):
    """True while ``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def descendants(pid):
    """Every process below ``pid`` (by parent links in /proc), found now."""
    children = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def test_stop_escalates_to_sigkill_and_takes_the_whole_group():
    from mike_ros.procgroup import ProcessGroup

    with ProcessGroup(timeouts=(0.5, 0.5, 5.0), handle_signals=False) as group:
        p = group.start([sys.executable, "-c", STUBBORN], stdout=subprocess.PIPE, text=True)
        grandchild = int(p.stdout.readline())
        assert alive(p.pid) and alive(grandchild)
        used = group.stop(p)
    assert used == signal.SIGKILL and p.returncode == -signal.SIGKILL
    from conftest import wait_for

    # the orphaned grandchild is killed by the group SIGKILL, then reaped by init: wait for that event
    assert wait_for(lambda: not alive(grandchild), timeout=10)


def test_stop_takes_what_the_leader_left_in_its_group():
    """A leader that exits on SIGINT but leaves a child in its group: the child goes too."""
    from mike_ros.procgroup import stop

    # (SIGINT's default handler set explicitly: a program started in the background inherits it ignored)
    code = ("import signal, subprocess, sys, time; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "g = subprocess.Popen([sys.executable, '-c', "
            "'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(600)']); "
            "print(g.pid, flush=True); time.sleep(600)")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, start_new_session=True)
    orphan = int(p.stdout.readline())
    assert stop(p, timeouts=(10.0, 5.0, 5.0)) == signal.SIGINT
    assert p.returncode != 0
    from conftest import wait_for

    assert wait_for(lambda: not alive(orphan), timeout=10)  # SIGKILL is delivered, not waited for


def test_process_group_stops_its_children_at_exit_and_on_sigterm():
    """A program that started children with ProcessGroup and dies of SIGTERM, or just returns, leaves
    none of them running (the atexit hook and the signal handler)."""
    prog = textwrap.dedent(f"""
        import subprocess, sys, time
        sys.path.insert(0, {REPO!r})
        from mike_ros.procgroup import ProcessGroup
        g = ProcessGroup(timeouts=(0.5, 0.5, 5.0))
        ps = [g.start([sys.executable, "-c", {STUBBORN!r}], stdout=subprocess.PIPE, text=True) for _ in range(2)]
        pids = [p.pid for p in ps] + [int(p.stdout.readline()) for p in ps]
        print(*pids, flush=True)
        if sys.argv[1] == "exit":
            sys.exit(0)
        time.sleep(600)
    """)
    for how in ("exit", "sigterm"):
        p = subprocess.Popen([sys.executable, "-c", prog, how], stdout=subprocess.PIPE, text=True)
        pids = [int(x) for x in p.stdout.readline().split()]
        assert len(pids) == 4 and all(alive(x) for x in pids)
        if how == "sigterm":
            p.send_signal(signal.SIGTERM)
        assert p.wait(timeout=60) == (0 if how == "exit" else 128 + signal.SIGTERM)
        assert not any(alive(x) for x in pids), how


def test_bench_graph_killed_mid_walk_leaves_no_process(tmp_path):
    """bench/graph.py gets SIGTERM while its nodes walk: the controller and the sim go with it (on main
    the controller, in a session of its own, kept running)."""
    bench = subprocess.Popen([sys.executable, os.path.join(REPO, "bench", "graph.py"), "--lockstep-steps", "100000",
                              "--realtime-steps", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    err = Lines(bench.stderr, "bench/graph.py")
    started = []
    try:
        err.wait("lockstep walk of 100000 steps", timeout=120)
        # both node processes exist (their logs go to /dev/null: the process table is what is observed)
        from conftest import wait_for

        def nodes():
            return [pid for pid in descendants(bench.pid)
                    if any(k in open(f"/proc/{pid}/cmdline", "rb").read() for k in (b"controller", b"sim"))]

        assert wait_for(lambda: len(nodes()) >= 2, timeout=120)
        # watch the bench's own (isolated) domain, read from a node's environment, until the walk is on
        env = dict(v.split("=", 1) for v in open(f"/proc/{nodes()[0]}/environ", "rb").read().decode().split("\0")
                   if "=" in v)
        watcher = subprocess.Popen([sys.executable, os.path.join(REPO, "test", "helpers", "watch.py"),
                                    "/sim/heel_strike=mike_ros/msg/HeelStrike"], stdout=subprocess.PIPE, text=True,
                                   env=dict(os.environ, ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"], PYTHONPATH=REPO),
                                   start_new_session=True)
        try:
            seen = Lines(watcher.stdout, "watch.py")
            seen.wait("/sim/heel_strike 2", timeout=300)  # mid-walk
        finally:
            from mike_ros.procgroup import stop

            stop(watcher, timeouts=(10.0, 5.0, 5.0))
        started = descendants(bench.pid)
        bench.send_signal(signal.SIGTERM)
        rc = bench.wait(timeout=120)
        left = [pid for pid in started if alive(pid)]
        assert not left, [open(f"/proc/{pid}/cmdline", "rb").read() for pid in left]
        assert rc == 128 + signal.SIGTERM and "Traceback" not in err.join(), (rc, err.join())
    finally:  # whatever the bench left: by pid, the processes this test saw it start
        if bench.poll() is None:
            os.killpg(bench.pid, signal.SIGKILL)
        for pid in set(started + descendants(bench.pid)):
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_make_test_stress_kills_its_hogs_even_when_tests_fail(tmp_path):
    probe = tmp_path / "test_probe.py"
    out = tmp_path / "hogs.txt"
    probe.write_text(textwrap.dedent(f"""
        import os

        def test_hogs_run_beside_me():
            shell = os.getppid()
            hogs = []
            for d in os.listdir("/proc"):
                if d.isdigit():
                    try:
                        stat = open(f"/proc/{{d}}/stat").read()
                        cmd = open(f"/proc/{{d}}/cmdline", "rb").read()
                    except OSError:
                        continue
                    if int(stat.rsplit(")", 1)[1].split()[1]) == shell and b"while 1: pass" in cmd:
                        hogs.append(d)
            open({str(out)!r}, "w").write(" ".join(hogs))
            assert len(hogs) == 2
            assert False, "a failing suite"
    """))
    r = run(["make", "-s", "-C", REPO, "-o", "setup", "test-stress", f"STRESS_TESTS={probe}",
             "PYTEST_ARGS=-q -p no:cacheprovider"], timeout=300, reap_group=False)  # the hogs: make's own job
    assert r.returncode != 0 and "a failing suite" in r.stdout, r.stdout + r.stderr
    hogs = [int(x) for x in out.read_text().split()]
    assert len(hogs) == 2, r.stdout
    assert not any(alive(h) for h in hogs)


@pytest.mark.parametrize("how", ["run", "procs"])
def test_sigterm_to_the_test_session_stops_what_its_tests_started(tmp_path, how):
    """A test session that gets SIGTERM (a cancelled CI job, make's trap) stops the processes its running
    test started, the ones a shell started for it included: conftest turns SIGTERM into the teardown
    Ctrl-C runs, and ``run`` stops the command's whole process group (subprocess.run killed only the
    shell, and a sim it had started walked on)."""
    pids = tmp_path / "pids.txt"
    shell = f"{sys.executable} -c 'import time; time.sleep(600)' & echo $! > {pids}; wait"
    body = (f"run(['bash', '-c', {shell!r}], timeout=600)" if how == "run" else
            f"procs.start(['bash', '-c', {shell!r}]); import time; time.sleep(600)")
    # the project's conftest, as the probe's own (its hooks and fixtures star-imported)
    (tmp_path / "conftest.py").write_text(textwrap.dedent(f"""
        import importlib.util
        import sys
        sys.path.insert(0, {os.path.join(REPO, 'test')!r})
        spec = importlib.util.spec_from_file_location("project_conftest", {os.path.join(REPO, 'test', 'conftest.py')!r})
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        globals().update({{k: v for k, v in vars(mod).items() if not k.startswith("__")}})
    """))
    probe = tmp_path / "test_probe.py"
    probe.write_text(textwrap.dedent(f"""
        from conftest import run

        def test_hangs(procs):
            {body}
    """))
    env = dict(os.environ, PYTHONPATH=REPO)
    session = subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(probe)],
                               cwd=str(tmp_path), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)
    try:
        from conftest import wait_for

        assert wait_for(lambda: pids.exists() and pids.read_text().strip(), timeout=120), "the probe never started"
        sleeper = int(pids.read_text())
        assert alive(sleeper)
        session.send_signal(signal.SIGTERM)
        out, _ = session.communicate(timeout=120)
        assert wait_for(lambda: not alive(sleeper), timeout=30), out
    finally:
        if session.poll() is None:
            os.killpg(session.pid, signal.SIGKILL)
        if pids.exists() and pids.read_text().strip() and alive(int(pids.read_text())):
            os.kill(int(pids.read_text()), signal.SIGKILL)
