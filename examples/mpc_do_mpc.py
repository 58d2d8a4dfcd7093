r"""A nonlinear MPC designed in do-mpc on the public model's step Phi.

The design a control researcher would write with do-mpc (docs/model-api.md walks through it):

1. the do-mpc model of :func:`ballbeam_gym.adapters.do_mpc_model`: the env's step Phi over the
   MPC's 20 ms period (two RK4 steps of 10 ms, smooth: the stops are constraints here), with the
   setpoint y_d as a time-varying parameter;
2. the stage cost of :meth:`ballbeam_gym.model.BallBeamModel.stage_cost` (the distance to the
   setpoint's equilibrium ``x_s = [y_d, 0, 0, 0]``, ``u_s = u_eq(y_d)``) and a terminal cost from the
   discrete Riccati equation of the public linearisation;
3. the rig's constraints from :attr:`ballbeam_gym.model.BallBeamModel.constraints`: the supply and
   the stops as bounds, the ball on the beam and the stops with a margin as do-mpc's soft
   constraints.

IPOPT solves it every 20 ms; the voltage is held in between. Rank it against the built-ins::

    PYTHONPATH=. python scripts/compare.py --suite paper --policy lqg=examples.lqg_control:LQG \
        mpc=examples.mpc_do_mpc:DoMPC lqr tsfadsc --out results/mine

Needs the ``control`` extra: ``pip install "ballbeam-tsfadsc[control]"``.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import casadi as ca
import numpy as np
from ballbeam_gym.controllers.base import Policy, check_dt
from scipy.linalg import solve_discrete_are

from ballbeam_gym.adapters import do_mpc_model
from ballbeam_gym.model import STATE_NAMES, BallBeamModel
from ballbeam_gym.params import BallBeamParams

with warnings.catch_warnings():
    warnings.simplefilter("ignore", UserWarning)  # do-mpc's notes on its uninstalled features
    import do_mpc

__all__ = ["DoMPC"]

_HEADER = ("initialised", "hold_count", "held_voltage", "has_guess")


class DoMPC(Policy):
    """Nonlinear MPC in do-mpc with the rig's constraints, on the design model (7).

    ``min sum_k [|x_k - x_s|_Q^2 + r (u_k - u_s)^2] + |x_N - x_s|_P^2`` subject to
    ``x_{k+1} = Phi(x_k, u_k)``, ``|u_k| <= u_max``, ``|x_k3| <= x3_stop`` and, softly (do-mpc's
    slack with a linear penalty), ``delta1 <= x_k1 <= l - delta1`` and
    ``|x_k3| <= x3_stop - delta3``. Each solve starts from the last observation and from the row's
    previous solution (kept in the policy's state, so that rows of a batch do not share warm
    starts); a fresh row starts from do-mpc's initial guess, the observed state and the
    equilibrium voltage at every node. No disturbance estimate: with a ball the design does not
    know (case 3) the ball settles slightly off the setpoint.

    Args:
        dt: the env's control period (s); must divide ``control_period``.
        params: the parameters it designs with (default: Table I).
        control_period: the MPC's period (s).
        horizon: N, control periods predicted.
        q: the diagonal of Q for ``[x1, x2, x3, x4]``.
        r: the weight of the voltage.
        x1_margin: delta1 (m).
        x3_margin: delta3 (rad).
        slack_weight: the soft constraints' penalty per unit of violation.
        max_iter: IPOPT's iteration limit.
        design_target: the setpoint of the terminal cost's linearisation (m).
        solver_options: further options of CasADi's IPOPT interface (``{"ipopt.tol": 1e-8}``).

    Raises:
        ValueError: for a dt that does not divide the control period.
    """

    def __init__(
        self,
        dt: float = 0.001,
        params: BallBeamParams | None = None,
        control_period: float = 0.02,
        horizon: int = 15,
        q: tuple[float, float, float, float] = (1000.0, 100.0, 100.0, 1.0),
        r: float = 1.0 / 16.0,
        x1_margin: float = 0.01,
        x3_margin: float = 0.005,
        slack_weight: float = 1e3,
        max_iter: int = 50,
        design_target: float = 0.2,
        solver_options: dict[str, Any] | None = None,
    ) -> None:
        self.dt = check_dt(dt)
        self.hold = round(control_period / self.dt)
        if self.hold < 1 or abs(self.hold * self.dt - control_period) > 1e-9:
            raise ValueError(
                f"dt = {dt} s must divide control_period = {control_period} s a whole number of times"
            )
        self.control_period = control_period
        self.model = BallBeamModel("nominal", params)
        limits = self.model.constraints
        self.u_max = limits.u_max

        plant = do_mpc_model(
            self.model, control_period, h=control_period / 2, stops=False, setup=False
        )
        y_d = plant.set_variable("_tvp", "y_d")
        plant.setup()
        x = ca.vertcat(*(plant.x[name] for name in STATE_NAMES))
        u = plant.u["u"]

        lin = self.model.linearise_discrete(design_target, control_period)
        p = solve_discrete_are(lin.A, lin.B, np.diag(q), np.array([[r]]))
        error = x - ca.vertcat(y_d, 0.0, 0.0, 0.0)

        mpc = do_mpc.controller.MPC(plant)
        mpc.settings.n_horizon = horizon
        mpc.settings.t_step = control_period
        mpc.settings.store_full_solution = False
        # The built-in NMPC's IPOPT settings (a warm start sits near the solution); expanding the
        # NLP into CasADi's SX graph makes its Hessian a tenth as dear.
        mpc.settings.nlpsol_opts = {
            "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "expand": True,
            "ipopt.max_iter": max_iter, "ipopt.tol": 1e-4, "ipopt.mu_init": 1e-4,
            "ipopt.bound_push": 1e-6, **(solver_options or {}),
        }  # fmt: skip
        mpc.set_objective(
            lterm=self.model.stage_cost(x, u, y_d, q, r), mterm=ca.bilin(p, error, error)
        )
        mpc.set_rterm(u=0.0)
        mpc.bounds["lower", "_u", "u"] = -limits.u_max
        mpc.bounds["upper", "_u", "u"] = limits.u_max
        mpc.bounds["lower", "_x", "x3"] = -limits.x3_stop
        mpc.bounds["upper", "_x", "x3"] = limits.x3_stop
        x1, x3 = plant.x["x1"], plant.x["x3"]
        soft = {
            "ball_near_pivot": limits.x1_min + x1_margin - x1,
            "ball_near_end": x1 - (limits.x1_max - x1_margin),
            "beam_margin_up": x3 - (limits.x3_stop - x3_margin),
            "beam_margin_down": -x3 - (limits.x3_stop - x3_margin),
        }
        for name, expr in soft.items():
            mpc.set_nl_cons(
                name, expr, ub=0.0, soft_constraint=True, penalty_term_cons=slack_weight
            )
        self._tvp = mpc.get_tvp_template()
        mpc.set_tvp_fun(lambda t: self._tvp)
        with warnings.catch_warnings():
            # do-mpc 5.1 calls np.any on a CasADi value in its bound check; CasADi 3.8 warns
            warnings.filterwarnings("ignore", r"\s*casadi: a numpy function", FutureWarning)
            mpc.setup()
        self.mpc = mpc
        n_guess = int(mpc.opt_x_num.cat.numel())
        self.state_fields = (*_HEADER, *(f"guess_{i}" for i in range(n_guess)))

    def _solve(self, x: list[float], y_d: float, row: list[float]) -> tuple[float, list[float]]:
        """One MPC solve for one row: the voltage and the solution, the next warm start."""
        mpc = self.mpc
        self._tvp["_tvp", :, "y_d"] = y_d
        u_eq = float(self.model.equilibrium_voltage(y_d))
        if row[3] > 0.5:
            mpc.opt_x_num.master = ca.DM(row[len(_HEADER) :])
        else:
            mpc.x0 = np.array(x)
            mpc.u0 = np.array([u_eq])
            mpc.set_initial_guess()
        u = float(mpc.make_step(np.array(x).reshape(-1, 1))[0, 0])
        mpc.reset_history()  # do-mpc keeps every step's data otherwise
        guess = mpc.opt_x_num.cat.full().ravel().tolist()
        if not (math.isfinite(u) and all(map(math.isfinite, guess))):
            return u_eq, [0.0] * len(guess)
        return u, guess

    def _act_one(self, obs: list[float], row: list[float]) -> tuple[float, list[float]]:
        """One env step of one row: hold the voltage, or solve and hold anew."""
        if row[0] > 0.5 and row[1] > 0.5:
            return row[2], [row[0], row[1] - 1.0, *row[2:]]
        u, guess = self._solve(obs[:4], obs[4], row)
        u = min(max(u, -self.u_max), self.u_max)
        has_guess = 1.0 if any(guess) else 0.0
        return u, [1.0, float(self.hold - 1), u, has_guess, *guess]

    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch: the rows are solved one after the other."""
        out = [self._act_one(o, r) for o, r in zip(obs.tolist(), rows.tolist(), strict=True)]
        return np.array([u for u, _ in out]), np.array([r for _, r in out], dtype=np.float64)

    def __repr__(self) -> str:
        return f"DoMPC(dt={self.dt}, control_period={self.control_period})"
