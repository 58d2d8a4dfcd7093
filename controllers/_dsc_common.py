"""Pieces shared by the dynamic surface controllers (DSC and TSFADSC): the filters and the voltage.

Both run the recursion of Sections III-A and IV: error surfaces S_1..S_4, virtual controls
x̄_2, x̄_3, x̄_4 smoothed by the first-order filters (15), (37), (45), (53), and the voltage (58).
"""

from __future__ import annotations

from typing import Any

from ballbeam_gym import _xp as xp
from ballbeam_gym.dynamics import inverse_inertia
from ballbeam_gym.params import Coefficients

__all__ = ["low_pass", "voltage_58"]

#: Lower bound on cos(l x3 / d) in the denominator of (58) (Remark 4). The beam's stops keep
#: cos(l x3 / d) >= cos(0.95) = 0.58; only an observation past the stops (sensor noise) reaches
#: the bound, which keeps the voltage finite there.
COS_LX3D_MIN = 0.1


def low_pass(
    x_bar: Any, x_d: Any, initialised: Any, tau: float, decay: float
) -> tuple[Any, Any, Any]:
    """The first-order filter ``tau x_d' + x_d = x_bar`` of (15)/(37)/(45)/(53), one period.

    Args:
        x_bar: the virtual control x̄_i at this sample.
        x_d: the filter state x_id carried from the previous sample.
        initialised: 0 on an episode's first sample, where ``x_id(0) = x̄_i(0)``; 1 afterwards.
        tau: time constant (s).
        decay: ``exp(-dt / tau)``, the filter's exact zero-order-hold discretisation.

    Returns:
        ``(x_id, x_id', x_id at the next sample)``.
    """
    x_d = xp.where(initialised > 0.5, x_d, x_bar)
    return x_d, (x_bar - x_d) / tau, x_bar + (x_d - x_bar) * decay


def voltage_58(x1: Any, x2: Any, x3: Any, x4: Any, x4d_dot: Any, v: Any, c: Coefficients) -> Any:
    """The voltage of (58), the last step of the recursion, on the simplified model (8).

    ``u = [B cos x3 (D x4 cos(l x3/d) + E + F x1) + B G x1 x2 x4 + x_4d' + v]
    / (B C cos x3 cos(l x3/d))`` with ``v = -k4 S4 - rho_4 sw(S4)`` (TSFADSC) or ``-k4 S4`` (DSC).
    cos(l x3/d) is kept >= :data:`COS_LX3D_MIN` (Remark 4's singularity).

    Args:
        x1: ball position (m).
        x2: ball velocity (m/s).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        x4d_dot: derivative of the filtered x4 command (rad/s^2).
        v: the stabilising term (rad/s^2).
        c: the design model's coefficients.

    Returns:
        Voltage (V), before saturation.
    """
    b = inverse_inertia(x1, c)
    cos_x3 = xp.cos(x3)
    cos_lx3d = xp.maximum(xp.cos(c.l_over_d * x3), COS_LX3D_MIN)
    drift = b * cos_x3 * (c.D * x4 * cos_lx3d + c.E + c.F * x1) + b * c.G * x1 * x2 * x4
    return (drift + x4d_dot + v) / (b * c.C * cos_x3 * cos_lx3d)
