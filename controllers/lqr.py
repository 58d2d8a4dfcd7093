"""LQR on the Jacobian linearisation of the nominal model (7), the linear baseline."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import cont2discrete

from ballbeam_gym.dynamics import equilibrium_voltage
from ballbeam_gym.integrator import NOMINAL, state_derivative
from ballbeam_gym.params import BallBeamParams, Coefficients
from ballbeam_gym.space import Dimension
from ballbeam_gym.validation import real, reals

from .base import Controller, next_initialised

__all__ = ["LQR", "linearise"]


def linearise(
    c: Coefficients, x1_eq: float, model: int = NOMINAL, step: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians ``(A, B)`` of a model at the equilibrium ``x = [x1_eq, 0, 0, 0]``, u = u_eq.

    Central differences of :func:`ballbeam_gym.integrator.state_derivative`; the truncation
    error is about ``step^2`` times the third derivatives, far below 1e-8 here.

    Args:
        c: model coefficients.
        x1_eq: the ball's equilibrium position (m).
        model: the model's code (default (7)).
        step: difference step, in state units and volts.

    Returns:
        ``A`` of shape (4, 4) and ``B`` of shape (4, 1).
    """
    x1_eq = real(x1_eq, "linearise x1_eq", unit="m")
    step = real(step, "linearise step", low=0.0, low_open=True)
    x_eq = np.array([x1_eq, 0.0, 0.0, 0.0])
    u_eq = float(equilibrium_voltage(x1_eq, 0.0, c))

    def f(x: np.ndarray, u: float) -> np.ndarray:
        return np.array(state_derivative(model, *x.tolist(), u, 0.0, c))

    a = np.empty((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = step
        a[:, j] = (f(x_eq + dx, u_eq) - f(x_eq - dx, u_eq)) / (2.0 * step)
    b = ((f(x_eq, u_eq + step) - f(x_eq, u_eq - step)) / (2.0 * step)).reshape(4, 1)
    return a, b


class LQR(Controller):
    """Discrete LQR at the control period on the linearisation of (7), plus the equilibrium voltage.

    ``u = u_eq(y_d) - K [x1 - y_d, x2 - ẏ_d, x3 - x3_ref, x4]`` with ``u_eq(y_d) = (E + F y_d) / C``,
    ``x3_ref = -ÿ_d / (A g)`` (the beam angle that gives the ball the setpoint's acceleration;
    ẏ_d, ÿ_d estimated from the observed setpoint by :func:`~ballbeam_gym.controllers.base.reference_derivatives`,
    both 0 for a constant one) and K the
    discrete-time LQR gain (zero-order hold at dt, :func:`scipy.linalg.solve_discrete_are`) for
    the Jacobians of (7) at ``x = [design_target, 0, 0, 0]``. No integral action: with another
    ball than the design's, the equilibrium voltage is wrong and the ball settles off the setpoint
    (that is what a user picking LQR first would see).

    Q and R follow Bryson's rule, ``Q = diag(1 / x_max^2)``, ``R = 1 / u_max^2``, with the
    acceptable excursions ``x_max = (0.1 m, 0.2 m/s, 0.05 rad, 1 rad/s)`` and ``u_max = 4 V``.

    Args:
        params: the parameters the controller designs with (default: Table I).
        dt: control period (s).
        q: the diagonal of Q, each >= 0.
        r: R, > 0.
        design_target: the setpoint of the linearisation (m), in ``(0, l)``.

    Search space (``search_space``, for ``scripts/tune.py``): each diagonal entry of Q and R
    within two decades either side of Bryson's values (q1 in [1, 1e4], q2 in [0.25, 2500], q3 in
    [4, 4e4], q4 in [0.01, 100], r in [6.25e-4, 6.25]), on log scales.

    Example:
        >>> from controllers import LQR
        >>> u, state = LQR(dt=0.001).predict([0.38, 0.0, 0.0, 0.0, 0.2])
    """

    state_fields: ClassVar[tuple[str, ...]] = ("initialised", "yd_prev", "yd_rate")
    search_space: ClassVar[tuple[Dimension, ...]] = (
        Dimension("q1", 1.0, 1e4, log=True, argument="q", index=0),
        Dimension("q2", 0.25, 2500.0, log=True, argument="q", index=1),
        Dimension("q3", 4.0, 4e4, log=True, argument="q", index=2),
        Dimension("q4", 0.01, 100.0, log=True, argument="q", index=3),
        Dimension("r", 6.25e-4, 6.25, log=True),
    )

    def __init__(
        self,
        params: BallBeamParams | None = None,
        dt: float = 0.001,
        q: tuple[float, float, float, float] = (100.0, 25.0, 400.0, 1.0),
        r: float = 1.0 / 16.0,
        design_target: float = 0.2,
    ) -> None:
        super().__init__(params, dt)
        self.q = reals(q, "LQR q", size=4, low=0.0)
        self.r = real(r, "LQR r", low=0.0, low_open=True)
        self.design_target = real(
            design_target, "LQR design_target", low=0.0, low_open=True, high=self.params.l, high_open=True,
            unit="m", why="on the beam",
        )  # fmt: skip
        a, b = linearise(self.c, self.design_target)
        ad, bd, *_ = cont2discrete((a, b, np.eye(4), np.zeros((4, 1))), self.dt, method="zoh")
        qm, rm = np.diag(self.q), np.array([[self.r]])
        p = solve_discrete_are(ad, bd, qm, rm)
        self.K = np.linalg.solve(rm + bd.T @ p @ bd, bd.T @ p @ ad).ravel()
        self.A_lin, self.B_lin = a, b

    def _law(
        self, x1: Any, x2: Any, x3: Any, x4: Any, y_d: Any, yd_dot: Any, yd_ddot: Any,
        initialised: Any, yd_prev: Any, yd_rate: Any,
    ) -> tuple[Any, ...]:  # fmt: skip
        """See :meth:`Controller._law`."""
        k1, k2, k3, k4 = self.K.tolist()
        x3_ref = -yd_ddot / (self.c.A * self.c.g)  # the angle that accelerates the ball as y_d
        u_eq = equilibrium_voltage(y_d, 0.0, self.c)
        u = u_eq - (k1 * (x1 - y_d) + k2 * (x2 - yd_dot) + k3 * (x3 - x3_ref) + k4 * x4)
        return u, next_initialised(initialised), y_d, yd_dot
