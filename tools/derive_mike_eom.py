#!/usr/bin/env python3
"""Derive Mike's planar equations of motion with sympy and write ``mike_ros/models/mike_eom_generated.py``.

Run from the repository root:  ``.venv/bin/python tools/derive_mike_eom.py``  (takes ~10 s).

Model (SI units: m, kg, s, rad). Frame: x along the floor in the walking direction (downhill when the
slope gamma > 0), y along the floor normal, up. Gravity is g (sin gamma, -cos gamma).

Angle convention for every segment: the absolute angle of the proximal->distal direction measured from
the downward floor normal, counter-clockwise positive, so a positive angle means "distal end in front".
A segment at angle q points along (sin q, -cos q).

Each leg (in 2-D one "leg" is a pair of Mike's legs moving as one) is a thigh (hip->knee, length l_t,
mass m_t, CoM c_t from the hip, central inertia I_t) and a shank (knee->sole, length l_s, mass m_s, CoM
c_s from the knee, central inertia I_s). A circular-arc foot of radius R is fixed to the shank with its
centre l_s - R along the shank axis from the knee level, so the straight leg is l = l_t + l_s long from the
hip to the lowest point of the arc. The hip is a point mass M_h.

Offsets (issue 10 item 4; a segment's forward normal is n(q) = (cos q, sin q) = de/dq): the segment angles
are those of the segments' MASS AXES (hip -> thigh CoM, shank reference point -> shank CoM; the two axes are
one line, the "thigh/shank line", when the knee is straight). The knee hinge sits d_k forward of that line:
K = H + l_t e(q_thigh) + d_k n(q_thigh); the shank's axis point at the knee level is S = K - d_k n(q_shank),
its CoM S + c_s e(q_shank), and the arc-foot centre C = S + (l_s - R) e(q_shank) + d_f n(q_shank), d_f
forward of the shank axis. With d_k = d_f = 0 every expression reduces to the collinear leg. The knee's
offset from the hip -> arc-centre line (the load line of a straight stance leg), mike.MikeParams's
knee_axis_offset, is (d_k (l - R) - d_f l_t) / sqrt((l - R)^2 + d_f^2); MikeParams.P() derives d_k from it.

Two coordinate sets are derived:

1. Stance coordinates q = (q1, q2, q3): q1 the stance leg (knee locked, thigh and shank at angle q1),
   q2 the swing thigh, q3 the swing shank. The stance foot rolls without slip on a flat floor of
   height h_st: its arc centre is C1 = (x0 - R q1, h_st + R), x0 = contact point at q1 = 0. Outputs:
   M(q) (3x3) and h(q, u) (3) with  M(q) q'' = h(q, u) + Q  (Q = generalized joint torques), the
   energy, the points the event functions need, and the stance-knee holding moment (below).
2. Floating coordinates p = (xh, yh, a1, a2, b1, b2): the hip position and the thigh/shank angles of
   legs a and b, no contact. Outputs: M_f(p) (6x6), the Jacobians of both foot arc centres, and the
   per-body kinematics (mass, inertia, CoM position and velocity, angular rate) for momentum checks.
   The impacts (heel strike, knee strike) are solved in these coordinates.

Stance-knee holding moment (the stance knee is kinematically locked in the stance coordinates; on Mike it
is held straight only by its extensor muscles against the hyperextension stop): M_k(q, u, q'') = the moment
[N m, counter-clockwise] that the stance shank exerts on everything above the stance knee K1 (hip, stance
thigh, swing thigh, swing shank), from that upper part's angular-momentum balance about K1:
    M_k = sum_i [ (r_i - K1) x m_i (a_i - g) + I_i alpha_i ],   a_i = J_i q'' + (dJ_i/dt) u.
The hip and swing-knee torques are internal to the upper part and drop out. M_k > 0 tends to flex the knee
(thigh turned forward of the shank): only the stop can give that; M_k < 0 extends it: only the extensor can.

Parameter vector P (same order in the generated code):
    P = [M_h, m_t, m_s, l_t, l_s, c_t, c_s, I_t, I_s, R, g, gamma, d_k, d_f]
"""

import os
import sys
import time

import sympy as sp

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(os.path.dirname(HERE), "mike_ros", "models", "mike_eom_generated.py")

Mh, mt, ms, lt, ls, ct, cs, It, Is, R, g, gam = sp.symbols("M_h m_t m_s l_t l_s c_t c_s I_t I_s R g gamma", real=True)
dk, df = sp.symbols("d_k d_f", real=True)  # knee hinge / arc-foot centre forward of the thigh/shank line [m]
PARAMS = [Mh, mt, ms, lt, ls, ct, cs, It, Is, R, g, gam, dk, df]
PARAM_NAMES = ["M_h", "m_t", "m_s", "l_t", "l_s", "c_t", "c_s", "I_t", "I_s", "R", "g", "gamma", "d_k", "d_f"]


def e(q):
    """Unit vector of a segment at absolute angle q (distal direction)."""
    return sp.Matrix([sp.sin(q), -sp.cos(q)])


def n(q):
    """Forward normal of a segment at angle q (e rotated +90 deg; de/dq)."""
    return sp.Matrix([sp.cos(q), sp.sin(q)])


def potential(m, r):
    # V = -m g . r with g = g (sin gamma, -cos gamma)
    return m * g * (r[1] * sp.cos(gam) - r[0] * sp.sin(gam))


def stance_model(dk=dk, df=df, simp=True):
    S = sp.simplify if simp else (lambda ex: ex)
    q1, q2, q3 = sp.symbols("q1 q2 q3", real=True)
    u1, u2, u3 = sp.symbols("u1 u2 u3", real=True)
    x0, hst = sp.symbols("x0 h_st", real=True)
    q = sp.Matrix([q1, q2, q3])
    u = sp.Matrix([u1, u2, u3])
    C1 = sp.Matrix([x0 - R * q1, hst + R])
    H = C1 - (ls - R) * e(q1) - df * n(q1) - lt * e(q1)  # stance leg: sole arc centre -> knee -> hip
    # stance thigh/shank CoMs (leg straight at angle q1)
    G_st_t = H + ct * e(q1)
    G_st_s = H + (lt + cs) * e(q1)
    K2 = H + lt * e(q2) + dk * n(q2)  # swing knee hinge
    S2 = K2 - dk * n(q3)  # swing shank axis at the knee level
    G_sw_t = H + ct * e(q2)
    G_sw_s = S2 + cs * e(q3)
    C2 = S2 + (ls - R) * e(q3) + df * n(q3)
    bodies = [  # (mass, inertia, CoM position, angular rate)
        (Mh, 0, H, 0),
        (mt, It, G_st_t, u1),
        (ms, Is, G_st_s, u1),
        (mt, It, G_sw_t, u2),
        (ms, Is, G_sw_s, u3),
    ]
    T = 0
    V = 0
    for m, I, r, w in bodies:
        v = r.jacobian(q) * u
        T += sp.Rational(1, 2) * m * (v.T * v)[0] + sp.Rational(1, 2) * I * w**2
        V += potential(m, r)
    T = S(T)
    M = sp.hessian(T, u)
    M = M.applyfunc(S)
    dTdu = sp.Matrix([sp.diff(T, ui) for ui in u])
    # d/dt(dT/du) = M u' + (d(dT/du)/dq) u  ;  EOM: M u' = dT/dq - dV/dq - (d(dT/du)/dq) u
    h = sp.Matrix([sp.diff(T, qi) - sp.diff(V, qi) for qi in q]) - dTdu.jacobian(q) * u
    h = h.applyfunc(S)
    points = sp.Matrix([H[0], H[1], K2[0], K2[1], C2[0], C2[1], C1[0], C1[1]])
    # stance-knee holding moment (see the module doc)
    a1, a2, a3 = sp.symbols("a1 a2 a3", real=True)
    acc = sp.Matrix([a1, a2, a3])
    K1 = H + lt * e(q1) + dk * n(q1)  # stance knee hinge (the moment is taken about it)
    grav = sp.Matrix([g * sp.sin(gam), -g * sp.cos(gam)])
    Mk = 0
    for m, I, r, alpha in ((Mh, 0, H, 0), (mt, It, G_st_t, a1), (mt, It, G_sw_t, a2), (ms, Is, G_sw_s, a3)):
        v = r.jacobian(q) * u
        a = v.jacobian(u) * acc + v.jacobian(q) * u
        d = r - K1
        f = m * (a - grav)
        Mk += d[0] * f[1] - d[1] * f[0] + I * alpha
    Mk = S(sp.expand(Mk))
    # ground reaction on the walker (floor frame; y = normal): total linear-momentum balance of all bodies
    #   F = sum_i m_i (a_i - g)  (Newton's second law for the whole system; the only other external force)
    F = sp.zeros(2, 1)
    for m, I, r, w in bodies:
        v = r.jacobian(q) * u
        a = v.jacobian(u) * acc + v.jacobian(q) * u
        F += m * (a - grav)
    F = F.applyfunc(lambda ex: S(sp.expand(ex)))
    return dict(q=q, u=u, x0=x0, hst=hst, M=M, h=h, T=T, V=V, points=points, C2=C2, H=H, Mk=Mk, F=F)


def stance4_model(dk=dk, df=df, simp=True):
    """Yielding-knee stance phase: q = (qa stance thigh, qb stance shank, q2 swing thigh, q3 swing shank).

    The stance foot (fixed to the stance SHANK) rolls without slip: arc centre C1 = (x0 - R qb, h_st + R);
    stance shank axis S1 = C1 - (l_s - R) e(qb) - d_f n(qb), knee hinge K1 = S1 + d_k n(qb); hip
    H = K1 - d_k n(qa) - l_t e(qa). Stance knee flexion psi_st = qa - qb
    (>= 0; 0 = straight, against the hyperextension stop), as psi = q2 - q3 for the swing knee. With
    qa = qb = q1 this is the 3-DOF stance model. No simplify (cse only): the 4x4 matrices stay cheap."""
    qa, qb, q2, q3 = sp.symbols("qa qb q2 q3", real=True)
    ua, ub, u2, u3 = sp.symbols("ua ub u2 u3", real=True)
    x0, hst = sp.symbols("x0 h_st", real=True)
    q = sp.Matrix([qa, qb, q2, q3])
    u = sp.Matrix([ua, ub, u2, u3])
    C1 = sp.Matrix([x0 - R * qb, hst + R])
    S1 = C1 - (ls - R) * e(qb) - df * n(qb)  # stance shank axis at the knee level
    K1 = S1 + dk * n(qb)  # stance knee hinge
    H = K1 - dk * n(qa) - lt * e(qa)
    K2 = H + lt * e(q2) + dk * n(q2)
    S2 = K2 - dk * n(q3)
    C2 = S2 + (ls - R) * e(q3) + df * n(q3)
    bodies = [
        (Mh, 0, H, 0),
        (mt, It, H + ct * e(qa), ua),
        (ms, Is, S1 + cs * e(qb), ub),
        (mt, It, H + ct * e(q2), u2),
        (ms, Is, S2 + cs * e(q3), u3),
    ]
    T = 0
    V = 0
    for m, I, r, w in bodies:
        v = r.jacobian(q) * u
        T += sp.Rational(1, 2) * m * (v.T * v)[0] + sp.Rational(1, 2) * I * w**2
        V += potential(m, r)
    T = sp.expand(T)
    M = sp.hessian(T, u)
    dTdu = sp.Matrix([sp.diff(T, ui) for ui in u])
    h = sp.Matrix([sp.diff(T, qi) - sp.diff(V, qi) for qi in q]) - dTdu.jacobian(q) * u
    points = sp.Matrix([H[0], H[1], K2[0], K2[1], C2[0], C2[1], C1[0], C1[1], K1[0], K1[1]])
    return dict(q=q, u=u, M=M, h=h, T=T, V=V, points=points)


def floating_model(dk=dk, df=df, simp=True):
    xh, yh, a1, a2, b1, b2 = sp.symbols("xh yh a1 a2 b1 b2", real=True)
    vx, vy, va1, va2, vb1, vb2 = sp.symbols("vx vy va1 va2 vb1 vb2", real=True)
    p = sp.Matrix([xh, yh, a1, a2, b1, b2])
    pd = sp.Matrix([vx, vy, va1, va2, vb1, vb2])
    H = sp.Matrix([xh, yh])
    Ka = H + lt * e(a1) + dk * n(a1)  # knee hinges
    Kb = H + lt * e(b1) + dk * n(b1)
    Sa = Ka - dk * n(a2)  # shank axes at the knee level
    Sb = Kb - dk * n(b2)
    Ca = Sa + (ls - R) * e(a2) + df * n(a2)
    Cb = Sb + (ls - R) * e(b2) + df * n(b2)
    bodies = [
        (Mh, 0, H, 0),
        (mt, It, H + ct * e(a1), va1),
        (ms, Is, Sa + cs * e(a2), va2),
        (mt, It, H + ct * e(b1), vb1),
        (ms, Is, Sb + cs * e(b2), vb2),
    ]
    T = 0
    kin = []
    for m, I, r, w in bodies:
        v = r.jacobian(p) * pd
        T += sp.Rational(1, 2) * m * (v.T * v)[0] + sp.Rational(1, 2) * I * w**2
        kin += [m, I, r[0], r[1], v[0], v[1], w]
    M = sp.hessian(sp.expand(T), pd).applyfunc(sp.simplify if simp else (lambda ex: ex))
    Ja = Ca.jacobian(p)
    Jb = Cb.jacobian(p)
    return dict(p=p, pd=pd, M=M, Ja=Ja, Jb=Jb, Ca=Ca, Cb=Cb, kin=sp.Matrix(kin))


def offset_terms(full, base):
    """The offset-dependent part of each expression: expand(full) - expand(base), both built without
    simplification from the same geometry (with d_k = d_f = 0 for the base), so every term that does not
    carry a factor d_k or d_f cancels exactly."""
    return [sp.expand(a - b) for a, b in zip(full, base)]


def emit_function(name, args_doc, unpack, exprs, shape, doc, corr=None, scalars=None):
    """Code for a numba function computing the entries of a matrix/vector from cse'd expressions.

    ``exprs`` are the collinear-leg expressions (d_k = d_f = 0), emitted exactly as before the offsets existed,
    so that with zero offsets the numbers are bit for bit those of the collinear model; ``corr`` (same
    length) are the offset terms, added only when an offset is nonzero.

    ``scalars`` = (scalar arguments, their values from the array arguments, unpack lines that remain): also
    emit ``{name}_t`` taking the coordinates as scalars and returning the entries as a tuple (row-major; a
    single entry as a float), and make ``{name}`` a wrapper that stores that tuple. The compiled right-hand
    side calls the ``_t`` form: no array is allocated or reference-counted per call (atomic increments and
    decrements were the largest single cost of a walk); the arithmetic, and so every bit, is the same."""
    flat = list(exprs)
    n = len(flat)
    repl, red = sp.cse(flat, symbols=sp.numbered_symbols("x"), optimizations="basic")

    def idx(k):
        return f"{k}" if len(shape) == 1 else f"{k // shape[1]}, {k % shape[1]}"
    target = (lambda k: f"o{k}") if scalars else (lambda k: f"out[{idx(k)}]")
    # error_model="numpy": a float division by zero gives inf/nan instead of raising ZeroDivisionError; without
    # the raise paths numba's reference-count pruning removes the atomic incref/decref of every array argument,
    # which profiling showed to be ~1/3 of the Mike walk's CPU (the arithmetic, and so every bit, is the same)
    deco = '@njit(cache=True, error_model="numpy")'
    if scalars:
        sargs, svals, sunpack = scalars
        lines = [deco, f"def {name}_t({sargs}):", f'    """{name} with scalar coordinates, entries as a tuple."""']
        lines += ["    " + s_ for s_ in sunpack]
    else:
        lines = [deco, f"def {name}({args_doc}):", f'    """{doc}"""']
        lines += ["    " + s_ for s_ in unpack]
    for sym, ex in repl:
        lines.append(f"    {sym} = {sp.pycode(ex, fully_qualified_modules=True)}")
    if not scalars:
        lines.append(f"    out = np.empty({shape[0]})" if len(shape) == 1 else f"    out = np.empty(({shape[0]}, {shape[1]}))")
    for k, ex in enumerate(red):
        lines.append(f"    {target(k)} = {sp.pycode(ex, fully_qualified_modules=True)}")
    if corr is not None and any(c != 0 for c in corr):
        repl2, red2 = sp.cse(list(corr), symbols=sp.numbered_symbols("z"), optimizations="basic")
        lines.append("    if d_k != 0.0 or d_f != 0.0:  # knee-hinge / foot-centre offsets (zero: collinear leg)")
        for sym, ex in repl2:
            lines.append(f"        {sym} = {sp.pycode(ex, fully_qualified_modules=True)}")
        for k, ex in enumerate(red2):
            if ex == 0:
                continue
            lines.append(f"        {target(k)} += {sp.pycode(ex, fully_qualified_modules=True)}")
    if scalars:
        outs = ", ".join(f"o{k}" for k in range(n))
        lines.append(f"    return {outs}" if n > 1 else "    return o0")
        lines += ["", "", deco, f"def {name}({args_doc}):", f'    """{doc}"""']
        lines.append(f"    out = np.empty({shape[0]})" if len(shape) == 1 else f"    out = np.empty(({shape[0]}, {shape[1]}))")
        lhs = ", ".join(f"out[{idx(k)}]" for k in range(n))
        lines.append(f"    {lhs} = {name}_t({svals})")
        lines.append("    return out")
    else:
        lines.append("    return out")
    return "\n".join(lines) + "\n"


def emit_combined(name, sargs, unpack, blocks, doc):
    """One ``_t`` function computing several blocks (each (exprs, corr) as for :func:`emit_function`, cse'd on
    its own exactly as there, symbols prefixed per block) and returning all their entries as one tuple. The
    arithmetic of each entry is that of the block's own function, bit for bit; what is shared is only the
    call and the sin/cos of the same angles, which LLVM computes once (and as one sincos) for both blocks."""
    lines = ['@njit(cache=True, error_model="numpy")', f"def {name}({sargs}):", f'    """{doc}"""']
    lines += ["    " + s_ for s_ in unpack]
    outs = []
    for b, (exprs, corr) in enumerate(blocks):
        repl, red = sp.cse(list(exprs), symbols=sp.numbered_symbols(f"x{b}_"), optimizations="basic")
        for sym, ex in repl:
            lines.append(f"    {sym} = {sp.pycode(ex, fully_qualified_modules=True)}")
        names = [f"o{b}_{k}" for k in range(len(red))]
        for nm, ex in zip(names, red):
            lines.append(f"    {nm} = {sp.pycode(ex, fully_qualified_modules=True)}")
        if corr is not None and any(c != 0 for c in corr):
            repl2, red2 = sp.cse(list(corr), symbols=sp.numbered_symbols(f"z{b}_"), optimizations="basic")
            lines.append("    if d_k != 0.0 or d_f != 0.0:  # knee-hinge / foot-centre offsets (zero: collinear leg)")
            for sym, ex in repl2:
                lines.append(f"        {sym} = {sp.pycode(ex, fully_qualified_modules=True)}")
            for k, ex in enumerate(red2):
                if ex != 0:
                    lines.append(f"        {names[k]} += {sp.pycode(ex, fully_qualified_modules=True)}")
        outs += names
    lines.append(f"    return {', '.join(outs)}")
    return "\n".join(lines) + "\n"


def main():
    t0 = time.time()
    Z = sp.Integer(0)
    st = stance_model(Z, Z)  # the collinear leg, simplified as before the offsets existed
    st_u0, st_u = stance_model(Z, Z, simp=False), stance_model(simp=False)
    fl = floating_model(Z, Z)
    fl_u0, fl_u = floating_model(Z, Z, simp=False), floating_model(simp=False)

    def off(full, base, key):
        return offset_terms(list(full[key]), list(base[key]))
    unpack_P = ["M_h, m_t, m_s, l_t, l_s, c_t, c_s, I_t, I_s, R, g, gamma, d_k, d_f = "
                "P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9], P[10], P[11], P[12], P[13]"]
    unpack_q = ["q1, q2, q3 = q[0], q[1], q[2]"]
    unpack_u = ["u1, u2, u3 = u[0], u[1], u[2]"]
    unpack_p = ["xh, yh, a1, a2, b1, b2 = p[0], p[1], p[2], p[3], p[4], p[5]"]
    unpack_pd = ["vx, vy, va1, va2, vb1, vb2 = pd[0], pd[1], pd[2], pd[3], pd[4], pd[5]"]
    QUA = "q1, q2, q3, u1, u2, u3, a1, a2, a3, P"  # scalar arguments of the _t forms (emit_function)
    QUA_V = "q[0], q[1], q[2], u[0], u[1], u[2], a[0], a[1], a[2], P"
    parts = []
    parts.append(emit_function("stance_mass", "q, P", unpack_P + unpack_q, list(st["M"]), (3, 3),
                               "Stance-phase mass matrix M(q) [kg m^2], q = (stance leg, swing thigh, swing shank).",
                               corr=off(st_u, st_u0, "M"), scalars=("q1, q2, q3, P", "q[0], q[1], q[2], P", unpack_P)))
    parts.append(emit_function("stance_forces", "q, u, P", unpack_P + unpack_q + unpack_u, list(st["h"]), (3,),
                               "Gravity + velocity terms h(q, u) [N m] of M q'' = h + Q (stance coordinates).",
                               corr=off(st_u, st_u0, "h"),
                               scalars=("q1, q2, q3, u1, u2, u3, P", "q[0], q[1], q[2], u[0], u[1], u[2], P", unpack_P)))
    parts.append(emit_combined("stance_mass_forces_t", "q1, q2, q3, u1, u2, u3, P", unpack_P,
                               [(list(st["M"]), off(st_u, st_u0, "M")), (list(st["h"]), off(st_u, st_u0, "h"))],
                               "(M (9, row-major), h (3)): stance_mass_t and stance_forces_t in one call (the "
                               "right-hand side's form; the same arithmetic, the angles' sin/cos computed once)."))
    parts.append(emit_function("stance_energy", "q, u, x0, h_st, P", unpack_P + unpack_q + unpack_u,
                               [st["T"], st["V"]], (2,),
                               "(kinetic, potential) energy [J]; potential zero at y = 0, x = 0 of the floor frame.",
                               corr=offset_terms([st_u["T"], st_u["V"]], [st_u0["T"], st_u0["V"]])))
    parts.append(emit_function("stance_knee_moment", "q, u, a, P",
                               unpack_P + unpack_q + unpack_u + ["a1, a2, a3 = a[0], a[1], a[2]"], [st["Mk"]], (1,),
                               "Moment [N m, CCW] of the stance shank on the parts above the stance knee, given q, u and "
                               "q'' = a (> 0 flexes the knee: the stop holds it; < 0 extends it: the extensor must).",
                               corr=offset_terms([st_u["Mk"]], [st_u0["Mk"]]), scalars=(QUA, QUA_V, unpack_P)))
    parts.append(emit_function("stance_contact_force", "q, u, a, P",
                               unpack_P + unpack_q + unpack_u + ["a1, a2, a3 = a[0], a[1], a[2]"], list(st["F"]), (2,),
                               "Ground reaction (F_x tangential, F_y normal) [N] on the walker at the stance foot, given "
                               "q, u and q'' = a (total linear-momentum balance). F_y <= 0 = no compressive contact.",
                               corr=off(st_u, st_u0, "F"), scalars=(QUA, QUA_V, unpack_P)))
    parts.append(emit_function("stance_points", "q, x0, h_st, P", unpack_P + unpack_q, list(st["points"]), (8,),
                               "(hip x, y, swing knee x, y, swing foot arc centre x, y, stance arc centre x, y) [m].",
                               corr=off(st_u, st_u0, "points"),
                               scalars=("q1, q2, q3, x0, h_st, P", "q[0], q[1], q[2], x0, h_st, P", unpack_P)))
    s4 = stance4_model(Z, Z)
    s4_u = stance4_model()
    unpack_q4 = ["qa, qb, q2, q3 = q[0], q[1], q[2], q[3]"]
    unpack_u4 = ["ua, ub, u2, u3 = u[0], u[1], u[2], u[3]"]
    parts.append(emit_function("stance4_mass", "q, P", unpack_P + unpack_q4, list(s4["M"]), (4, 4),
                               "Yielding-knee stance mass matrix [kg m^2], q = (stance thigh, stance shank, swing "
                               "thigh, swing shank).", corr=off(s4_u, s4, "M")))
    parts.append(emit_function("stance4_forces", "q, u, P", unpack_P + unpack_q4 + unpack_u4, list(s4["h"]), (4,),
                               "Gravity + velocity terms h(q, u) [N m] of M q'' = h + Q (yielding-knee stance).",
                               corr=off(s4_u, s4, "h")))
    parts.append(emit_function("stance4_energy", "q, u, x0, h_st, P", unpack_P + unpack_q4 + unpack_u4,
                               [s4["T"], s4["V"]], (2,), "(kinetic, potential) energy [J] of the yielding-knee stance.",
                               corr=offset_terms([s4_u["T"], s4_u["V"]], [s4["T"], s4["V"]])))
    parts.append(emit_function("stance4_points", "q, x0, h_st, P", unpack_P + unpack_q4, list(s4["points"]), (10,),
                               "(hip, swing knee, swing foot arc centre, stance arc centre, stance knee) x, y [m].",
                               corr=off(s4_u, s4, "points")))
    parts.append(emit_function("float_mass", "p, P", unpack_P + unpack_p, list(fl["M"]), (6, 6),
                               "Floating-base mass matrix, p = (xh, yh, a1, a2, b1, b2).", corr=off(fl_u, fl_u0, "M")))
    parts.append(emit_function("float_foot_jac", "p, P", unpack_P + unpack_p,
                               list(fl["Ja"]) + list(fl["Jb"]), (4, 6),
                               "Rows 0-1: Jacobian of leg a's foot arc centre; rows 2-3: leg b's.",
                               corr=offset_terms(list(fl_u["Ja"]) + list(fl_u["Jb"]), list(fl_u0["Ja"]) + list(fl_u0["Jb"]))))
    parts.append(emit_function("float_feet", "p, P", unpack_P + unpack_p,
                               list(fl["Ca"]) + list(fl["Cb"]), (4,),
                               "Foot arc centres (xa, ya, xb, yb) [m] in floating coordinates.",
                               corr=offset_terms(list(fl_u["Ca"]) + list(fl_u["Cb"]), list(fl_u0["Ca"]) + list(fl_u0["Cb"]))))
    parts.append(emit_function("float_kinematics", "p, pd, P", unpack_P + unpack_p + unpack_pd,
                               list(fl["kin"]), (35,),
                               "Per body (hip, thigh a, shank a, thigh b, shank b): m, I, x, y, vx, vy, omega.",
                               corr=off(fl_u, fl_u0, "kin")))
    header = f'''"""GENERATED by tools/derive_mike_eom.py -- do not edit by hand; rerun the generator.

Planar equations of motion of Mike (knees, circular-arc feet, distributed segment masses); see the
generator's docstring for the coordinates and the parameter vector
P = {PARAM_NAMES}.
"""

import math

import numpy as np
from numba import njit

PARAM_NAMES = {PARAM_NAMES!r}

'''
    src = header + "\n\n".join(parts)
    with open(OUT, "w", encoding="utf-8") as f:
        f.write(src)
    print(f"wrote {OUT} in {time.time() - t0:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
