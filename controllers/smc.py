"""Sliding-mode control on the full state, the comparison controller of the paper's case 4."""

from __future__ import annotations

from typing import Any, ClassVar

from ballbeam_gym import _xp as xp
from ballbeam_gym.dynamics import (
    ball_acceleration,
    beam_acceleration_nominal,
    inverse_inertia,
    lever_cos_theta,
)
from ballbeam_gym.params import BallBeamParams
from ballbeam_gym.space import Dimension
from ballbeam_gym.validation import flag, real

from .base import Controller, next_initialised

__all__ = ["SMC"]


class SMC(Controller):
    """Sliding-mode control in the line of Almutairi and Zribi (Nonlinear Dyn. 59, 2010).

    That paper is the most likely identity of the reference [7] that case 4 compares with; the text
    does not give the comparison controller's equations, so this is a design in that line of work.

    Surface on the full state, with e = x1 - y_d and ẏ_d, ÿ_d estimated from the observed
    setpoint (:func:`~ballbeam_gym.controllers.base.reference_derivatives`; 0 for a constant setpoint):

    ``s = x4 + gamma1 (x3 - x3_ref) + gamma2 (x2 - ẏ_d) + gamma3 e`` with ``x3_ref = -ÿ_d / (A g)``,
    the beam angle that gives the ball the setpoint's acceleration (its own derivative, from y_d's
    third derivative, is left out of the equivalent control).

    On s = 0 the ball subsystem, linearised (x2' = -a x3 with a = A g), has the characteristic
    polynomial ``lambda^3 + gamma1 lambda^2 - a gamma2 lambda - a gamma3``; the gains place its
    three roots at ``-p``: ``gamma1 = 3p``, ``gamma2 = -3p^2 / a``, ``gamma3 = -p^3 / a``.

    Reaching law ``s' = -k s - eta sat(s / phi)``, from the design model (7):

    ``u = [-k s - eta sat(s/phi) - gamma1 x4 - gamma2 (x2' - ÿ_d) - gamma3 (x2 - ẏ_d) - f4(x)] / g4(x)``,

    where ``x4' = f4(x) + g4(x) u`` is model (7) (``g4 = B(x1) C cos x3 cos(theta)``) and x2' its
    ball row. Inside the boundary layer the loop on s has the gain ``k + eta/phi``; a mismatch
    Delta of the beam row (the small ball: about 0.6 rad/s^2 at y_d = 0.2 m) leaves
    ``s = Delta / (k + eta/phi)`` and hence ``e = s / |gamma3|``. The defaults (p = 3 rad/s,
    so gamma = (9, -3.89, -3.89); k = 20 1/s, eta = 2 rad/s^2, phi = 0.01 rad/s) make that about
    1.3 mm for the small ball (0.8 mm measured in case 3), inside this project's 3.6 mm settling
    band (2 % of the cases' initial error; the paper defines none), with a loop gain of 220 1/s
    far below the 1 kHz sampling rate. p = 2 rad/s is too slow to catch the ball of case 2 before
    it leaves the beam.

    **Integral action** (``integral=True``, this project's addition; the paper's comparison
    controller has none). Under the rig's position noise the surface s, built from the noisy rate
    estimates, jitters by about 1.9 rad/s RMS (this surface as tuned by the protocol, study
    ``smc-v2``, on ``validation``'s noisy episodes),
    far beyond any boundary layer phi of the search space: ``sat(s/phi)`` becomes a dithered sign
    whose mean gain is about ``eta / sigma_s`` instead of ``eta / phi``, so the loop gain on s
    falls from ``k + eta/phi`` to a few 1/s and the mismatch Delta above leaves an offset
    ``Delta / (k + eta/sigma_s) / |gamma3|`` — 5.4 mm (median) for that design against
    0.14 mm with the noise off, whatever phi from 0.0015 to 1 rad/s (``scripts/noise_losses.py``,
    docs/benchmark.md). The integral surface adds ``z = ∫ e dt``, which removes a constant offset
    whatever the loop gain:

    ``s = x4 + gamma1 (x3 - x3_ref) + gamma2 (x2 - ẏ_d) + gamma3 e + gamma0 z``, whose sliding
    dynamics ``lambda^4 + gamma1 lambda^3 - a gamma2 lambda^2 - a gamma3 lambda - a gamma0`` has
    its four roots at ``-p``: ``gamma1 = 4p``, ``gamma2 = -6p^2/a``, ``gamma3 = -4p^3/a``,
    ``gamma0 = -p^4/a``; the equivalent control gains ``- gamma0 e``. Anti-windup: z is clamped
    to ``|gamma0 z| <= |gamma3| integral_band`` (it cancels an offset up to ``integral_band``) and
    its term leaves the equivalent control while clamped, so a ball far from y_d (a start, a
    pulse) does not wind it up.

    Args:
        params: the parameters the controller designs with (default: Table I).
        dt: control period (s).
        pole: the sliding dynamics' triple pole p (rad/s), > 0 (a quadruple one with
            ``integral``).
        k: linear reaching gain (1/s), > 0.
        eta: switching gain (rad/s^2), > 0.
        phi: boundary layer of the saturation (rad/s), > 0.
        integral: the integral surface (a bool; default False, the design above it).
        integral_band: with ``integral``, the largest offset the integral cancels (m), > 0.

    Search space (``search_space``, for ``scripts/tune.py``): the sliding poles p in [1.5, 8]
    rad/s, the reaching gains k in [2, 100] 1/s and eta in [0.1, 20] rad/s^2, the boundary layer
    phi in [0.001, 0.1] rad/s (the last three on log scales).

    Example:
        >>> from controllers import SMC
        >>> u, state = SMC(dt=0.001).predict([0.38, 0.0, 0.0, 0.0, 0.2])
    """

    #: ``z`` is the tracking error's integral (m s), 0 without ``integral``.
    state_fields: ClassVar[tuple[str, ...]] = ("initialised", "s", "yd_prev", "yd_rate", "z")
    search_space: ClassVar[tuple[Dimension, ...]] = (
        Dimension("pole", 1.5, 8.0),
        Dimension("k", 2.0, 100.0, log=True),
        Dimension("eta", 0.1, 20.0, log=True),
        Dimension("phi", 0.001, 0.1, log=True),
    )

    def __init__(
        self,
        params: BallBeamParams | None = None,
        dt: float = 0.001,
        pole: float = 3.0,
        k: float = 20.0,
        eta: float = 2.0,
        phi: float = 0.01,
        integral: bool = False,
        integral_band: float = 0.02,
    ) -> None:
        super().__init__(params, dt)
        self.pole = real(pole, "SMC pole", low=0.0, low_open=True, unit="rad/s")
        self.k = real(k, "SMC k", low=0.0, low_open=True, unit="1/s")
        self.eta = real(eta, "SMC eta", low=0.0, low_open=True, unit="rad/s^2")
        self.phi = real(phi, "SMC phi", low=0.0, low_open=True, unit="rad/s")
        self.integral = flag(integral, "SMC integral")
        self.integral_band = real(
            integral_band, "SMC integral_band", low=0.0, low_open=True, unit="m"
        )
        a = self.c.A * self.c.g
        p = self.pole
        if self.integral:
            self.gamma = (4.0 * p, -6.0 * p * p / a, -4.0 * p**3 / a)
            #: The integral's gain gamma0 (1/s^3) and z's clamp (m s).
            self.gamma0 = -(p**4) / a
            self.z_max = self.integral_band * abs(self.gamma[2] / self.gamma0)
        else:
            self.gamma = (3.0 * p, -3.0 * p * p / a, -(p**3) / a)
            self.gamma0 = 0.0
            self.z_max = 0.0

    def _law(
        self, x1: Any, x2: Any, x3: Any, x4: Any, y_d: Any, yd_dot: Any, yd_ddot: Any,
        initialised: Any, s_prev: Any, yd_prev: Any, yd_rate: Any, z: Any,
    ) -> tuple[Any, ...]:  # fmt: skip
        """See :meth:`Controller._law`."""
        c = self.c
        g1, g2, g3 = self.gamma
        e = x1 - y_d
        z_term = z_rate_term = 0.0  # without the integral, z stays as it is (0)
        if self.integral:
            # z = ∫ e dt from this sample's e (0 on an episode's first), clamped; its rate while
            # it is not clamped enters the equivalent control
            z = xp.where(initialised > 0.5, xp.clip(z + e * self.dt, -self.z_max, self.z_max), 0.0)
            z_term = self.gamma0 * z
            z_rate_term = self.gamma0 * xp.where(abs(z) >= self.z_max, 0.0, e)
        x3_ref = -yd_ddot / (c.A * c.g)  # the angle that accelerates the ball as y_d, as LQR's
        x3c = xp.clip(x3, -self.params.x3_stop, self.params.x3_stop)
        s = x4 + g1 * (x3 - x3_ref) + g2 * (x2 - yd_dot) + g3 * e + z_term
        x2_dot = ball_acceleration(x1, x3c, x4, 0.0, c)
        f4 = beam_acceleration_nominal(x1, x2, x3c, x4, 0.0, c)
        g4 = inverse_inertia(x1, c) * c.C * xp.cos(x3c) * lever_cos_theta(x3c, c)
        v = -self.k * s - self.eta * xp.clip(s / self.phi, -1.0, 1.0)
        u = (v - g1 * x4 - g2 * (x2_dot - yd_ddot) - g3 * (x2 - yd_dot) - z_rate_term - f4) / g4
        return u, next_initialised(initialised), s, y_d, yd_dot, z
