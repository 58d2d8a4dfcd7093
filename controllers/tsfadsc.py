"""T-S fuzzy model-based adaptive dynamic surface control (TSFADSC), Section IV of the paper."""

from __future__ import annotations

import math
from typing import Any, ClassVar

from ballbeam_gym import _xp as xp
from ballbeam_gym.fuzzy import OMEGA, ts_coefficients
from ballbeam_gym.params import BallBeamParams
from ballbeam_gym.space import Dimension
from ballbeam_gym.validation import describe, real, reals

from ._dsc_common import low_pass, voltage_58
from .base import Controller, next_initialised

__all__ = ["TSFADSC"]

SWITCHING = ("saturation", "sign")
#: The adaptive laws: the paper's, and three standard robust modifications (Ioannou and Sun,
#: "Robust Adaptive Control", 1996, ch. 8).
ADAPTATION = ("paper", "sigma", "dead_zone", "projection")


class TSFADSC(Controller):
    """The TSFADSC of (30)-(59).

    Per sample, with y_d read from the observation, ẏ_d estimated from its samples
    (:func:`~ballbeam_gym.controllers.base.reference_derivatives`; 0 for a constant setpoint) and ``sw`` the
    switching function:

    * ``S1 = x1 - y_d``, ``x̄2 = -k1 S1 + ẏ_d - rho_1 sw(S1)`` (30), (34); filter (37);
    * ``S2 = x2 - x_2d``, ``x̄3 = [-k2 S2 - sum h_i a_1i + x_2d' - rho_2 sw(S2)] / sum h_i a_2i``
      (38), (42) with the T-S model of :mod:`ballbeam_gym.fuzzy`; x̄3 is limited to
      ``+-x3_command_limit``; filter (45);
    * ``S3 = x3 - x_3d``, ``x̄4 = -k3 S3 + x_3d' - rho_3 sw(S3)`` (46), (50); filter (53);
    * ``S4 = x4 - x_4d``, u from (58) with ``-k4 S4 - rho_4 sw(S4)``;
    * the adaptive laws ``rho_i' = beta_i |S_i|`` (35), (43), (51), (59), integrated at dt.

    Departures from the paper's literal law (defaults; see the README for the measurements):

    * ``switching="saturation"``: ``sw(S_i) = sat(S_i / phi_i)`` with the boundary layers
      ``boundary_layer = (phi_1..phi_4)`` = (0.05 m, 0.05 m/s, 0.05 rad, 0.5 rad/s).
      ``switching="sign"`` is the paper's ``sign(S_i)``, which loses the ball in every case
      (case 1: off the beam at 14.6 s). phi_1 = 0.05 m settles case 1 in 2.07 s; 0.02 m takes
      3.10 s and loses case 2, (0.1, 0.1, 0.1, 1) takes 3.41 s and leaves 1.86 mm in case 3,
      0.01 everywhere fails like the sign law (``python scripts/departures.py``).
    * ``x3_command_limit``: x̄3 is clipped to the beam's stops (``"stops"``: the design
      parameters' ``x3_stop``), so the filtered beam-angle command is always one the beam can
      follow. ``None`` removes the limit (the paper has none). With the saturation it changes
      nothing in cases 1-4; the literal sign law asks for angles beyond the stops within 2 s.

    Args:
        params: the parameters the controller designs with (default: Table I).
        dt: control period (s).
        omega: the T-S sector bound on |x4| (rad/s); the paper's 0.6.
        k: ``(k1, k2, k3, k4)``; the paper's ``(0.5, 1, 30, 30)``.
        tau: ``(tau2, tau3, tau4)`` (s); the paper's 0.1 each.
        beta: adaptation gains ``(beta_1..beta_4)``; the paper's 0.5 each.
        rho0: initial estimates ``rho_i(0)``; the paper's 0.
        switching: ``"saturation"`` or ``"sign"``.
        boundary_layer: ``(phi_1..phi_4)`` of the saturation (m, m/s, rad, rad/s).
        x3_command_limit: bound on x̄3 (rad) in ``(0, x3_stop]``, ``"stops"`` or ``None``.
        adaptation: one of :data:`ADAPTATION` (default ``"paper"``).
        sigma: the leakage rate of ``adaptation="sigma"`` (1/s).
        dead_zone: the dead zones of ``adaptation="dead_zone"`` (units of S_1..S_4), default the
            boundary layers.
        rho_max: the bounds of ``adaptation="projection"``.

    Adaptation (``adaptation``): the paper's laws ``rho_i' = beta_i |S_i|`` only ever grow (in
    case 3 rho_4 goes 0.067 -> 0.123 -> 0.233 at 5, 10 and 20 s while x4 is about 0), so three
    standard robust modifications are offered; the default stays the paper's:

    * ``"sigma"``: sigma-modification, ``rho_i' = beta_i |S_i| - sigma rho_i`` (leakage at
      ``sigma`` 1/s, default 0.1): the estimates decay when the surfaces are small;
    * ``"dead_zone"``: ``rho_i' = beta_i |S_i|`` only where ``|S_i| > dead_zone_i``, else 0 (default:
      the boundary layers, inside which the saturation is linear anyway);
    * ``"projection"``: ``rho_i`` held in ``[0, rho_max_i]`` (default (0.25, 0.15, 0.025, 0.5),
      about twice the largest values of cases 1-4: 0.12, 0.074, 0.0105, 0.237).

    Search space (``search_space``, for ``scripts/tune.py``): the gains k1-k4 as DSC's
    (k1 in [0.1, 5], k2 in [0.2, 10], k3, k4 in [3, 100]), the boundary layers phi1-phi3 in
    [0.005, 0.2] (m, m/s, rad) and phi4 in [0.05, 2] rad/s, the adaptation gains beta1-beta4 in
    [0.01, 5]; all on log scales around the defaults above.

    Example:
        >>> from controllers import TSFADSC
        >>> u, state = TSFADSC(dt=0.001).predict([0.38, 0.0, 0.0, 0.0, 0.2])
    """

    state_fields: ClassVar[tuple[str, ...]] = (
        "initialised", "x2d", "x3d", "x4d", "rho1", "rho2", "rho3", "rho4", "yd_prev", "yd_rate",
    )  # fmt: skip
    search_space: ClassVar[tuple[Dimension, ...]] = (
        Dimension("k1", 0.1, 5.0, log=True, argument="k", index=0),
        Dimension("k2", 0.2, 10.0, log=True, argument="k", index=1),
        Dimension("k3", 3.0, 100.0, log=True, argument="k", index=2),
        Dimension("k4", 3.0, 100.0, log=True, argument="k", index=3),
        Dimension("phi1", 0.005, 0.2, log=True, argument="boundary_layer", index=0),
        Dimension("phi2", 0.005, 0.2, log=True, argument="boundary_layer", index=1),
        Dimension("phi3", 0.005, 0.2, log=True, argument="boundary_layer", index=2),
        Dimension("phi4", 0.05, 2.0, log=True, argument="boundary_layer", index=3),
        Dimension("beta1", 0.01, 5.0, log=True, argument="beta", index=0),
        Dimension("beta2", 0.01, 5.0, log=True, argument="beta", index=1),
        Dimension("beta3", 0.01, 5.0, log=True, argument="beta", index=2),
        Dimension("beta4", 0.01, 5.0, log=True, argument="beta", index=3),
    )

    def __init__(
        self,
        params: BallBeamParams | None = None,
        dt: float = 0.001,
        omega: float = OMEGA,
        k: tuple[float, float, float, float] = (0.5, 1.0, 30.0, 30.0),
        tau: tuple[float, float, float] = (0.1, 0.1, 0.1),
        beta: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5),
        rho0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        switching: str = "saturation",
        boundary_layer: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 0.5),
        x3_command_limit: float | str | None = "stops",
        adaptation: str = "paper",
        sigma: float = 0.1,
        dead_zone: tuple[float, float, float, float] | None = None,
        rho_max: tuple[float, float, float, float] = (0.25, 0.15, 0.025, 0.5),
    ) -> None:
        super().__init__(params, dt)
        self.omega = real(omega, "TSFADSC omega", low=0.0, low_open=True, unit="rad/s")
        self.k = reals(k, "TSFADSC k", size=4, low=0.0, low_open=True)
        self.tau = reals(tau, "TSFADSC tau", size=3, low=0.0, low_open=True, unit="s")
        self.beta = reals(beta, "TSFADSC beta", size=4, low=0.0)
        self.rho0 = reals(rho0, "TSFADSC rho0", size=4, low=0.0)
        if switching not in SWITCHING:
            raise ValueError(
                f"unknown switching {describe(switching)}; valid values are {list(SWITCHING)}"
            )
        self.switching = switching
        self.boundary_layer = reals(
            boundary_layer, "TSFADSC boundary_layer", size=4, low=0.0, low_open=True
        )
        stop = self.params.x3_stop
        if isinstance(x3_command_limit, str) and x3_command_limit == "stops":
            x3_command_limit = stop
        if x3_command_limit is not None:
            x3_command_limit = real(
                x3_command_limit, "TSFADSC x3_command_limit", low=0.0, low_open=True, high=stop, unit="rad",
                why=f"x3_stop = {stop} rad at most; or 'stops', or None",
            )  # fmt: skip
        self.x3_command_limit = x3_command_limit
        if adaptation not in ADAPTATION:
            raise ValueError(
                f"unknown adaptation {describe(adaptation)}; valid values are {list(ADAPTATION)}"
            )
        self.adaptation = adaptation
        self.sigma = real(sigma, "TSFADSC sigma", low=0.0, low_open=True, unit="1/s")
        self.dead_zone = reals(
            self.boundary_layer if dead_zone is None else dead_zone, "TSFADSC dead_zone", size=4,
            low=0.0,
        )  # fmt: skip
        self.rho_max = reals(rho_max, "TSFADSC rho_max", size=4, low=0.0, low_open=True)
        self._decay = tuple(math.exp(-self.dt / t) for t in self.tau)

    def initial_state(self, n_envs: int = 1) -> Any:
        """See :meth:`Controller.initial_state`; the rho columns start at ``rho0``."""
        state = super().initial_state(n_envs)
        state[:, 4:8] = self.rho0
        return state

    def _sw(self, s: Any, i: int) -> Any:
        if self.switching == "sign":
            return xp.sign(s)
        return xp.clip(s / self.boundary_layer[i], -1.0, 1.0)

    def _law(
        self, x1: Any, x2: Any, x3: Any, x4: Any, y_d: Any, yd_dot: Any, yd_ddot: Any,
        initialised: Any, x2d: Any, x3d: Any, x4d: Any,
        rho1: Any, rho2: Any, rho3: Any, rho4: Any, yd_prev: Any, yd_rate: Any,
    ) -> tuple[Any, ...]:  # fmt: skip
        """See :meth:`Controller._law`."""
        c = self.c
        k1, k2, k3, k4 = self.k
        (tau2, tau3, tau4), (e2, e3, e4) = self.tau, self._decay
        b1, b2, b3, b4 = self.beta
        s1 = x1 - y_d
        x2d, x2d_dot, x2d_next = low_pass(
            -k1 * s1 + yd_dot - rho1 * self._sw(s1, 0), x2d, initialised, tau2, e2
        )
        s2 = x2 - x2d
        sum_a1, sum_a2 = ts_coefficients(x1, x3, x4, c, self.omega)
        x3_bar = (-k2 * s2 - sum_a1 + x2d_dot - rho2 * self._sw(s2, 1)) / sum_a2
        if self.x3_command_limit is not None:
            x3_bar = xp.clip(x3_bar, -self.x3_command_limit, self.x3_command_limit)
        x3d, x3d_dot, x3d_next = low_pass(x3_bar, x3d, initialised, tau3, e3)
        s3 = x3 - x3d
        x4_bar = -k3 * s3 + x3d_dot - rho3 * self._sw(s3, 2)
        x4d, x4d_dot, x4d_next = low_pass(x4_bar, x4d, initialised, tau4, e4)
        s4 = x4 - x4d
        u = voltage_58(x1, x2, x3, x4, x4d_dot, -k4 * s4 - rho4 * self._sw(s4, 3), c)
        rho = tuple(
            self._adapt(r, beta, s, i)
            for i, (r, beta, s) in enumerate(
                ((rho1, b1, s1), (rho2, b2, s2), (rho3, b3, s3), (rho4, b4, s4))
            )
        )
        return (
            u, next_initialised(initialised), x2d_next, x3d_next, x4d_next, *rho, y_d, yd_dot,
        )  # fmt: skip

    def _adapt(self, rho: Any, beta: float, s: Any, i: int) -> Any:
        """One sample of the adaptive law of rho_i, (35), (43), (51), (59) or a modification."""
        dt, growth = self.dt, beta * abs(s)
        if self.adaptation == "sigma":
            return rho + dt * (growth - self.sigma * rho)
        if self.adaptation == "dead_zone":
            return rho + dt * xp.where(abs(s) > self.dead_zone[i], growth, 0.0)
        if self.adaptation == "projection":
            return xp.clip(rho + dt * growth, 0.0, self.rho_max[i])
        return rho + dt * growth
