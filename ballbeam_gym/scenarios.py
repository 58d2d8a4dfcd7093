"""The paper's cases 1-4 and how an episode's initial state, ball, setpoint and disturbance are chosen.

Shared by :class:`~ballbeam_gym.env.BallBeamEnv` and :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`
so that an env and a vector-env row given the same generator draw the same episode.

| Case | x(0)                    | Ball    | Disturbance                        |
|------|-------------------------|---------|------------------------------------|
| 1    | [0.38, 0, 0, 0]         | nominal | none                               |
| 2    | [0.38, 0, -0.0873, 0]   | nominal | none                               |
| 3    | [0.38, 0, 0, 0]         | small   | none                               |
| 4    | [0.38, 0, 0, 0]         | small   | :data:`~ballbeam_gym.disturbances.CASE4_DISTURBANCE` at t = 10 s |

The setpoint is y_d = 0.2 m in every case (Section V-A).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .disturbances import (
    CASE4_DISTURBANCE,
    Disturbance,
    NoDisturbance,
    RandomPulse,
    resolve_disturbance,
)
from .params import NOMINAL_BALL, SMALL_BALL, Ball, BallBeamParams, resolve_ball

__all__ = [
    "CASES",
    "RESET_OPTIONS",
    "X2_MAX",
    "X4_MAX",
    "Case",
    "Scenario",
    "ScenarioConfig",
    "validate_target",
    "validate_x0",
]

#: Bound on |x2| (m/s) of the observation space and of an initial state. A ball rolling the whole
#: beam on a stop reaches 0.72 m/s; the rest is room for disturbances.
X2_MAX = 3.0
#: Bound on |x4| (rad/s) of the observation space and of an initial state. Back-EMF damping limits
#: the beam to about (C u_max + E + F l) / D = 2.3 rad/s at 12 V.
X4_MAX = 10.0
#: The setpoint of Section V-A (m).
DEFAULT_TARGET = 0.2
#: Keys a ``reset(options=...)`` may hold.
RESET_OPTIONS = ("case", "x0", "ball", "target", "disturbance")
_RESET_OPTION_SET = frozenset(RESET_OPTIONS)
_NO_OPTIONS: Mapping[str, Any] = {}
_NO_DISTURBANCE = NoDisturbance()


@dataclass(frozen=True)
class Case:
    """One of the paper's simulation cases (Section V-A).

    Attributes:
        number: 1-4.
        x0: initial state ``[x1 m, x2 m/s, x3 rad, x4 rad/s]``.
        ball: the ball.
        disturbance: the external force profile.
        description: one line for tables and plots.
    """

    number: int
    x0: tuple[float, float, float, float]
    ball: Ball
    disturbance: Disturbance
    description: str


CASES: dict[int, Case] = {
    1: Case(1, (0.38, 0.0, 0.0, 0.0), NOMINAL_BALL, NoDisturbance(), "nominal ball"),
    2: Case(
        2, (0.38, 0.0, -0.0873, 0.0), NOMINAL_BALL, NoDisturbance(), "nominal ball, beam tilted"
    ),
    3: Case(3, (0.38, 0.0, 0.0, 0.0), SMALL_BALL, NoDisturbance(), "small ball"),
    4: Case(4, (0.38, 0.0, 0.0, 0.0), SMALL_BALL, CASE4_DISTURBANCE, "small ball, disturbance"),
}


def _case(case: Any) -> Case:
    if isinstance(case, bool) or not isinstance(case, (int, np.integer)) or int(case) not in CASES:
        raise ValueError(f"unknown case {case!r}; valid cases are {sorted(CASES)} or None")
    return CASES[int(case)]


def validate_x0(x0: Any, params: BallBeamParams) -> tuple[float, float, float, float]:
    """Check an initial state against the beam and the state bounds.

    Args:
        x0: ``[x1, x2, x3, x4]``.
        params: the plant, for the beam length and the stops.

    Returns:
        The state as a tuple of floats.

    Raises:
        ValueError: naming the offending component and its valid range.
    """
    arr = np.asarray(x0, dtype=np.float64)
    if arr.shape != (4,):
        raise ValueError(f"x0 must have 4 components [x1, x2, x3, x4], got shape {arr.shape}")
    bounds = (
        ("x1", 0.0, params.l, "m (on the beam)"),
        ("x2", -X2_MAX, X2_MAX, "m/s"),
        ("x3", -params.x3_stop, params.x3_stop, "rad (between the beam's stops)"),
        ("x4", -X4_MAX, X4_MAX, "rad/s"),
    )
    for value, (name, lo, hi, unit) in zip(arr.tolist(), bounds, strict=True):
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"x0 {name} = {value!r} is outside [{lo}, {hi}] {unit}")
    return tuple(float(v) for v in arr)  # type: ignore[return-value]


def validate_target(target: Any, params: BallBeamParams) -> float:
    """Check a setpoint y_d.

    Args:
        target: y_d (m).
        params: the plant, for the beam length.

    Returns:
        The setpoint as a float.

    Raises:
        ValueError: unless ``0 < target < l``.
    """
    try:
        value = float(target)
    except (TypeError, ValueError):
        raise ValueError(f"target must be a number in (0, {params.l}) m, got {target!r}") from None
    if not (math.isfinite(value) and 0.0 < value < params.l):
        raise ValueError(f"target must be a number in (0, {params.l}) m, got {target!r}")
    return value


def _range(name: str, value: Sequence[float], lo: float, hi: float) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
        raise ValueError(f"{name} must satisfy {lo} <= low <= high <= {hi}, got {value!r}")
    return a, b


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one episode.

    Attributes:
        x0: initial state ``(x1 m, x2 m/s, x3 rad, x4 rad/s)``.
        ball: the ball on the beam.
        target: setpoint y_d (m).
        disturbance: the external force profile.
        case: the paper's case number, or ``None``.
    """

    x0: tuple[float, float, float, float]
    ball: Ball
    target: float
    disturbance: Disturbance
    case: int | None


class ScenarioConfig:
    """An env's settings for drawing episodes, validated once at construction.

    Args:
        params: the plant (for the beam length, the stops and the default ball).
        case: the paper's case 1-4 as the default episode, or ``None`` for random starts.
        x0: fixed initial state, overriding the case's or the random one.
        ball: fixed ball (see :func:`~ballbeam_gym.params.resolve_ball`), overriding the case's.
        target: y_d (m), or ``"random"`` for a uniform draw from ``target_range``.
        disturbance: profile or sampler (see :func:`~ballbeam_gym.disturbances.resolve_disturbance`)
            overriding the case's; ``None`` keeps the case's (none without a case).
        randomize_ball: draw mass and radius uniformly from the ranges at each reset without a case
            and without a fixed ball; the inertia follows with the nominal factor.
        ball_mass_range: range of m_B (kg).
        ball_radius_range: range of R (m).
        x0_low: lower corner of the random initial state.
        x0_high: upper corner of the random initial state.
        target_range: range of a random setpoint (m).
    """

    def __init__(
        self,
        params: BallBeamParams,
        *,
        case: int | None = None,
        x0: Sequence[float] | None = None,
        ball: Any = None,
        target: float | str = DEFAULT_TARGET,
        disturbance: Any = None,
        randomize_ball: bool = False,
        ball_mass_range: Sequence[float] = (0.018, 0.032),
        ball_radius_range: Sequence[float] = (0.008, 0.010),
        x0_low: Sequence[float] = (0.05, 0.0, -0.08, 0.0),
        x0_high: Sequence[float] = (0.35, 0.0, 0.08, 0.0),
        target_range: Sequence[float] = (0.1, 0.3),
    ) -> None:
        self.params = params
        self._params_ball = params.ball
        self.case = None if case is None else _case(case).number
        self.x0 = None if x0 is None else validate_x0(x0, params)
        self.ball = None if ball is None else resolve_ball(ball)
        self.target_is_random = isinstance(target, str) and target == "random"
        self.target = DEFAULT_TARGET if self.target_is_random else validate_target(target, params)
        self.disturbance = None if disturbance is None else resolve_disturbance(disturbance)
        self.randomize_ball = bool(randomize_ball)
        self.ball_mass_range = _range("ball_mass_range", ball_mass_range, 1e-6, 10.0)
        self.ball_radius_range = _range("ball_radius_range", ball_radius_range, 1e-5, 0.5)
        self.target_range = _range("target_range", target_range, 1e-6, params.l - 1e-6)
        low = validate_x0(x0_low, params)
        high = validate_x0(x0_high, params)
        if any(a > b for a, b in zip(low, high, strict=True)):
            raise ValueError(f"x0_low must be <= x0_high componentwise, got {low} and {high}")
        self.x0_low = np.array(low)
        self.x0_high = np.array(high)

    def draw(self, rng: np.random.Generator, options: Mapping[str, Any] | None = None) -> Scenario:
        """The episode for one reset.

        A reset option ``case`` starts from that case and ignores the constructor's ``x0``, ``ball``
        and ``disturbance``; the other options override on top. Without any case the initial state
        is drawn uniformly between ``x0_low`` and ``x0_high``.

        Args:
            rng: the env's seeded generator; the only source of randomness.
            options: reset options, keys among :data:`RESET_OPTIONS`.

        Returns:
            The scenario.

        Raises:
            ValueError: for an unknown option key or an invalid value; nothing is drawn then.
        """
        options = _NO_OPTIONS if options is None else options
        unknown = options.keys() - _RESET_OPTION_SET
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; valid options are {list(RESET_OPTIONS)}"
            )
        params = self.params
        if "case" in options:
            case = None if options["case"] is None else _case(options["case"]).number
            x0, ball, disturbance = None, None, None
        else:
            case, x0, ball, disturbance = self.case, self.x0, self.ball, self.disturbance
        if "x0" in options:
            x0 = validate_x0(options["x0"], params)
        if "ball" in options:
            ball = resolve_ball(options["ball"])
        if "disturbance" in options:
            disturbance = resolve_disturbance(options["disturbance"])
        target_is_random = self.target_is_random
        target = self.target
        if "target" in options:
            target_is_random = isinstance(options["target"], str) and options["target"] == "random"
            if not target_is_random:
                target = validate_target(options["target"], params)

        the_case = CASES[case] if case is not None else None
        if x0 is None:
            x0 = the_case.x0 if the_case else tuple(rng.uniform(self.x0_low, self.x0_high).tolist())
        if ball is None:
            if the_case:
                ball = the_case.ball
            elif self.randomize_ball:
                mass, radius = rng.uniform(
                    (self.ball_mass_range[0], self.ball_radius_range[0]),
                    (self.ball_mass_range[1], self.ball_radius_range[1]),
                )
                ball = Ball.from_mass_radius(float(mass), float(radius))
            else:
                ball = self._params_ball
        if target_is_random:
            target = float(rng.uniform(*self.target_range))
        if disturbance is None:
            disturbance = the_case.disturbance if the_case else _NO_DISTURBANCE
        if isinstance(disturbance, RandomPulse):
            disturbance = disturbance.sample(rng)
        return Scenario(x0=x0, ball=ball, target=target, disturbance=disturbance, case=case)  # type: ignore[arg-type]
