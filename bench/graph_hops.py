"""Per-hop latency of the sim -> controller -> sim path (issue 13): where a contact's answer spends its time.

    .venv/bin/python bench/graph_hops.py SECONDS PRIORITY spin|take        (e.g. 20 40 take)

The real ControllerNode in one process (its EventsExecutor spin), a sim-like pinger in the other that
publishes FootSwitches edges at 200 Hz and waits for the echoing ValveCommand either with the executor
(--wait spin: SingleThreadedExecutor.spin_once on a node with the sim's entities) or a direct take.
Timestamps (CLOCK_MONOTONIC, comparable across processes): t0 before publish, t1 on_sample entry,
t2 after the controller's publish returned, t3 the sim's callback entry; with HOPS_STAGES=1 also the
median wall time of the controller's stages (clock read, control core, deadlines, publish). Prints JSON.
Runs in an isolated ROS domain; the controller process is killed (its group) at exit."""
import json, os, subprocess, sys, time
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
PY = os.path.join(REPO, ".venv", "bin", "python")

def ctl(seconds, prio):
    if prio: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    import gc, rclpy
    rclpy.init()
    from mike_ros.nodes.controller import ControllerNode
    node = ControllerNode()
    rec = {}
    orig_on, orig_pub = node.on_sample, node.pub.publish  # wrapped below (the node's own code is unchanged)
    def on_sample(msg):  # t1: the callback's entry; the publish wrapper below records t2 and the CPU
        node._cur = (msg.seq, time.monotonic(), time.thread_time())
        orig_on(msg)
    def publish(m):
        tp = time.perf_counter_ns()
        orig_pub(m)
        node._stages.setdefault("pub.publish", []).append(time.perf_counter_ns() - tp)
        if getattr(node, "_cur", None) is not None:
            node._stages.setdefault("entry_to_publish_call", []).append(int((time.monotonic() - node._cur[1]) * 1e9) - (time.perf_counter_ns() - tp))
        cur = getattr(node, "_cur", None)
        if cur is not None and m.foot_switch_seq == cur[0]:
            rec[cur[0]] = (cur[1], time.monotonic(), None, time.thread_time() - cur[2])
    stages = {}
    def wrap(obj, name):
        f = getattr(obj, name)
        def w(*a, **k):
            t = time.perf_counter_ns(); r = f(*a, **k); stages.setdefault(name, []).append(time.perf_counter_ns() - t); return r
        setattr(obj, name, w)
    import os as _os
    if _os.environ.get("HOPS_STAGES"):
        for n in ("on_sample", "next_deadline", "next_sample_due"):
            wrap(node.core, n)
        wrap(node, "clock_s"); wrap(node, "arm_deadline")
    node._stages = stages
    node.on_sample = on_sample
    node.sub.callback = on_sample
    node.pub.publish = publish
    gc.collect(); gc.freeze()
    t_end = time.monotonic() + seconds
    c0 = time.process_time()
    while time.monotonic() < t_end:
        node.spin_once(timeout_sec=0.1)
    st = {k: (sorted(v)[len(v)//2] / 1e3, len(v)) for k, v in stages.items()}
    print(json.dumps({"rec": rec, "cpu": time.process_time() - c0, "stages_us_p50": st}), flush=True)

def sim(seconds, prio, wait):
    if prio: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    import gc, rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from mike_ros.msg import FootSwitches, ValveCommand, HeelStrike
    from mike_ros.nodes._common import reliable_qos, s_to_stamp
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import Trigger
    rclpy.init()
    node = rclpy.create_node("hops_sim")
    pub = node.create_publisher(FootSwitches, "foot_switches", reliable_qos(100))
    pubc = node.create_publisher(Clock, "/clock", 10)
    for i in range(6): node.create_publisher(HeelStrike, f"extra{i}", 10)
    for i in range(3): node.create_service(Trigger, f"srv{i}", lambda a, b: b)
    t3 = {}
    def on_cmd(m):
        t3.setdefault(m.foot_switch_seq, time.monotonic())
    sub = node.create_subscription(ValveCommand, "valve_command", on_cmd, reliable_qos(100))
    ex = SingleThreadedExecutor(); ex.add_node(node)
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    while pub.get_subscription_count() == 0 or node.count_publishers("valve_command") == 0:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(1.0)
    gc.collect(); gc.freeze()
    t0 = {}
    seq, t = 0, 1.0
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        seq += 1; t += 0.3  # 0.3 s simulated between edges: past debounce and the plausibility checks
        m = FootSwitches(inner=(seq % 2 == 0), outer=(seq % 2 == 1), seq=seq)
        m.header.stamp = s_to_stamp(t)
        pubc.publish(Clock(clock=m.header.stamp))
        t0[seq] = time.monotonic()
        pub.publish(m)
        dl = time.monotonic() + 0.05
        while seq not in t3 and time.monotonic() < dl:
            if wait == "spin":
                ex.spin_once(timeout_sec=max(0.0, dl - time.monotonic()))
            else:
                info = sub.handle.take_message(sub.msg_type, sub.raw)
                if info is None:
                    ws.clear_entities(); ws.add_subscription(sub.handle)
                    ws.wait(int(max(0.0, dl - time.monotonic()) * 1e9))
                    info = sub.handle.take_message(sub.msg_type, sub.raw)
                if info is not None:
                    on_cmd(info[0])
        nxt = t0[seq] + 0.005
        while time.monotonic() < nxt:
            ex.spin_once(timeout_sec=max(0.0, nxt - time.monotonic()))
    print(json.dumps({"t0": t0, "t3": t3}), flush=True)

def pct(v, q):
    v = sorted(v); return v[min(len(v) - 1, int(q * len(v)))] * 1e3 if v else None

if __name__ == "__main__":
    if sys.argv[1:2] == ["ctl"]: ctl(float(sys.argv[2]), int(sys.argv[3])); sys.exit()
    if sys.argv[1:2] == ["sim"]: sim(float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]); sys.exit()
    argv = sys.argv[1:] + ["20", "40", "take"][len(sys.argv) - 1:]  # defaults: 20 s, SCHED_FIFO 40, take
    if len(argv) != 3 or argv[2] not in ("spin", "take"):
        sys.exit("usage: bench/graph_hops.py [SECONDS [PRIORITY [spin|take]]]")
    seconds, prio, wait = float(argv[0]), int(argv[1]), argv[2]
    from mike_ros.rosenv import isolate
    env = dict(os.environ); lock = isolate(env)
    c = subprocess.Popen([PY, __file__, "ctl", str(seconds + 8), str(prio)], env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        s = subprocess.run([PY, __file__, "sim", str(seconds), str(prio), wait], env=env, capture_output=True, text=True, timeout=seconds + 60)
        co, _ = c.communicate(timeout=seconds + 60)
    finally:
        if c.poll() is None: os.killpg(c.pid, 9)
    S = json.loads(s.stdout.strip().splitlines()[-1]); C = json.loads(co.strip().splitlines()[-1])
    hop1, work, hop2, tot, cpu = [], [], [], [], []
    for k, t0 in S["t0"].items():
        r = C["rec"].get(k); t3 = S["t3"].get(k)
        if r is None or t3 is None or r[1] is None: continue
        t1, t2, _, c = r
        hop1.append(t1 - t0); work.append(t2 - t1); hop2.append(t3 - t2); tot.append(t3 - t0); cpu.append(c)
    out = {"wait": wait, "n": len(tot), "sent": len(S["t0"]), "controller_cpu_s": C["cpu"], "stages_us_p50": C["stages_us_p50"]}
    for name, v in (("sim_pub_to_ctl_callback", hop1), ("ctl_callback_to_after_publish", work), ("ctl_publish_to_sim_callback", hop2), ("round_trip", tot), ("ctl_callback_cpu_to_publish", cpu)):
        out[name] = {"p50_ms": round(pct(v, 0.5), 4), "p99_ms": round(pct(v, 0.99), 4)}
    print(json.dumps(out, indent=1))
