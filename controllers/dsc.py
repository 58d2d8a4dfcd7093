"""Conventional dynamic surface control, Section III-A of the paper."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from ballbeam_gym import _xp as xp
from ballbeam_gym.params import BallBeamParams
from ballbeam_gym.space import Dimension
from ballbeam_gym.validation import describe, reals

from ._dsc_common import low_pass, voltage_58
from .base import Controller, next_initialised

__all__ = ["DSC", "InfeasibleArcsineError"]


class InfeasibleArcsineError(ValueError):
    """Raised by ``DSC(on_infeasible="raise")`` when |f(t)| > 1 in (19) (Remark 1)."""


class DSC(Controller):
    """The conventional DSC of (11)-(19), completed as (50)-(58) without the adaptive terms.

    Per sample, with y_d read from the observation and ẏ_d estimated from its samples
    (:func:`~ballbeam_gym.controllers.base.reference_derivatives`; 0 for a constant setpoint):

    * ``S1 = x1 - y_d``, ``x̄2 = -k1 S1 + ẏ_d`` (11), (14); filter (15) gives x_2d, x_2d';
    * ``S2 = x2 - x_2d``, ``f = (A x1 x4^2 - x_2d' + k2 S2) / (A g)``, ``x̄3 = asin(f)`` (16), (19);
      filter gives x_3d, x_3d';
    * ``S3 = x3 - x_3d``, ``x̄4 = -k3 S3 + x_3d'`` (46), (50) without rho_3; filter gives x_4d, x_4d';
    * ``S4 = x4 - x_4d``, u from (58) with ``-k4 S4``.

    (19) exists only for |f| <= 1 (Remark 1). f and the flag ``f_infeasible`` (1 where |f| > 1)
    are columns of the returned state at every step. By default f is clipped to [-1, 1] there;
    ``on_infeasible="raise"`` raises :class:`InfeasibleArcsineError` instead.

    Args:
        params: the parameters the controller designs with (default: Table I).
        dt: control period (s).
        k: the gains ``(k1, k2, k3, k4)``, each > 0; the paper's ``(0.5, 1, 30, 30)``.
        tau: the filter time constants ``(tau2, tau3, tau4)`` (s), each > 0; the paper's 0.1 each.
        on_infeasible: ``"clip"`` or ``"raise"``.

    Search space (``search_space``, for ``scripts/tune.py``): the gains k1 in [0.1, 5], k2 in
    [0.2, 10], k3 and k4 in [3, 100], each on a log scale around the paper's (0.5, 1, 30, 30);
    the filters keep the paper's tau = 0.1 s.

    Example:
        >>> from controllers import DSC
        >>> u, state = DSC(dt=0.001).predict([0.38, 0.0, 0.0, 0.0, 0.2])
    """

    state_fields: ClassVar[tuple[str, ...]] = (
        "initialised", "x2d", "x3d", "x4d", "f", "f_infeasible", "yd_prev", "yd_rate",
    )  # fmt: skip
    search_space: ClassVar[tuple[Dimension, ...]] = (
        Dimension("k1", 0.1, 5.0, log=True, argument="k", index=0),
        Dimension("k2", 0.2, 10.0, log=True, argument="k", index=1),
        Dimension("k3", 3.0, 100.0, log=True, argument="k", index=2),
        Dimension("k4", 3.0, 100.0, log=True, argument="k", index=3),
    )

    def __init__(
        self,
        params: BallBeamParams | None = None,
        dt: float = 0.001,
        k: tuple[float, float, float, float] = (0.5, 1.0, 30.0, 30.0),
        tau: tuple[float, float, float] = (0.1, 0.1, 0.1),
        on_infeasible: str = "clip",
    ) -> None:
        super().__init__(params, dt)
        self.k = reals(k, "DSC k", size=4, low=0.0, low_open=True)
        self.tau = reals(tau, "DSC tau", size=3, low=0.0, low_open=True, unit="s")
        if on_infeasible not in ("clip", "raise"):
            raise ValueError(
                f"on_infeasible must be 'clip' or 'raise', got {describe(on_infeasible)}"
            )
        self.on_infeasible = on_infeasible
        self._decay = tuple(math.exp(-self.dt / t) for t in self.tau)

    def _law(
        self, x1: Any, x2: Any, x3: Any, x4: Any, y_d: Any, yd_dot: Any, yd_ddot: Any,
        initialised: Any, x2d: Any, x3d: Any, x4d: Any, f_prev: Any, infeasible_prev: Any,
        yd_prev: Any, yd_rate: Any,
    ) -> tuple[Any, ...]:  # fmt: skip
        """See :meth:`Controller._law`."""
        c = self.c
        k1, k2, k3, k4 = self.k
        (tau2, tau3, tau4), (e2, e3, e4) = self.tau, self._decay
        s1 = x1 - y_d
        x2d, x2d_dot, x2d_next = low_pass(-k1 * s1 + yd_dot, x2d, initialised, tau2, e2)
        s2 = x2 - x2d
        f = (c.A * x1 * x4 * x4 - x2d_dot + k2 * s2) / (c.A * c.g)
        infeasible = abs(f) > 1.0
        if self.on_infeasible == "raise" and bool(np.any(infeasible)):
            raise InfeasibleArcsineError(
                f"|f(t)| > 1 in (19): f = {f!r}; the conventional DSC is not computable here"
            )
        x3_bar = xp.asin(xp.clip(f, -1.0, 1.0))
        x3d, x3d_dot, x3d_next = low_pass(x3_bar, x3d, initialised, tau3, e3)
        s3 = x3 - x3d
        x4d, x4d_dot, x4d_next = low_pass(-k3 * s3 + x3d_dot, x4d, initialised, tau4, e4)
        s4 = x4 - x4d
        u = voltage_58(x1, x2, x3, x4, x4d_dot, -k4 * s4, c)
        flag = xp.where(infeasible, 1.0, 0.0)
        return u, next_initialised(initialised), x2d_next, x3d_next, x4d_next, f, flag, y_d, yd_dot
