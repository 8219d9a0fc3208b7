"""Mike as a stick figure: frames from the pure model or from a bag, drawn with matplotlib (pure: no rclpy).

A *frame* is ``dict(t, segments, stance)``: ``t`` simulation time [s], ``segments`` the sim's three line
segments in the sagittal plane [m] (hip-swing knee, swing knee-swing foot arc centre, hip-stance foot arc
centre; :meth:`mike_ros.simulation.MikePlant.segments`, the same points the sim publishes on
``sim/markers``), ``stance`` "inner", "outer" or None. The feet are drawn as arcs of the foot radius R
about those centres (config/mike.yaml ``foot_radius_frac``), the floor as the trial's piecewise-level
profile (:class:`mike_ros.models.terrain.Floor`), at true scale: a step-down too small to see is said so
on the figure and shown in an inset with its own mm axis, never exaggerated in the main view.

Sources:

- :func:`frames_from_model`: a closed-loop walk of :class:`mike_ros.models.mike.MikeModel` with the
  feet-forward controller (the same code as ``mike-ros walk``), sampled every ``1/fps`` s.
- :func:`frames_from_bag`: ``sim/markers`` (visualization_msgs/MarkerArray, LINE_LIST in frame
  ``world``) when the bag has it without gaps, else a reconstruction from ``sim/walker`` (hip position, stance leg)
  and ``joint_states`` (hip angle, knee flexions): the stance leg angle theta from the hip height,
  y_hip = h + R + (l - R) cos(theta) for a foot arc rolling on a floor at height h, signed so that the arc's
  contact point x0 = x_hip + R theta + (l - R) sin(theta) stays fixed during a step (rolling without slip,
  the model's contact law); then the swing thigh = theta +- hip angle, the swing shank = thigh - knee flexion.
  It assumes a locked stance knee and a complete record: a record in which the stance knee yields (its
  flexion in joint_states is not zero) is not reconstructed but re-simulated; in a trial that falls, the
  frames around the fall may be off by millimetres (sim/markers are preferred for that reason).
  A bag with neither (or with gaps: a recorder that fell behind loses messages) is re-simulated in-process
  from its trial record (:func:`frames_from_replay`) and drawn only if that reproduces its heel strikes.

Rendering (:func:`render`): matplotlib with blitting, frames written by Pillow (GIF) or by
``imageio-ffmpeg`` (MP4, the ffmpeg binary its wheel ships). matplotlib.animation's writers redraw the whole
figure twice per frame (about 1 s a frame on this shared machine); blitting draws only the legs.
"""

import json
import math
import os

import numpy as np

from mike_ros.errors import UserError

INNER_COLOR = "#1f5fbf"
OUTER_COLOR = "#d9661a"
FLOOR_COLOR = "#8c8c8c"


# ------------------------------------------------------------------------------------------------
# geometry
# ------------------------------------------------------------------------------------------------
def geometry(params=None):
    """dict(R foot radius, l leg length, l_t thigh, l_s shank) [m] of config/mike.yaml (or ``params``)."""
    if params is None:
        from mike_ros.models.mike import load_params

        params = load_params()
    return dict(R=float(params.R), l=float(params.l_t + params.l_s), l_t=float(params.l_t), l_s=float(params.l_s))


def segments_from_angles(hip, q_stance, q_swing, q_shank, geo):
    """The three segments from the hip point and absolute segment angles (+ = forward of the hip, from the
    downward vertical) [rad], the conventions of ``stance_points`` (mike_eom_generated)."""
    R, l_t, l_s = geo["R"], geo["l_t"], geo["l_s"]
    hx, hy = hip
    knee = (hx + l_t * math.sin(q_swing), hy - l_t * math.cos(q_swing))
    sw = (knee[0] + (l_s - R) * math.sin(q_shank), knee[1] - (l_s - R) * math.cos(q_shank))
    st = (hx + (geo["l"] - R) * math.sin(q_stance), hy - (geo["l"] - R) * math.cos(q_stance))
    return [((hx, hy), knee), (knee, sw), ((hx, hy), st)]


# ------------------------------------------------------------------------------------------------
# sources
# ------------------------------------------------------------------------------------------------
def frames_from_model(pressure_mpa, steps, floor=None, fps=15.0, params=None, ic=None, progress=None):
    """Walk ``steps`` heel strikes at ``pressure_mpa`` from the hand launch; one frame every 1/fps s.

    Returns dict(frames, floor, heel_strikes [t], fell, fall_reason, geometry, source)."""
    from mike_ros.analysis.mike_gait import run_closed_loop, start_closed_loop
    from mike_ros.models.mike import InitialCondition, MikeModel, load_params
    from mike_ros.models.terrain import Floor

    params = params or load_params()
    floor = floor or Floor()
    model = MikeModel(params, floor=floor, pressure_mpa=pressure_mpa)
    ctl = start_closed_loop(model, ic or InitialCondition.hand_launch(params))
    dt = 1.0 / fps
    frames, heels = [], []

    def grab():
        pts = model.points()
        hip, knee, sw, st = pts["hip"], pts["swing_knee"], pts["swing_foot"], pts["stance_foot"]
        segs = [(hip, knee), (knee, sw), (hip, st)]
        frames.append(dict(t=float(model.t), stance=model.stance,
                           segments=[tuple((float(a), float(b)) for a, b in s) for s in segs]))

    grab()
    while not model.fallen and len(heels) < steps:
        ev = run_closed_loop(model, ctl, n_steps=steps - len(heels), t_end=model.t + dt)
        heels += [e.t for e in ev]
        grab()
        if progress and ev:
            progress(len(ev))
    if model.fallen:  # a few frames of the frozen fall so it can be seen
        frames += [dict(frames[-1], t=frames[-1]["t"] + dt * (i + 1)) for i in range(int(fps // 2))]
    return dict(frames=frames, floor=floor, heel_strikes=heels, fell=bool(model.fallen),
                fall_reason=model.fall_reason, geometry=geometry(params), pressure_mpa=pressure_mpa,
                source=f"model (mike_ros.models.mike, {pressure_mpa:.2f} MPa, hand launch)")


def _stamp_s(msg):
    s = msg.header.stamp
    return s.sec + s.nanosec * 1e-9


def _read_topics(path, wanted):
    """{key: [decoded message]} for the bag topics matching ``wanted`` {key: name} (exact or namespaced)."""
    import warnings

    from mike_ros.analysis.bag_analysis import _find, decoder
    from mike_ros.bag import BagReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            reader = BagReader(path)
        except UserError:
            raise
        except Exception as exc:  # not an MCAP file at all
            raise UserError(f"cannot read bag '{path}': {exc}") from None
    try:
        names = {k: _find(reader.topics, n) for k, n in wanted.items()}
        dec = {}
        for k, n in names.items():
            if n is not None:
                f = decoder(reader.topics[n].type, reader.topics[n].definition)
                if f is not None:
                    dec[n] = (k, f)
        out = {k: [] for k in wanted}
        for m in reader.messages(topics=list(dec)):
            k, f = dec[m.topic]
            try:
                out[k].append(f(m.data))
            except Exception:
                pass
        return out, sorted(reader.topics), list(reader.warnings)
    finally:
        reader.close()


def bag_floor(trial_msgs, leg_length=None):
    """The trial's floor from ``/experiment/trial`` (step_down_m at step_down_x_m), else level."""
    from mike_ros.models.terrain import Floor

    meta = {}
    for m in trial_msgs:
        try:
            meta.update({k: v for k, v in json.loads(m.data).items() if v is not None})
        except (ValueError, AttributeError):
            pass
    h = float(meta.get("step_down_m") or 0.0)
    x = meta.get("step_down_x_m", meta.get("step_down_position_m"))
    if h > 0 and x is not None:
        return Floor([(float(x), h)], leg_length=leg_length), meta
    return Floor(), meta


def frames_from_bag(path, fps=15.0, params=None, prefer="markers"):
    """Frames of a recorded trial (see the module doc); ``prefer`` 'markers' or 'walker'."""
    geo = geometry(params)
    data, topics, warns = _read_topics(path, dict(markers="sim/markers", walker="sim/walker", js="joint_states",
                                                  trial="experiment/trial", hs="sim/heel_strike",
                                                  mus="sim/muscles", fall="sim/fall"))
    floor, meta = bag_floor(data["trial"], geo["l"])
    raw = []
    source = None
    data["markers"] = [ma for ma in data["markers"] if ma.markers]
    t_last = max([float(h.time) for h in data["hs"]] + [float(f.time) for f in data["fall"]], default=None)
    if prefer == "markers" and _covered(data["markers"], lambda ma: _stamp_s(ma.markers[0]), t_last):
        raw = marker_frames(data["markers"], _stance_lookup(data["walker"], data["hs"]))
        source = "sim/markers"
    elif _covered(data["walker"], _stamp_s, t_last) and _covered(data["js"], _stamp_s, t_last):
        raw = reconstruct_from_walker(data["walker"], data["js"], geo, floor)
        source = "sim/walker + joint_states (reconstructed stance angle)"
    if not raw:
        return frames_from_replay(path, fps)
    raw.sort(key=lambda f: f["t"])
    frames = _subsample(raw, fps)
    t_origin = _trial_start(data, raw[0]["t"])
    pressure = meta.get("pressure_mpa")
    if pressure is None and data["mus"]:
        pressure = round(data["mus"][len(data["mus"]) // 2].regulator_pressure / 1e6, 6)
    heels = sorted(float(h.time) for h in data["hs"])
    fall = data["fall"][0] if data["fall"] else None
    return dict(frames=frames, floor=floor, heel_strikes=heels, fell=fall is not None,
                fall_reason=(f"{fall.mode}: {fall.detail}" if fall else None), geometry=geo,
                pressure_mpa=pressure, source=f"{os.path.basename(os.fspath(path))} ({source})",
                meta=meta, warnings=warns, t_origin=t_origin)


class _RecordingPlant:
    """A plant that records a frame after every advance (delegates everything else to the plant)."""

    def __init__(self, plant):
        self._plant = plant
        self.frames = []

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def advance(self, t_target):
        res = self._plant.advance(t_target)
        segs = self._plant.segments()
        self.frames.append(dict(t=self._plant.t, stance=self._plant.model.stance,
                                segments=[tuple((float(a), float(b)) for a, b in s) for s in segs]))
        return res


def frames_from_replay(path, fps=15.0, tol=1e-6):
    """Frames of a recorded trial re-simulated in-process: the sim's plant and lockstep schedule with the
    controller core (:func:`mike_ros.simulation.run_closed_loop`, what the graph runs), from the same hand
    launch at the bag's pressure with its step-down. Used when the bag has no usable sim/markers or
    sim/walker; checked against the bag's own heel-strike sections (refused beyond ``tol``)."""
    from mike_ros.control.valve_controller import ValveControllerCore
    from mike_ros.simulation import MikePlant, run_closed_loop

    data, topics, warns = _read_topics(path, dict(trial="experiment/trial", hs="sim/heel_strike"))
    hs = sorted(data["hs"], key=lambda h: h.time)
    floor, meta = bag_floor(data["trial"])
    p = meta.get("pressure_mpa")
    if p is None or not hs:
        raise UserError(f"bag '{path}' has no sim/markers, no sim/walker + joint_states and no trial record with "
                        "heel strikes to re-simulate it from; nothing to draw")
    plant = MikePlant(pressure_mpa=float(p))
    plant.reset(t=0.0)
    for x, h in floor.step_downs:
        plant.inject_step_down(x, h)
    rec = _RecordingPlant(plant)
    core = run_closed_loop(rec, ValveControllerCore(), steps=len(hs))
    n = min(len(hs), len(core.heel_strikes))
    t_off = float(hs[0].time) - core.heel_strikes[0].time if n else 0.0
    diff = max((abs(a - b) for h, r in zip(hs[:n], core.heel_strikes[:n]) for a, b in zip(h.section[:3], r.section[:3])),
               default=math.inf)
    if n < len(hs) or not diff <= tol:
        raise UserError(f"bag '{path}': its trial could not be reproduced in-process (heel strikes {n} of {len(hs)}, "
                        f"largest section difference {diff:.2g}); not drawing a different walk")
    frames = [dict(f, t=f["t"] + t_off) for f in rec.frames]
    t_origin = t_off  # the replay starts its trial at t = 0
    geo = geometry(plant.params)
    return dict(frames=_subsample(frames, fps), floor=floor, heel_strikes=[float(h.time) for h in hs],
                fell=core.fall is not None, fall_reason=core.fall[1] if core.fall else None, geometry=geo,
                pressure_mpa=float(p), meta=meta, warnings=warns, replay_section_diff=diff, t_origin=t_origin,
                source=f"{os.path.basename(os.fspath(path))} (re-simulated in-process: its sim/markers and sim/walker "
                       f"records have gaps or are missing; heel strikes agree with the bag's to {diff:.1g})")


def marker_frames(marker_arrays, stance_at=lambda t: None):
    """Frames from sim/markers MarkerArrays: the 'walker' LINE_LIST's three segments (x, z) [m]."""
    raw = []
    for ma in marker_arrays:
        for mk in ma.markers:
            if mk.ns == "walker" and len(mk.points) >= 6:
                p = mk.points
                segs = [((p[i].x, p[i].z), (p[i + 1].x, p[i + 1].z)) for i in range(0, 6, 2)]
                t = _stamp_s(mk)
                raw.append(dict(t=t, segments=segs, stance=stance_at(t)))
    return raw


def _trial_start(data, t_first):
    """The trial's start [s]: its reset time from /experiment/trial when recorded, else the first frame."""
    for m in data.get("trial", []):
        try:
            d = json.loads(m.data)
        except (ValueError, AttributeError):
            continue
        for k in ("t_reset_s", "reset_time_s", "t_start_s"):
            if d.get(k) is not None:
                return float(d[k])
    return t_first


def _covered(msgs, stamp, t_end=None, max_gap_s=0.25):
    """True if the messages cover their time span, and up to ``t_end`` [s] (the trial's last heel strike),
    without a gap longer than ``max_gap_s`` (a recorder that fell behind loses messages, often the trial's
    tail; a GIF of such a record would jump or stop early)."""
    if len(msgs) < 2:
        return False
    ts = np.sort([stamp(m) for m in msgs])
    if t_end is not None and ts[-1] < t_end - max_gap_s:
        return False
    return float(np.max(np.diff(ts))) <= max_gap_s


def _stance_lookup(walker_msgs, hs_msgs):
    """t -> stance leg pair at t from sim/walker (or the heel strikes), None if unknown."""
    pts = sorted((_stamp_s(w), w.stance_leg) for w in walker_msgs)
    if not pts:
        pts = sorted((float(h.time), h.stance_leg) for h in hs_msgs)
    if not pts:
        return lambda t: None
    ts = np.array([p[0] for p in pts])

    def at(t):
        i = int(np.searchsorted(ts, t + 1e-9, side="right")) - 1
        return pts[max(i, 0)][1] or None

    return at


def reconstruct_from_walker(walker_msgs, js_msgs, geo, floor):
    """Frames from sim/walker and joint_states matched by stamp (see the module doc)."""
    R, lr = geo["R"], geo["l"] - geo["R"]
    js = sorted(((_stamp_s(m), m) for m in js_msgs), key=lambda r: r[0])
    jt = np.array([r[0] for r in js])
    out = []
    x0 = None
    last_stance = None
    for w in sorted(walker_msgs, key=_stamp_s):
        t = _stamp_s(w)
        if w.fallen or not js:
            continue
        i = int(np.clip(np.searchsorted(jt, t), 0, len(js) - 1))
        if abs(jt[i] - t) > 1e-6 and i > 0 and abs(jt[i - 1] - t) < abs(jt[i] - t):
            i -= 1
        m = js[i][1]
        pos = dict(zip(m.name, m.position))
        hip, ki, ko = pos.get("hip", 0.0), pos.get("knee_inner", 0.0), pos.get("knee_outer", 0.0)
        if abs(ki if w.stance_leg == "inner" else ko) > 1e-9:
            return []  # a yielding stance knee: the hip height no longer gives theta (the caller re-simulates)
        if w.stance_leg != last_stance or x0 is None:
            # a step starts with the stance foot in front; the foot rolls on the level it landed on
            # (terrain.py), so that level, found where the arc touches, holds for the whole step
            h = floor.height(w.hip_x)
            for _ in range(2):
                a = math.acos(float(np.clip((w.hip_y - h - R) / lr, -1.0, 1.0)))
                x0 = w.hip_x + R * a + lr * math.sin(a)
                h = floor.height(x0 - R * a)  # the contact point under the arc centre
            last_stance = w.stance_leg
        c = float(np.clip((w.hip_y - h - R) / lr, -1.0, 1.0))
        a = math.acos(c)
        cands = [s * a for s in (1.0, -1.0)]
        q1 = min(cands, key=lambda q: abs(w.hip_x + R * q + lr * math.sin(q) - x0))
        if w.stance_leg == "inner":
            q2, knee = q1 + hip, ko
        else:
            q2, knee = q1 - hip, ki
        segs = segments_from_angles((w.hip_x, w.hip_y), q1, q2, q2 - knee, geo)
        out.append(dict(t=t, segments=segs, stance=w.stance_leg))
    return out


def _subsample(raw, fps):
    """Every frame at least 1/fps after the previous kept one (the last frame always kept)."""
    if not raw:
        return raw
    dt = 1.0 / fps
    keep = [raw[0]]
    for f in raw[1:]:
        if f["t"] >= keep[-1]["t"] + dt * 0.999:
            keep.append(f)
    if keep[-1] is not raw[-1]:
        keep.append(raw[-1])
    return keep


def window(anim, t0=None, t1=None):
    """The same animation restricted to t0 <= t <= t1 [s]."""
    fr = [f for f in anim["frames"] if (t0 is None or f["t"] >= t0) and (t1 is None or f["t"] <= t1)]
    return dict(anim, frames=fr or anim["frames"][-1:])


# ------------------------------------------------------------------------------------------------
# drawing
# ------------------------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _foot_arc(centre, axis_from, R, half=0.7, n=24):
    """Points of the foot arc of radius R about ``centre``, centred on the leg axis (from ``axis_from``
    through ``centre``), +- ``half`` rad."""
    dx, dy = centre[0] - axis_from[0], centre[1] - axis_from[1]
    ang = math.atan2(dy, dx)
    a = np.linspace(ang - half, ang + half, n)
    return centre[0] + R * np.cos(a), centre[1] + R * np.sin(a)


def leg_lines(frame, R):
    """((xs, ys) swing leg incl. foot arc, (xs, ys) stance leg incl. foot arc)."""
    (hip, knee), (_, sw), (_, st) = frame["segments"]
    ax_, ay_ = _foot_arc(sw, knee, R)
    bx, by = _foot_arc(st, hip, R)
    n = len(ax_) // 2  # the arc's middle: where the shank axis meets the sole
    swing = (np.r_[hip[0], knee[0], ax_[n], np.nan, ax_], np.r_[hip[1], knee[1], ay_[n], np.nan, ay_])
    stance = (np.r_[hip[0], bx[n], np.nan, bx], np.r_[hip[1], by[n], np.nan, by])
    return swing, stance


def leg_colors(stance):
    """(swing colour, stance colour): inner pair blue, outer pair orange (grey/black if unknown)."""
    if stance == "inner":
        return OUTER_COLOR, INNER_COLOR
    if stance == "outer":
        return INNER_COLOR, OUTER_COLOR
    return "0.45", "k"


def floor_profile(floor, x_lo, x_hi):
    """(xs, ys) of the floor surface over [x_lo, x_hi] [m], vertical at each step-down edge."""
    xs, ys = [x_lo], [floor.height(x_lo)]
    for e in floor.edges:
        if x_lo < e < x_hi:
            xs += [e, e]
            ys += [floor.height(e - 1e-12), floor.height(e)]
    xs.append(x_hi)
    ys.append(floor.height(x_hi))
    return np.array(xs), np.array(ys)


def draw_floor(ax, floor, x_lo, x_hi, depth=0.05):
    xs, ys = floor_profile(floor, x_lo, x_hi)
    ax.fill_between(xs, ys, min(ys) - depth, color=FLOOR_COLOR, alpha=0.35, lw=0, zorder=1)
    ax.plot(xs, ys, "-", color="0.3", lw=1.2, zorder=2)


def step_down_note(floor, inset=True):
    """Text for the step-downs (height in mm and position) or None on a level floor."""
    if not floor.step_downs:
        return None
    parts = [f"{h * 1e3:.2f} mm at x = {x:.3f} m" for x, h in floor.step_downs]
    small = any(h < 0.01 for _, h in floor.step_downs)
    return "step-down " + "; ".join(parts) + ((" (true scale: too small to see here; see the inset in mm)" if inset
                                               else " (drawn at true scale: too small to see; the red dotted line "
                                                    "marks its edge)") if small else "")


def add_step_inset(fig, ax_main, floor, rect=(0.66, 0.56, 0.3, 0.3)):
    """An inset: floor height [mm] near the first step-down edge; returns (inset axes, marker line)."""
    x, h = floor.step_downs[0]
    ins = fig.add_axes(rect)
    xs, ys = floor_profile(floor, x - 0.15, x + 0.15)
    ins.fill_between(xs, ys * 1e3, (min(ys) - h) * 1e3, color=FLOOR_COLOR, alpha=0.35, lw=0)
    ins.plot(xs, ys * 1e3, "-", color="0.3", lw=1.2)
    ins.set_xlim(x - 0.15, x + 0.15)
    ins.set_ylim((min(ys) - h) * 1e3, h * 0.6e3)
    ins.set_xlabel("x [m]", fontsize=6, labelpad=1)
    ins.set_ylabel("floor [mm]", fontsize=6, labelpad=1)
    ins.tick_params(labelsize=6, pad=1)
    ins.set_title(f"{h * 1e3:.2f} mm (v: stance foot)", fontsize=6, pad=2)
    mark, = ins.plot([], [], "v", color="k", ms=4)
    return ins, mark


def render(anim, out, title=None, fps=None, dpi=90, page_m=1.6, progress=None):
    """Write the animation to ``out``: .gif (Pillow) or .mp4 (H.264 through the ffmpeg binary of
    ``imageio-ffmpeg``). Playback in real time at the frames' own rate.

    Fast by blitting (matplotlib's own animation fast path): the axes, floor and labels are drawn once per
    camera page (a window of ``page_m`` metres that moves on when the hip nears its edge), and each frame
    redraws only the legs and the clock onto that background. Returns dict(path, frames, seconds, fps)."""
    plt = _plt()
    frames = anim["frames"]
    if not frames:
        raise UserError("nothing to draw: no frames")
    ext = os.path.splitext(out)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise UserError(f"--out {out}: give a .gif or .mp4 file name")
    if fps is None:
        dts = np.diff([f["t"] for f in frames])
        fps = 1.0 / float(np.median(dts)) if len(dts) else 10.0
    fps = float(min(max(fps, 1.0), 50.0))
    R = anim["geometry"]["R"]
    floor = anim["floor"]
    fig = plt.figure(figsize=(7.6, 3.6), dpi=dpi)  # 684 x 324 px at 90 dpi: even, as H.264 wants
    ax = fig.add_axes([0.075, 0.17, 0.68, 0.72])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x along the floor [m]", fontsize=8)
    ax.set_ylabel("height [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    hs = [f["segments"][0][0][1] for f in frames]
    y_lo, y_hi = min(floor.heights) - 0.06, max(max(hs), 0.6) + 0.1
    x_all = [p[0] for f in frames for s in f["segments"] for p in s]
    draw_floor(ax, floor, min(x_all) - page_m, max(x_all) + page_m)
    for x, h in floor.step_downs:
        ax.axvline(x, color="r", lw=0.6, ls=":", zorder=1)
    swing_ln, = ax.plot([], [], "-", lw=3, solid_capstyle="round", zorder=4, animated=True)
    stance_ln, = ax.plot([], [], "-", lw=3, solid_capstyle="round", zorder=5, animated=True)
    hip_pt, = ax.plot([], [], "o", color="k", ms=6, zorder=6, animated=True)
    txt = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=8, family="monospace", animated=True)
    dyn = [swing_ln, stance_ln, hip_pt, txt]
    from matplotlib.lines import Line2D

    fig.legend(handles=[Line2D([], [], color=INNER_COLOR, lw=3, label="inner leg pair"),
                        Line2D([], [], color=OUTER_COLOR, lw=3, label="outer leg pair"),
                        Line2D([], [], color="k", marker="o", lw=0, label="hip")],
               loc="upper left", bbox_to_anchor=(0.77, 0.88), fontsize=7, frameon=False)
    fig.suptitle(title or f"Mike walking: {anim['source']}", fontsize=8, y=0.97)
    note = step_down_note(floor)
    mark = None
    if note:
        fig.text(0.5, 0.012, note, ha="center", fontsize=7, color="r")
        if floor.step_downs[0][1] < 0.01:
            _, mark = add_step_inset(fig, ax, floor, rect=(0.82, 0.2, 0.15, 0.3))
            mark.set_animated(True)
            dyn.append(mark)
    heels = np.array(anim.get("heel_strikes") or [])
    t_end = frames[-1]["t"]
    t_origin = anim.get("t_origin", 0.0)  # the trial's start: a bag's sim clock runs on across resets
    p = anim.get("pressure_mpa")
    canvas = fig.canvas
    page = [None, None]  # [x_left, background]

    def background(x_left):
        ax.set_xlim(x_left, x_left + page_m)
        ax.set_ylim(y_lo, y_hi)
        canvas.draw()
        page[0], page[1] = x_left, canvas.copy_from_bbox(fig.bbox)

    images = []
    for i, f in enumerate(frames):
        hip = f["segments"][0][0]
        if page[0] is None or not (page[0] + 0.2 * page_m <= hip[0] <= page[0] + 0.8 * page_m):
            background(hip[0] - 0.3 * page_m)
        canvas.restore_region(page[1])
        (sx, sy), (tx, ty) = leg_lines(f, R)
        c_sw, c_st = leg_colors(f["stance"])
        swing_ln.set_data(sx, sy)
        swing_ln.set_color(c_sw)
        stance_ln.set_data(tx, ty)
        stance_ln.set_color(c_st)
        hip_pt.set_data([hip[0]], [hip[1]])
        n = int(np.sum(heels <= f["t"] + 1e-9))
        fell = anim.get("fell") and i == len(frames) - 1
        txt.set_text(f"t = {f['t'] - t_origin:6.2f} s   heel strikes {n:3d}" + (f"   {p:.2f} MPa" if p else "")
                     + ("   FELL" if fell else ""))
        if mark is not None:
            st = f["segments"][2][1]
            mark.set_data([st[0]], [floor.height(st[0]) * 1e3 + 0.2 * floor.step_downs[0][1] * 1e3])
        for art in dyn:
            art.axes.draw_artist(art)
        canvas.blit(fig.bbox)
        images.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
        if progress:
            progress(1)
    plt.close(fig)
    try:
        if ext == ".gif":
            from PIL import Image

            # fast octree to 64 colours: the picture has few (median cut, Pillow's default, took 0.1 s a frame)
            ims = [Image.fromarray(a).quantize(colors=64, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
                   for a in images]
            ims[0].save(out, save_all=True, append_images=ims[1:], duration=int(round(1000.0 / fps)), loop=0,
                        optimize=False)
        else:
            import imageio_ffmpeg

            h, w = images[0].shape[:2]
            wr = imageio_ffmpeg.write_frames(out, (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                             macro_block_size=2, quality=7)
            wr.send(None)
            for a in images:
                wr.send(np.ascontiguousarray(a))
            wr.close()
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write the file ({exc.strerror or exc})") from None
    return dict(path=out, frames=len(frames), seconds=t_end - frames[0]["t"], fps=fps)


def snapshot_strip(anim, path, t0, t1, n=8, title=None):
    """Fig. 10 style: a strip of ``n`` stick-figure snapshots evenly spaced from t0 to t1 [s], one small
    panel each (true scale, 0.7 m wide around the hip), with the floor, the step-down edge (red dotted
    line) and the time of each. Writes a PNG; returns dict(path, times)."""
    plt = _plt()
    R = anim["geometry"]["R"]
    floor = anim["floor"]
    fr = [f for f in anim["frames"] if t0 - 1e-9 <= f["t"] <= t1 + 1e-9]
    if not fr:
        raise UserError("no frames in the requested time window")
    want = np.linspace(fr[0]["t"], fr[-1]["t"], n)
    keep = [min(fr, key=lambda f: abs(f["t"] - tw)) for tw in want]
    fig, axes = plt.subplots(1, n, figsize=(1.5 * n, 2.3), sharey=True)
    axes = np.atleast_1d(axes)
    hips = [f["segments"][0][0][0] for f in keep]
    lo, hi = min(hips) - 0.33, max(hips) + 0.33  # one fixed window: the walker moves, the floor stays
    for k, (ax, f) in enumerate(zip(axes, keep)):
        hip = f["segments"][0][0]
        draw_floor(ax, floor, lo - 0.5, hi + 0.5)
        (sx, sy), (tx, ty) = leg_lines(f, R)
        c_sw, c_st = leg_colors(f["stance"])
        ax.plot(sx, sy, "-", color=c_sw, lw=2.2, solid_capstyle="round", zorder=3)
        ax.plot(tx, ty, "-", color=c_st, lw=2.2, solid_capstyle="round", zorder=4)
        ax.plot([hip[0]], [hip[1]], "o", color="k", ms=4, zorder=5)
        for x, h in floor.step_downs:
            if lo - 0.5 < x < hi + 0.5:
                ax.axvline(x, color="r", lw=0.9, ls=":", zorder=2)
        ax.set_xlim(lo, hi)
        ax.set_ylim(min(floor.heights) - 0.05, 0.72)
        ax.set_aspect("equal")
        ax.set_title(f"t = {f['t'] - keep[0]['t']:.2f} s", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_xticks(np.round(np.linspace(lo + 0.08, hi - 0.08, 3), 2))
        if k == 0:
            ax.set_ylabel("height [m]", fontsize=7)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=INNER_COLOR, lw=2, label="inner leg pair"),
               Line2D([], [], color=OUTER_COLOR, lw=2, label="outer leg pair")]
    note = step_down_note(floor, inset=False)
    if note:
        handles.append(Line2D([], [], color="r", lw=0.9, ls=":", label="step-down edge"))
    fig.legend(handles=handles, loc="lower left", ncol=3, fontsize=7, frameon=False, bbox_to_anchor=(0.01, 0.0))
    fig.text(0.99, 0.02, ("x along the floor [m]; " + note) if note else "x along the floor [m]", ha="right",
             fontsize=6.5, color="r" if note else "k")
    fig.suptitle(title or f"Snapshots from t = {keep[0]['t']:.2f} s", fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 0.95), w_pad=0.4)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return dict(path=path, times=[f["t"] for f in keep])
