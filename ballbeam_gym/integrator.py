"""Fixed-step classical RK4 at 1 ms with the beam's stops, the external force and injected uncertainty.

One function, :func:`integrate`, advances a plant (floats) or a batch of plants (arrays) over a
control period of ``n_ticks`` internal steps of ``h = 1 ms`` with the voltage held (zero-order
hold). It serves the single env, the vector env (NumPy or, compiled by Numba, its accelerated
kernel) and the tests. Per internal step:

1. the external force tau_B is sampled at the step's start: a profile is the triple
   ``(start_tick, end_tick, force_n)``, active for ``start_tick <= tick < end_tick`` (see
   :mod:`ballbeam_gym.disturbances`);
2. optional uncertainty terms ``(Delta f_1, ..., Delta f_4)`` of (27) are sampled likewise from a
   callable ``uncertainty(t, x, u)``;
3. one classical RK4 step of the selected model; inside its stages the beam angle is held in
   ``[-x3_stop, x3_stop]`` where the model is evaluated, so that models (7) and ``"consistent"`` are
   never evaluated at or beyond ``asin(d/l)``, where they do not exist;
4. the inelastic stops: an angle past a stop is set to the stop and the outward angular velocity to
   zero.

The ball leaving the beam (``x1`` outside ``[0, l]``) is for the caller to check at the end of the
period; the equations stay finite there.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

from . import _xp as xp
from .dynamics import (
    ball_acceleration,
    beam_acceleration_consistent,
    beam_acceleration_nominal,
    beam_acceleration_simplified,
    modelling_error,
)
from .fuzzy import OMEGA, ball_acceleration_ts
from .params import BallBeamParams, Coefficients, ball_coefficients

__all__ = [
    "CONSISTENT",
    "DT_INTERNAL",
    "FUZZY",
    "MAX_CONTROL_PERIOD_S",
    "MAX_EPISODE_SECONDS",
    "MODELS",
    "NOMINAL",
    "RK4_STABILITY_LIMIT",
    "SIMPLIFIED",
    "apply_stops",
    "check_integrable",
    "integrate",
    "model_code",
    "rk4_step",
    "state_derivative",
]

_INF = float("inf")
#: Internal integration step (s): the rig's 1 ms sampling period.
DT_INTERNAL = 1e-3
#: The longest episode the envs run (s of simulated time): ``episode_seconds <= 3600``. Every
#: suite, test and training run uses 20-40 s; an hour is 3.6 million internal steps, whose tick
#: counts, disturbance times and setpoint profiles are checked against it (docs/limits.md).
MAX_EPISODE_SECONDS = 3600.0
#: The longest control period (s): the envs' ``frame_skip <= 1000`` and every controller's and
#: agent's period. Uncontrolled, the ball rolls off the beam in about a second from a tilted start,
#: and one step runs ``frame_skip`` RK4 steps before it returns (docs/limits.md).
MAX_CONTROL_PERIOD_S = 1.0

NOMINAL = 0  #: model (7)
SIMPLIFIED = 1  #: model (8)
FUZZY = 2  #: T-S model (26)/(27)
CONSISTENT = 3  #: this project's power-consistent plant (not the paper's); see the dynamics module
#: Model names accepted by the environments, with their codes.
MODELS = {"nominal": NOMINAL, "simplified": SIMPLIFIED, "fuzzy": FUZZY, "consistent": CONSISTENT}

#: |h lambda| on the negative real axis beyond which classical RK4 diverges (2.785).
RK4_STABILITY_LIMIT = 2.785
#: The largest h lambda :func:`check_integrable` admits: a margin under the limit.
_STIFFNESS_MAX = 2.5

#: ``uncertainty(t, x, u) -> (df1, df2, df3, df4)``, x the tuple ``(x1, x2, x3, x4)``.
Uncertainty = Callable[[float, tuple[Any, Any, Any, Any], Any], tuple[Any, Any, Any, Any]]


def model_code(model: str) -> int:
    """The integer code of a model name.

    Args:
        model: ``"nominal"`` (7), ``"simplified"`` (8), ``"fuzzy"`` (26)/(27) or ``"consistent"``
            (this project's power-consistent plant).

    Returns:
        Its code.

    Raises:
        ValueError: for any other name.
    """
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; valid models are {list(MODELS)}")
    return MODELS[model]


def state_derivative(
    model: int,
    x1: Any,
    x2: Any,
    x3: Any,
    x4: Any,
    u: Any,
    tau_B: Any,
    c: Coefficients,
    omega: float = OMEGA,
) -> tuple[Any, Any, Any, Any]:
    """Right-hand side of model (7), (8), (26) or the power-consistent plant.

    * ``NOMINAL``: (7) with the external force in the ball row (eq. (3));
    * ``SIMPLIFIED``: (8), likewise;
    * ``FUZZY``: (26), the T-S ball row (25) with the external force as part of Delta f_2 of (27),
      and the beam row (8) + Delta_4 of (10);
    * ``CONSISTENT``: the ball row of (7) and the beam row of
      :func:`~ballbeam_gym.dynamics.beam_acceleration_consistent` (lever by virtual work, rotor
      inertia J_m); this project's model, not the paper's.

    Args:
        model: :data:`NOMINAL`, :data:`SIMPLIFIED`, :data:`FUZZY` or :data:`CONSISTENT`.
        x1: ball position (m).
        x2: ball velocity (m/s).
        x3: beam angle (rad), ``|x3| < asin(d/l)``.
        x4: beam angular velocity (rad/s).
        u: motor voltage (V).
        tau_B: external force on the ball (N).
        c: model coefficients.
        omega: bound on |x4| of the T-S sector of z1 (rad/s); used by ``FUZZY`` only.

    Returns:
        ``(x1', x2', x3', x4')``.
    """
    if model == SIMPLIFIED:
        x2_dot = ball_acceleration(x1, x3, x4, tau_B, c)
        x4_dot = beam_acceleration_simplified(x1, x2, x3, x4, u, c)
    elif model == FUZZY:
        x2_dot = ball_acceleration_ts(x1, x3, x4, tau_B, c, omega)
        x4_dot = beam_acceleration_simplified(x1, x2, x3, x4, u, c) + modelling_error(
            x1, x3, x4, u, c
        )
    elif model == CONSISTENT:
        x2_dot = ball_acceleration(x1, x3, x4, tau_B, c)
        x4_dot = beam_acceleration_consistent(x1, x2, x3, x4, u, c)
    else:
        x2_dot = ball_acceleration(x1, x3, x4, tau_B, c)
        x4_dot = beam_acceleration_nominal(x1, x2, x3, x4, u, c)
    return x2, x2_dot, x4, x4_dot


def _stage(
    model: int,
    x1: Any,
    x2: Any,
    x3: Any,
    x4: Any,
    u: Any,
    tau_B: Any,
    df: tuple[Any, Any, Any, Any],
    c: Coefficients,
    omega: float,
    x3_stop: float,
) -> tuple[Any, Any, Any, Any]:
    """One RK4 stage: the model at the angle held inside the stops, plus the uncertainty terms."""
    d1, d2, d3, d4 = state_derivative(
        model, x1, x2, xp.clip(x3, -x3_stop, x3_stop), x4, u, tau_B, c, omega
    )
    return d1 + df[0], d2 + df[1], d3 + df[2], d4 + df[3]


def rk4_step(
    model: int,
    x1: Any,
    x2: Any,
    x3: Any,
    x4: Any,
    u: Any,
    tau_B: Any,
    df: tuple[Any, Any, Any, Any],
    c: Coefficients,
    omega: float,
    h: float,
    x3_stop: float,
) -> tuple[Any, Any, Any, Any]:
    """One classical fourth-order Runge-Kutta step of length h, inputs held over the step.

    Args:
        model: model code.
        x1: ball position (m).
        x2: ball velocity (m/s).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        u: motor voltage (V).
        tau_B: external force on the ball (N).
        df: additive uncertainty ``(Delta f_1, ..., Delta f_4)`` of (27), held over the step.
        c: model coefficients.
        omega: T-S sector bound (rad/s), ``FUZZY`` only.
        h: step (s).
        x3_stop: stop angle (rad) inside which the model is evaluated.

    Returns:
        The state after the step (stops not yet applied).
    """
    half = 0.5 * h
    a1, a2, a3, a4 = _stage(model, x1, x2, x3, x4, u, tau_B, df, c, omega, x3_stop)
    b1, b2, b3, b4 = _stage(
        model, x1 + half * a1, x2 + half * a2, x3 + half * a3, x4 + half * a4,
        u, tau_B, df, c, omega, x3_stop,
    )  # fmt: skip
    c1, c2, c3, c4 = _stage(
        model, x1 + half * b1, x2 + half * b2, x3 + half * b3, x4 + half * b4,
        u, tau_B, df, c, omega, x3_stop,
    )  # fmt: skip
    d1, d2, d3, d4 = _stage(
        model, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4,
        u, tau_B, df, c, omega, x3_stop,
    )  # fmt: skip
    sixth = h / 6.0
    return (
        x1 + sixth * (a1 + 2.0 * (b1 + c1) + d1),
        x2 + sixth * (a2 + 2.0 * (b2 + c2) + d2),
        x3 + sixth * (a3 + 2.0 * (b3 + c3) + d3),
        x4 + sixth * (a4 + 2.0 * (b4 + c4) + d4),
    )


def apply_stops(x3: Any, x4: Any, x3_stop: float) -> tuple[Any, Any]:
    """Inelastic beam stops at ``+-x3_stop``: angle held at the stop, outward velocity zeroed.

    Args:
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        x3_stop: stop angle (rad).

    Returns:
        ``(x3, x4)`` after the stops.
    """
    x4 = xp.clip(x4, xp.where(x3 < -x3_stop, 0.0, -_INF), xp.where(x3 > x3_stop, 0.0, _INF))
    return xp.clip(x3, -x3_stop, x3_stop), x4


def _uncertainty_terms(
    uncertainty: Uncertainty | None,
    t: Any,
    x: tuple[Any, Any, Any, Any],
    u: Any,
    df: tuple[Any, Any, Any, Any],
) -> tuple[Any, Any, Any, Any]:
    """``uncertainty(t, x, u)``, or ``df`` unchanged without one.

    :func:`integrate` calls it only with an uncertainty; the ``None`` case lets Numba type that call
    when it inlines :func:`integrate` into the vector env's kernel with ``uncertainty=None`` (inlined
    code is typed without pruning the branch; this function, compiled on its own, is pruned).

    Args:
        uncertainty: ``uncertainty(t, x, u) -> (df1, df2, df3, df4)``, or ``None``.
        t: time (s).
        x: the state ``(x1, x2, x3, x4)``.
        u: motor voltage (V).
        df: the terms to keep without an uncertainty.

    Returns:
        ``(Delta f_1, ..., Delta f_4)`` of (27).
    """
    if uncertainty is None:
        return df
    return uncertainty(t, x, u)


def integrate(
    model: int,
    x1: Any,
    x2: Any,
    x3: Any,
    x4: Any,
    u: Any,
    tick: Any,
    n_ticks: int,
    disturbance: tuple[Any, Any, Any],
    c: Coefficients,
    omega: float,
    h: float,
    x3_stop: float,
    uncertainty: Uncertainty | None = None,
) -> tuple[Any, Any, Any, Any, Any]:
    """Advance over one control period of ``n_ticks`` RK4 steps with the voltage held.

    Args:
        model: model code.
        x1: ball position (m).
        x2: ball velocity (m/s).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        u: motor voltage (V), held over the period.
        tick: index of the first internal step (time ``tick * h`` s since reset).
        n_ticks: internal steps in the period (the env's ``frame_skip``).
        disturbance: ``(start_tick, end_tick, force_n)`` of the external force.
        c: model coefficients.
        omega: T-S sector bound (rad/s), ``FUZZY`` only.
        h: internal step (s).
        x3_stop: stop angle (rad).
        uncertainty: optional ``uncertainty(t, x, u) -> (df1, df2, df3, df4)``, sampled at the
            start of each internal step; ``None`` for none.

    Returns:
        ``(x1, x2, x3, x4, stop_ticks)``: the state at the end of the period and the number of
        internal steps that ended with the beam on a stop.
    """
    start, end, force = disturbance
    zero = 0.0 * x1
    df = (zero, zero, zero, zero)
    stop_ticks = 0 * tick
    for k in range(n_ticks):
        tk = tick + k
        tau_B = xp.where((tk >= start) & (tk < end), force, 0.0)
        if uncertainty is not None:
            df = _uncertainty_terms(uncertainty, tk * h, (x1, x2, x3, x4), u, df)
        x1, x2, x3, x4 = rk4_step(model, x1, x2, x3, x4, u, tau_B, df, c, omega, h, x3_stop)
        x3, x4 = apply_stops(x3, x4, x3_stop)
        stop_ticks = stop_ticks + (abs(x3) >= x3_stop)
    return x1, x2, x3, x4, stop_ticks


@functools.lru_cache(maxsize=1024)
def check_integrable(params: BallBeamParams, model: str) -> float:
    """Refuse a plant that classical RK4 at 1 ms cannot integrate.

    The back-EMF damping of the beam is the plant's fastest mode, and RK4 diverges when h times
    its rate passes 2.785 on the real axis. The rate ``-d(x4')/d(x4)`` is evaluated by central
    differences of :func:`state_derivative` with the ball at the pivot (x1 = 0, the smallest beam
    inertia) at 41 beam angles across the stops. Table I gives h lambda = 0.12 under (7) and 1.15
    under the consistent model with J_m = 0 (at the stops, where its damping grows as
    1 / cos^2 theta).

    Args:
        params: the plant.
        model: its model's name.

    Returns:
        The largest ``h lambda`` (-).

    Raises:
        ValueError: when a derived constant is not finite or h lambda exceeds 2.5, naming the
            parameters and the limit.
    """
    code = model_code(model)
    c = ball_coefficients(params, params.ball)
    if not all(math.isfinite(float(v)) for v in c):
        raise ValueError(f"the parameters {params!r} give non-finite model constants {c!r}")
    worst = 0.0
    step = 1e-3
    for k in range(41):
        x3 = params.x3_stop * (k / 20.0 - 1.0)
        _, _, _, up = state_derivative(code, 0.0, 0.0, x3, step, 0.0, 0.0, c)
        _, _, _, down = state_derivative(code, 0.0, 0.0, x3, -step, 0.0, 0.0, c)
        rate = -(up - down) / (2.0 * step)
        if not math.isfinite(rate):
            raise ValueError(f"model {model!r} is not finite at x3 = {x3} rad with {params!r}")
        worst = max(worst, rate * DT_INTERNAL)
    if worst > _STIFFNESS_MAX:
        raise ValueError(
            f"model {model!r} with these parameters has a beam mode of {worst / DT_INTERNAL:.4g} 1/s "
            f"(h lambda = {worst:.3g} at h = 1 ms); RK4 at 1 ms diverges beyond h lambda = "
            f"{RK4_STABILITY_LIMIT}, so it cannot be simulated (admitted: <= {_STIFFNESS_MAX}). "
            f"Check R_a, K_t, K_b, J_b, J_m (got {params!r})"
        )
    return worst
