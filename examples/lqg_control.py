r"""An LQG designed in python-control on the public model: LQR gain, Kalman filter, offset-free.

The design a control researcher would write on this plant (docs/model-api.md walks through it):

1. the discrete linearisation of model (7) at the setpoint ``x1 = 0.2`` m, zero-order hold at the
   control period (:meth:`ballbeam_gym.model.BallBeamModel.linearise_discrete`);
2. the LQR gain of ``control.dlqr`` with Bryson's weights (those of the built-in ``lqr``);
3. a stationary Kalman filter from ``control.dlqe`` on the positions the rig measures, the ball's
   x1 (ADC) and the beam's x3 (encoder); the model is augmented with a constant input disturbance
   d (a random walk in the filter), so that a ball the design does not know (case 3) leaves no
   steady-state offset: the filter's d̂ absorbs the wrong equilibrium voltage.

``u = u_eq(y_d) - K (x̂ - x_s(y_d)) - d̂``, saturated at the supply, with ``x_s = [y_d, 0, 0, 0]``
and ``u_eq`` the model's equilibrium voltage. Rank it against the built-ins::

    PYTHONPATH=. python scripts/compare.py --suite paper --policy lqg=examples.lqg_control:LQG \\
        mpc=examples.mpc_do_mpc:DoMPC lqr tsfadsc --out results/mine

Needs the ``control`` extra: ``pip install "ballbeam-tsfadsc[control]"``.
"""

from __future__ import annotations

from typing import ClassVar

import control as ct
import numpy as np
from ballbeam_gym.controllers.base import Policy, check_dt

from ballbeam_gym.model import BallBeamModel
from ballbeam_gym.params import BallBeamParams

__all__ = ["LQG"]

#: The state's and the disturbance's estimate, in deviation from the linearisation's equilibrium.
_ESTIMATE = ("dx1_hat", "dx2_hat", "dx3_hat", "dx4_hat", "d_hat")


class LQG(Policy):
    """Discrete LQG with an input-disturbance estimate, designed on the public model (7).

    The filter estimates ``[x - x_eq, d]`` of ``dx+ = A dx + B (u - u_eq + d) + B w_u + B_tau w_tau``,
    ``d+ = d + w_d``, from ``y = [x1, x3]``. The measurement noise is the rig's: 0.5 mm rms on the
    ball's position (its ADC's noise; the 12-bit quantisation over 0.4 m adds 0.03 mm) and, on the
    beam's angle, one encoder count seen through gear and lever, ``(d/l) 2 pi / (2000 n)`` =
    7.5e-5 rad, as a uniform error (``/ sqrt(12)``: 2.2e-5 rad rms). The process noise on the ball
    (``w_tau``, a force) lets the filter follow the ball where the linear model is wrong (far from
    the setpoint, under a force pulse); without it the filter trusted the model's ball row and case
    1 settled in 6.2 s instead of 2.3 s. The filter is the current-estimator form of the stationary
    Kalman filter (the measurement of this step corrects the prediction before the voltage is
    computed); a fresh row starts from its first observation, velocities included, and d̂ = 0.

    Args:
        dt: the env's control period (s): the controller runs and is designed at it.
        params: the parameters it designs with (default: Table I).
        q: the diagonal of the LQR's Q for ``[x1, x2, x3, x4]`` (Bryson: 0.1 m, 0.2 m/s, 0.05 rad,
            1 rad/s).
        r: the LQR's weight of the voltage (Bryson: 4 V).
        voltage_noise_v: standard deviation of the process noise on the voltage (V), per step.
        force_noise_n: standard deviation of the process noise on the ball (N), per step.
        disturbance_rate_v: standard deviation of the input disturbance's random walk (V), per
            step.
        position_noise_m: standard deviation of the measured x1 (m).
        angle_noise_rad: standard deviation of the measured x3 (rad).
        design_target: the setpoint of the linearisation (m).

    Raises:
        ValueError: for a bad dt.
    """

    state_fields: ClassVar[tuple[str, ...]] = ("initialised", "u_prev", *_ESTIMATE)

    def __init__(
        self,
        dt: float = 0.001,
        params: BallBeamParams | None = None,
        q: tuple[float, float, float, float] = (100.0, 25.0, 400.0, 1.0),
        r: float = 1.0 / 16.0,
        voltage_noise_v: float = 0.5,
        force_noise_n: float = 0.01,
        disturbance_rate_v: float = 0.01,
        position_noise_m: float = 5e-4,
        angle_noise_rad: float = 2.2e-5,
        design_target: float = 0.2,
    ) -> None:
        self.dt = check_dt(dt)
        self.model = BallBeamModel("nominal", params)
        self.u_max = self.model.constraints.u_max
        lin = self.model.linearise_discrete(design_target, self.dt)
        self.x_eq, self.u_eq = lin.x_eq, lin.u_eq
        k, _, _ = ct.dlqr(lin.A, lin.B, np.diag(q), np.array([[r]]))
        #: The LQR gain on ``x - x_s``.
        self.K = np.asarray(k).ravel()
        # The filter's model: [dx, d] with d entering where the voltage does.
        a = np.block([[lin.A, lin.B], [np.zeros((1, 4)), np.ones((1, 1))]])
        b_filter = np.vstack([lin.B, [[0.0]]])
        #: The measured components, x1 and x3.
        self.C = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]])
        g = np.block([[lin.B, lin.B_tau, np.zeros((4, 1))], [np.zeros((1, 2)), np.ones((1, 1))]])
        qn = np.diag([voltage_noise_v**2, force_noise_n**2, disturbance_rate_v**2])
        rn = np.diag([position_noise_m**2, angle_noise_rad**2])
        _, p, _ = ct.dlqe(a, g, self.C, qn, rn)
        #: The current estimator's gain ``M = P C^T (C P C^T + R)^-1`` (P the prior covariance).
        self.M = p @ self.C.T @ np.linalg.inv(self.C @ p @ self.C.T + rn)
        # One step of the filter, x̂ <- (I - M C)(A x̂ + B du) + M y, as three products.
        correct = np.eye(5) - self.M @ self.C
        self._from_estimate = correct @ a
        self._from_voltage = (correct @ b_filter).ravel()

    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step of every row: predict, correct with ``[x1, x3]``, LQR on the estimate."""
        y = obs[:, [0, 2]] - self.x_eq[[0, 2]]
        du = rows[:, 1] - self.u_eq
        corrected = (
            rows[:, 2:] @ self._from_estimate.T + du[:, None] * self._from_voltage + y @ self.M.T
        )
        start = np.hstack([obs[:, :4] - self.x_eq, np.zeros((len(obs), 1))])
        estimate = np.where(rows[:, :1] < 0.5, start, corrected)
        y_d = obs[:, 4]
        error = estimate[:, :4] + self.x_eq
        error[:, 0] -= y_d
        u_eq = self.model.equilibrium_voltage(y_d)
        u = np.clip(u_eq - error @ self.K - estimate[:, 4], -self.u_max, self.u_max)
        return u, np.hstack([np.ones((len(obs), 1)), u[:, None], estimate])

    def _act_one(self, obs: list[float], row: list[float]) -> tuple[float, list[float]]:
        """:meth:`_act` for one observation, on 1-D arrays (a third of the batch path's time)."""
        x1, x2, x3, x4, y_d = obs[:5]  # BallBeam-v1 appends the reference's rates
        x_eq = self.x_eq
        if row[0] < 0.5:
            estimate = np.array([x1 - x_eq[0], x2, x3, x4, 0.0])
        else:
            y = np.array([x1 - x_eq[0], x3])
            estimate = (
                self._from_estimate @ np.array(row[2:])
                + (row[1] - self.u_eq) * self._from_voltage
                + self.M @ y
            )
        error = estimate[:4] + x_eq
        error[0] -= y_d
        u = self.model.equilibrium_voltage(y_d) - float(self.K @ error) - float(estimate[4])
        u = min(max(u, -self.u_max), self.u_max)
        return u, [1.0, u, *estimate.tolist()]

    def __repr__(self) -> str:
        return f"LQG(dt={self.dt})"
