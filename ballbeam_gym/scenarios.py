"""The paper's cases 1-4 and how an episode's start, ball, setpoint, disturbance and plant are chosen.

Shared by :class:`~ballbeam_gym.env.BallBeamEnv` and :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`
so that an env and a vector-env row given the same generator draw the same episode.

| Case | x(0)                    | Ball    | Disturbance                        |
|------|-------------------------|---------|------------------------------------|
| 1    | [0.38, 0, 0, 0]         | nominal | none                               |
| 2    | [0.38, 0, -0.0873, 0]   | nominal | none                               |
| 3    | [0.38, 0, 0, 0]         | small   | none                               |
| 4    | [0.38, 0, 0, 0]         | small   | :data:`~ballbeam_gym.disturbances.CASE4_DISTURBANCE` at t = 10 s |

The setpoint is y_d = 0.2 m in every case (Section V-A).

Beyond the cases an episode may also vary its plant: the motor constants (``params`` reset option,
or ``randomize_motor`` for domain randomisation) and the model (``model`` reset option, or
``model_mix``). The env's own ``params`` fix the spaces (beam length, stops, supply), so those
fields, and the ball's (given by ``ball``), cannot change per episode.
"""

from __future__ import annotations

import dataclasses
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
    check_ticks,
    resolve_disturbance,
)
from .integrator import check_integrable, model_code
from .params import (
    BALL_MASS_RANGE,
    BALL_RADIUS_RANGE,
    NOMINAL_BALL,
    SMALL_BALL,
    Ball,
    BallBeamParams,
    resolve_ball,
)
from .references import Constant, Ramp, Reference, Sine, Square, reference_from_dict
from .validation import describe, flag, integer, real, reals

__all__ = [
    "CASES",
    "EPISODE_PARAM_FIELDS",
    "RESET_OPTIONS",
    "X2_MAX",
    "X2_OBSERVATION_MAX",
    "X4_MAX",
    "X4_OBSERVATION_MAX",
    "Case",
    "Scenario",
    "ScenarioConfig",
    "validate_params",
    "validate_reference",
    "validate_target",
    "validate_x0",
]

#: Bound on |x2| (m/s) of an initial state. A ball rolling the whole beam on a stop reaches
#: 0.72 m/s; the rest is room for disturbances.
X2_MAX = 3.0
#: Bound on |x4| (rad/s) of an initial state. Back-EMF damping limits the beam to about
#: (C u_max + E + F l) / D = 2.3 rad/s at 12 V, so |x4| never grows beyond max(|x4(0)|, 2.3) under (7).
X4_MAX = 10.0
#: Bound on |x2| (m/s) of the observation. From any valid start the ball stays below it while it is
#: on the beam: gravity on a beam at its stop adds at most 0.1 m/s over the beam's length to
#: X2_MAX, the centripetal term of a beam decaying from X4_MAX a further 0.15 m/s.
X2_OBSERVATION_MAX = 5.0
#: Bound on |x4| (rad/s) of the observation: 2 X4_MAX. The consistent model's lever turns a beam
#: started on its stop at 10 rad/s up to 18 rad/s (the extreme-start test of
#: ``tests/test_hardening.py``); (7), (8) and the T-S model never exceed their start.
X4_OBSERVATION_MAX = 20.0
#: The setpoint of Section V-A (m).
DEFAULT_TARGET = 0.2
#: Keys a ``reset(options=...)`` may hold.
RESET_OPTIONS = ("case", "x0", "ball", "target", "disturbance", "params", "model")
#: The fields of :class:`~ballbeam_gym.params.BallBeamParams` an episode may change (``params``
#: reset option). The beam length, the stops and the supply define the spaces; the ball's fields
#: come from the ``ball`` option.
EPISODE_PARAM_FIELDS = ("m_b", "d", "J_b", "K_b", "K_t", "R_a", "g", "n", "J_m")
#: The motor constants that ``randomize_motor`` scales.
MOTOR_FIELDS = ("K_t", "K_b", "R_a")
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
    try:
        return CASES[integer(case, "case", low=min(CASES), high=max(CASES))]
    except ValueError:
        raise ValueError(
            f"unknown case {describe(case)}; valid cases are {sorted(CASES)} or None"
        ) from None


def validate_x0(x0: Any, params: BallBeamParams) -> tuple[float, float, float, float]:
    """Check an initial state against the beam and the state bounds.

    Args:
        x0: ``[x1, x2, x3, x4]``, real numbers (a list, tuple or array; never strings).
        params: the plant, for the beam length and the stops.

    Returns:
        The state as a tuple of floats.

    Raises:
        ValueError: naming the offending component and its valid range.
    """
    if isinstance(x0, np.ndarray) and x0.ndim == 1 and x0.shape != (4,):
        raise ValueError(f"x0 must have 4 components [x1, x2, x3, x4], got shape {x0.shape}")
    if isinstance(x0, (list, tuple)) and len(x0) != 4:
        raise ValueError(f"x0 must have 4 components [x1, x2, x3, x4], got {describe(x0)}")
    values = reals(x0, "x0", size=4, finite=False)
    bounds = (
        ("x1", 0.0, params.l, "m (on the beam)"),
        ("x2", -X2_MAX, X2_MAX, "m/s"),
        ("x3", -params.x3_stop, params.x3_stop, "rad (between the beam's stops)"),
        ("x4", -X4_MAX, X4_MAX, "rad/s"),
    )
    for value, (name, lo, hi, unit) in zip(values, bounds, strict=True):
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"x0 {name} = {value!r} is outside [{lo}, {hi}] {unit}")
    return values  # type: ignore[return-value]


def validate_target(target: Any, params: BallBeamParams) -> float:
    """Check a constant setpoint y_d.

    Args:
        target: y_d (m), a real number.
        params: the plant, for the beam length.

    Returns:
        The setpoint as a float.

    Raises:
        ValueError: unless ``0 < target < l``.
    """
    try:
        return real(target, "target", low=0.0, high=params.l, low_open=True, high_open=True)
    except ValueError:
        raise ValueError(
            f"target must be a number in (0, {params.l}) m, 'random' or a reference profile, "
            f"got {describe(target)}"
        ) from None


def validate_reference(
    target: Any,
    params: BallBeamParams,
    horizon_s: float | None = None,
    derivative_bounds: tuple[float, float] | None = None,
) -> Reference:
    """Check a setpoint or a setpoint profile against the beam over an episode.

    Args:
        target: y_d (m), a :class:`~ballbeam_gym.references.Reference`, or its
            :meth:`~ballbeam_gym.references.Reference.as_dict` form.
        params: the plant, for the beam length.
        horizon_s: the time of the episode's last step (s); the profile must stay on the beam
            over ``[0, horizon_s]`` (:meth:`~ballbeam_gym.references.Reference.bounds`). None:
            at every time.
        derivative_bounds: ``(largest |ẏ_d| in m/s, largest |ÿ_d| in m/s²)`` that the
            observation can hold (``BallBeam-v1`` observes them), or None for no limit.

    Returns:
        The profile (a :class:`~ballbeam_gym.references.Constant` for a number).

    Raises:
        ValueError: unless the profile stays inside ``(0, l)`` over the episode, and its
            derivatives within ``derivative_bounds``.
    """
    if isinstance(target, Mapping):
        target = reference_from_dict(dict(target))
    if not isinstance(target, Reference):
        return Constant(validate_target(target, params))
    lo, hi = target.bounds(horizon_s)
    if not (0.0 < lo and hi < params.l):
        during = "" if horizon_s is None else f" over the episode's [0, {horizon_s:g}] s"
        raise ValueError(
            f"target profile {target!r} takes values in [{lo}, {hi}] m{during}; it must stay "
            f"inside (0, {params.l}) m"
        )
    if derivative_bounds is not None:
        rate_max, accel_max = derivative_bounds
        rate, accel = target.rate_bound(), target.accel_bound()
        if not (rate <= rate_max and accel <= accel_max):
            raise ValueError(
                f"target profile {target!r} moves at up to {rate:g} m/s and {accel:g} m/s^2; the "
                f"observation of its derivatives holds at most {rate_max:g} m/s and {accel_max:g} "
                "m/s^2"
            )
    return target


def validate_params(overrides: Any, params: BallBeamParams) -> BallBeamParams:
    """The plant of one episode: the env's parameters with some fields replaced.

    Args:
        overrides: a mapping ``{field: value}`` with fields among :data:`EPISODE_PARAM_FIELDS`
            (e.g. ``{"K_t": 0.16, "R_a": 20.0}``), or ``None`` for the env's own parameters.
        params: the env's parameters.

    Returns:
        The episode's parameters.

    Raises:
        ValueError: for another field or an invalid value.
    """
    if overrides is None:
        return params
    if not isinstance(overrides, Mapping):
        raise ValueError(
            f"the params option must be a mapping of fields among {list(EPISODE_PARAM_FIELDS)}, "
            f"got {describe(overrides)}"
        )
    bad = set(overrides) - set(EPISODE_PARAM_FIELDS)
    if bad:
        raise ValueError(
            f"an episode cannot change the parameter(s) {describe(sorted(map(str, bad)))}; valid "
            f"fields are {list(EPISODE_PARAM_FIELDS)} (the beam length, stops and supply define "
            "the spaces; the ball comes from the 'ball' option)"
        )
    values = {name: real(value, f"params[{name!r}]") for name, value in overrides.items()}
    return dataclasses.replace(params, **values)


def _model(model: Any) -> str:
    if not isinstance(model, str):
        raise ValueError(f"model must be a model name, got {describe(model)}")
    model_code(model)  # raises for an unknown name
    return model


def _range(
    name: str, value: Sequence[float], lo: float, hi: float, unit: str
) -> tuple[float, float]:
    a, b = reals(value, name, size=2, low=lo, high=hi, unit=unit)
    if a > b:
        raise ValueError(f"{name} must satisfy {lo} <= low <= high <= {hi}, got {describe(value)}")
    return a, b


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one episode.

    Attributes:
        x0: initial state ``(x1 m, x2 m/s, x3 rad, x4 rad/s)``.
        ball: the ball on the beam.
        reference: the setpoint profile y_d(t).
        disturbance: the external force profile.
        case: the paper's case number, or ``None``.
        params: the plant's parameters in this episode (the ball aside).
        model: the plant's model in this episode (``"nominal"``, ...).
    """

    x0: tuple[float, float, float, float]
    ball: Ball
    reference: Reference
    disturbance: Disturbance
    case: int | None
    params: BallBeamParams
    model: str

    @property
    def target(self) -> float:
        """y_d at t = 0 (m)."""
        return float(self.reference.value(0.0))


@dataclass(frozen=True)
class _Resolved:
    """Reset options, validated; ``None`` where the option was not given."""

    case: int | None
    has_case: bool
    x0: tuple[float, float, float, float] | None
    ball: Ball | None
    reference: Reference | None
    target_is_random: bool | None
    disturbance: Disturbance | RandomPulse | None
    params: BallBeamParams | None
    model: str | None


class ScenarioConfig:
    """An env's settings for drawing episodes, validated once at construction.

    Args:
        params: the plant (for the beam length, the stops and the default ball).
        case: the paper's case 1-4 as the default episode, or ``None`` for random starts.
        x0: fixed initial state, overriding the case's or the random one.
        ball: fixed ball (see :func:`~ballbeam_gym.params.resolve_ball`), overriding the case's.
        target: y_d (m), ``"random"`` for a uniform draw from ``target_range``, or a profile
            (:mod:`ballbeam_gym.references`, or its ``as_dict()`` form).
        disturbance: profile or sampler (see :func:`~ballbeam_gym.disturbances.resolve_disturbance`)
            overriding the case's; ``None`` keeps the case's (none without a case).
        randomize_ball: draw mass and radius uniformly from the ranges at each reset without a case
            and without a fixed ball; the inertia follows with the nominal factor.
        ball_mass_range: range of m_B (kg).
        ball_radius_range: range of R (m).
        x0_low: lower corner of the random initial state.
        x0_high: upper corner of the random initial state.
        target_range: range of a random setpoint (m).
        model: the plant's model when neither ``model_mix`` nor a reset option chooses one.
        randomize_motor: draw the motor per reset within this relative half-width of
            ``params``' values (0.15: +-15 %), as a real motor varies: one factor for the motor
            constant K_t = K_b (the same constant in SI units), one for R_a; 0 keeps them.
        reference_mix: with ``target="random"``, ``{kind: probability}`` over ``"constant"``,
            ``"sine"``, ``"square"``, ``"ramp"`` (summing to 1): the setpoint profile drawn per
            reset (:func:`random_reference`); None: a constant setpoint in ``target_range``.
        model_mix: ``{model: probability}`` to draw the plant's model per reset (probabilities
            summing to 1), or ``None`` to use ``model``.
        horizon_s: the time of an episode's last step (s), over which setpoint profiles must stay
            on the beam; None (the default) for every time. The envs pass theirs
            (:attr:`~ballbeam_gym.env.SimulationSettings.horizon_s`).
        derivative_bounds: the largest |ẏ_d| (m/s) and |ÿ_d| (m/s²) a profile may have, when the
            observation carries them (``BallBeam-v1``); None for no limit.

    Every number is read by :mod:`ballbeam_gym.validation` (real numbers, never bools or
    strings; ``randomize_ball`` a bool).
    """

    def __init__(
        self,
        params: BallBeamParams,
        *,
        case: int | None = None,
        x0: Sequence[float] | None = None,
        ball: Any = None,
        target: Any = DEFAULT_TARGET,
        disturbance: Any = None,
        randomize_ball: bool = False,
        ball_mass_range: Sequence[float] = (0.018, 0.032),
        ball_radius_range: Sequence[float] = (0.008, 0.010),
        x0_low: Sequence[float] = (0.05, 0.0, -0.08, 0.0),
        x0_high: Sequence[float] = (0.35, 0.0, 0.08, 0.0),
        target_range: Sequence[float] = (0.1, 0.3),
        model: str = "nominal",
        randomize_motor: float = 0.0,
        model_mix: Mapping[str, float] | None = None,
        horizon_s: float | None = None,
        derivative_bounds: tuple[float, float] | None = None,
        reference_mix: Mapping[str, float] | None = None,
    ) -> None:
        self.params = params
        self.derivative_bounds = derivative_bounds
        self._params_ball = params.ball
        self.horizon_s = (
            None if horizon_s is None else real(horizon_s, "horizon_s", low=0.0, unit="s")
        )
        self.case = None if case is None else _case(case).number
        self.x0 = None if x0 is None else validate_x0(x0, params)
        self.ball = None if ball is None else resolve_ball(ball)
        self.target_is_random = isinstance(target, str) and target == "random"
        self.reference = (
            Constant(DEFAULT_TARGET)
            if self.target_is_random
            else validate_reference(target, params, self.horizon_s, derivative_bounds)
        )
        self.disturbance = None if disturbance is None else resolve_disturbance(disturbance)
        self.randomize_ball = flag(randomize_ball, "randomize_ball")
        self.ball_mass_range = _range("ball_mass_range", ball_mass_range, *BALL_MASS_RANGE, "kg")
        self.ball_radius_range = _range(
            "ball_radius_range", ball_radius_range, *BALL_RADIUS_RANGE, "m"
        )
        self.target_range = _range("target_range", target_range, 1e-6, params.l - 1e-6, "m")
        self.reference_mix = _reference_mix(reference_mix)
        if self.reference_mix is not None and not self.target_is_random:
            raise ValueError("reference_mix draws the setpoint per reset: it needs target='random'")
        low = validate_x0(x0_low, params)
        high = validate_x0(x0_high, params)
        if any(a > b for a, b in zip(low, high, strict=True)):
            raise ValueError(f"x0_low must be <= x0_high componentwise, got {low} and {high}")
        self.x0_low = np.array(low)
        self.x0_high = np.array(high)
        self.model = _model(model)
        self.randomize_motor = real(
            randomize_motor, "randomize_motor", low=0.0, high=1.0, high_open=True
        )
        self.model_mix = _model_mix(model_mix)
        stiffest = params
        if self.randomize_motor > 0.0:  # the most damped motor the draws can give
            k = self.randomize_motor
            stiffest = dataclasses.replace(
                params, K_t=params.K_t * (1 + k), K_b=params.K_b * (1 + k), R_a=params.R_a * (1 - k)
            )
        for name in self._models():
            check_integrable(stiffest, name)

    def _models(self) -> list[str]:
        """The models an episode may run without a ``model`` option."""
        return list(self.model_mix[0]) if self.model_mix is not None else [self.model]

    def resolve(self, options: Mapping[str, Any] | None) -> _Resolved:
        """Validate reset options without drawing anything.

        Raises:
            ValueError: for an unknown option key or an invalid value.
        """
        options = _NO_OPTIONS if options is None else options
        if not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a dict, got {describe(options)}")
        unknown = options.keys() - _RESET_OPTION_SET
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {describe(sorted(map(str, unknown)))}; valid options are "
                f"{list(RESET_OPTIONS)}"
            )
        params = self.params
        has_case = "case" in options
        case = None
        if has_case and options["case"] is not None:
            case = _case(options["case"]).number
        x0 = validate_x0(options["x0"], params) if "x0" in options else None
        ball = resolve_ball(options["ball"]) if "ball" in options else None
        disturbance = (
            resolve_disturbance(options["disturbance"]) if "disturbance" in options else None
        )
        reference, random_target = None, None
        if "target" in options:
            random_target = isinstance(options["target"], str) and options["target"] == "random"
            if not random_target:
                reference = validate_reference(
                    options["target"], params, self.horizon_s, self.derivative_bounds
                )
        plant = validate_params(options["params"], params) if "params" in options else None
        model = _model(options["model"]) if "model" in options else None
        if plant is not None or model is not None:
            for name in [model] if model is not None else self._models():
                check_integrable(plant or params, name)
        return _Resolved(
            case, has_case, x0, ball, reference, random_target, disturbance, plant, model
        )

    def draw(
        self, rng: np.random.Generator, options: Mapping[str, Any] | _Resolved | None = None
    ) -> Scenario:
        """The episode for one reset.

        A reset option ``case`` starts from that case and ignores the constructor's ``x0``, ``ball``
        and ``disturbance``; the other options override on top. Without any case the initial state
        is drawn uniformly between ``x0_low`` and ``x0_high``. Draws happen in a fixed order (start,
        ball, setpoint, disturbance, motor, model) and only for what is random, so adding a random
        element never changes the draws of the others.

        Args:
            rng: the env's seeded generator; the only source of randomness.
            options: reset options, keys among :data:`RESET_OPTIONS` (or :meth:`resolve`'s result).

        Returns:
            The scenario.

        Raises:
            ValueError: for an unknown option key or an invalid value, nothing drawn then; or
                for a sampled disturbance out of range (a :class:`RandomPulse` subclass's), after
                draws (the envs restore their generators).
        """
        o = options if isinstance(options, _Resolved) else self.resolve(options)
        if o.has_case:
            case, x0, ball, disturbance = o.case, None, None, None
        else:
            case, x0, ball, disturbance = self.case, self.x0, self.ball, self.disturbance
        x0 = o.x0 if o.x0 is not None else x0
        ball = o.ball if o.ball is not None else ball
        disturbance = o.disturbance if o.disturbance is not None else disturbance
        target_is_random, reference = self.target_is_random, self.reference
        if o.target_is_random is not None:
            target_is_random = o.target_is_random
            reference = o.reference if o.reference is not None else reference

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
            if self.reference_mix is None:
                reference = Constant(float(rng.uniform(*self.target_range)))
            else:
                kinds, weights = self.reference_mix
                kind = kinds[int(np.searchsorted(weights, rng.random(), side="right"))]
                reference = random_reference(rng, kind, self.target_range)
                validate_reference(reference, self.params, self.horizon_s, self.derivative_bounds)
        if disturbance is None:
            disturbance = the_case.disturbance if the_case else _NO_DISTURBANCE
        if isinstance(disturbance, RandomPulse):
            disturbance = disturbance.sample(rng)
            if not isinstance(disturbance, Disturbance):
                raise ValueError(
                    f"{type(self).__name__}: a RandomPulse's sample() must return a Disturbance, "
                    f"got {describe(disturbance)}"
                )
            check_ticks(disturbance)
        plant = o.params
        if plant is None:
            plant = self.params
            if self.randomize_motor > 0.0:
                # One motor constant (K_t = K_b in SI units: Table I gives both 0.1491), one
                # armature resistance: the mismatch a real DC motor has.
                k, r = rng.uniform(1.0 - self.randomize_motor, 1.0 + self.randomize_motor, 2)
                plant = dataclasses.replace(
                    plant,
                    K_t=plant.K_t * float(k),
                    K_b=plant.K_b * float(k),
                    R_a=plant.R_a * float(r),
                )
        model = o.model
        if model is None:
            model = self.model
            if self.model_mix is not None:
                names, weights = self.model_mix
                model = names[int(np.searchsorted(weights, rng.random(), side="right"))]
        return Scenario(
            x0=x0,  # type: ignore[arg-type]
            ball=ball,
            reference=reference,
            disturbance=disturbance,
            case=case,
            params=plant,
            model=model,
        )


#: The profiles ``reference_mix`` draws from, and their ranges (:func:`random_reference`).
REFERENCE_KINDS = ("constant", "sine", "square", "ramp")
#: Sine: amplitude (m), period (s); square: half-width of the steps around the range's middle is
#: at least this (m), period (s); ramp: least travel (m), when it starts (s), how long it lasts (s).
SINE_AMPLITUDE_M = (0.02, 0.08)
SINE_PERIOD_S = (6.0, 20.0)
SQUARE_GAP_M = 0.02
SQUARE_PERIOD_S = (8.0, 16.0)
RAMP_TRAVEL_M = 0.05
RAMP_START_S = (1.0, 4.0)
RAMP_DURATION_S = (6.0, 14.0)


def random_reference(
    rng: np.random.Generator, kind: str, target_range: Sequence[float]
) -> Reference:
    """A setpoint profile of ``kind`` drawn inside ``target_range`` (m).

    ``"constant"``: uniform in the range. ``"sine"``: amplitude in :data:`SINE_AMPLITUDE_M`
    (at most half the range), centre so that it stays in the range, period in
    :data:`SINE_PERIOD_S`, phase uniform. ``"square"``: its low level in the range's lower part,
    its high in the upper part (at least :data:`SQUARE_GAP_M` from the middle), period in
    :data:`SQUARE_PERIOD_S`, either start. ``"ramp"``: start and end in the range, at least
    :data:`RAMP_TRAVEL_M` apart (a range shorter than that: its two ends), from
    :data:`RAMP_START_S` on for :data:`RAMP_DURATION_S`.

    Raises:
        ValueError: for another kind.
    """
    lo, hi = float(target_range[0]), float(target_range[1])
    if kind == "constant":
        return Constant(float(rng.uniform(lo, hi)))
    if kind == "sine":
        amplitude = min(float(rng.uniform(*SINE_AMPLITUDE_M)), 0.5 * (hi - lo))
        center = float(rng.uniform(lo + amplitude, hi - amplitude))
        period = float(rng.uniform(*SINE_PERIOD_S))
        return Sine(center, amplitude, period, float(rng.uniform(0.0, 2.0 * np.pi)))
    if kind == "square":
        mid = 0.5 * (lo + hi)
        gap = min(SQUARE_GAP_M, 0.25 * (hi - lo))
        low, high = float(rng.uniform(lo, mid - gap)), float(rng.uniform(mid + gap, hi))
        return Square(low, high, float(rng.uniform(*SQUARE_PERIOD_S)), bool(rng.random() < 0.5))
    if kind == "ramp":
        start = float(rng.uniform(lo, hi))
        room = [
            (a, b) for a, b in ((lo, start - RAMP_TRAVEL_M), (start + RAMP_TRAVEL_M, hi)) if b > a
        ]
        if room:
            a, b = room[int(rng.integers(len(room)))]
            end = float(rng.uniform(a, b))
        else:
            end = hi if start - lo < hi - start else lo
        t0 = float(rng.uniform(*RAMP_START_S))
        return Ramp(start, end, t0, t0 + float(rng.uniform(*RAMP_DURATION_S)))
    raise ValueError(f"unknown reference kind {kind!r}; valid are {list(REFERENCE_KINDS)}")


def _reference_mix(mix: Mapping[str, float] | None) -> tuple[list[str], np.ndarray] | None:
    """``reference_mix`` checked: kinds among :data:`REFERENCE_KINDS`, probabilities summing to 1."""
    if mix is None:
        return None
    if not isinstance(mix, Mapping) or not mix:
        raise ValueError(f"reference_mix must be a dict {{kind: probability}}, got {describe(mix)}")
    unknown = sorted(set(mix) - set(REFERENCE_KINDS))
    if unknown:
        raise ValueError(
            f"reference_mix: unknown kinds {unknown}; valid are {list(REFERENCE_KINDS)}"
        )
    kinds = sorted(mix, key=REFERENCE_KINDS.index)
    p = np.array([real(mix[k], f"reference_mix[{k!r}]", low=0.0, high=1.0) for k in kinds])
    if abs(float(p.sum()) - 1.0) > 1e-9:
        raise ValueError(f"reference_mix probabilities must sum to 1, got {float(p.sum())!r}")
    cumulative = np.cumsum(p)
    cumulative[-1] = 1.0
    return kinds, cumulative


def _model_mix(mix: Mapping[str, float] | None) -> tuple[list[str], np.ndarray] | None:
    """``(names, cumulative probabilities)`` of a model mix."""
    if mix is None:
        return None
    if not isinstance(mix, Mapping) or not mix:
        raise ValueError(
            f"model_mix must be a non-empty {{model: probability}} mapping, got {describe(mix)}"
        )
    names = [_model(m) for m in mix]
    probs = [real(p, f"model_mix[{name!r}]", low=0.0, high=1.0) for name, p in mix.items()]
    if abs(sum(probs) - 1.0) > 1e-9:
        raise ValueError(f"model_mix probabilities must sum to 1, got {sum(probs)!r}")
    cumulative = np.cumsum(probs)
    cumulative[-1] = 1.0
    return names, cumulative
