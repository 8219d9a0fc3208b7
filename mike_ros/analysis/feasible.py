"""The region of feasible initial conditions, bounded by Lines (1)-(3) of Section III-A (Fig. 5).

Dimensionless (l = g = M = 1). With theta_dot < 0 at the start of a step:

- Line (1), eq. (6): |theta_dot| > 2 sin(theta / 2) -- enough energy to pass the apex (eq. (5));
- Line (2), eq. (8): |theta_dot| < sqrt(cos theta) -- compressive foot contact, f_v > 0 of eq. (7);
- Line (3): theta > 0 -- stance foot in front of the swing foot.

Lines (1) and (2) meet where 4 sin^2(theta/2) = cos theta, i.e. cos theta = 2/3 (theta = 0.841 rad).
"""

import math

import numpy as np

THETA_CORNER = math.acos(2.0 / 3.0)  # Line 1 meets Line 2


def line1(theta):
    """|theta_dot| on Line (1), eq. (6)."""
    return 2.0 * np.sin(np.asarray(theta) / 2.0)


def line2(theta):
    """|theta_dot| on Line (2), eq. (8)."""
    return np.sqrt(np.clip(np.cos(np.asarray(theta)), 0.0, None))


def feasible(theta, theta_dot):
    """Boolean mask of points inside Lines (1)-(3)."""
    theta = np.asarray(theta)
    a = np.abs(np.asarray(theta_dot))
    return (theta > 0) & (np.asarray(theta_dot) < 0) & (a > line1(theta)) & (a < line2(theta))


def feasible_area():
    """Exact area of the feasible region: int_0^acos(2/3) (sqrt(cos t) - 2 sin(t/2)) dt."""
    from scipy.integrate import quad

    return quad(lambda t: math.sqrt(math.cos(t)) - 2.0 * math.sin(t / 2.0), 0.0, THETA_CORNER)[0]


def default_window():
    """The cell-mapping window: the bounding box of the feasible region (theta, theta_dot)."""
    return (0.0, 0.85, -1.0, 0.0)
