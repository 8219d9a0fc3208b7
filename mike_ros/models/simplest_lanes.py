"""Lane-batched step map of the simplest walker (point feet): many cells integrated in lockstep (issue 13).

The reference kernel (:func:`mike_ros.models.simplest.step_map_batch_kernel`) integrates one cell after the
other. Each Dormand-Prince stage needs the previous stage's sines, so a cell is a chain of dependent libm
``sin``/``cos`` calls: ~200 ns per accepted step measured, of which the 18 transcendentals of the six
right-hand sides are ~95 ns. Here ``LANES`` cells are held in a structure-of-arrays work array and advanced
together: the trial step (six right-hand sides, the 5th-order solution, f there and the error norm) is one
branch-free loop across the lanes that LLVM vectorises (AVX2: 4 doubles), with sin and cos evaluated
in-line (:func:`_sincos`). The common outcomes of a trial step (rejected; accepted with no heel strike near,
no failure, not at t_max: ~97 % of them) are then committed for all lanes in a second branch-free pass
(:func:`_commit_steps`); only the other lanes go through the per-lane control (heel-strike bracketing and
location, the failure tests), as in :func:`mike_ros.models.simplest._integrate`, and a lane that finishes
its cell takes the next one from its share of the grid. Profiled at grid 1000, k = 100 (one thread, before
the commit pass): the trial steps ~45 % of the map's CPU, the per-lane control ~30 % (unpredictable
branches and a libm ``pow`` per lane-step), heel-strike location ~10 %.

What is and is not the same as the reference:

- the algorithm, its constants and its operation order (same Dormand-Prince tableau, error norm, step-size
  rule, heel-strike bracketing, Newton location (the reference's own routine), failure tests, fastmath off);
- sin/cos: Cody-Waite reduction by pi/2 and Taylor series on |r| <= pi/4 instead of libm: within 2 ulp of
  libm (exactly equal in ~75 % of arguments). Walking cells' post-impact states therefore differ from the
  reference by round-off carried through the step: at grid 1000 at most 7e-12 (passive) and 5e-15 (k = 100),
  medians 4e-16 and 3e-17, against cells of 1e-3. The labels of the cell mapping are identical to the
  reference's at grids 300 and 1000, k = 0 and 100 (``test/test_basin_lanes.py``); an image could only change
  for a walking image within ~1e-11 of a cell edge. ``kernel="reference"`` in
  :func:`mike_ros.analysis.stepmap.step_map_batch` (``mike-ros basin --kernel reference``) runs the old kernel;
- the step-size factor 0.9 err^-0.2 of the commit pass is :func:`_inv_fifth_root` instead of libm's pow:
  within 4 ulp; a step size one ulp off moves the solution by round-off only (labels identical at the four
  tested grids/stiffnesses);
- the trial step may fuse a multiply and an add (``fastmath={"contract"}``, FMA; no other fast-math flag:
  no reassociation, no finite-math assumptions), ~15 % less CPU, again a round-off-level change (labels
  identical at the four tested grids/stiffnesses);
- two rewrites are exact: K[s][0] = theta_dot and K[s][2] = phi_dot of the stage state (as in ``_rhs``), and
  the contact-force sign test of eq. (7), f_v = -cos(theta) (theta_dot^2 - cos(theta - gamma)) < 0, is
  ``theta_dot^2 - cos(theta - gamma) > 0`` where cos(theta) > 0 (|theta| < 1.5): the factor is positive and
  the product of finite non-zero doubles has the sign of the product of the signs (the bracket is a difference
  of order-one numbers and cannot underflow); cos(theta - gamma) is the right-hand side's at that state.

Circular feet (R > 0) are not handled here; :func:`mike_ros.analysis.stepmap.step_map_batch` sends them to the
reference kernel. Dimensionless units (time in sqrt(l/g)), as in :mod:`mike_ros.models.simplest`.
"""

import math

import numpy as np
from numba import njit, prange

from mike_ros.models import simplest as sm
from mike_ros.models.simplest import (_A21, _A31, _A32, _A41, _A42, _A43, _A51, _A52, _A53, _A54, _A61, _A62, _A63,
                                      _A64, _A65, _B1, _B3, _B4, _B5, _B6, _E1, _E3, _E4, _E5, _E6, _E7, BACKWARD,
                                      FORWARD, HALF_PI, RUNNING, WALK)

LANES = 8  # cells advanced together (a multiple of the SIMD width; more lanes: more overlap, longer tails)
# rows of the work array (each LANES long): state, f(state), step size, trial state, f(trial), error norm,
# cos(theta_trial - gamma), time in the step, "f_v < 0 seen" (0/1), "needs the per-lane control" (0/1)
_Y, _F, _H, _YN, _FN, _ERR, _CG, _T, _RAN, _SP = 0, 4, 8, 9, 13, 17, 18, 19, 20, 21
_ROWS = 22
MAX_PERIOD = 16  # as mike_ros.analysis.direct
UNRESOLVED = -1


_P1, _P2, _P3 = 1.5707963267341256, 6.077100506303966e-11, 2.0222662487959506e-21  # pi/2 in 33+33+53 bits
_TWO_OVER_PI = 0.6366197723675814
_S1, _S2, _S3, _S4 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
_S5, _S6, _S7, _S8 = -1.0 / 39916800.0, 1.0 / 6227020800.0, -1.0 / 1307674368000.0, 1.0 / 355687428096000.0
_C2, _C3, _C4, _C5 = 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0
_C6, _C7, _C8, _C9 = 1.0 / 479001600.0, -1.0 / 87178291200.0, 1.0 / 20922789888000.0, -1.0 / 6402373705728000.0


@njit(cache=True, fastmath=False, inline="always")
def _sincos(x):
    """sin x, cos x without a library call (so that a loop over lanes vectorises): Cody-Waite reduction by
    pi/2 and the Taylor series to order 17/18 on |r| <= pi/4 (truncation below 1e-18)."""
    nq = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - nq * _P1) - nq * _P2) - nq * _P3
    z = r * r
    sr = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * (_S6 + z * (_S7 + z * _S8)))))))
    cr = 1.0 - 0.5 * z + z * z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * (_C6 + z * (_C7 + z * (_C8 + z * _C9)))))))
    q = nq - 4.0 * math.floor(0.25 * nq)
    odd = (q == 1.0) | (q == 3.0)
    sv = cr if odd else sr
    cv = sr if odd else cr
    sv = -sv if q >= 2.0 else sv
    cv = -cv if (q == 1.0) | (q == 2.0) else cv
    return sv, cv


_R2 = (2.0 ** -0.2, 4.0 ** -0.2, 16.0 ** -0.2, 256.0 ** -0.2, 65536.0 ** -0.2)
_R2I = (2.0 ** 0.2, 4.0 ** 0.2, 16.0 ** 0.2, 256.0 ** 0.2, 65536.0 ** 0.2)
_R2_0, _R2_1, _R2_2, _R2_3, _R2_4 = _R2
_R2I_0, _R2I_1, _R2I_2, _R2I_3, _R2I_4 = _R2I


@njit(cache=True, fastmath=False, inline="always")
def _inv_fifth_root(x):
    """x ** -0.2 without a library call (so that the loop over lanes vectorises), for the step-size factor
    0.9 err ** -0.2: a guess from scaling x into [1, 2) by powers of two, then Newton's iteration for
    inverse roots, y <- y (1.2 - 0.2 x y^5), to round-off (a few ulp of pow). Outside [1e-4, 1e5] (where
    the factor is clamped to 5 or 0.1 anyway) it returns 6.3 or 0.09, beyond those clamps."""
    xs = x
    g = 1.0
    big = xs >= 65536.0
    xs = xs * (1.0 / 65536.0) if big else xs
    g = g * _R2_4 if big else g
    big = xs >= 256.0
    xs = xs * (1.0 / 256.0) if big else xs
    g = g * _R2_3 if big else g
    big = xs >= 16.0
    xs = xs * (1.0 / 16.0) if big else xs
    g = g * _R2_2 if big else g
    big = xs >= 4.0
    xs = xs * 0.25 if big else xs
    g = g * _R2_1 if big else g
    big = xs >= 2.0
    xs = xs * 0.5 if big else xs
    g = g * _R2_0 if big else g
    small = xs < 1.0 / 65536.0
    xs = xs * 65536.0 if small else xs
    g = g * _R2I_4 if small else g
    small = xs < 1.0 / 256.0
    xs = xs * 256.0 if small else xs
    g = g * _R2I_3 if small else g
    small = xs < 1.0 / 16.0
    xs = xs * 16.0 if small else xs
    g = g * _R2I_2 if small else g
    small = xs < 0.25
    xs = xs * 4.0 if small else xs
    g = g * _R2I_1 if small else g
    small = xs < 1.0
    xs = xs * 2.0 if small else xs
    g = g * _R2I_0 if small else g
    y = g * (1.0 - 0.12942 * (xs - 1.0))  # chord of xs ** -0.2 on [1, 2): within 1.2 %
    for _ in range(4):
        y5 = y * y
        y5 = y5 * y5 * y
        y = y * (1.2 - 0.2 * (x * y5))
    y = 6.3 if x < 1e-4 else y
    y = 0.09 if x > 1e5 else y
    return y


@njit(cache=True, fastmath=False, inline="always")
def _f3(a0, a2, a3, gamma, k, c, phsp, a1):
    """phi_dd of eqs. (9), (10) at (a0, a1, a2, a3) = (theta, theta_dot, phi, phi_dot), with theta_dd =
    sin(theta - gamma) and cos(theta - gamma): the expression of :func:`mike_ros.models.simplest._rhs`, R = 0."""
    s, cg = _sincos(a0 - gamma)
    s2, _ = _sincos(a2)
    return s, s2 * (a1 * a1 - cg) + s - k * (a2 - phsp) - c * a3, cg


@njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _trial_steps(wk, gamma, k, c, phsp, rtol, atol):
    """One Dormand-Prince trial step in every lane: wk[_YN..], wk[_FN..] = f(trial), wk[_ERR] (the RMS error
    norm of :func:`mike_ros.models.simplest._integrate`). Operation order as in ``_dp_step``; error_model
    "numpy" drops the division-by-zero branches (the divisors atol + rtol |y| are positive) so that the loop
    vectorises."""
    W = LANES
    for j in range(W):
        y0 = wk[(_Y + 0) * W + j]
        y1 = wk[(_Y + 1) * W + j]
        y2 = wk[(_Y + 2) * W + j]
        y3 = wk[(_Y + 3) * W + j]
        p0 = wk[(_F + 0) * W + j]
        p1 = wk[(_F + 1) * W + j]
        p2 = wk[(_F + 2) * W + j]
        p3 = wk[(_F + 3) * W + j]
        h = wk[_H * W + j]
        # stage 2 (K1)
        a0 = y0 + h * _A21 * p0
        a1 = y1 + h * _A21 * p1
        a2 = y2 + h * _A21 * p2
        a3 = y3 + h * _A21 * p3
        q0, q2 = a1, a3
        q1, q3, _ = _f3(a0, a2, a3, gamma, k, c, phsp, a1)
        # stage 3 (K2)
        a0 = y0 + h * (_A31 * p0 + _A32 * q0)
        a1 = y1 + h * (_A31 * p1 + _A32 * q1)
        a2 = y2 + h * (_A31 * p2 + _A32 * q2)
        a3 = y3 + h * (_A31 * p3 + _A32 * q3)
        r0, r2 = a1, a3
        r1, r3, _ = _f3(a0, a2, a3, gamma, k, c, phsp, a1)
        # stage 4 (K3)
        a0 = y0 + h * (_A41 * p0 + _A42 * q0 + _A43 * r0)
        a1 = y1 + h * (_A41 * p1 + _A42 * q1 + _A43 * r1)
        a2 = y2 + h * (_A41 * p2 + _A42 * q2 + _A43 * r2)
        a3 = y3 + h * (_A41 * p3 + _A42 * q3 + _A43 * r3)
        s0, s2 = a1, a3
        s1, s3, _ = _f3(a0, a2, a3, gamma, k, c, phsp, a1)
        # stage 5 (K4)
        a0 = y0 + h * (_A51 * p0 + _A52 * q0 + _A53 * r0 + _A54 * s0)
        a1 = y1 + h * (_A51 * p1 + _A52 * q1 + _A53 * r1 + _A54 * s1)
        a2 = y2 + h * (_A51 * p2 + _A52 * q2 + _A53 * r2 + _A54 * s2)
        a3 = y3 + h * (_A51 * p3 + _A52 * q3 + _A53 * r3 + _A54 * s3)
        u0, u2 = a1, a3
        u1, u3, _ = _f3(a0, a2, a3, gamma, k, c, phsp, a1)
        # stage 6 (K5)
        a0 = y0 + h * (_A61 * p0 + _A62 * q0 + _A63 * r0 + _A64 * s0 + _A65 * u0)
        a1 = y1 + h * (_A61 * p1 + _A62 * q1 + _A63 * r1 + _A64 * s1 + _A65 * u1)
        a2 = y2 + h * (_A61 * p2 + _A62 * q2 + _A63 * r2 + _A64 * s2 + _A65 * u2)
        a3 = y3 + h * (_A61 * p3 + _A62 * q3 + _A63 * r3 + _A64 * s3 + _A65 * u3)
        v0, v2 = a1, a3
        v1, v3, _ = _f3(a0, a2, a3, gamma, k, c, phsp, a1)
        # 5th-order solution and f there (K6, FSAL)
        n0 = y0 + h * (_B1 * p0 + _B3 * r0 + _B4 * s0 + _B5 * u0 + _B6 * v0)
        n1 = y1 + h * (_B1 * p1 + _B3 * r1 + _B4 * s1 + _B5 * u1 + _B6 * v1)
        n2 = y2 + h * (_B1 * p2 + _B3 * r2 + _B4 * s2 + _B5 * u2 + _B6 * v2)
        n3 = y3 + h * (_B1 * p3 + _B3 * r3 + _B4 * s3 + _B5 * u3 + _B6 * v3)
        w0, w2 = n1, n3
        w1, w3, cg = _f3(n0, n2, n3, gamma, k, c, phsp, n1)
        # error estimate (K7) and its norm
        e0 = h * (_E1 * p0 + _E3 * r0 + _E4 * s0 + _E5 * u0 + _E6 * v0 + _E7 * w0)
        e1 = h * (_E1 * p1 + _E3 * r1 + _E4 * s1 + _E5 * u1 + _E6 * v1 + _E7 * w1)
        e2 = h * (_E1 * p2 + _E3 * r2 + _E4 * s2 + _E5 * u2 + _E6 * v2 + _E7 * w2)
        e3 = h * (_E1 * p3 + _E3 * r3 + _E4 * s3 + _E5 * u3 + _E6 * v3 + _E7 * w3)
        err = 0.0
        x = e0 / (atol + rtol * max(abs(y0), abs(n0)))
        err += x * x
        x = e1 / (atol + rtol * max(abs(y1), abs(n1)))
        err += x * x
        x = e2 / (atol + rtol * max(abs(y2), abs(n2)))
        err += x * x
        x = e3 / (atol + rtol * max(abs(y3), abs(n3)))
        err += x * x
        wk[(_YN + 0) * W + j] = n0
        wk[(_YN + 1) * W + j] = n1
        wk[(_YN + 2) * W + j] = n2
        wk[(_YN + 3) * W + j] = n3
        wk[(_FN + 0) * W + j] = w0
        wk[(_FN + 1) * W + j] = w1
        wk[(_FN + 2) * W + j] = w2
        wk[(_FN + 3) * W + j] = w3
        wk[_ERR * W + j] = math.sqrt(0.25 * err)
        wk[_CG * W + j] = cg


@njit(cache=True, fastmath=False, error_model="numpy")
def _commit_steps(wk, t_max):
    """The common outcomes of a trial step, in every lane without a branch per lane: a rejected step (its
    smaller h) and an accepted one with no heel strike near, no failure and no end of the time span (the
    state, f, t, the running flag and the next h). Every other lane (a heel-strike bracket to test, a
    failure, NaN, t_max) is left untouched with wk[_SP] = 1 for the per-lane control in ``_run_lanes``,
    which then runs the whole step logic as before. The same floating-point operations as that control
    (fastmath off: no fused multiply-add) except err ** -0.2, which is :func:`_inv_fifth_root` (within 4 ulp
    of libm's pow; a step size one ulp off changes the solution by round-off only)."""
    W = LANES
    for j in range(W):
        err = wk[_ERR * W + j]
        h = wk[_H * W + j]
        tj = wk[_T * W + j]
        y0 = wk[(_Y + 0) * W + j]
        y1 = wk[(_Y + 1) * W + j]
        y2 = wk[(_Y + 2) * W + j]
        y3 = wk[(_Y + 3) * W + j]
        n0 = wk[(_YN + 0) * W + j]
        n1 = wk[(_YN + 1) * W + j]
        n2 = wk[(_YN + 2) * W + j]
        n3 = wk[(_YN + 3) * W + j]
        pw = 0.9 * _inv_fifth_root(err)  # the controller's 0.9 err ** -0.2 (err = 0: not used)
        acc = err <= 1.0
        # rejected: as the control's "not (err <= 1.0)" branch; NaN and h < 1e-12 go to the control
        h_rej = h * max(0.1, pw)
        sp_rej = (err != err) | (h_rej < 1e-12) | (tj + h_rej > t_max)
        # accepted: heel-strike bracket candidates (the control's test before the bracketing) go to the control
        g0 = y2 - 2.0 * y0
        g1 = n2 - 2.0 * n0
        d0 = h * (y3 - 2.0 * y1)
        d1 = h * (n3 - 2.0 * n1)
        cand = ((n2 < 0.0) | (y2 < 0.0)) & (((g0 < 0.0) & (g1 >= 0.0)) | (abs(g0) + abs(g1) < abs(d0) + abs(d1)))
        fac = 5.0 if err == 0.0 else min(5.0, max(0.2, pw))
        h_acc = h * fac
        t_acc = tj + h
        sp_acc = cand | (abs(n0) >= 1.5) | (n1 >= 0.0) | (not (t_acc < t_max)) | (t_acc + h_acc > t_max)
        ran = 1.0 if n1 * n1 - wk[_CG * W + j] > 0.0 else 0.0
        sp = sp_acc if acc else sp_rej
        wk[_SP * W + j] = 1.0 if sp else 0.0
        if not sp:
            wk[_H * W + j] = h_acc if acc else h_rej
            if acc:
                wk[_T * W + j] = t_acc
                wk[_RAN * W + j] = max(wk[_RAN * W + j], ran)
                for q in range(4):
                    wk[(_Y + q) * W + j] = wk[(_YN + q) * W + j]
                    wk[(_F + q) * W + j] = wk[(_FN + q) * W + j]


@njit(cache=True, fastmath=False)
def _start_lane(wk, j, theta, theta_dot, gamma, k, c, phsp):
    """Put a cell's start (eq. (2): phi = 2 theta, phi_dot = (1 - cos 2 theta) theta_dot) into lane j, with
    f(y) and the first step size of ``_step_one``."""
    W = LANES
    c2 = math.cos(2.0 * theta)
    y2 = 2.0 * theta
    y3 = (1.0 - c2) * theta_dot
    wk[(_Y + 0) * W + j] = theta
    wk[(_Y + 1) * W + j] = theta_dot
    wk[(_Y + 2) * W + j] = y2
    wk[(_Y + 3) * W + j] = y3
    s, pdd, _ = _f3(theta, y2, y3, gamma, k, c, phsp, theta_dot)
    wk[(_F + 0) * W + j] = theta_dot
    wk[(_F + 1) * W + j] = s
    wk[(_F + 2) * W + j] = y3
    wk[(_F + 3) * W + j] = pdd
    wk[_H * W + j] = 0.05
    wk[_T * W + j] = 0.0
    wk[_RAN * W + j] = 0.0


@njit(cache=True, fastmath=False)
def _idle_lane(wk, j):
    W = LANES
    for r in range(_ROWS):
        wk[r * W + j] = 0.0


@njit(cache=True, fastmath=False)
def _precheck(theta, theta_dot, gamma):
    """The outcome of ``_step_one`` decided without integration, or -1 (integrate)."""
    if theta_dot >= 0.0:
        return BACKWARD
    if sm.contact_force(theta, theta_dot, gamma) < 0.0:
        return RUNNING
    if theta > gamma and 0.5 * theta_dot * theta_dot + math.cos(theta - gamma) < 1.0:
        return BACKWARD
    return -1


@njit(cache=True, fastmath=False)
def _run_lanes(cells, theta, theta_dot, gamma, k, c, phsp, rtol, atol, t_max, n_max, tol, spread_tol, out_code,
               out_theta, out_theta_dot, out_time, out_steps, out_period):
    """The cells listed in ``cells`` (indices into theta/theta_dot/out_*), LANES at a time.

    n_max = 0: one step map per cell -> out_code, out_theta, out_theta_dot, out_time as ``_step_one``
    (out_steps/out_period unused). n_max >= 1: iterate each cell's steps as
    :func:`mike_ros.analysis.direct.iterate_until_kernel` (a walking lane starts the cell's next step at once)
    -> out_code (WALK converged, a failure, or UNRESOLVED), out_steps, out_period, out_theta/out_theta_dot the
    last walking state (out_time: the last step's time)."""
    W = LANES
    P = MAX_PERIOD + 1
    iterate = n_max >= 1
    wk = np.zeros(_ROWS * W)
    cell = np.full(W, -1, dtype=np.int64)
    m_it = np.zeros(W, dtype=np.int64)  # steps done by the lane's cell (iterate mode)
    hth = np.empty((W, P))
    hthd = np.empty((W, P))
    K = np.empty((8, 4))  # scratch of the reference's heel-strike location
    y = np.empty(4)
    ynew = np.empty(4)
    ytmp = np.empty(4)
    yev = np.empty(4)
    nxt = 0
    n = cells.size
    active = 0
    while True:
        for j in range(W):  # fill idle lanes; cells decided without integration are written at once
            if cell[j] >= 0:
                continue
            while nxt < n:
                i = cells[nxt]
                nxt += 1
                out_theta[i] = theta[i]
                out_theta_dot[i] = theta_dot[i]
                out_time[i] = 0.0
                if iterate:
                    out_code[i] = UNRESOLVED
                    out_period[i] = 0
                    out_steps[i] = 1
                pre = _precheck(theta[i], theta_dot[i], gamma)
                if pre >= 0:
                    out_code[i] = pre
                    continue
                _start_lane(wk, j, theta[i], theta_dot[i], gamma, k, c, phsp)
                cell[j] = i
                m_it[j] = 0
                active += 1
                break
        if active == 0:
            break
        _trial_steps(wk, gamma, k, c, phsp, rtol, atol)
        _commit_steps(wk, t_max)
        for j in range(W):
            i = cell[j]
            if i < 0 or wk[_SP * W + j] == 0.0:  # idle, or the step's outcome committed in _commit_steps
                continue
            h = wk[_H * W + j]
            err = wk[_ERR * W + j]
            code = -1  # -1 still integrating; else the outcome of the step
            rth = 0.0
            rthd = 0.0
            if not (err <= 1.0):  # rejected (also NaN)
                if err != err:
                    fac = 0.1
                else:
                    fac = max(0.1, 0.9 * err ** -0.2)
                h *= fac
                wk[_H * W + j] = h
                if h < 1e-12:
                    code = BACKWARD  # cannot integrate: stalled
            else:
                y0 = wk[(_Y + 0) * W + j]
                y1 = wk[(_Y + 1) * W + j]
                y2 = wk[(_Y + 2) * W + j]
                y3 = wk[(_Y + 3) * W + j]
                n0 = wk[(_YN + 0) * W + j]
                n1 = wk[(_YN + 1) * W + j]
                n2 = wk[(_YN + 2) * W + j]
                n3 = wk[(_YN + 3) * W + j]
                ulo, uhi = -1.0, -1.0
                if n2 < 0.0 or y2 < 0.0:
                    g0 = y2 - 2.0 * y0
                    g1 = n2 - 2.0 * n0
                    d0 = h * (y3 - 2.0 * y1)
                    d1 = h * (n3 - 2.0 * n1)
                    if g0 < 0.0 and g1 >= 0.0:
                        ulo, uhi = 0.0, 1.0
                    elif abs(g0) + abs(g1) < abs(d0) + abs(d1):  # g near zero: a dip inside the step?
                        ulo, uhi = sm._first_upward_bracket(g0, d0, g1, d1)
                heel = False
                if ulo >= 0.0:
                    for q in range(4):
                        y[q] = wk[(_Y + q) * W + j]
                        ynew[q] = wk[(_YN + q) * W + j]
                        K[0, q] = wk[(_F + q) * W + j]
                    s = sm._locate_heel_strike(y, h, gamma, k, c, phsp, 0.0, K, ynew, ytmp, yev, ulo, uhi)
                    # swing foot in front (phi < 0), coming down (g increasing): heel strike
                    if yev[2] < 0.0 and abs(yev[2] - 2.0 * yev[0]) < 1e-9 and yev[3] - 2.0 * yev[1] >= 0.0:
                        heel = True
                        wk[_T * W + j] += s
                        if sm.contact_force(yev[0], yev[1], gamma) < 0.0:
                            wk[_RAN * W + j] = 1.0
                        if wk[_RAN * W + j] != 0.0:
                            code = RUNNING
                            rth = yev[0]
                            rthd = yev[1]
                        else:  # eq. (2) and the leg switch
                            code = WALK
                            rth = -yev[0]
                            rthd = math.cos(2.0 * yev[0]) * yev[1]
                if not heel:
                    wk[_T * W + j] += h
                    for q in range(4):
                        wk[(_Y + q) * W + j] = wk[(_YN + q) * W + j]
                        wk[(_F + q) * W + j] = wk[(_FN + q) * W + j]  # = f(y) also after a rejected candidate
                    if abs(n0) < 1.5:  # cos(theta) > 0: f_v < 0 iff theta_dot^2 - cos(theta - gamma) > 0
                        if n1 * n1 - wk[_CG * W + j] > 0.0:
                            wk[_RAN * W + j] = 1.0
                    elif sm.contact_force(n0, n1, gamma) < 0.0:
                        wk[_RAN * W + j] = 1.0
                    if n1 >= 0.0:
                        code = BACKWARD
                    elif n0 <= -HALF_PI:
                        code = FORWARD
                    else:
                        fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
                        h *= fac
                        wk[_H * W + j] = h
            if code < 0:  # the top of the reference's loop: stop at t_max, or shorten the last step
                tj = wk[_T * W + j]
                if not (tj < t_max):
                    code = BACKWARD
                elif tj + h > t_max:
                    h = t_max - tj
                    wk[_H * W + j] = h
                    if h <= 1e-15:
                        code = BACKWARD
            if code < 0:
                continue
            if code == BACKWARD or code == FORWARD:  # the state where the step failed
                rth = wk[(_Y + 0) * W + j]
                rthd = wk[(_Y + 1) * W + j]
            done = True
            if not iterate:
                out_code[i] = code
                out_theta[i] = rth
                out_theta_dot[i] = rthd
                out_time[i] = wk[_T * W + j]
            else:
                m = m_it[j]
                out_steps[i] = m + 1
                out_time[i] = wk[_T * W + j]
                if code != WALK:
                    out_code[i] = code
                else:
                    out_theta[i] = rth
                    out_theta_dot[i] = rthd
                    slot = m % P
                    hth[j, slot] = rth
                    hthd[j, slot] = rthd
                    found = 0
                    for p in range(1, MAX_PERIOD + 1):
                        if m - p < 0:
                            break
                        sl = (m - p) % P
                        if abs(hth[j, sl] - rth) < tol and abs(hthd[j, sl] - rthd) < tol:
                            found = p
                            break
                    if found > 1:  # a slow spiral onto a fixed point: an "orbit" within spread_tol is that point
                        spread = 0.0
                        for q in range(1, found):
                            sl = (m - q) % P
                            spread = max(spread, abs(hth[j, sl] - rth) + abs(hthd[j, sl] - rthd))
                        if spread < spread_tol:
                            found = 1
                    if found > 0:
                        out_code[i] = WALK
                        out_period[i] = found
                    elif m + 1 >= n_max:
                        out_code[i] = UNRESOLVED
                    else:  # the cell's next step, in the same lane
                        m_it[j] = m + 1
                        pre = _precheck(rth, rthd, gamma)
                        if pre >= 0:
                            out_code[i] = pre
                            out_steps[i] = m + 2
                        else:
                            done = False
                            _start_lane(wk, j, rth, rthd, gamma, k, c, phsp)
            if done:
                cell[j] = -1
                active -= 1
                _idle_lane(wk, j)


@njit(cache=True, parallel=True, fastmath=False)
def step_map_lanes_kernel(theta, theta_dot, gamma, k, c, phsp, rtol, atol, t_max, out_code, out_theta, out_theta_dot,
                          out_time):
    """Batched step map (point feet), prange over interleaved groups of cells, each group LANES at a time
    (the interleaving spreads cheap failures and costly walking steps evenly, as in the reference)."""
    n = theta.size
    nch = min(n, 256)
    dummy = np.zeros(1, dtype=np.int32)
    for ch in prange(nch):
        cells = np.arange(ch, n, nch)
        _run_lanes(cells, theta, theta_dot, gamma, k, c, phsp, rtol, atol, t_max, 0, 0.0, 0.0, out_code, out_theta,
                   out_theta_dot, out_time, dummy, dummy)


@njit(cache=True, parallel=True, fastmath=False)
def iterate_until_lanes_kernel(theta, theta_dot, gamma, k, c, phsp, rtol, atol, t_max, n_max, tol, spread_tol,
                               code_out, steps_out, period_out, th_out, thd_out):
    """Lane-batched :func:`mike_ros.analysis.direct.iterate_until_kernel` (point feet), prange over
    interleaved groups of starts."""
    n = theta.size
    nch = min(n, 256)
    time_scratch = np.empty(n)
    for ch in prange(nch):
        cells = np.arange(ch, n, nch)
        _run_lanes(cells, theta, theta_dot, gamma, k, c, phsp, rtol, atol, t_max, n_max, tol, spread_tol, code_out,
                   th_out, thd_out, time_scratch, steps_out, period_out)
