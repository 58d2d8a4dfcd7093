"""The classical controllers' base: a control law written once, run on floats or on arrays.

:class:`Controller` implements the policy contract of :mod:`ballbeam_gym.policy` (Stable-Baselines3's
``predict``, per-episode state in rows, ``episode_start``) for a control law written once as
:meth:`Controller._law` on the elementwise helpers of :mod:`ballbeam_gym._xp`: one observation
runs it on Python floats (a few microseconds), a batch on NumPy arrays. The controller holds only
its design (gains and the parameters it designs with), so one object serves any number of envs.

:func:`reference_derivatives` estimates ẏ_d and ÿ_d from the observed setpoint for the designs that
need them.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

import numpy as np

from ballbeam_gym import _xp as xp
from ballbeam_gym.params import BallBeamParams, Coefficients
from ballbeam_gym.policy import Policy, check_dt, observation_limits

__all__ = [
    "REFERENCE_ACCEL_MAX",
    "REFERENCE_RATE_MAX",
    "Controller",
    "next_initialised",
    "reference_derivatives",
]

#: A setpoint that moves faster than this between two samples (m/s) has jumped (a step of a square
#: wave): its derivative is taken as 0 there. The tracking suite's fastest sine moves at 0.13 m/s.
REFERENCE_RATE_MAX = 1.0
#: Likewise for the reference's second derivative (m/s^2): a ramp's kinks are not accelerations.
#: The tracking suite's sines reach 0.16 m/s^2.
REFERENCE_ACCEL_MAX = 5.0


def reference_derivatives(
    y_d: Any, yd_prev: Any, yd_rate_prev: Any, initialised: Any, dt: float
) -> tuple[Any, Any]:
    """The setpoint's derivatives ẏ_d and ÿ_d, estimated from the observed y_d.

    The observation carries y_d at each sample but not its derivatives, which the paper's designs
    use (x̄2 = -k1 S1 + ẏ_d, (14) and (34)). They are backward differences of the samples, kept
    in the controller's state: ``ẏ_d = (y_d[k] - y_d[k-1]) / dt`` and ``ÿ_d`` the difference of
    those. A difference above :data:`REFERENCE_RATE_MAX` (:data:`REFERENCE_ACCEL_MAX`) is a jump
    of the setpoint, whose derivative is 0 almost everywhere, and counts as 0. ẏ_d is 0 on an
    episode's first sample, ÿ_d on its first two. For a constant setpoint both are exactly 0, so
    the paper's cases are unchanged.

    Args:
        y_d: the setpoint now (m).
        yd_prev: the setpoint at the previous sample (m), from the state.
        yd_rate_prev: the previous sample's ẏ_d estimate (m/s), from the state.
        initialised: the samples seen this episode, capped at 2 (:func:`next_initialised`).
        dt: the control period (s).

    Returns:
        ``(ẏ_d, ÿ_d)``.
    """
    rate = xp.where(initialised > 0.5, (y_d - yd_prev) / dt, 0.0)
    rate = xp.where(abs(rate) > REFERENCE_RATE_MAX, 0.0, rate)
    accel = xp.where(initialised > 1.5, (rate - yd_rate_prev) / dt, 0.0)
    accel = xp.where(abs(accel) > REFERENCE_ACCEL_MAX, 0.0, accel)
    return rate, accel


def next_initialised(initialised: Any) -> Any:
    """The ``initialised`` column after a sample: the samples seen, capped at 2 (0 means fresh)."""
    return xp.minimum(initialised + 1.0, 2.0)


class Controller(Policy):
    """Base class of the classical controllers: a control law on floats or arrays.

    Args:
        params: the plant parameters the controller designs with (default: Table I's nominal
            values). The plant's own parameters live in the env; passing different ones here is
            how model mismatch is studied.
        dt: control period (s), the env's ``dt``.
    """

    def __init__(self, params: BallBeamParams | None = None, dt: float = 0.001) -> None:
        self.params = BallBeamParams() if params is None else params
        if not isinstance(self.params, BallBeamParams):
            raise ValueError(f"params must be a BallBeamParams, got {type(self.params).__name__}")
        self.dt = check_dt(dt)
        self.u_max = self.params.u_max
        self.obs_limits = observation_limits(self.params)
        self.c: Coefficients = self.params.coefficients()

    def _derivatives(self, obs: Any, row: Any) -> tuple[Any, Any]:
        """ẏ_d, ÿ_d: the v1 observation's exact values, else estimated from the samples.

        Args:
            obs: one observation's values (floats) or a batch's columns (arrays), in order.
            row: the state's columns, in order.
        """
        if len(obs) >= 7:
            return obs[5], obs[6]
        f = self.state_fields
        return reference_derivatives(
            obs[4], row[f.index("yd_prev")], row[f.index("yd_rate")], row[0], self.dt
        )

    def _act_one(self, obs: list[float], row: list[float]) -> tuple[float, list[float]]:
        """One observation runs :meth:`_law` on Python floats."""
        out = self._law(*obs[:5], *self._derivatives(obs, row), *row)
        return float(out[0]), [float(v) for v in out[1:]]

    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch runs :meth:`_law` on arrays."""
        n = obs.shape[0]
        columns, state = list(obs.T), list(rows.T)
        out = self._law(*columns[:5], *self._derivatives(columns, state), *state)
        columns = [np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)) for v in out[1:]]
        return np.broadcast_to(np.asarray(out[0], dtype=np.float64), (n,)), np.stack(
            columns, axis=1
        )

    @abstractmethod
    def _law(
        self, x1: Any, x2: Any, x3: Any, x4: Any, y_d: Any, yd_dot: Any, yd_ddot: Any, *state: Any
    ) -> tuple[Any, ...]:
        """One control step on floats or arrays.

        Args:
            x1: ball position (m).
            x2: ball velocity (m/s).
            x3: beam angle (rad).
            x4: beam angular velocity (rad/s).
            y_d: setpoint (m).
            yd_dot: ẏ_d (m/s): exact from a v1 observation, else estimated
                (:func:`reference_derivatives` on the state's ``yd_prev``, ``yd_rate``).
            yd_ddot: ÿ_d (m/s²), likewise.
            *state: the columns of :attr:`state_fields`, ``initialised`` first (0 or 1).

        Returns:
            ``(u, *new_state)``: the voltage before clipping and the new columns.
        """

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dt={self.dt})"
