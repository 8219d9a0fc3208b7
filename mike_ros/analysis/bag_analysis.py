"""Offline Poincare analysis of recorded bags (pure: no simulator, no ROS graph).

From each bag: the heel-strike section states, the return map theta_n -> theta_{n+1}, and per regulator
pressure a least-squares estimate of the step map near its fixed point,

    x_{n+1} = J x_n + b   (affine fit over the recorded steps after the launch transient)
    x* = (I - J)^{-1} b,  eigenvalues of J,

with a stated uncertainty: the fit's one-step residual (RMS) propagated to the fixed point,
rms / (1 - max|lambda|), plus how far the last recorded step may still be from the fixed point,
|x_N - x_(N-1)| max|lambda| / (1 - max|lambda|). Then the steps to converge after the launch, the steps to recover after
a step-down, and the step-down table (largest survived / smallest failed height per pressure).

Two sources of section states, the first that a bag has:

- ``truth``: ``sim/heel_strike`` (mike_ros/HeelStrike): the simulator's section state just after each
  impact. The fit uses the mechanical coordinates (theta, theta_dot, swing_rate); the four muscle
  pressures of Mike's section are slaved to the valve timing (eigenvalues <= 0.01) and are reported
  as the mean of the last steps.
- ``hardware``: only the hardware contract (``foot_switches``, ``joint_states``, ``valve_command``), as a
  bag from the real robot: heel strikes = contact edges of a foot switch while the other switch was
  closed (an edge after both switches were open is a launch touchdown, not a heel strike); step periods
  from their times; theta_hw = half the hip angle at the edge, signed by the landing leg (on a level
  floor both soles touch at heel strike, so the inter-leg angle is exactly 2 theta); its return map and
  a 2-D fit on (theta_hw, step period). Not reconstructable without more sensors: theta_dot and
  swing_rate (need an absolute angle or rate sensor, e.g. an IMU), the muscle and regulator pressures
  (the valves are on/off; the regulator is set by hand), the step length and the floor height.

Trial metadata comes from ``/experiment/trial`` (written by the experiment node) or, failing that, from
the file name ``<protocol>_<p>MPa[_<h>mm].mcap``. Deserialisation is the only ROS-dependent part and
lives in :func:`decoder` (rclpy's when present, else the ``rosbags`` package with the bag's own schema).
"""

import json
import math
import os
import re
import warnings

import numpy as np

from mike_ros.errors import UserError

HW_TOPICS = ("foot_switches", "joint_states", "valve_command")
TRUTH_COORDS = ("theta", "theta_dot", "swing_rate")
SKIP_TRANSIENT = 2          # steps after a launch left out of the fit (the fast modes decay by ~0.1 per step)
CONVERGE_REL_TOL = 0.01     # "converged" = |theta_n - theta*| <= 1% of theta* from then on
MIN_PAIRS = 6
EXPECTED = dict(hs="mike_ros/msg/HeelStrike", fall="mike_ros/msg/Fall", fs="mike_ros/msg/FootSwitches",
                js="sensor_msgs/msg/JointState", vc="mike_ros/msg/ValveCommand", mus="mike_ros/msg/MuscleState",
                trial="std_msgs/msg/String")


# ------------------------------------------------------------------------------------------------
# decoding (the only ROS-dependent part)
# ------------------------------------------------------------------------------------------------
class _Decoders:
    def __init__(self):
        self.cache = {}
        self.rosbags_store = None

    def get(self, type_name, definition):
        if type_name in self.cache:
            return self.cache[type_name]
        fn = self._rclpy(type_name) or self._rosbags(type_name, definition)
        self.cache[type_name] = fn
        return fn

    @staticmethod
    def _rclpy(type_name):
        try:
            import importlib

            from rclpy.serialization import deserialize_message

            pkg, ns, name = type_name.split("/")
            cls = getattr(importlib.import_module(f"{pkg}.{ns}"), name)
            return lambda data: deserialize_message(data, cls)
        except Exception:
            return None

    def _rosbags(self, type_name, definition):
        try:
            from rosbags.typesys import Stores, get_typestore, get_types_from_msg

            if self.rosbags_store is None:
                self.rosbags_store = get_typestore(Stores.ROS2_JAZZY)
            store = self.rosbags_store
            if type_name not in store.fielddefs:
                types = {}
                for i, part in enumerate(re.split(r"\n=+\n", definition)):
                    if i == 0:
                        types.update(get_types_from_msg(part, type_name))
                    else:
                        head, _, body = part.partition("\n")
                        sub = head.replace("MSG: ", "").strip()
                        if "/msg/" not in sub:
                            sub = sub.replace("/", "/msg/")
                        types.update(get_types_from_msg(body, sub))
                store.register(types)
            return lambda data: store.deserialize_cdr(bytes(data), type_name)
        except Exception:
            return None


def decoder(type_name, definition="", _d=_Decoders()):
    """A function bytes -> message object for ``type_name``, or None if no decoder is available."""
    return _d.get(type_name, definition)


def _stamp(msg):
    s = msg.header.stamp
    return s.sec + s.nanosec * 1e-9


# ------------------------------------------------------------------------------------------------
# per bag
# ------------------------------------------------------------------------------------------------
_NAME_RE = re.compile(r"(?P<protocol>[a-z-]+)_(?P<p>\d+(?:\.\d+)?)MPa(?:_(?P<h>\d+(?:\.\d+)?)mm)?(?:\.mcap)?$")


def meta_from_name(path):
    m = _NAME_RE.search(os.path.basename(os.path.normpath(path)))
    if not m:
        return {}
    out = dict(protocol=m.group("protocol"), pressure_mpa=float(m.group("p")))
    out["step_down_m"] = float(m.group("h")) / 1e3 if m.group("h") else 0.0
    return out


def _find(topics, name):
    """The bag topic matching ``name`` (exact, or ending in /name: namespaced or remapped)."""
    for t in topics:
        if t == name or t == "/" + name or t.endswith("/" + name):
            return t
    return None


def read_bag(path, prefer="truth", segment=None):
    """Read what the analysis needs from one bag; returns a dict (see :func:`analyze_bags`).

    ``prefer``: 'truth' uses sim/heel_strike when present; 'hardware' ignores the sim topics.
    ``segment``: which recording of a file holding several (concatenated bags); None reads them all and
    reports ``segment_count``. What the reader found while iterating counts too: ``damaged``,
    ``warnings``, ``messages_lost_estimate`` and ``complete`` are taken after every message was read."""
    from mike_ros.bag import BagReader

    out = dict(path=os.fspath(path), warnings=[], problems=[])
    if segment is not None:
        out["segment"] = segment
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reader = BagReader(path, segment=segment)
        try:
            data, names, topics = _read_topics(reader, out, prefer)
        finally:
            out["warnings"] = list(reader.warnings)
            out["damaged"] = reader.damaged
            out["complete"] = reader.complete
            out["messages_lost_estimate"] = reader.messages_lost_estimate
            out["segment_count"] = reader.segment_count
            out["file_count"] = len(reader.paths)
            out["content_sha256"] = reader.content_digest()
            reader.close()
    out["warnings"] += [str(w.message) for w in caught if str(w.message) not in out["warnings"]]
    _interpret(out, path, data, names, topics)
    return out


def _read_topics(reader, out, prefer):
    """Decode the topics the analysis needs -> (data by kind, topic names by kind, reader topics)."""
    topics = reader.topics
    out["topics"] = {n: dict(type=t.type, count=t.count) for n, t in sorted(topics.items())}
    names = dict(hs=_find(topics, "sim/heel_strike"), fall=_find(topics, "sim/fall"),
                 fs=_find(topics, "foot_switches"), js=_find(topics, "joint_states"),
                 vc=_find(topics, "valve_command"), mus=_find(topics, "sim/muscles"),
                 trial=_find(topics, "experiment/trial"))
    if prefer == "hardware":
        for k in ("hs", "fall", "mus", "trial"):
            names[k] = None
    dec = {}
    for k, n in names.items():
        if n is None:
            continue
        if topics[n].type != EXPECTED[k]:
            out["problems"].append(f"topic {n} has type {topics[n].type}, not {EXPECTED[k]}; skipped")
            names[k] = None
            continue
        f = decoder(topics[n].type, topics[n].definition)
        if f is None:
            out["problems"].append(f"cannot decode topic {n}: unknown message type {topics[n].type} "
                                   "(install its package or the 'rosbags' package)")
            names[k] = None
        else:
            dec[n] = (k, f)
    data = dict(hs=[], fall=[], fs=[], js=[], vc=[], mus=[], trial=[])
    bad = 0
    for m in reader.messages(topics=list(dec)):
        k, f = dec[m.topic]
        try:
            data[k].append(f(m.data))
        except Exception:
            bad += 1
    if bad:
        out["problems"].append(f"{bad} message(s) could not be decoded and were skipped")
    return data, names, topics


def _interpret(out, path, data, names, topics):
    # --- trial metadata
    meta = meta_from_name(path)
    for m in data["trial"]:
        try:
            meta.update({k: v for k, v in json.loads(m.data).items() if v is not None})
        except (ValueError, AttributeError):
            pass
    if data["mus"] and "pressure_mpa" not in meta:
        meta["pressure_mpa"] = round(data["mus"][len(data["mus"]) // 2].regulator_pressure / 1e6, 6)
    out["meta"] = meta
    out["pressure_mpa"] = meta.get("pressure_mpa")
    out["step_down_m"] = float(meta.get("step_down_m") or 0.0)
    # --- section states
    if names["hs"] is not None and (data["hs"] or data["fall"]):
        out["source"] = "truth"
        names0 = [n.split(" ")[0] for n in data["hs"][0].section_names] if data["hs"] else list(TRUTH_COORDS)
        out["section_names"] = names0
        hs = sorted(data["hs"], key=lambda h: h.time)
        out["steps"] = [int(h.step) for h in hs]
        out["times"] = [float(h.time) for h in hs]
        out["sections"] = [[float(v) for v in h.section] for h in hs]
        out["step_periods"] = [float(h.step_period) for h in hs]
        out["step_lengths"] = [float(h.step_length) for h in hs]
        out["theta"] = [s[0] for s in out["sections"]]
        out["reconstructed"] = ["section state (sim/heel_strike truth)"]
        out["not_reconstructed"] = []
    elif data["fs"]:
        hw = reconstruct_hardware(data["fs"], data["js"], data["vc"])
        out.update(hw)
        out["source"] = "hardware"
    else:
        out["source"] = None
        if names["hs"] is not None or names["fs"] is not None:
            n = sum(t.count for t in topics.values())
            out["problems"].append(f"nothing to analyse: no heel strikes or foot-switch samples recorded "
                                   f"({n} readable messages in all)")
        else:
            out["problems"].append(f"nothing to analyse: the bag has neither sim/heel_strike nor foot_switches "
                                   f"(topics: {', '.join(sorted(topics)) or 'none'})")
        out["theta"] = []
    # --- outcome
    if data["fall"]:
        f = data["fall"][0]
        out["fall"] = dict(mode=f.mode, step=int(f.step), time=float(f.time), detail=f.detail)
    else:
        out["fall"] = None
        ends = [json.loads(m.data) for m in data["trial"] if '"end"' in m.data]
        if ends and not ends[-1].get("walked", True):
            out["fall"] = ends[-1].get("fall") or dict(mode="fall")
    ended = [m for m in data["trial"] if '"end"' in m.data]
    for m in ended:  # the recorder's own account of what it did not receive (experiment_rig)
        try:
            missing = json.loads(m.data).get("incomplete_topics") or []
        except ValueError:
            missing = []
        if missing:
            w = f"the recorder reports messages missing on {', '.join(missing)} (see the experiment's log)"
            if w not in out["warnings"]:
                out["warnings"].append(w)
            out["recording_incomplete"] = sorted(missing)
            out["damaged"] = True  # what the file lacks is lost data, though every byte of it reads
    out["walked"] = out["fall"] is None if (data["fall"] or data["trial"] or out["source"] == "truth") else None
    # "walks" means no fall was recorded; from a bag that lost messages or its end that is no evidence
    # (the fall may be among the lost messages). A fall that was read, or the experiment's own end
    # record, still decides.
    out["verdict_refused"] = None
    if out["walked"] and not data["fall"] and not ended and out["damaged"]:
        out["walked"] = None
        if not out["complete"]:
            why = "the end of the recording is missing (cut off or not finished)"
        else:
            lost = out["messages_lost_estimate"]
            why = (f"{lost} message(s) were lost" if lost else "the bag is damaged") + \
                " and a fall may be among them"
        out["verdict_refused"] = f"no verdict: {why}"


def reconstruct_hardware(fs_msgs, js_msgs, vc_msgs):
    """Heel strikes, periods and theta_hw from the hardware-contract topics alone."""
    fs = sorted(((_stamp(m), bool(m.inner), bool(m.outer)) for m in fs_msgs), key=lambda r: r[0])
    edges = []  # (t, leg, kind)
    prev = None
    for t, inner, outer in fs:
        if prev is not None:
            for leg, now, before, other_before in (("inner", inner, prev[1], prev[2]),
                                                   ("outer", outer, prev[2], prev[1])):
                if now and not before:
                    edges.append((t, leg, "heel strike" if other_before else "touchdown"))
        prev = (t, inner, outer)
    heel = [(t, leg) for t, leg, kind in edges if kind == "heel strike"]
    touch = [t for t, _, kind in edges if kind == "touchdown"]
    js = []
    hip_idx = None
    for m in js_msgs:
        if hip_idx is None:
            names = list(m.name)
            hip_idx = names.index("hip") if "hip" in names else 0
        if len(m.position) > hip_idx:
            vel = m.velocity[hip_idx] if len(m.velocity) > hip_idx else 0.0
            js.append((_stamp(m), float(m.position[hip_idx]), float(vel)))
    js.sort()
    jt = np.array([r[0] for r in js]) if js else np.zeros(0)
    times, theta, periods, legs = [], [], [], []
    last = touch[0] if touch else None
    for t, leg in heel:
        times.append(t)
        legs.append(leg)
        periods.append(t - last if last is not None else float("nan"))
        last = t
        if len(jt):
            i = int(np.searchsorted(jt, t + 1e-7)) - 1  # last sample at or before the edge
            if i >= 0 and t - jt[i] < 0.1:
                _, pos, vel = js[i]
                hip = pos + vel * (t - jt[i])
                theta.append(-0.5 * hip if leg == "inner" else 0.5 * hip)
                continue
        theta.append(float("nan"))
    rec = ["heel-strike times (foot-switch contact edges)", "step periods",
           "stance leg per step (which switch closed)"]
    if js:
        rec.append("theta_hw = hip angle / 2 at heel strike (joint_states; = theta on a level floor)")
    if vc_msgs:
        rec.append("valve timing (valve_command)")
    return dict(
        times=times, steps=list(range(1, len(times) + 1)), stance_legs=legs, step_periods=periods,
        theta=theta, section_names=["theta_hw", "step_period"],
        sections=[[a, b] for a, b in zip(theta, periods)], launch_touchdowns=touch,
        reconstructed=rec,
        not_reconstructed=["theta_dot and swing_rate (need an absolute angle/rate sensor)",
                           "muscle and regulator pressures (valves are on/off, the regulator is set by hand; "
                           "pressure taken from the file name if it says)",
                           "step length and floor height (no foot-position sensing)"]
        + ([] if js else ["theta (no joint_states in the bag)"]))


# ------------------------------------------------------------------------------------------------
# fits and derived quantities
# ------------------------------------------------------------------------------------------------
def fit_affine(pairs):
    """Least squares x_{n+1} = J x_n + b over ``pairs`` (list of (x_n, x_{n+1})). Returns a dict with J,
    b, the fixed point, eigenvalues, one-step residual RMS per coordinate and the fixed-point tolerance;
    None if there are too few pairs."""
    if len(pairs) < MIN_PAIRS:
        return None
    X = np.array([p[0] for p in pairs], dtype=float)
    Y = np.array([p[1] for p in pairs], dtype=float)
    n = X.shape[1]
    if len(pairs) < n + 2:
        return None
    mu = X.mean(axis=0)
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0
    A = np.hstack([(X - mu) / scale, np.ones((len(X), 1))])
    coef, _, rank, sv = np.linalg.lstsq(A, Y, rcond=None)
    Js = coef[:n].T
    J = Js / scale[None, :]
    b = coef[n] - J @ mu
    resid = Y - A @ coef
    dof = max(1, len(X) - (n + 1))
    rms = np.sqrt((resid ** 2).sum(axis=0) / dof)
    eig = np.linalg.eigvals(J)
    eig = eig[np.argsort(-np.abs(eig))]
    lam = float(np.max(np.abs(eig)))
    try:
        xs = np.linalg.solve(np.eye(n) - J, b)
    except np.linalg.LinAlgError:
        xs = np.full(n, np.nan)
    margin = max(1e-3, 1.0 - lam)
    # how far the recorded walk may still be from its fixed point: |x_N - x_N-1| lambda / (1 - lambda)
    remainder = np.abs(Y[-1] - X[-1]) * min(lam, 0.999) / margin
    return dict(J=J.tolist(), b=b.tolist(), fixed_point=xs.tolist(), eigenvalues=[[float(e.real), float(e.imag)] for e in eig],
                max_abs_eig=lam, residual_rms=rms.tolist(), n_pairs=len(pairs), rank=int(rank),
                condition=float(sv[0] / sv[-1]) if len(sv) and sv[-1] > 0 else float("inf"),
                tolerance=(rms / margin + remainder + 1e-12).tolist(),
                last_state=Y[-1].tolist())


def _pairs(bag, coords_idx):
    """Consecutive-step pairs usable for the level-floor map of a bag: after the launch transient,
    not across the step-down (steps_before -> steps_before + 1), not the last two before a fall."""
    secs = bag.get("sections") or []
    steps = bag.get("steps") or []
    k = bag["meta"].get("steps_before") if bag["step_down_m"] > 0 else None
    pairs = []
    n = len(secs)
    stop = n - 2 if bag.get("fall") else n
    for i in range(n - 1):
        if i + 1 >= stop:
            break
        if steps[i] <= SKIP_TRANSIENT or steps[i + 1] != steps[i] + 1:
            continue
        if k is not None and steps[i] in (k, k + 1):
            continue  # the step onto the lower floor, and the first one after (landing floor height)
        a = [secs[i][j] for j in coords_idx]
        c = [secs[i + 1][j] for j in coords_idx]
        if all(math.isfinite(v) for v in a + c):
            pairs.append((a, c))
    return pairs


def steps_to_converge(theta, theta_star, rel_tol=CONVERGE_REL_TOL):
    """First step number n (1-based) from which |theta_m - theta*| <= rel_tol |theta*| for all m >= n."""
    if not theta or theta_star is None or not math.isfinite(theta_star):
        return None
    tol = rel_tol * abs(theta_star)
    n = None
    for i in range(len(theta) - 1, -1, -1):
        if not (math.isfinite(theta[i]) and abs(theta[i] - theta_star) <= tol):
            break
        n = i + 1
    return n


def steps_to_recover(bag, theta_star, rel_tol=CONVERGE_REL_TOL):
    """Steps after the first step onto the lower floor until theta is back within rel_tol of theta*."""
    k = bag["meta"].get("steps_before")
    if not bag["step_down_m"] or k is None or not bag.get("walked"):
        return None
    theta = bag["theta"]
    if len(theta) <= k + 1:
        return None
    n = steps_to_converge(theta[k + 1:], theta_star, rel_tol)  # theta[k + 1] = heel strike k + 2
    return None if n is None else n


def analyze_bags(paths, prefer="truth"):
    """Analyse bags; returns (result dict, list of one-line errors of bags that could not be read)."""
    bags, errors, notes = [], [], []
    seen = {}
    for p in paths:
        try:
            found = [read_bag(p, prefer=prefer)]
            if found[0]["segment_count"] > found[0]["file_count"] == 1:  # concatenated: one bag each
                found = [read_bag(p, prefer=prefer, segment=k) for k in range(found[0]["segment_count"])]
        except UserError as exc:
            errors.append(f"{p}: {exc}")
            continue
        if len(found) > 1:
            notes.append(f"{p} holds {len(found)} concatenated recordings; each was analysed as its own bag "
                         f"({', '.join(bag_name(b) for b in found)})")
        for b in found:
            first = seen.get(b["content_sha256"])
            if first is not None:
                notes.append(f"{bag_name(b)} is the same recording as {bag_name(first)} (identical content); "
                             f"analysed once")
                continue
            seen[b["content_sha256"]] = b
            bags.append(b)
    groups = {}
    for b in bags:
        if b.get("source") and b.get("sections"):
            groups.setdefault((b["source"], b.get("pressure_mpa")), []).append(b)
    fits = []
    for (source, pressure), bs in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0)):
        # the level-floor map near its fixed point: trials that walked on (a fall's last steps are far
        # from the fixed point and the affine fit is local)
        # Level-floor trials only: the recovery after a step-down is too far from the fixed point for the
        # affine (local) fit (it gave spurious complex pairs); it is used for the steps to recover.
        level = [b for b in bs if b.get("walked") is not False and not b["step_down_m"]]
        bs = level or [b for b in bs if b.get("walked") is not False] or bs
        names = bs[0]["section_names"]
        idx = [names.index(c) for c in TRUTH_COORDS if c in names] if source == "truth" else [0, 1]
        pairs = [pr for b in bs for pr in _pairs(b, idx)]
        f = fit_affine(pairs)
        row = dict(source=source, pressure_mpa=pressure, coordinates=[names[i] for i in idx],
                   bags=[bag_name(b) for b in bs], n_pairs=len(pairs),
                   damaged_bags=[bag_name(b) for b in bs if b["damaged"]])
        if f is None:
            row["error"] = f"too few usable steps ({len(pairs)} pairs; need >= {max(MIN_PAIRS, len(idx) + 2)})"
        else:
            row.update(f)
            if source == "truth" and len(names) > len(idx):
                level = [b for b in bs if not b["step_down_m"] and b.get("walked")]
                tail = [s for b in level for s in b["sections"][-5:]]
                if tail:
                    row["slaved_coordinates"] = {names[j]: float(np.mean([s[j] for s in tail]))
                                                 for j in range(len(names)) if j not in idx}
        fits.append(row)
    fit_by = {(f["source"], f["pressure_mpa"]): f for f in fits if "fixed_point" in f}
    for b in bags:
        f = fit_by.get((b.get("source"), b.get("pressure_mpa")))
        th = f["fixed_point"][0] if f else None
        if not b["step_down_m"]:
            b["steps_to_converge"] = steps_to_converge(b.get("theta"), th)
        else:
            b["steps_to_recover"] = steps_to_recover(b, th)
    table = step_down_table(bags)
    warns = notes + [f"{bag_name(b)}: {w}" for b in bags for w in b["warnings"]]
    return dict(bags=bags, fits=fits, step_down_table=table, damaged=any(b["damaged"] for b in bags),
                warnings=warns, notes=notes,
                messages_lost_estimate=sum(b["messages_lost_estimate"] for b in bags)), errors


def bag_name(b):
    """File name of a bag, with ``#k`` (1-based) for the k-th of several concatenated recordings."""
    name = os.path.basename(os.path.normpath(b["path"]))
    return name + (f"#{b['segment'] + 1}" if b.get("segment") is not None else "")


def step_down_table(bags):
    rows = {}
    for b in bags:
        p = b.get("pressure_mpa")
        if p is None or b.get("walked") is None:
            continue
        r = rows.setdefault(p, dict(pressure_mpa=p, walks=None, max_step_down_m=None, min_fall_m=None,
                                    trials=0, recover_steps=[]))
        r["trials"] += 1
        h = b["step_down_m"]
        if h == 0:
            r["walks"] = bool(b["walked"]) if r["walks"] is None else (r["walks"] or bool(b["walked"]))
        elif b["walked"]:
            r["walks"] = True if r["walks"] is None else r["walks"]
            r["max_step_down_m"] = max(h, r["max_step_down_m"] or 0.0)
            if b.get("steps_to_recover") is not None:
                r["recover_steps"].append(b["steps_to_recover"])
        else:
            r["min_fall_m"] = h if r["min_fall_m"] is None else min(h, r["min_fall_m"])
    out = []
    for p in sorted(rows):
        r = rows[p]
        if r["walks"] and r["max_step_down_m"] is None and r["min_fall_m"] is not None:
            r["max_step_down_m"] = 0.0
        out.append(r)
    has_step_downs = any(b["step_down_m"] > 0 for b in bags)
    return out if has_step_downs else []


def jsonable(result):
    """The analysis result without the bulky per-bag arrays that are not needed downstream."""
    def clean(v):
        if isinstance(v, float):
            return v if math.isfinite(v) else None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return clean(v.item())
        return v

    return clean(result)
