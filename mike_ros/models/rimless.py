"""The rimless spoked wheel (Coleman et al. 1997; paper Section III-B, Fig. 6): exact step map.

Dimensionless: spoke length l = 1, g = 1, all mass at the hub, time in sqrt(l/g). Spoke half-angle
``alpha`` (interspoke angle 2 alpha; the paper uses 2 alpha = 0.3), slope ``gamma``. The wheel is the k -> inf
limit of the hip spring of eq. (10) (Section III-C): the swing leg is held at phi = -2 alpha.

During a step the stance spoke obeys the stance equation of eq. (1), theta_dd = sin(theta - gamma), so the
energy theta_d^2 / 2 + cos(theta - gamma) is conserved. A step from (theta0, theta_d0 < 0) ends when the next
spoke touches at theta = -alpha. Derivation:

- energy:  theta_d-^2 = theta_d0^2 + 2 (cos(theta0 - gamma) - cos(alpha + gamma));
  for theta0 = alpha this is omega-^2 = omega+^2 + 4 sin(alpha) sin(gamma) (PHYSICS_NOTES);
- apex: the hub must pass theta = gamma: theta_d0^2 + 2 cos(theta0 - gamma) > 2 (else falling backward);
- impact (angular momentum about the new contact point, point mass at the hub):
  omega+ = cos(2 alpha) omega- (eq. (2) with the swing leg held at 2 alpha);
- contact (eq. (7)): theta_d^2 - cos(theta - gamma) = C - 3 cos(theta - gamma) with
  C = theta_d0^2 + 2 cos(theta0 - gamma) is largest at the end of the step farthest from gamma, so f_v < 0
  anywhere in the step iff it is negative at theta0 or at -alpha -> running.

Next state: (alpha, cos(2 alpha) theta_d-). The map in theta_d is one-dimensional; its fixed point is

    omega*^2 = 4 cos^2(2 alpha) sin(alpha) sin(gamma) / (1 - cos^2(2 alpha)),   theta_d* = -omega*,

with eigenvalue d omega_{n+1} / d omega_n = cos(2 alpha) omega* / omega-* = cos^2(2 alpha).
An initial theta0 > alpha needs the wheel started from a table edge (right of the dashed line in Fig. 6).
"""

import math

import numpy as np

from mike_ros.errors import UserError
from mike_ros.models.simplest import BACKWARD, RUNNING, WALK


def check(gamma, alpha):
    if not (math.isfinite(gamma) and gamma > 0):
        raise UserError(f"gamma must be a positive slope in rad (got {gamma}); e.g. --gamma 0.004")
    if not (math.isfinite(alpha) and 0 < alpha < 0.7):
        raise UserError(f"spoke half-angle alpha must be in (0, 0.7) rad (got {alpha}); paper: 0.15")


def step_map_batch(theta, theta_dot, gamma, alpha):
    """Exact step map for arrays -> (code int8, theta+, theta_dot+, step_time=nan)."""
    th = np.asarray(theta, dtype=float).ravel()
    thd = np.asarray(theta_dot, dtype=float).ravel()
    C = thd * thd + 2.0 * np.cos(th - gamma)
    code = np.full(th.shape, WALK, dtype=np.int8)
    fv0 = -np.cos(th) * (thd * thd - np.cos(th - gamma))
    w2 = C - 2.0 * math.cos(alpha + gamma)  # theta_d-^2 at theta = -alpha
    back = (thd >= 0) | ((th > gamma) & (C <= 2.0))
    run = (fv0 < 0) | (w2 - math.cos(alpha + gamma) > 0)
    code[run] = RUNNING
    code[back] = BACKWARD
    omega_m = -np.sqrt(np.clip(w2, 0.0, None))
    th1 = np.full(th.shape, alpha)
    thd1 = math.cos(2.0 * alpha) * omega_m
    return code, th1, thd1, np.full(th.shape, np.nan)


def step_map(theta, theta_dot, gamma, alpha):
    """One step: (code, theta+, theta_dot+)."""
    c, a, b, _ = step_map_batch([theta], [theta_dot], gamma, alpha)
    return int(c[0]), float(a[0]), float(b[0])


def fixed_point(gamma, alpha):
    """Closed-form fixed point (alpha, theta_d*) of the rimless wheel; UserError if it cannot walk."""
    check(gamma, alpha)
    c2 = math.cos(2.0 * alpha)
    w2 = 4.0 * c2 * c2 * math.sin(alpha) * math.sin(gamma) / (1.0 - c2 * c2)
    thd = -math.sqrt(w2)
    code, _, _ = step_map(alpha, thd, gamma, alpha)
    if code != WALK:
        raise UserError(f"the rimless wheel with alpha={alpha} cannot walk on gamma={gamma}: its fixed point "
                        f"does not pass the apex; use a smaller interspoke angle or a steeper slope")
    return alpha, thd


def eigenvalue(alpha):
    """Eigenvalue of the 1-D step map at its fixed point: cos^2(2 alpha)."""
    return math.cos(2.0 * alpha) ** 2


def step_time(theta0, theta_dot0, gamma, alpha):
    """Duration of one step (quadrature of dt = dtheta / |theta_dot|)."""
    from scipy.integrate import quad

    C = theta_dot0 ** 2 + 2.0 * math.cos(theta0 - gamma)

    def inv(t):
        return 1.0 / math.sqrt(max(C - 2.0 * math.cos(t - gamma), 1e-300))

    return quad(inv, -alpha, theta0, limit=200)[0]
