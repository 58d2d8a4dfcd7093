"""The plant as a model for control design: f, Phi, linearisations, constraints and costs.

:class:`BallBeamModel` exposes each of the env's four models, ``"nominal"`` (7), ``"simplified"``
(8), ``"fuzzy"`` (26)/(27) and ``"consistent"`` (this project's power-consistent plant), as a
control researcher needs them:

* :meth:`BallBeamModel.f`, the continuous right-hand side ``x' = f(x, u, tau_B)``;
* :meth:`BallBeamModel.phi`, the discrete step ``x+ = Phi(x, u; dt)``: the env's own step, the
  1 ms classical RK4 of :func:`ballbeam_gym.integrator.integrate` with its inelastic stops, so
  that a model-based design predicts exactly what the env does;
* :meth:`BallBeamModel.linearise` and :meth:`BallBeamModel.linearise_discrete`, the Jacobian
  linearisation at any equilibrium and its discrete pair (zero-order hold, or the exact Jacobian
  of Phi);
* :attr:`BallBeamModel.constraints`, the supply, the stops and the beam's length, with
  :meth:`BallBeamModel.equilibrium_voltage` and a quadratic :meth:`BallBeamModel.stage_cost`.

Nothing here is a second copy of the physics: every method evaluates the functions the env runs
(:func:`~ballbeam_gym.integrator.state_derivative`, :func:`~ballbeam_gym.integrator.rk4_step`,
:func:`~ballbeam_gym.integrator.integrate`) on the coefficients of
:func:`~ballbeam_gym.params.derive_coefficients`, the one place eq. (6)'s constants are computed.

**Numbers and symbols.** A state is ``[x1 m, x2 m/s, x3 rad, x4 rad/s]`` along the first axis: a
sequence of four numbers, an array of shape ``(4,)`` or a batch ``(4, n)`` (the layout of
python-control and of :func:`scipy.integrate.solve_ivp` with ``vectorized=True``), or a CasADi
4-vector (``SX``, ``MX``). Numbers in give NumPy arrays out, of the state's shape; symbols in give
a CasADi column vector. The model's parameters may be symbols too
(``BallBeamModel(symbols={"m_B": casadi.SX.sym("m_B")})``): every result is then an expression in
them, for identification or robust design. :mod:`ballbeam_gym.adapters` wraps all this for CasADi,
python-control and do-mpc.

**Derivatives** are exact: CasADi's automatic differentiation when CasADi is installed, else the
complex step ``df/dx_j = Im f(x + i eps e_j) / eps`` (eps = 1e-30; Squire and Trapp, SIAM Review
40, 1998), which has no subtractive cancellation and so is exact to rounding: the equations use
only ``+ - * /``, ``sin``, ``cos``, ``sqrt``, ``asin`` (analytic), and ``min``, ``max``, ``clip``
whose branch the real part selects. The core needs neither CasADi nor anything beyond NumPy and
SciPy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .fuzzy import OMEGA
from .integrator import DT_INTERNAL, MODELS, SIMPLIFIED, integrate, model_code, rk4_step
from .integrator import state_derivative as _state_derivative
from .params import COEFFICIENT_FIELDS, BallBeamParams, derive_coefficients

__all__ = [
    "INPUT_NAMES",
    "MODEL_NAMES",
    "STATE_NAMES",
    "BallBeamModel",
    "Constraints",
    "LinearModel",
    "substeps",
]

#: The models, by the names the env's ``model`` argument takes.
MODEL_NAMES = tuple(MODELS)
#: The state's components (m, m/s, rad, rad/s).
STATE_NAMES = ("x1", "x2", "x3", "x4")
#: The inputs: the motor voltage (V) and the external force on the ball along the beam (N).
INPUT_NAMES = ("u", "tau_B")
_NX = 4
_CASADI_MODULE = "casadi.casadi"
_COMPLEX_STEP = 1e-30
_ZERO_DF = (0.0, 0.0, 0.0, 0.0)


def _is_casadi(value: Any) -> bool:
    return type(value).__module__ == _CASADI_MODULE


def _casadi() -> Any:
    """The ``casadi`` module, or None when it is not installed."""
    try:
        import casadi
    except ImportError:
        return None
    return casadi


def _real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 array, or a ValueError unless it holds finite real numbers."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.bool_:
        raise ValueError(f"{name} must hold real numbers, got {value!r}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _positive(name: str, value: Any, unit: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"{name} must be a real number > 0 {unit}, got {value!r}")
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    return float(value)


def substeps(dt: float, h: float) -> int:
    """The number of integrator steps h in a period dt.

    Args:
        dt: the period (s), > 0.
        h: the integrator's step (s), > 0.

    Returns:
        ``dt / h``, a whole number >= 1.

    Raises:
        ValueError: unless dt is a whole multiple of h (to 1e-9 relative).
    """
    dt = _positive("dt", dt, "s")
    h = _positive("h", h, "s")
    n = round(dt / h)
    if n < 1 or abs(n * h - dt) > 1e-9 * dt:
        raise ValueError(
            f"dt = {dt!r} s must be a whole number (>= 1) of integrator steps h = {h!r} s"
        )
    return n


@dataclass(frozen=True)
class Constraints:
    """The rig's limits: what an MPC constrains and what the env enforces.

    | Field           | Unit | Limit                               | What the env does                 |
    |-----------------|------|-------------------------------------|-----------------------------------|
    | ``u_max``       | V    | ``abs(u) <= u_max``, the supply     | clips the action                  |
    | ``x3_stop``     | rad  | ``abs(x3) <= x3_stop``, the stops   | inelastic stops (see ``phi``)     |
    | ``x1_min``      | m    | ``x1 >= 0``, the pivot end          | ends the episode (ball off beam)  |
    | ``x1_max``      | m    | ``x1 <= l``, the far end            | ends the episode                  |
    | ``x3_singular`` | rad  | ``asin(d/l)``, the lever vertical   | never reached: the stops are inside |

    Models (7), (26)/(27) and the consistent plant exist only for ``abs(x3) < x3_singular``
    (0.10017 rad for Table I); the stops (0.095 rad) keep the beam inside.
    """

    u_max: float
    x3_stop: float
    x1_min: float
    x1_max: float
    x3_singular: float

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds of the state, ``(lower, upper)``: the beam's length and the stops.

        Returns:
            ``[x1_min, -inf, -x3_stop, -inf]`` and ``[x1_max, inf, x3_stop, inf]``.
        """
        inf = math.inf
        return (
            np.array([self.x1_min, -inf, -self.x3_stop, -inf]),
            np.array([self.x1_max, inf, self.x3_stop, inf]),
        )

    def input_bounds(self) -> tuple[float, float]:
        """``(-u_max, u_max)`` (V)."""
        return -self.u_max, self.u_max


@dataclass(frozen=True, eq=False)
class LinearModel:
    """A linearisation of the plant about an equilibrium, in deviation variables.

    Continuous (``dt is None``): ``d(dx)/dt = A dx + B du + B_tau tau_B``; discrete:
    ``dx[k+1] = A dx[k] + B du[k] + B_tau tau_B[k]``, with ``dx = x - x_eq`` and ``du = u - u_eq``.

    Attributes:
        A: ``(4, 4)``, per unit of each state component.
        B: ``(4, 1)``, per volt.
        B_tau: ``(4, 1)``, per newton of force on the ball.
        x_eq: the equilibrium state ``(4,)``, ``[x1_eq, 0, 0, 0]``.
        u_eq: the equilibrium voltage (V).
        dt: the sampling period (s), or None for the continuous model.
        method: ``None`` (continuous), ``"zoh"`` (zero-order hold of the continuous pair) or
            ``"phi"`` (the Jacobian of the env's step Phi).
    """

    A: np.ndarray
    B: np.ndarray
    B_tau: np.ndarray
    x_eq: np.ndarray
    u_eq: float
    dt: float | None
    method: str | None


class BallBeamModel:
    """One of the env's four models with its parameters, as functions for control design.

    Args:
        model: ``"nominal"`` (7), ``"simplified"`` (8), ``"fuzzy"`` (26)/(27) or ``"consistent"``
            (this project's power-consistent plant; see :mod:`ballbeam_gym.dynamics`).
        params: the plant (default: Table I, its stops and supply).
        ball: put another ball on the beam (``"small"``, ``{"mass": kg, "radius": m}``, a
            :class:`~ballbeam_gym.params.Ball`; see :func:`~ballbeam_gym.params.resolve_ball`).
        omega: the T-S sector bound on ``abs(x4)`` (rad/s), ``model="fuzzy"`` only.
        symbols: parameters to leave symbolic, ``{field: CasADi symbol or expression}`` for fields
            of :data:`~ballbeam_gym.params.COEFFICIENT_FIELDS` (the stops and the supply are
            constraints, not model parameters, and stay numbers). The other fields come from
            ``params``.

    Raises:
        ValueError: for an unknown model, invalid parameters, a bad omega, or a symbol for
            another field or that is not a CasADi value.

    Example:
        >>> from ballbeam_gym.model import BallBeamModel
        >>> m = BallBeamModel("nominal")
        >>> x_eq, u_eq = m.equilibrium(0.2)  # [0.2, 0, 0, 0], 2.1437 V
        >>> x_next = m.phi(x_eq, u_eq + 1.0, dt=0.02)  # the env's 20 ms step
        >>> lin = m.linearise_discrete(0.2, dt=0.02)  # (A, B) of a 20 ms zero-order hold
    """

    def __init__(
        self,
        model: str = "nominal",
        params: BallBeamParams | None = None,
        *,
        ball: Any = None,
        omega: float = OMEGA,
        symbols: Mapping[str, Any] | None = None,
    ) -> None:
        self.code = model_code(model)
        self.name = model
        params = BallBeamParams() if params is None else params
        if not isinstance(params, BallBeamParams):
            raise ValueError(f"params must be a BallBeamParams, got {type(params).__name__}")
        self.params = params if ball is None else params.with_ball(ball)
        self.omega = _positive("omega", omega, "rad/s")
        symbols = dict(symbols or {})
        unknown = sorted(set(symbols) - set(COEFFICIENT_FIELDS))
        if unknown:
            raise ValueError(
                f"symbols for unknown field(s) {unknown}; symbolic parameters are among "
                f"{list(COEFFICIENT_FIELDS)} (the stops and the supply are constraints)"
            )
        for name, value in symbols.items():
            if not _is_casadi(value):
                raise ValueError(
                    f"symbols[{name!r}] must be a CasADi symbol or expression, got {value!r}; "
                    f"numbers go into params (dataclasses.replace(params, {name}=...))"
                )
        self.symbols = symbols
        fields = {name: getattr(self.params, name) for name in COEFFICIENT_FIELDS}
        #: The coefficients of eqs. (6)-(8): floats, or CasADi expressions of the symbols.
        self.c = derive_coefficients(**{**fields, **symbols})
        p = self.params
        #: The rig's limits (see :class:`Constraints`).
        self.constraints = Constraints(
            u_max=p.u_max, x3_stop=p.x3_stop, x1_min=0.0, x1_max=p.l, x3_singular=p.x3_singular
        )
        self._jacobian_functions: dict[tuple[Any, ...], Any] = {}

    @property
    def is_symbolic(self) -> bool:
        """Whether some parameters are CasADi symbols."""
        return bool(self.symbols)

    # --- the model ------------------------------------------------------------------------------
    def f(self, x: Any, u: Any, tau_B: Any = 0.0) -> Any:
        """The continuous right-hand side of the model: the state's time derivative x'.

        Rows: ``x1' = x2``; ``x2'`` the ball row of (6)-(8) (``A (x1 x4^2 - g sin x3) + tau_B / (m_B
        + J_B / R^2)``, eq. (3)) or, for ``"fuzzy"``, the T-S row (25)-(27); ``x3' = x4``; ``x4'``
        the beam row of (7), (8), (8) + (10) or the consistent plant
        (:func:`~ballbeam_gym.integrator.state_derivative`).

        **The stops are not in f.** The beam's inelastic stops are a discrete-time projection
        that the env's integrator applies after each 1 ms step (see :meth:`phi`); f is the plant
        only while the beam is off them, ``abs(x3) < x3_stop``. Between the stops and
        ``asin(d/l)`` it evaluates the model's equations for a beam that would be pressed past
        its stop; at and beyond ``asin(d/l)``, where (7), (26) and the consistent plant do not
        exist, numbers are refused (the simplified model (8) exists everywhere).

        Args:
            x: the state ``[x1 m, x2 m/s, x3 rad, x4 rad/s]``: ``(4,)``, ``(4, n)`` or a CasADi
                4-vector.
            u: motor voltage (V): a number, ``(n,)``, or a CasADi scalar.
            tau_B: external force on the ball along the beam (N), likewise.

        Returns:
            ``x'`` of the state's shape (a NumPy array), or a CasADi ``(4, 1)`` column.

        Raises:
            ValueError: for numbers that are not finite reals, a state without 4 components, or
                ``abs(x3) >= asin(d/l)`` under a model that does not exist there.
        """
        components, symbolic = self._state(x)
        u, tau_B = self._input("u", u), self._input("tau_B", tau_B)
        if not symbolic:
            self._check_angle(components[2])
        out = _state_derivative(self.code, *components, u, tau_B, self.c, self.omega)
        return self._pack(out, symbolic)

    def phi(
        self,
        x: Any,
        u: Any,
        dt: float = DT_INTERNAL,
        *,
        tau_B: Any = 0.0,
        h: float = DT_INTERNAL,
        stops: bool = True,
    ) -> Any:
        """The discrete step ``x+ = Phi(x, u; dt)``: the env's step with the voltage held for dt.

        With the defaults it is exactly what ``BallBeam-v0`` with ``frame_skip = dt / 1 ms`` does
        to its state on ``step(u)`` for a voltage within the supply (the env first clips the
        action to ``+-u_max``; Phi takes the applied voltage): ``dt / h`` classical RK4 steps of
        f (:func:`~ballbeam_gym.integrator.rk4_step`), the beam angle held inside the stops where
        f is evaluated, and after each step the inelastic stops (an angle past a stop is set to
        the stop, the outward velocity to zero;
        :func:`~ballbeam_gym.integrator.apply_stops`). Bit for bit on floats.

        ``stops=False`` leaves out the projection after each step: the map is then smooth, which
        a gradient-based optimiser that imposes ``abs(x3) <= x3_stop`` as a constraint (as
        :class:`~ballbeam_gym.controllers.NMPC` does) prefers; inside the stops the two agree.

        Args:
            x: the state (see :meth:`f`). Any finite state is accepted: the stages are evaluated
                with the angle held inside the stops, as in the env.
            u: motor voltage (V), held over the period.
            dt: the period (s), a whole number of steps h; default 1 ms.
            tau_B: external force on the ball (N), held over the period.
            h: the RK4 step (s); default the env's 1 ms.
            stops: apply the inelastic stops after each step.

        Returns:
            The state after dt, as :meth:`f` returns its result.

        Raises:
            ValueError: for numbers that are not finite reals, or dt not a whole number of h.
        """
        n = substeps(dt, h)
        components, symbolic = self._state(x)
        u, tau_B = self._input("u", u), self._input("tau_B", tau_B)
        return self._pack(self._steps(components, u, tau_B, n, h, stops), symbolic)

    # --- equilibria, costs ------------------------------------------------------------------------
    def equilibrium_voltage(self, x1: Any, x3: Any = 0.0) -> Any:
        """The voltage that holds the beam still (``x4' = 0``) at angle x3, the ball still at x1.

        Every model's beam row is affine in u, so this is ``-f4(u=0) / (f4(u=1) - f4(u=0))``
        with ``x2 = x4 = 0``, from the model's own f. The plant is in equilibrium only at
        ``x3 = 0`` (without external force), where all four models give eq. (7)'s
        ``u_eq(x1) = (E + F x1) / C`` (2.1437 V at x1 = 0.2 m for Table I).

        Args:
            x1: ball position (m), number, array or CasADi expression.
            x3: beam angle (rad).

        Returns:
            The voltage (V), of the type of the operands.

        Raises:
            ValueError: for numbers that are not finite reals, or an angle where the model does
                not exist (see :meth:`f`).
        """
        if not (self.is_symbolic or _is_casadi(x1) or _is_casadi(x3)):
            x1, x3 = self._input("x1", x1), self._input("x3", x3)
            self._check_angle(x3)
        zero = _state_derivative(self.code, x1, 0.0, x3, 0.0, 0.0, 0.0, self.c, self.omega)[3]
        one = _state_derivative(self.code, x1, 0.0, x3, 0.0, 1.0, 0.0, self.c, self.omega)[3]
        return -zero / (one - zero)

    def equilibrium(self, x1: float) -> tuple[np.ndarray, float]:
        """The equilibrium with the ball at rest at x1: ``([x1, 0, 0, 0], u_eq(x1))``.

        Args:
            x1: ball position (m), in ``[0, l]``.

        Returns:
            ``(x_eq, u_eq)``: the state ``(4,)`` and the voltage (V).

        Raises:
            ValueError: unless x1 is a number on the beam; for a symbolic model (use
                :meth:`equilibrium_voltage`, which takes symbols).
        """
        if self.is_symbolic:
            raise ValueError(
                "equilibrium() returns numbers; with symbolic parameters use "
                "equilibrium_voltage(x1), which returns an expression"
            )
        value = float(_real_array("x1", x1)) if np.ndim(x1) == 0 else math.nan
        if not (0.0 <= value <= self.params.l):
            raise ValueError(f"x1 must be a number in [0, {self.params.l}] m, got {x1!r}")
        return np.array([value, 0.0, 0.0, 0.0]), float(self.equilibrium_voltage(value))

    def stage_cost(
        self,
        x: Any,
        u: Any,
        y_d: Any,
        q: tuple[float, float, float, float],
        r: float,
    ) -> Any:
        """The quadratic cost of tracking the setpoint y_d: ``|x - x_s|_Q^2 + r (u - u_s)^2``.

        ``x_s = [y_d, 0, 0, 0]`` and ``u_s = u_eq(y_d)`` (:meth:`equilibrium_voltage`), the
        equilibrium an MPC or LQR regulates to; ``Q = diag(q)``.

        Args:
            x: the state (as for :meth:`f`).
            u: voltage (V).
            y_d: setpoint (m), a number or a CasADi expression (a do-mpc time-varying parameter).
            q: the diagonal of Q, per unit of each state component squared.
            r: the weight of the voltage (1/V^2).

        Returns:
            The cost: a NumPy array (``()`` or ``(n,)``) or a CasADi scalar.
        """
        components, symbolic = self._state(x)
        if len(q) != _NX:
            raise ValueError(f"q must have 4 entries, one per state component, got {q!r}")
        setpoint = (y_d, 0.0, 0.0, 0.0)
        cost = r * (u - self.equilibrium_voltage(y_d)) ** 2
        for weight, xi, si in zip(q, components, setpoint, strict=True):
            cost = cost + weight * (xi - si) ** 2
        return cost if symbolic or _is_casadi(cost) else np.asarray(cost)

    # --- linearisation ----------------------------------------------------------------------------
    def jacobians(self, x: Any, u: Any, tau_B: Any = 0.0) -> tuple[Any, Any, Any]:
        """The exact Jacobians of f at a point: ``(df/dx, df/du, df/dtau_B)``.

        Args:
            x: the state ``(4,)``.
            u: voltage (V).
            tau_B: external force on the ball (N).

        Returns:
            ``(4, 4)``, ``(4, 1)`` and ``(4, 1)`` arrays, or CasADi matrices of the symbolic
            parameters.
        """
        self.f(x, u, tau_B)  # validates the point
        return self._jacobians(("f",), x, u, tau_B)

    def phi_jacobians(
        self,
        x: Any,
        u: Any,
        dt: float = DT_INTERNAL,
        *,
        tau_B: Any = 0.0,
        h: float = DT_INTERNAL,
        stops: bool = True,
    ) -> tuple[Any, Any, Any]:
        """The exact Jacobians of the env's step Phi (:meth:`phi`) at a point.

        Args:
            x: the state ``(4,)``.
            u: voltage (V).
            dt: the period (s).
            tau_B: external force on the ball (N).
            h: the RK4 step (s).
            stops: with the stops' projection (at a point on a stop the derivative is one-sided).

        Returns:
            ``(dPhi/dx, dPhi/du, dPhi/dtau_B)``, as :meth:`jacobians` returns them.
        """
        n = substeps(dt, h)
        self.phi(x, u, dt, tau_B=tau_B, h=h, stops=stops)  # validates the point
        return self._jacobians(("phi", n, float(h), bool(stops)), x, u, tau_B)

    def linearise(self, x1_eq: float = 0.2) -> LinearModel:
        """The continuous Jacobian linearisation at the equilibrium with the ball at x1_eq.

        Args:
            x1_eq: ball position of the equilibrium (m), in ``[0, l]``.

        Returns:
            ``A = df/dx``, ``B = df/du``, ``B_tau = df/dtau_B`` at ``([x1_eq, 0, 0, 0], u_eq)``.
        """
        x_eq, u_eq = self.equilibrium(x1_eq)
        a, b, b_tau = self.jacobians(x_eq, u_eq)
        return LinearModel(a, b, b_tau, x_eq, u_eq, None, None)

    def linearise_discrete(
        self, x1_eq: float = 0.2, dt: float = DT_INTERNAL, *, method: str = "zoh"
    ) -> LinearModel:
        """The discrete linearisation at the equilibrium with the ball at x1_eq, period dt.

        Args:
            x1_eq: ball position of the equilibrium (m).
            dt: the sampling period (s), a whole number of the env's 1 ms steps for ``"phi"``.
            method: ``"zoh"``, the exact zero-order hold of the continuous pair
                (:func:`scipy.signal.cont2discrete`: the matrix exponential); or ``"phi"``, the
                Jacobian of the env's step (:meth:`phi_jacobians`), which includes the 1 ms RK4's
                own discretisation error (the two differ by about 1e-9 at dt = 20 ms).

        Returns:
            The discrete pair and the equilibrium.

        Raises:
            ValueError: for another method or a bad dt.
        """
        if method not in ("zoh", "phi"):
            raise ValueError(f"unknown method {method!r}; valid methods are ['zoh', 'phi']")
        x_eq, u_eq = self.equilibrium(x1_eq)
        if method == "phi":
            a, b, b_tau = self.phi_jacobians(x_eq, u_eq, dt)
            return LinearModel(a, b, b_tau, x_eq, u_eq, float(dt), method)
        from scipy.signal import cont2discrete

        dt = _positive("dt", dt, "s")
        cont = self.linearise(x1_eq)
        inputs = np.hstack([cont.B, cont.B_tau])
        a, bd, *_ = cont2discrete((cont.A, inputs, np.eye(_NX), np.zeros((_NX, 2))), dt, "zoh")
        return LinearModel(a, bd[:, :1], bd[:, 1:], x_eq, u_eq, dt, method)

    def __repr__(self) -> str:
        symbols = f", symbols={sorted(self.symbols)}" if self.symbols else ""
        return f"BallBeamModel({self.name!r}{symbols})"

    # --- helpers ------------------------------------------------------------------------------------
    def _state(self, x: Any) -> tuple[list[Any], bool]:
        """The state's four components and whether the result is symbolic."""
        if _is_casadi(x):
            if x.numel() != _NX or 1 not in x.shape:
                raise ValueError(f"a CasADi state must be a 4-vector, got shape {x.shape}")
            return [x[i] for i in range(_NX)], True
        if isinstance(x, (list, tuple)) and any(_is_casadi(v) for v in x):
            if len(x) != _NX:
                raise ValueError(f"the state must have 4 components, got {len(x)}")
            return list(x), True
        arr = _real_array("x", x)
        if arr.ndim not in (1, 2) or arr.shape[0] != _NX:
            raise ValueError(
                "x must have the 4 components [x1 m, x2 m/s, x3 rad, x4 rad/s] along its first "
                f"axis, shape (4,) or (4, n), got shape {arr.shape}"
            )
        components = arr.tolist() if arr.ndim == 1 else list(arr)
        return components, self.is_symbolic

    def _input(self, name: str, value: Any) -> Any:
        """A voltage or force: a CasADi value as it is, numbers as a float or an array."""
        if _is_casadi(value):
            return value
        arr = _real_array(name, value)
        return float(arr) if arr.ndim == 0 else arr

    def _check_angle(self, x3: Any) -> None:
        """Refuse a numeric angle at or beyond asin(d/l) under a model that ends there."""
        limit = self.constraints.x3_singular
        if self.code != SIMPLIFIED and (np.abs(np.asarray(x3)) >= limit).any():
            raise ValueError(
                f"x3 = {x3!r} rad: model {self.name!r} exists only for |x3| < asin(d/l) = "
                f"{limit:.6g} rad (the stops are at {self.params.x3_stop} rad)"
            )

    def _pack(self, out: tuple[Any, ...], symbolic: bool) -> Any:
        if symbolic or any(_is_casadi(v) for v in out):
            ca = _casadi()
            return ca.vertcat(*out)
        return np.stack(np.broadcast_arrays(*out))

    def _expression(self, key: tuple[Any, ...], z: Any) -> Any:
        """The model's f or Phi of ``z = [x, u, tau_B]`` (a CasADi vector or complex numbers)."""
        x, u, tau_B = [z[i] for i in range(_NX)], z[_NX], z[_NX + 1]
        if key[0] == "f":
            return _state_derivative(self.code, *x, u, tau_B, self.c, self.omega)
        _, n, h, stops = key
        return self._steps(x, u, tau_B, n, h, stops)

    def _steps(
        self, x: list[Any], u: Any, tau_B: Any, n: int, h: float, stops: bool
    ) -> tuple[Any, ...]:
        """The env's integrator: n RK4 steps of h, the voltage and the force held."""
        x3_stop = self.params.x3_stop
        if stops:
            force = (0, n, tau_B)  # (start tick, end tick, N): the whole period
            return integrate(self.code, *x, u, 0, n, force, self.c, self.omega, h, x3_stop)[:_NX]
        state = tuple(x)
        for _ in range(n):
            state = rk4_step(self.code, *state, u, tau_B, _ZERO_DF, self.c, self.omega, h, x3_stop)
        return state

    def _jacobians(self, key: tuple[Any, ...], x: Any, u: Any, tau_B: Any) -> tuple[Any, Any, Any]:
        point = np.concatenate([_real_array("x", x).reshape(_NX), [float(u), float(tau_B)]])
        ca = _casadi()
        if ca is not None:
            if self.is_symbolic:
                z = ca.SX.sym("z", _NX + 2)
                jac = ca.jacobian(ca.vertcat(*self._expression(key, z)), z)
                jac = ca.substitute(jac, z, ca.DM(point))
            else:
                if key not in self._jacobian_functions:
                    z = ca.SX.sym("z", _NX + 2)
                    jac = ca.jacobian(ca.vertcat(*self._expression(key, z)), z)
                    self._jacobian_functions[key] = ca.Function("jacobian", [z], [jac])
                jac = self._jacobian_functions[key](point).full()
            return jac[:, :_NX], jac[:, _NX : _NX + 1], jac[:, _NX + 1 :]
        columns = []
        for j in range(_NX + 2):
            z = point.astype(np.complex128)
            z[j] += 1j * _COMPLEX_STEP
            out = self._expression(key, list(z))
            columns.append([complex(v).imag / _COMPLEX_STEP for v in out])
        jac = np.array(columns).T
        return jac[:, :_NX], jac[:, _NX : _NX + 1], jac[:, _NX + 1 :]
