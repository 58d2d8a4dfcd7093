"""The T-S fuzzy model of the ball subsystem, eqs. (20)-(27), shared by the env and TSFADSC.

The ball subsystem ``x2' = z1 - z2`` (20)-(21) has the premise variables ``z1 = A x1 x4^2`` and
``z2 = A g sin x3``. On the operating ranges ``x1 in [0, l]``, ``x4 in [-omega, omega]`` and
``x3 in [-pi/6, pi/6]`` they are written as convex combinations of their sector bounds,
(22)-(23):

* ``z1 = M_1^1 * l A omega^2 + M_1^2 * 0``  (the paper's 0.4 is the beam length l),
* ``z2 = M_2^1 * A g x3 + M_2^2 * (3 A g / pi) x3``  (Fig. 2),

and the four rules R^1..R^4 combine into (25): ``x2' = sum_i h_i (a_1i + a_2i x3)``.

Completions of the printed text (see the README):

* z1 leaves ``[0, l A omega^2]`` whenever ``|x4| > omega``; M_1^1 is clipped to [0, 1] there.
* M_2^1 is 0/0 at x3 = 0, where its limit is 1; it is evaluated through
  ``asin(z2 / (A g)) = x3`` as ``(sin(x3)/x3 - 3/pi) / (1 - 3/pi)`` with that limit, and clipped to
  [0, 1] outside the sector.
* The rule weights use the paper's minimum inference, normalised by the sum of the four minima
  (the text's ``h_T = h1 + ... + h4`` would normalise by the normalised weights). With the minimum,
  (25) reproduces ``z1 - z2`` only approximately; the remainder belongs to Delta f_2 of (27).
"""

from __future__ import annotations

import math
from typing import Any

from . import _xp as xp
from .params import Coefficients

__all__ = [
    "OMEGA",
    "X3_SECTOR",
    "ball_acceleration_ts",
    "consequents",
    "memberships",
    "premise_variables",
    "rule_weights",
    "ts_coefficients",
]

#: The paper's bound omega on |x4| for the sector of z1 (rad/s), Section V-A.
OMEGA = 0.6
#: The sector of z2 in x3, [-pi/6, pi/6] (rad), Fig. 2.
X3_SECTOR = math.pi / 6.0
_THREE_OVER_PI = 3.0 / math.pi
_SINC_SERIES_BELOW = 1e-4


def premise_variables(x1: Any, x3: Any, x4: Any, c: Coefficients) -> tuple[Any, Any]:
    """The premise variables of (21): ``z1 = A x1 x4^2`` and ``z2 = A g sin x3`` (m/s^2).

    Args:
        x1: ball position (m).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        c: model coefficients.

    Returns:
        ``(z1, z2)``.
    """
    return c.A * x1 * x4 * x4, c.A * c.g * xp.sin(x3)


def memberships(
    x1: Any, x3: Any, x4: Any, c: Coefficients, omega: float = OMEGA
) -> tuple[Any, Any, Any, Any]:
    """The membership functions of (22)-(23) (Figs. 3 and 4), each in [0, 1].

    ``M_1^1 = z1 / (l A omega^2)``, ``M_1^2 = 1 - M_1^1``;
    ``M_2^1 = (z2 - (3Ag/pi) asin(z2/Ag)) / ((Ag - 3Ag/pi) asin(z2/Ag))``, ``M_2^2 = 1 - M_2^1``.

    Args:
        x1: ball position (m).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        c: model coefficients.
        omega: the bound on |x4| of the z1 sector (rad/s).

    Returns:
        ``(M_1^1, M_1^2, M_2^1, M_2^2)``.
    """
    z1, _ = premise_variables(x1, x3, x4, c)
    m11 = xp.clip(z1 / (c.l * c.A * omega * omega), 0.0, 1.0)
    small = abs(x3) < _SINC_SERIES_BELOW
    x3_safe = xp.where(small, 1.0, x3)
    sinc = xp.where(small, 1.0 - x3 * x3 / 6.0, xp.sin(x3_safe) / x3_safe)
    m21 = xp.clip((sinc - _THREE_OVER_PI) / (1.0 - _THREE_OVER_PI), 0.0, 1.0)
    return m11, 1.0 - m11, m21, 1.0 - m21


def rule_weights(
    x1: Any, x3: Any, x4: Any, c: Coefficients, omega: float = OMEGA
) -> tuple[Any, Any, Any, Any]:
    """Normalised firing strengths h_1..h_4 of the rules R^1..R^4, eq. (25).

    ``h_1 = min(M_1^1, M_2^1) / h_T``, ``h_2 = min(M_1^2, M_2^1) / h_T``,
    ``h_3 = min(M_1^1, M_2^2) / h_T``, ``h_4 = min(M_1^2, M_2^2) / h_T``, where h_T is the sum of the
    four minima (always >= 1/2 since the memberships of each premise sum to 1).

    Args:
        x1: ball position (m).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        c: model coefficients.
        omega: the bound on |x4| of the z1 sector (rad/s).

    Returns:
        ``(h_1, h_2, h_3, h_4)``, non-negative and summing to 1.
    """
    m11, m12, m21, m22 = memberships(x1, x3, x4, c, omega)
    w1 = xp.minimum(m11, m21)
    w2 = xp.minimum(m12, m21)
    w3 = xp.minimum(m11, m22)
    w4 = xp.minimum(m12, m22)
    h_total = w1 + w2 + w3 + w4
    return w1 / h_total, w2 / h_total, w3 / h_total, w4 / h_total


def consequents(c: Coefficients, omega: float = OMEGA) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """The consequents of the rules, eq. (25): ``(a_11..a_14), (a_21..a_24)``.

    ``a_11 = a_13 = l A omega^2``, ``a_12 = a_14 = 0``, ``a_21 = a_22 = -A g``,
    ``a_23 = a_24 = -3 A g / pi``.

    Args:
        c: model coefficients.
        omega: the bound on |x4| of the z1 sector (rad/s).

    Returns:
        The two 4-tuples (m/s^2 and m/s^2 per rad).
    """
    a1_top = c.l * c.A * omega * omega
    ag = c.A * c.g
    a2_low = -_THREE_OVER_PI * ag
    return (a1_top, 0.0, a1_top, 0.0), (-ag, -ag, a2_low, a2_low)


def ts_coefficients(
    x1: Any, x3: Any, x4: Any, c: Coefficients, omega: float = OMEGA
) -> tuple[Any, Any]:
    """``sum_i h_i a_1i`` and ``sum_i h_i a_2i``, the two sums of (25) that TSFADSC's (42) divides by.

    ``sum_i h_i a_2i`` lies in ``[-A g, -3 A g / pi]`` and never vanishes.

    Args:
        x1: ball position (m).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        c: model coefficients.
        omega: the bound on |x4| of the z1 sector (rad/s).

    Returns:
        ``(sum h a_1, sum h a_2)`` (m/s^2, m/s^2 per rad).
    """
    h1, h2, h3, h4 = rule_weights(x1, x3, x4, c, omega)
    (a11, a12, a13, a14), (a21, a22, a23, a24) = consequents(c, omega)
    return (
        h1 * a11 + h2 * a12 + h3 * a13 + h4 * a14,
        h1 * a21 + h2 * a22 + h3 * a23 + h4 * a24,
    )


def ball_acceleration_ts(
    x1: Any, x3: Any, x4: Any, tau_B: Any, c: Coefficients, omega: float = OMEGA
) -> Any:
    """Second row of the T-S models (26)/(27): ``x2' = sum_i h_i (a_1i + a_2i x3) + Delta f_2``.

    Here Delta f_2 carries the external force, ``tau_B / (m_B + J_B / R^2)``; further uncertainty is
    injected by the integrator (see :func:`ballbeam_gym.integrator.integrate`).

    Args:
        x1: ball position (m).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        tau_B: external force on the ball along the beam (N).
        c: model coefficients.
        omega: the bound on |x4| of the z1 sector (rad/s).

    Returns:
        Ball acceleration (m/s^2).
    """
    sum_a1, sum_a2 = ts_coefficients(x1, x3, x4, c, omega)
    return sum_a1 + sum_a2 * x3 + c.inv_m_eff * tau_B
