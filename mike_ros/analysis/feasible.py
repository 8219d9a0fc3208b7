"""The region of feasible initial conditions, bounded by Lines (1)-(3) of Section III-A (Fig. 5).

Dimensionless (l = g = M = 1). With theta_dot < 0 at the start of a step:

- Line (1), eq. (6): |theta_dot| > 2 sin(theta / 2) -- enough energy to pass the apex (eq. (5));
- Line (2), eq. (8): |theta_dot| < sqrt(cos theta) -- compressive foot contact, f_v > 0 of eq. (7);
- Line (3): theta > 0 -- stance foot in front of the swing foot.

Lines (1) and (2) meet where 4 sin^2(theta/2) = cos theta, i.e. cos theta = 2/3 (theta = 0.841 rad).

Circular feet of radius R (leg lengths; tools/derive_simplest_round_feet.py): the hip is d(theta) from the
contact point, d^2 = R^2 + rho^2 + 2 R rho cos theta, rho = 1 - R, and rises only by rho (1 - cos theta):

- Line (1): (1/2) d^2 theta_dot^2 > rho (1 - cos theta), |theta_dot| > 2 sqrt(rho) sin(theta / 2) / d;
- Line (2): N = 1 - rho (sin theta theta_dd + cos theta theta_dot^2) > 0 with theta_dd of the rolling
  stance leg, i.e. theta_dot^2 (rho cos theta + R rho^2 sin^2 theta / d^2) < 1 - rho^2 sin^2 theta / d^2.

Both on a level floor (gamma = 0), as eqs. (6) and (8); at R = 0 they are evaluated by the point-foot
expressions above (identical numbers).
"""

import math

import numpy as np

THETA_CORNER = math.acos(2.0 / 3.0)  # Line 1 meets Line 2


def line1(theta, R=0.0):
    """|theta_dot| on Line (1), eq. (6) (feet of radius R: see the module docstring)."""
    theta = np.asarray(theta)
    if R == 0.0:
        return 2.0 * np.sin(theta / 2.0)
    rho = 1.0 - R
    return 2.0 * math.sqrt(rho) * np.sin(theta / 2.0) / np.sqrt(R * R + rho * rho + 2.0 * R * rho * np.cos(theta))


def line2(theta, R=0.0):
    """|theta_dot| on Line (2), eq. (8) (feet of radius R: see the module docstring); 0 where no speed keeps
    the foot on the floor."""
    theta = np.asarray(theta)
    if R == 0.0:
        return np.sqrt(np.clip(np.cos(theta), 0.0, None))
    rho = 1.0 - R
    d2 = R * R + rho * rho + 2.0 * R * rho * np.cos(theta)
    s2 = np.sin(theta) ** 2
    a = rho * np.cos(theta) + R * rho * rho * s2 / d2
    b = 1.0 - rho * rho * s2 / d2
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(a > 0, np.sqrt(np.clip(b / a, 0.0, None)), 0.0)


def feasible(theta, theta_dot, R=0.0):
    """Boolean mask of points inside Lines (1)-(3)."""
    theta = np.asarray(theta)
    a = np.abs(np.asarray(theta_dot))
    return (theta > 0) & (np.asarray(theta_dot) < 0) & (a > line1(theta, R)) & (a < line2(theta, R))


def feasible_area():
    """Exact area of the feasible region: int_0^acos(2/3) (sqrt(cos t) - 2 sin(t/2)) dt."""
    from scipy.integrate import quad

    return quad(lambda t: math.sqrt(math.cos(t)) - 2.0 * math.sin(t / 2.0), 0.0, THETA_CORNER)[0]


def default_window(R=0.0):
    """The cell-mapping window: the bounding box of the feasible region (theta, theta_dot), rounded out to
    0.05 (feet of radius R > 0: found on a fine theta grid, theta <= pi/2)."""
    if R == 0.0:
        return (0.0, 0.85, -1.0, 0.0)
    th = np.linspace(1e-9, 0.5 * math.pi, 20001)
    l1, l2 = line1(th, R), line2(th, R)
    ok = l2 > l1
    th_max = float(th[ok].max()) if ok.any() else 0.85
    thd_max = float(l2[ok].max()) if ok.any() else 1.0
    return (0.0, min(math.ceil(th_max / 0.05) * 0.05, 1.6), -math.ceil(thd_max / 0.05) * 0.05, 0.0)
