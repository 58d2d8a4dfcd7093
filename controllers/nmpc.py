"""Nonlinear model-predictive control on the nominal model (7), with the rig's constraints.

CasADi builds the optimal control problem once per :class:`NMPC` object from the public model
(:class:`ballbeam_gym.model.BallBeamModel`: its step Phi over (7), the project's own RK4 evaluated
on CasADi symbols, as :func:`ballbeam_gym.adapters.casadi_functions` gives it), and a
structure-exploiting interior-point solver (fatrop, by default) solves it at every control
instant. CasADi is an optional dependency: ``pip install "ballbeam-tsfadsc[mpc]"``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import re
import signal
import threading
import time
from collections.abc import Iterator, Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
from scipy.linalg import solve_discrete_are

from ballbeam_gym.adapters import casadi_functions
from ballbeam_gym.dynamics import equilibrium_voltage
from ballbeam_gym.env import resolve_backend
from ballbeam_gym.integrator import DT_INTERNAL, integrate
from ballbeam_gym.model import BallBeamModel
from ballbeam_gym.params import COEFFICIENT_FIELDS, BallBeamParams
from ballbeam_gym.policy import check_dt
from ballbeam_gym.space import Dimension
from ballbeam_gym.validation import describe, flag, integer, mapping, real, reals

from ._compiled import compiled_nlpsol
from .base import Controller
from .lqr import LQR

__all__ = [
    "MAX_HORIZON",
    "MAX_PREDICTION_STEPS",
    "MAX_RK4_SUBSTEPS",
    "MAX_SOLVER_ITERATIONS",
    "MEASUREMENTS",
    "NMPC",
    "STATUS",
]

#: Codes of the ``status`` column: the outcome of the last solve of the row.
STATUS = {
    0: "not solved yet",
    1: "solved",
    2: "fallback: the solver did not converge (iteration limit, failed restoration, ...)",
    3: "fallback: the solver reported the problem infeasible (IPOPT; fatrop reports 2)",
    4: "fallback: the solver returned a non-finite solution or raised",
}
_SOLVED, _NOT_CONVERGED, _INFEASIBLE, _ERROR = 1, 2, 3, 4

#: The solvers NMPC can use, with the options it sets for each (``solver_options`` adds to them).
SOLVERS = ("fatrop", "ipopt", "sqpmethod")
#: What a solve starts from (see the class docstring, **Measurement**).
MEASUREMENTS = ("mean", "last")
#: The prediction models.
_MODELS = ("nominal", "simplified", "consistent")
#: How the setpoint over the horizon is formed (see the class docstring, **Reference**).
REFERENCES = ("auto", "preview", "extrapolate", "constant")
_NX = 4

# The sizes of the optimal control problem (docs/limits.md). CasADi expands the prediction model
# into one expression graph of horizon * rk4_substeps RK4 steps, and building the solver takes
# about 16 ms per step on this project's machines (15 x 2, the default: 0.8 s; 200 x 2: 6.4 s;
# 100 x 10: 17 s); a solve's time grows with it too.
#: The longest horizon N (control periods): 4 s at the default 20 ms, 13 times the default.
MAX_HORIZON = 200
#: The most RK4 steps per control period: 20 makes the default 20 ms period's step 1 ms, the
#: env's own; finer steps predict nothing the plant does.
MAX_RK4_SUBSTEPS = 20
#: The most RK4 steps over the horizon, ``horizon * rk4_substeps``: about 17 s to build.
MAX_PREDICTION_STEPS = 1000
#: The largest iteration limit of one solve; the default is 50, a warm start needs 1-5.
MAX_SOLVER_ITERATIONS = 10_000


def _import_casadi() -> Any:
    try:
        import casadi
    except ImportError as err:  # pragma: no cover - exercised with casadi uninstalled
        raise ImportError(
            'NMPC needs CasADi, an optional dependency: pip install "ballbeam-tsfadsc[mpc]"'
        ) from err
    return casadi


#: The signals a solve holds until it returns (:func:`_signals_after_solve`).
_HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _signals_after_solve() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) and SIGTERM while CasADi works on decisions; deliver them after.

    CasADi checks for signals during a solve; when the Python handler raises there (Ctrl-C's
    ``KeyboardInterrupt``, the ``SystemExit`` of a SIGTERM handler such as the lab commands'),
    it prints ``KeyboardInterrupt``, drops the exception and finishes the solve: the program ran
    on, and a tuning run killed by SIGTERM kept tuning. Here a recording handler stands in for
    the solves (setting it costs about 20 µs; a solve takes about a millisecond), and each
    signal that came is then handed to the handler that was there before, outside CasADi: the
    exception is raised where the caller can see it, after the solves of the step (a batch's
    deciding rows, one after the other: a fifth of a second for 200 rows). Only the main thread
    can set handlers; elsewhere the solves run as they are.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def record(signum: int, frame: Any) -> None:
        caught.append(signum)

    previous = {s: signal.signal(s, record) for s in _HELD_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        for signum in dict.fromkeys(caught):
            handler = previous[signum]
            if callable(handler):
                handler(signum, None)
            elif handler in (signal.SIG_DFL, None):
                signal.raise_signal(signum)


def _status_of(stats: dict[str, Any]) -> int:
    """The :data:`STATUS` code of a solver's statistics."""
    if stats.get("success", False):
        return _SOLVED
    text = f"{stats.get('unified_return_status', '')} {stats.get('return_status', '')}".lower()
    return _INFEASIBLE if "infeasib" in text else _NOT_CONVERGED


class _Buffered:
    """A CasADi function evaluated through its ``FunctionBuffer``: NumPy arrays in, NumPy out.

    A call from Python converts every input and output between NumPy and CasADi matrices: 40-50
    µs for a small function, about 130 µs of a solve of the default NMPC. Through a buffer the
    function reads and writes arrays in place; the evaluation is the same (the same numbers:
    tests/test_nmpc.py), for about 1 µs of overhead. Each thread has a buffer and arrays of its
    own, so that one object serves threads that call it at once, as a CasADi call does. Dense
    inputs and outputs only.

    Args:
        function: the CasADi function.
        **fixed: inputs (by name) that every evaluation reads, written once per buffer (a
            solver's bounds); the others start at 0 and keep the last value given.
    """

    def __init__(self, function: Any, **fixed: Any) -> None:
        f = function
        for kind, names, sparsity in (("input", f.name_in(), f.sparsity_in),
                                      ("output", f.name_out(), f.sparsity_out)):  # fmt: skip
            sparse = [name for i, name in enumerate(names) if not sparsity(i).is_dense()]
            if sparse:
                raise ValueError(f"{f.name()}: {kind} {sparse[0]} is not dense")
        unknown = sorted(set(fixed) - set(function.name_in()))
        if unknown:
            raise ValueError(
                f"{function.name()} has no input {unknown}; it has {function.name_in()}"
            )
        self.function = function
        self._fixed = {name: np.array(value, dtype=np.float64) for name, value in fixed.items()}
        self._local = threading.local()

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (and copied) without the threads' buffers; each copy makes its own."""
        return {k: v for k, v in self.__dict__.items() if k != "_local"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._local = threading.local()

    def _thread(self) -> tuple[Mapping[str, np.ndarray], Mapping[str, np.ndarray], Any, Any]:
        """This thread's ``(inputs, outputs, buffer, trigger)``, made at its first evaluation."""
        try:
            return self._local.state  # type: ignore[no-any-return]
        except AttributeError:
            pass
        f = self.function
        # read-only mappings: the buffer holds the arrays' memory, so they are written into,
        # never replaced
        inputs = MappingProxyType({f.name_in(i): np.zeros(f.nnz_in(i)) for i in range(f.n_in())})
        outputs = MappingProxyType(
            {f.name_out(i): np.zeros(f.nnz_out(i)) for i in range(f.n_out())}
        )
        for name, value in self._fixed.items():
            inputs[name][:] = value
        buffer, trigger = f.buffer()
        for i, array in enumerate(inputs.values()):
            buffer.set_arg(i, memoryview(array))
        for i, array in enumerate(outputs.values()):
            buffer.set_res(i, memoryview(array))
        self._local.state = (inputs, outputs, buffer, trigger)
        return self._local.state  # type: ignore[no-any-return]

    @property
    def inputs(self) -> Mapping[str, np.ndarray]:
        """This thread's inputs by name, as its next evaluation reads them."""
        return self._thread()[0]

    @property
    def outputs(self) -> Mapping[str, np.ndarray]:
        """This thread's outputs by name, as its last evaluation wrote them."""
        return self._thread()[1]

    def __call__(self, **inputs: Any) -> Mapping[str, np.ndarray]:
        """Evaluate with ``inputs`` (by name) set; the others keep their last values.

        Returns:
            This thread's :attr:`outputs` (the arrays themselves, overwritten by its next call).

        Raises:
            RuntimeError: when the evaluation fails.
        """
        arrays, outputs, buffer, trigger = self._thread()
        for name, value in inputs.items():
            arrays[name][:] = value
        trigger()
        code = buffer.ret()
        if code != 0:
            raise RuntimeError(f"{self.function.name()} failed (return code {code})")
        return outputs

    def stats(self) -> dict[str, Any]:
        """The statistics of this thread's last evaluation (a solver's iterations and status)."""
        return dict(self._thread()[2].stats())


class NMPC(Controller):
    r"""Constrained nonlinear MPC with an input-disturbance estimator and an LQR fallback.

    **Prediction model.** The design parameters' nominal model (7) (``model="nominal"``), the
    model the env simulates by default. (8) is the worse choice here: near the stops it overstates
    the motor's authority (``cos(l x3/d) = 0.58`` at 0.095 rad where (7)'s ``cos(theta)`` is 0.32),
    and the stops are where the constraints act. Discretised on the control grid by the public
    model's step :meth:`~ballbeam_gym.model.BallBeamModel.phi` (classical RK4, the beam angle held
    inside the stops in its stages, as in the env, without the stops' projection after each step:
    the stops are constraints here), ``rk4_substeps`` steps per control period T_s:
    ``x_{k+1} = Phi(x_k, u_k + d)``, with multiple shooting (every node's state is a decision
    variable, tied to the next by a gap constraint). Two steps of 10 ms, because one step of 20 ms
    sits near RK4's stability limit for the beam's back-EMF mode (``D B(x1) ~ 110 1/s``:
    ``lambda T_s = -2.2``, limit -2.79), which left the solver cycling without convergence (50
    iterations) from starts near the pivot end (x1 = 0.02-0.05 m); with two it converges there
    from a cold start in 11-14 iterations.

    **Optimal control problem**, at every control instant, for the measured state x(t), the
    setpoint y_d and the disturbance estimate d̂::

        min   sum_{k=0}^{N-1} [ |x_k - x_s|_Q^2 + r (u_k - u_s)^2 ] + |x_N - x_s|_P^2
              + sum_{k=1}^{N} [ rho1 (s_k1 + s_k3) + rho2 (s_k1^2 + s_k3^2) ]
        s.t.  x_0 = x(t),  x_{k+1} = Phi(x_k, u_k + d̂)             k = 0..N-1
              |u_k| <= u_max                                     the supply
              |x_k3| <= x3_stop                                  the stops (hard)
              |x_k3| <= x3_stop - delta3 + s_k3                  the stops with a margin (soft)
              delta1 - s_k1 <= x_k1 <= l - delta1 + s_k1         the ball on the beam (soft)
              s_k1, s_k3 >= 0                                    k = 1..N

    with ``x_s = [y_d, 0, 0, 0]`` and ``u_s = (E + F y_d) / C - d̂`` (the equilibrium voltage of
    (7), :func:`~ballbeam_gym.dynamics.equilibrium_voltage`, less the estimated offset); y_d is
    held over the horizon. P solves the discrete Riccati equation of Phi linearised at
    ``[design_target, 0, 0, 0]`` with the same Q and r, so without active constraints the NMPC is
    that LQR. No terminal set: the soft margins keep the problem feasible from every state whose
    beam is not already being driven past a stop; stability rests on the terminal cost and is
    measured, not proven. Defaults, chosen on closed loops (cases 1-4, the off-case scenarios of
    ``tests/test_controllers.py``, 40 random starts and 60 episodes with force pulses up to
    0.016 N s):

    * T_s = 20 ms (50 Hz) and N = 15 (0.3 s). N = 20 and 25 gave the same closed loops (settling
      within 0.02 s, case 4's peak within 0.1 mm) at 35 % and 70 % more time per solve; under
      the pulses N = 20 and 30 balanced the same 58 of 60 episodes but fell back more often (32
      and 79 times against 15);
    * Q = diag(1000, 100, 100, 1), r = 1/16 (Bryson: 3.2 cm, 0.1 m/s, 0.1 rad, 1 rad/s, 4 V). The
      LQR's own weights (100, 25, 400, 1) never bring the beam near its margin in case 1 and settle
      in 2.4 s; these use the margin, settle case 1 in 1.52 s without overshoot and hold case 4's
      pulse to 19 mm (TSFADSC: 2.07 s, 25 mm);
    * margins delta1 = 0.01 m, delta3 = 0.005 rad (|x3| <= 0.09 rad: the beam peaks at 0.0901 rad
      in cases 1-4, the 20 ms between nodes included), penalties rho1 = 1e3, rho2 = 1e5.

    **Offset-free: input-disturbance estimator.** With a ball the design does not know (case 3's
    small ball) the model's equilibrium voltage is wrong and a plain MPC settles off the setpoint
    (0.40 mm in case 3 with these weights, ``estimator_gain=0``). The model is ``u + d`` with d
    constant, estimated at every solve from the one-step prediction error::

        x̂  = Phi_1ms(x_prev, u_prev + d̂)     the design model integrated as the env does
                                              (BallBeamModel.phi: 1 ms RK4 steps, the stops;
                                              the env's integrate, compiled by Numba with
                                              ``backend="numba"``: the same numbers)
        d̂ <- sat_{d_max}( d̂ + kappa Gamma^T (x - x̂) / (Gamma^T Gamma) ),   Gamma = dPhi/du

    a least-squares fit with gain kappa (``estimator_gain`` = 0.2, a time constant of about five
    periods) and ``|d̂| <= d_max`` (2 V; the small ball needs 0.0385 V). Predicting with the fine
    integrator keeps the coarse grid's discretisation error out of d̂ (a first try with a
    one-step Phi and kappa = 0.5 saw d̂ reach 40 V in the first transients). The equilibria of
    Phi are those of (7), so at rest the offset vanishes (case 3: 0.00003 mm). A constant force
    on the ball or an offset of the angle sensor is not of this form and would leave an offset.

    **Solver.** fatrop (``solver="fatrop"``), a structure-exploiting interior-point method for
    optimal control problems, exact Hessian, tolerance 1e-4 (the voltages differ from 1e-6's by at
    most 6 mV, half a PWM step, and the ball by 2 um; one iteration fewer), ``mu_init = 1e-4`` and
    ``bound_push = 1e-6`` (a warm start sits near the solution), at most ``max_iter = 50``
    iterations. Chosen against the other two by timing all three on the very same problems (each
    control instant of cases 1-4 solved by each, in alternating order, so that the machine's load
    cancels): CasADi's SQP method with qrqp and an eigenvalue-clipped exact Hessian took 0.99 of
    fatrop's time (1.3 iterations on average against fatrop's 3, each dearer), IPOPT (MUMPS, the
    same options) 1.74; the three voltages agree within 11 mV. Under force pulses up to 0.016 N s (60 episodes) the
    SQP method fell back 33 times in 4 episodes, fatrop 15 times in 2 (both balance 58). A
    Gauss-Newton Hessian (the cost's alone) converges only linearly here, about 0.7 per
    iteration: the curvature of ``cos(theta)(x3) u`` matters. ``"ipopt"`` and ``"sqpmethod"``
    remain selectable; every solver is silenced.

    **Compiled code.** With ``jit=True`` the NLP's functions (cost, constraints, their Jacobian
    and the Lagrangian's Hessian, three quarters of a solve's time on CasADi's virtual machine),
    and the estimator's Gamma and the model step of a cold start, run as C compiled by the
    machine's C compiler, built once per problem and kept in an on-disk
    cache (``ballbeam_gym.controllers._compiled``: the cache's place, its key, the compiler).
    The generated code performs the virtual machine's operations in its order, so the voltages
    are the same to the bit (compared over a 4000-step episode on this project's machine, and on
    every test run on a small problem); a solve of the default NMPC takes about 1.0 ms against
    4.8 ms. The first construction of a problem compiles it: about 25 s for the default NMPC
    (gcc -O1; the horizon and the weights are part of the problem, so each configuration
    compiles once), milliseconds from the cache afterwards. Off by default, so that building an
    NMPC needs no compiler; a policy spec turns it on with ``nmpc:jit=True``.

    **Warm start.** Each row's state holds the last solution (every node's state and voltage). The
    next solve starts from it shifted by one period (the last node repeated, the first replaced by
    the measurement). A row without one (an episode's first solve, or after a fallback) starts
    from the fallback LQR simulated on Phi, which needs fewer iterations than a constant guess
    (9-14 against 12-22 from the starts above and cases 1-2; 11 against 22 from x1 = 0.02 m,
    x3 = 0.09 rad).

    **Fallback.** When the solver fails (no convergence within ``max_iter``, an infeasible problem,
    a non-finite solution or an exception), the voltage is
    ``u_eq(y_d) - K [x1 - y_d, x2, x3, x4] - d̂``, saturated, with K the gain of
    :class:`~ballbeam_gym.controllers.lqr.LQR` at T_s on the same design parameters (its Bryson weights; alone
    it balances cases 1-4). The row's ``fallbacks`` count goes up by one, ``status`` says why
    (:data:`STATUS`), and the next solve starts cold. No NaN leaves the controller.

    **Reference.** Each node k of the horizon (time ``t + k T_s``) has its own setpoint r_k, the
    state it stands for ``[r_k, ṙ_k, -r̈_k / (A g), 0]`` (on the reference, at its rate, at the
    angle that accelerates the ball as the reference does) and voltage ``u_eq(r_k) - d̂``. On
    the benchmark's ``preview`` track the observation carries the next values of y_d and the NMPC
    optimises against them (:meth:`reference_nodes`); on the ``causal`` track it has y_d and its
    exact ẏ_d and extrapolates ``y_d + ẏ_d k T_s``; a ``BallBeam-v0`` observation (y_d alone)
    keeps y_d constant over the horizon. For a constant setpoint the three are the same problem.

    **Hold.** The voltage is computed every ``control_period`` and held over the env's
    ``control_period / dt`` steps in between (zero-order hold, as the shipped agents do).

    **Measurement.** A solve starts from the mean of the ball's position and velocity and of the
    beam's angular velocity over the ``control_period / dt`` samples since the last solve (a
    decimation filter, as the rig agents' ``"mean"`` observation), the beam's angle from the last
    sample (the encoder is quiet, and the stops act on it). Under the rig's position noise (0.5 mm
    rms, differenced into the velocity estimates) a solve from the last sample alone
    (``measurement="last"``) held each sample's noise for 20 ms: it balanced none of the holdout
    suite's 60 rig episodes (the ball wandering by 5-7 mm) against all six of the first six with
    the mean; neither lower weights nor a model-based blend of prediction and sample helped. On
    noise-free cases 1-4 the two agree to 0.01 s of settling.

    State columns (:attr:`state_fields`): ``initialised``, ``hold_count``, ``held_voltage`` (V),
    ``fallbacks`` (per episode, cumulative), ``status`` (:data:`STATUS`), ``iterations`` (of the
    last solve), ``d_hat`` (V), ``x1_prev``..``x4_prev`` (the state at the last solve),
    ``has_guess``, ``window_n``, ``window_x1``, ``window_x2``, ``window_x4`` (the samples since
    the last solve: count and sums), and the last predicted trajectory ``x{i}_{k}`` (i = 1..4, k = 0..N) and
    ``u_{k}`` (k = 0..N-1), the next warm start (:meth:`solution` reshapes it).

    Args:
        params: the parameters the controller designs with (default: Table I).
        dt: the env's control period (s); must divide ``control_period``.
        control_period: the NMPC's own period T_s (s).
        horizon: N, the number of control periods predicted.
        q: the diagonal of Q, for ``[x1 - y_d, x2, x3, x4]``.
        r: the voltage weight.
        x1_margin: delta1 (m): the ball is kept in ``[delta1, l - delta1]`` (soft).
        x3_margin: delta3 (rad): the beam is kept within ``x3_stop - delta3`` (soft).
        slack_weights: ``(rho1, rho2)``, the linear and quadratic penalties of the margins.
        estimator_gain: kappa in [0, 1]; 0 switches the estimator off (d̂ = 0).
        d_max: bound on |d̂| (V).
        measurement: what a solve starts from: ``"mean"`` (the mean of x1, x2 and x4 over the
            samples since the last solve, x3 the last sample; see **Measurement**) or
            ``"last"`` (the last sample of every state).
        rk4_substeps: RK4 steps per control period in the prediction model.
        model: the prediction model, ``"nominal"`` (7), ``"simplified"`` (8) or
            ``"consistent"`` (this project's power-consistent plant).
        design_target: the setpoint (m) where the terminal cost is computed.
        reference: how the setpoint over the horizon is formed (**Reference**): ``"auto"``
            (the observation's preview if it has one, else the extrapolation of y_d and ẏ_d if it
            carries them, else a constant y_d), ``"preview"``, ``"extrapolate"`` or
            ``"constant"``.
        preview_dt: the spacing of the observation's preview (s), the env's ``preview_dt``.
        plant_parameters: fields of :data:`~ballbeam_gym.params.COEFFICIENT_FIELDS` left as
            parameters of the NLP, built once: :meth:`set_plant` gives them values (the benchmark's
            oracle knows each episode's plant). Empty: the design parameters throughout.
        solver: ``"fatrop"``, ``"ipopt"`` or ``"sqpmethod"`` (with qrqp).
        max_iter: the solver's iteration limit, in ``[1, MAX_SOLVER_ITERATIONS]``; beyond it the
            fallback acts.
        solver_options: further options of the solver, on top of the NMPC's own (above): for
            fatrop and IPOPT the plugin's own options (``{"tol": 1e-8}``), for sqpmethod CasADi's
            options of ``sqpmethod`` (``"qpsol_options"`` adds to the NMPC's qrqp settings). The
            iteration limit is ``max_iter``'s alone. Each option is tried on a small problem at
            construction: a name or a value the solver does not accept is refused there, by name.
        jit: run the NLP's functions as compiled C (**Compiled code**): the same voltages, a
            solve about four times faster, after one compile per problem (cached on disk).
        backend: the integrator of the estimator's prediction, as the env's: ``"auto"`` (Numba
            when it is installed), ``"numba"`` or ``"python"``; the same numbers.

    Sizes (docs/limits.md): ``horizon`` in ``[1, MAX_HORIZON]`` = [1, 200], ``rk4_substeps`` in
    ``[1, MAX_RK4_SUBSTEPS]`` = [1, 20], their product at most ``MAX_PREDICTION_STEPS`` = 1000,
    all checked before anything is built.

    Raises:
        ImportError: without CasADi (or its solver plugin), naming the extra to install.
        ValueError: for a bad argument, naming it and the valid values; for a solver option the
            solver refuses, naming the option and CasADi's reason.
        RuntimeError: when CasADi cannot build the solver from valid arguments, with its reason.

    Search space (``search_space``, for ``scripts/tune.py``): the horizon N in [8, 30] periods
    and the diagonal of Q and r, each within a decade and a half either side of the defaults
    (q1 in [30, 3e4], q2 and q3 in [3, 3000], q4 in [0.03, 30], r in [2e-3, 2]), on log scales.

    Example:
        >>> from controllers import NMPC
        >>> ctrl = NMPC(dt=0.001)
        >>> u, state = ctrl.predict([0.38, 0.0, 0.0, 0.0, 0.2])
    """

    search_space: ClassVar[tuple[Dimension, ...]] = (
        Dimension("horizon", 8, 30, integer=True),
        Dimension("q1", 30.0, 3e4, log=True, argument="q", index=0),
        Dimension("q2", 3.0, 3000.0, log=True, argument="q", index=1),
        Dimension("q3", 3.0, 3000.0, log=True, argument="q", index=2),
        Dimension("q4", 0.03, 30.0, log=True, argument="q", index=3),
        Dimension("r", 2e-3, 2.0, log=True),
    )

    def __init__(
        self,
        params: BallBeamParams | None = None,
        dt: float = 0.001,
        control_period: float = 0.02,
        horizon: int = 15,
        q: tuple[float, float, float, float] = (1000.0, 100.0, 100.0, 1.0),
        r: float = 1.0 / 16.0,
        x1_margin: float = 0.01,
        x3_margin: float = 0.005,
        slack_weights: tuple[float, float] = (1e3, 1e5),
        estimator_gain: float = 0.2,
        d_max: float = 2.0,
        measurement: str = "mean",
        rk4_substeps: int = 2,
        model: str = "nominal",
        design_target: float = 0.2,
        solver: str = "fatrop",
        max_iter: int = 50,
        solver_options: dict[str, Any] | None = None,
        reference: str = "auto",
        preview_dt: float = 0.02,
        plant_parameters: tuple[str, ...] = (),
        jit: bool = False,
        backend: str = "auto",
    ) -> None:
        super().__init__(params, dt)
        self.jit = flag(jit, "NMPC jit")
        #: The estimator's integrator, as the env's ``backend`` (see **Offset-free**).
        self.backend = resolve_backend(backend)
        self._integrate: Any = integrate
        if self.backend == "numba":
            from ballbeam_gym._numba import integrate_scalar

            self._integrate = integrate_scalar
        plant_parameters = tuple(plant_parameters)
        unknown = sorted(set(plant_parameters) - set(COEFFICIENT_FIELDS))
        if unknown or len(set(plant_parameters)) != len(plant_parameters):
            raise ValueError(
                f"plant_parameters must be distinct fields among {list(COEFFICIENT_FIELDS)}, got "
                f"{describe(plant_parameters)}"
            )
        self.plant_parameters = plant_parameters
        if not isinstance(reference, str) or reference not in REFERENCES:
            raise ValueError(
                f"unknown reference {describe(reference)}; valid are {list(REFERENCES)}"
            )
        self.reference = reference
        self.preview_dt = check_dt(preview_dt, "preview_dt")
        p = self.params
        self.control_period = check_dt(control_period)
        ratio = self.control_period / self.dt
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"dt = {self.dt} s must divide control_period = {self.control_period} s "
                "(a whole number of env steps per control period)"
            )
        #: env steps per control period (the zero-order hold).
        self.hold = round(ratio)
        self.horizon = integer(
            horizon, "NMPC horizon", low=1, high=MAX_HORIZON, why="MAX_HORIZON; docs/limits.md"
        )
        self.rk4_substeps = integer(
            rk4_substeps, "NMPC rk4_substeps", low=1, high=MAX_RK4_SUBSTEPS,
            why="MAX_RK4_SUBSTEPS; docs/limits.md",
        )  # fmt: skip
        steps = self.horizon * self.rk4_substeps
        if steps > MAX_PREDICTION_STEPS:
            raise ValueError(
                f"NMPC horizon * rk4_substeps = {self.horizon} * {self.rk4_substeps} = {steps} RK4 "
                f"steps must be at most {MAX_PREDICTION_STEPS} (MAX_PREDICTION_STEPS: the solver's "
                "expression graph grows with it, about 16 ms of building per step; docs/limits.md)"
            )
        self.max_iter = integer(
            max_iter, "NMPC max_iter", low=1, high=MAX_SOLVER_ITERATIONS,
            why="MAX_SOLVER_ITERATIONS; docs/limits.md",
        )  # fmt: skip
        self.q = reals(q, "NMPC q", size=4, low=0.0)
        self.r = real(r, "NMPC r", low=0.0, low_open=True)
        self.slack_weights = reals(
            slack_weights, "NMPC slack_weights", size=2, low=0.0, low_open=True
        )
        self.x1_margin = real(
            x1_margin, "NMPC x1_margin", low=0.0, high=0.5 * p.l, high_open=True, unit="m",
            why="[0, l/2)",
        )  # fmt: skip
        self.x3_margin = real(
            x3_margin, "NMPC x3_margin", low=0.0, high=p.x3_stop, high_open=True, unit="rad",
            why="[0, x3_stop)",
        )  # fmt: skip
        self.estimator_gain = real(estimator_gain, "NMPC estimator_gain", low=0.0, high=1.0)
        self.d_max = real(d_max, "NMPC d_max", low=0.0, unit="V")
        self.design_target = real(
            design_target, "NMPC design_target", low=0.0, low_open=True, high=p.l,
            high_open=True, unit="m", why="on the beam",
        )  # fmt: skip
        if not isinstance(model, str) or model not in _MODELS:
            raise ValueError(f"unknown model {describe(model)}; valid models are {list(_MODELS)}")
        self.model = model
        if not isinstance(solver, str) or solver not in SOLVERS:
            raise ValueError(
                f"unknown solver {describe(solver)}; valid solvers are {list(SOLVERS)}"
            )
        self.solver = solver
        if not isinstance(measurement, str) or measurement not in MEASUREMENTS:
            raise ValueError(
                f"unknown measurement {describe(measurement)}; valid are {list(MEASUREMENTS)}"
            )
        self.measurement = measurement
        self.solver_options = _solver_options(solver, solver_options)
        #: When a list, every solver call appends its wall time (s) to it (instrumentation for
        #: :func:`ballbeam_gym.lab.nmpc_timing.solve_time_stats`; not episode state).
        self.solve_log: list[float] | None = None

        n = self.horizon
        self.state_fields = (
            "initialised", "hold_count", "held_voltage", "fallbacks", "status", "iterations",
            "d_hat", "x1_prev", "x2_prev", "x3_prev", "x4_prev", "has_guess",
            "window_n", "window_x1", "window_x2", "window_x4",
            *(f"x{i}_{k}" for k in range(n + 1) for i in range(1, _NX + 1)),
            *(f"u_{k}" for k in range(n)),
        )  # fmt: skip
        self._guess_start = self.state_fields.index("x1_0")
        self._window = self.state_fields.index("window_n")
        self._ticks = max(1, round(self.control_period / DT_INTERNAL))
        self._h_fine = self.control_period / self._ticks
        lqr = LQR(p, dt=self.control_period, design_target=self.design_target)
        self._fallback_gain: tuple[float, ...] = tuple(lqr.K.tolist())
        self._check_solver_options(_import_casadi())
        self._build()
        self.set_plant(self.params)

    def set_plant(self, plant: BallBeamParams) -> None:
        """The values of :attr:`plant_parameters` the next solves predict with (and the estimator).

        With ``plant_parameters`` the NLP is built once with those fields as parameters; this sets
        them, e.g. to an episode's true plant (the benchmark's oracle), without rebuilding. The
        other fields stay the design parameters'.

        Raises:
            ValueError: for a ``plant`` that is not a :class:`BallBeamParams`.
        """
        if not isinstance(plant, BallBeamParams):
            raise ValueError(f"plant must be a BallBeamParams, got {describe(plant)}")
        self.plant = plant
        self._plant_values = np.array([float(getattr(plant, f)) for f in self.plant_parameters])
        values = {f: getattr(plant, f) for f in self.plant_parameters}
        #: The model the estimator predicts with: the design model with the plant's values.
        self.estimator_model = (
            BallBeamModel(self.model, dataclasses.replace(self.params, **values))
            if values
            else self.design_model
        )

    # --- construction ----------------------------------------------------------------------------
    def _build(self) -> None:
        """The CasADi functions and the solver, once per object."""
        ca = _import_casadi()
        p, c, n = self.params, self.c, self.horizon
        #: The design model: the public model (ballbeam_gym.model) of the design parameters.
        self.design_model = BallBeamModel(self.model, p)
        h = self.control_period / self.rk4_substeps
        names = self.plant_parameters
        pp = ca.SX.sym("plant", len(names))
        phi_p = casadi_functions(
            self.design_model, self.control_period, h=h, stops=False, parameters=names
        ).phi
        #: Phi(x, u[, p]): the prediction model on the control grid, the public model's step
        #: without the stops' projection (the stops are constraints here); p the values of
        #: :attr:`plant_parameters`, when there are any.
        self.phi = phi_p
        x = ca.SX.sym("x", _NX)
        u = ca.SX.sym("u")

        def step(xk: Any, uk: Any) -> Any:
            return phi_p(xk, uk, pp) if names else phi_p(xk, uk)

        x_next = step(x, u)
        self._gamma = ca.Function(
            "nmpc_gamma", [x, u, pp], [ca.jacobian(x_next, u)], ["x", "u", "p"], ["gamma"]
        )
        self._phi_num = ca.Function("nmpc_phi", [x, u, pp], [x_next])
        jac = ca.Function(
            "linearisation", [x, u, pp], [ca.jacobian(x_next, x), ca.jacobian(x_next, u)]
        )
        # The cost's steady voltage with the plant's coefficients (symbols of pp where chosen).
        c_plant = (
            BallBeamModel(self.model, p, symbols={f: pp[i] for i, f in enumerate(names)}).c
            if names
            else c
        )

        x_eq = [self.design_target, 0.0, 0.0, 0.0]
        u_eq = float(equilibrium_voltage(self.design_target, 0.0, c))
        design_values = [float(getattr(p, f)) for f in names]
        a_d, b_d = (m.full() for m in jac(x_eq, u_eq, design_values))
        q_m, r_m = np.diag(self.q), np.array([[self.r]])
        #: P, the terminal weight: the discrete Riccati solution at the design target.
        self.P = solve_discrete_are(a_d, b_d, q_m, r_m)

        # Decision variables stage by stage, [x_k, u_k, s_k], as fatrop needs them. The
        # parameters: x(t), d̂, and the reference at every node: r_k, its rate and acceleration.
        core = ca.SX.sym("p", _NX + 1 + 3 * (n + 1))
        par = ca.vertcat(core, pp)
        x0, d_hat = core[:_NX], core[_NX]
        refs = core[_NX + 1 :]
        r_k, rdot_k, rddot_k = refs[: n + 1], refs[n + 1 : 2 * (n + 1)], refs[2 * (n + 1) :]
        rho1, rho2 = self.slack_weights
        x1_lo, x1_hi = self.x1_margin, p.l - self.x1_margin
        x3_soft = p.x3_stop - self.x3_margin
        inf = ca.inf
        w, lbw, ubw, g, lbg, ubg = [], [], [], [], [], []
        cost = 0
        nu: list[int] = []
        xk_list = [ca.SX.sym(f"x_{k}", _NX) for k in range(n + 1)]
        uk_list = [ca.SX.sym(f"u_{k}") for k in range(n)]
        sk_list = [ca.SX.sym(f"s_{k}", 2) for k in range(n + 1)]
        ix, iu, i_s, ng = [], [], [], []
        offset = 0
        for k in range(n + 1):
            xk = xk_list[k]
            ix.append(offset)
            w.append(xk)
            offset += _NX
            if k == 0:
                lbw += [-inf] * _NX
                ubw += [inf] * _NX
            else:
                lbw += [-inf, -inf, -p.x3_stop, -inf]
                ubw += [inf, inf, p.x3_stop, inf]
            width = 0
            if k < n:
                iu.append(offset)
                w.append(uk_list[k])
                lbw.append(-p.u_max)
                ubw.append(p.u_max)
                offset += 1
                width += 1
            if k > 0:
                sk = sk_list[k]
                i_s.append(offset)
                w.append(sk)
                lbw += [0.0, 0.0]
                ubw += [inf, inf]
                offset += 2
                width += 2
            nu.append(width)
            # The state that follows the reference: on it, at its rate, at the angle that
            # accelerates the ball as the reference does (as LQR's feedforward).
            x_s = ca.vertcat(r_k[k], rdot_k[k], -rddot_k[k] / (c.A * c.g), 0.0)
            e = xk - x_s
            if k < n:
                u_s = equilibrium_voltage(r_k[k], 0.0, c_plant) - d_hat
                cost += ca.bilin(q_m, e, e) + self.r * (uk_list[k] - u_s) ** 2
                g.append(xk_list[k + 1] - step(xk, uk_list[k] + d_hat))
                lbg += [0.0] * _NX
                ubg += [0.0] * _NX
            else:
                cost += ca.bilin(self.P, e, e)
            if k == 0:
                g.append(xk - x0)
                lbg += [0.0] * _NX
                ubg += [0.0] * _NX
            else:
                g.append(ca.vertcat(xk[0] + sk[0], xk[0] - sk[0], xk[2] + sk[1], xk[2] - sk[1]))
                lbg += [x1_lo, -inf, -x3_soft, -inf]
                ubg += [inf, x1_hi, inf, x3_soft]
                cost += rho1 * (sk[0] + sk[1]) + rho2 * (sk[0] ** 2 + sk[1] ** 2)
            ng.append(_NX)
        nlp = {"x": ca.vertcat(*w), "p": par, "f": cost, "g": ca.vertcat(*g)}
        self._ix = np.array(ix)[:, None] + np.arange(_NX)
        self._iu = np.array(iu)
        self._is = np.array(i_s)
        self._lbw, self._ubw = np.array(lbw), np.array(ubw)
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        self._nw = int(nlp["x"].shape[0])
        self._x1_soft = (x1_lo, x1_hi)
        self._x3_soft = x3_soft
        self._structure = {"N": n, "nx": [_NX] * (n + 1), "nu": nu, "ng": ng}
        if not ca.has_nlpsol(self.solver):
            raise ImportError(
                f"this CasADi ({ca.__version__}) has no {self.solver!r} plugin; "
                f'pip install -U "ballbeam-tsfadsc[mpc]" or choose another of {list(SOLVERS)}'
            )
        equality = [bool(lo == hi) for lo, hi in zip(self._lbg, self._ubg, strict=True)]
        structure = {"structure_detection": "manual", "equality": equality, **self._structure}
        try:
            options = self._options(self.solver_options, structure)
            self._nlpsol = ca.nlpsol("nmpc", self.solver, nlp, options)
        except RuntimeError as err:
            raise RuntimeError(
                f"NMPC: CasADi could not build the {self.solver} solver: {_casadi_reason(err)}"
            ) from err
        if self.jit:
            self._nlpsol, (self._gamma, self._phi_num) = compiled_nlpsol(
                ca, self._nlpsol, "ballbeam_nmpc", self.solver, options,
                functions=[self._gamma, self._phi_num],
            )  # fmt: skip
        # Called through buffers: the bounds written once, the multipliers' starts left at 0 (as
        # a call that does not give them), Gamma's inputs and output as arrays.
        self._solver = _Buffered(
            self._nlpsol, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg, ubg=self._ubg
        )
        self._gamma_buffer = _Buffered(self._gamma)

    def _options(self, extra: Mapping[str, Any], structure: dict[str, Any]) -> dict[str, Any]:
        """The solver's options: silent, bounded iterations, warm-start friendly, plus ``extra``.

        Args:
            extra: options on top of the NMPC's own (the ``solver_options`` argument, checked).
            structure: fatrop's description of the problem's stages (ignored by the others).
        """
        common: dict[str, Any] = {"print_time": False, "expand": True}
        if self.solver == "fatrop":
            inner = {"print_level": 0, "tol": 1e-4, "mu_init": 1e-4, "bound_push": 1e-6,
                     "max_iter": self.max_iter, **extra}  # fmt: skip
            return {**common, **structure, "fatrop": inner}
        if self.solver == "ipopt":
            inner = {"print_level": 0, "sb": "yes", "tol": 1e-4, "mu_init": 1e-4,
                     "bound_push": 1e-6, "warm_start_init_point": "yes",
                     "max_iter": self.max_iter, **extra}  # fmt: skip
            return {**common, "ipopt": inner}
        top = {k: v for k, v in extra.items() if k != "qpsol_options"}
        return {
            **common, "print_header": False, "print_iteration": False, "print_status": False,
            "max_iter": self.max_iter, "tol_pr": 1e-6, "tol_du": 1e-4,
            "convexify_strategy": "eigen-clip", "qpsol": "qrqp",
            "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                              "error_on_fail": False, **extra.get("qpsol_options", {})},
            **top,
        }  # fmt: skip

    def _check_solver_options(self, ca: Any) -> None:
        """Try each of ``solver_options`` on a small problem; refuse by name what CasADi refuses.

        fatrop reads its options only when it solves, and an option it does not know fails that
        solve after the options before it (alphabetically) were set and before the others were:
        the first solve falls back and the later ones run without the NMPC's settings. IPOPT and
        sqpmethod check theirs when built, with CasADi's ``RuntimeError``. A solve of the probe
        settles all three the same way, before the NMPC's problem is built.

        Raises:
            ValueError: naming the first option refused and CasADi's reason.
        """
        if not self.solver_options or not ca.has_nlpsol(self.solver):
            return  # nothing to try; or no plugin, which _build reports
        # min u^2 + (x1 - 1)^2 s.t. x1 = x0 + u, x0 = 0: one stage of an optimal control problem.
        x0, u0, x1 = ca.SX.sym("x0"), ca.SX.sym("u0"), ca.SX.sym("x1")
        nlp = {"x": ca.vertcat(x0, u0, x1), "f": u0**2 + (x1 - 1) ** 2,
               "g": ca.vertcat(x1 - x0 - u0, x0)}  # fmt: skip
        structure = {"structure_detection": "auto", "equality": [True, True]}
        for key, value in self.solver_options.items():
            try:
                probe = ca.nlpsol("probe", self.solver, nlp, self._options({key: value}, structure))
                probe(x0=0.0, lbg=0.0, ubg=0.0)
                status = str(probe.stats().get("return_status", ""))
                if "invalid_option" in status.lower():
                    raise RuntimeError(f"the solver returned {status}")
            except RuntimeError as err:
                raise ValueError(
                    f"NMPC solver_options[{key!r}] = {describe(value)} is refused by the "
                    f"{self.solver} solver: {_casadi_reason(err)}"
                ) from None

    # --- one control step ----------------------------------------------------------------------
    def _cold_guess(
        self, x0: np.ndarray, y_d: float, d_hat: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """A start without a previous solution: the fallback LQR simulated on the model."""
        xs = np.empty((self.horizon + 1, _NX))
        us = np.empty(self.horizon)
        xs[0] = x0
        for k in range(self.horizon):
            us[k] = self._fallback_voltage(xs[k].tolist(), y_d, d_hat)
            xs[k + 1] = self._phi_num(xs[k], us[k] + d_hat, self._plant_values).full().ravel()
        return xs, us

    def _guess(self, x0: np.ndarray, y_d: float, d_hat: float, row: list[float]) -> np.ndarray:
        """The initial guess: the row's last solution shifted by one period, or a cold start."""
        n, start = self.horizon, self._guess_start
        if row[self.state_fields.index("has_guess")] > 0.5:
            flat = np.array(row[start:])
            xs = flat[: (n + 1) * _NX].reshape(n + 1, _NX)
            us = flat[(n + 1) * _NX :]
            xs = np.vstack([xs[1:], xs[-1:]])
            us = np.append(us[1:], us[-1])
            xs[0] = x0
        else:
            xs, us = self._cold_guess(x0, y_d, d_hat)
        w = np.zeros(self._nw)
        w[self._ix] = xs
        w[self._iu] = us
        x1_lo, x1_hi = self._x1_soft
        s1 = np.maximum(0.0, np.maximum(x1_lo - xs[1:, 0], xs[1:, 0] - x1_hi))
        s3 = np.maximum(0.0, np.abs(xs[1:, 2]) - self._x3_soft)
        w[self._is] = s1
        w[self._is + 1] = s3
        return np.minimum(np.maximum(w, self._lbw), self._ubw)

    def _estimate(self, x: list[float], d_hat: float, row: list[float]) -> float:
        """The disturbance estimate after the one-step prediction error (see the class doc)."""
        if self.estimator_gain == 0.0:
            return 0.0
        f = self.state_fields
        x_prev = row[f.index("x1_prev") : f.index("x4_prev") + 1]
        u_prev = row[f.index("held_voltage")] + d_hat
        m, n = self.estimator_model, self._ticks
        # BallBeamModel.phi(x_prev, u_prev, control_period, h=_h_fine) on the env's integrator
        predicted = self._integrate(
            m.code, *x_prev, u_prev, 0, n, (0, n, 0.0), m.c, m.omega, self._h_fine,
            m.params.x3_stop,
        )[:_NX]  # fmt: skip
        gamma = self._gamma_buffer(x=x_prev, u=u_prev, p=self._plant_values)["gamma"]
        error = np.asarray(x) - np.asarray(predicted)
        step = self.estimator_gain * float(gamma @ error) / float(gamma @ gamma)
        if not math.isfinite(step):
            return d_hat
        return min(max(d_hat + step, -self.d_max), self.d_max)

    def reference_nodes(self, observation: list[float]) -> np.ndarray:
        """The setpoint at the horizon's nodes ``t + k T_s``, k = 0..N: ``(3, N + 1)`` rows r, ṙ, r̈.

        From the observation (see **Reference**): its preview (``BallBeam-v1`` with
        ``preview_steps``, spaced ``preview_dt``), linearly interpolated onto the nodes and held
        beyond its end; or, causal, ``y_d + ẏ_d k T_s`` (clipped to the beam); or a constant
        ``y_d`` for a ``BallBeam-v0`` observation. Rates and accelerations of a preview are its
        differences on the node grid (the first node's are the observation's own).
        """
        n, ts = self.horizon, self.control_period
        y_d = observation[4]
        has_rates = len(observation) >= 7
        preview = observation[7:]
        mode = self.reference
        if mode == "auto":
            mode = "preview" if preview else ("extrapolate" if has_rates else "constant")
        times = ts * np.arange(n + 1)
        out = np.zeros((3, n + 1))
        if mode == "preview" and preview:
            grid = self.preview_dt * np.arange(len(preview) + 1)
            out[0] = np.interp(times, grid, [y_d, *preview])
            out[1, 1:-1] = (out[0, 2:] - out[0, :-2]) / (2.0 * ts)
            out[1, -1] = (out[0, -1] - out[0, -2]) / ts
            out[2, 1:-1] = (out[0, 2:] - 2.0 * out[0, 1:-1] + out[0, :-2]) / ts**2
        elif mode in ("preview", "extrapolate") and has_rates:
            margin = self.x1_margin
            out[0] = np.clip(y_d + observation[5] * times, margin, self.params.l - margin)
            out[1] = np.where(out[0] == y_d + observation[5] * times, observation[5], 0.0)
        else:
            out[0] = y_d
        if has_rates:
            out[1, 0], out[2, 0] = observation[5], observation[6]
        return out

    def _solve(
        self, x: list[float], refs: np.ndarray, d_hat: float, row: list[float]
    ) -> tuple[int, float, np.ndarray | None]:
        """One NLP solve: ``(status, iterations, the solution or None if it failed)``."""
        x0 = np.asarray(x)
        guess = self._guess(x0, float(refs[0, 0]), d_hat, row)
        start = time.perf_counter()
        try:
            sol = self._solver(x0=guess, p=np.r_[x0, d_hat, refs.ravel(), self._plant_values])
            stats = self._solver.stats()
        except RuntimeError:
            sol, stats = None, {"success": False, "return_status": "exception"}
        if self.solve_log is not None:
            self.solve_log.append(time.perf_counter() - start)
        iterations = float(stats.get("iter_count", 0))
        if sol is None:
            return _ERROR, iterations, None
        w = np.array(sol["x"])
        status = _status_of(stats)
        if status == _SOLVED and not np.isfinite(w).all():
            status = _ERROR
        return status, iterations, (w if status == _SOLVED else None)

    def _law(
        self, x1: Any, x2: Any, x3: Any, x4: Any, y_d: Any, yd_dot: Any, yd_ddot: Any, *state: Any
    ) -> tuple[Any, ...]:
        """One env step of one row (a v1 observation without preview); see :meth:`_row`."""
        return self._row([x1, x2, x3, x4, y_d, yd_dot, yd_ddot], list(state))

    def _act_one(self, obs: list[float], row: list[float]) -> tuple[float, list[float]]:
        """One observation: :meth:`_row`, which reads the whole observation (its preview too)."""
        out = self._row(obs, row)
        return float(out[0]), [float(v) for v in out[1:]]

    def _row(self, obs: list[float], state: list[float]) -> tuple[Any, ...]:
        """One env step of one row: :meth:`_act` on a batch of one, as ``(u, *row)`` floats."""
        u, rows = self._act(np.array([obs], dtype=np.float64), np.array([state], dtype=np.float64))
        return (float(u[0]), *rows[0].tolist())

    def _decide(self, obs: list[float], row: list[float]) -> tuple[Any, ...]:
        """A decision of one row whose window already holds this step's sample: ``(u, *row)``.

        Every CasADi call of a decision (the estimate, the guess, the solve, its solution) must
        run inside :func:`_signals_after_solve`, not the solve alone: a CasADi call outside the
        hold may drop a Ctrl-C. :meth:`_act` holds the signals once for all the rows that decide
        at a step.
        """
        x1, x2, x3, x4, y_d = obs[:5]
        f = self.state_fields
        w0 = self._window
        initialised = row[0]
        if self.measurement == "mean":
            n = row[w0]
            x = [row[w0 + 1] / n, row[w0 + 2] / n, x3, row[w0 + 3] / n]
        else:
            x = [x1, x2, x3, x4]
        row[w0 : w0 + 4] = [0.0, 0.0, 0.0, 0.0]
        d_hat = row[f.index("d_hat")]
        if initialised > 0.5:
            d_hat = self._estimate(x, d_hat, row)
        status, iterations, w = self._solve(x, self.reference_nodes(obs), d_hat, row)
        if w is None:
            u = self._fallback_voltage(x, y_d, d_hat)
            row[f.index("fallbacks")] += 1.0
            row[f.index("has_guess")] = 0.0
        else:
            u = float(w[self._iu[0]])
            row[f.index("has_guess")] = 1.0
            row[self._guess_start :] = [*w[self._ix].ravel().tolist(), *w[self._iu].tolist()]
        u = min(max(u, -self.u_max), self.u_max)
        row[0], row[1], row[2] = 1.0, float(self.hold - 1), u
        row[f.index("status")] = float(status)
        row[f.index("iterations")] = iterations
        row[f.index("d_hat")] = d_hat
        row[f.index("x1_prev") : f.index("x4_prev") + 1] = x
        return (u, *row)

    def _fallback_voltage(self, x: list[float], y_d: float, d_hat: float) -> float:
        """The safe law: ``u_eq(y_d) - K [x1 - y_d, x2, x3, x4] - d̂``, saturated.

        K is the gain of :class:`~ballbeam_gym.controllers.lqr.LQR` at the control period on the same design
        parameters (its Bryson weights).
        """
        k1, k2, k3, k4 = self._fallback_gain
        u_eq = equilibrium_voltage(y_d, 0.0, self.c)
        u = u_eq - (k1 * (x[0] - y_d) + k2 * x[1] + k3 * x[2] + k4 * x[3]) - d_hat
        return min(max(u, -self.u_max), self.u_max) if math.isfinite(u) else 0.0

    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch; one observation is a batch of one (:meth:`_row`).

        The window's sums and the hold counts of every row at once, then the deciding rows one
        after the other (:meth:`_decide`).
        """
        rows = np.array(rows, dtype=np.float64)
        w0 = self._window
        rows[:, w0] += 1.0
        rows[:, w0 + 1] += obs[:, 0]
        rows[:, w0 + 2] += obs[:, 1]
        rows[:, w0 + 3] += obs[:, 3]
        held = (rows[:, 0] > 0.5) & (rows[:, 1] > 0.5)
        rows[held, 1] -= 1.0
        u = rows[:, 2].copy()
        deciding = np.flatnonzero(~held).tolist()
        if deciding:
            with _signals_after_solve():  # once for the batch's decisions (see _decide)
                for i in deciding:
                    out = self._decide(obs[i].tolist(), rows[i].tolist())
                    u[i] = out[0]
                    rows[i] = out[1:]
        return u, rows

    def solution(self, state: np.ndarray, row: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The last predicted trajectory of a row of ``state``.

        Args:
            state: a state returned by :meth:`predict`.
            row: which row.

        Returns:
            ``(x, u)``: the predicted states ``(N + 1, 4)`` and voltages ``(N,)`` of the last
            successful solve (zeros before the first).
        """
        rows = np.atleast_2d(state)
        row = integer(row, "row", low=0, high=rows.shape[0] - 1)
        flat = rows[row, self._guess_start :]
        n = self.horizon
        return flat[: (n + 1) * _NX].reshape(n + 1, _NX), flat[(n + 1) * _NX :]

    def __repr__(self) -> str:
        return (
            f"NMPC(dt={self.dt}, control_period={self.control_period}, horizon={self.horizon}, "
            f"solver={self.solver!r}, jit={self.jit})"
        )


def _solver_options(solver: str, options: Any) -> dict[str, Any]:
    """The ``solver_options`` argument, checked for its form (the names are probed later)."""
    if options is None:
        return {}
    checked = dict(mapping(options, "NMPC solver_options"))
    if "max_iter" in checked:
        raise ValueError(
            "NMPC solver_options['max_iter'] is the max_iter argument's: use NMPC(max_iter=...)"
        )
    if "qpsol_options" in checked:
        if solver != "sqpmethod":
            raise ValueError(
                f"NMPC solver_options['qpsol_options'] belongs to sqpmethod, not {solver}"
            )
        checked["qpsol_options"] = dict(
            mapping(checked["qpsol_options"], "NMPC solver_options['qpsol_options']")
        )
    return checked


def _casadi_reason(err: RuntimeError) -> str:
    """The reason of a CasADi error, without its call chain and source paths, with its suggestions."""
    lines = [re.sub(r"^\S*\.cpp:\d+: ", "", line.strip()) for line in str(err).splitlines()]
    noise = ("Error in Function::call", "Error calling", ">", "Did you mean", "Use print_options")
    reasons = [line for line in lines if line and not line.startswith(noise)]
    if not reasons:
        return str(err)
    reason = reasons[0]
    if (
        reason.endswith(":") and len(reasons) > 1
    ):  # 'Assertion "is_double()" failed:' + 'type mismatch'
        reason = f"{reason} {reasons[1]}"
    suggestions = re.findall(r'^> "(\w+)"', "\n".join(lines), flags=re.MULTILINE)
    if suggestions:
        reason += f" (did you mean one of {suggestions}?)"
    return reason
