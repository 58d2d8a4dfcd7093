"""``BallBeam-v0``: the end-point driven ball-and-beam of Chang, Chan and Chang as a Gymnasium env."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from .fuzzy import OMEGA
from .integrator import (
    DT_INTERNAL,
    MAX_CONTROL_PERIOD_S,
    MAX_EPISODE_SECONDS,
    Uncertainty,
    integrate,
    model_code,
)
from .params import BallBeamParams, ball_coefficients
from .scenarios import X2_OBSERVATION_MAX, X4_OBSERVATION_MAX, Scenario, ScenarioConfig
from .transition import RewardWeights, observation, step_outcome
from .validation import describe, integer, real

__all__ = [
    "MAX_FRAME_SKIP",
    "TERMINATIONS",
    "TERMINATION_BALL_OFF_BEAM",
    "TERMINATION_NONE",
    "TERMINATION_NON_FINITE",
    "BallBeamEnv",
    "SimulationSettings",
    "check_seed",
    "observation_bounds",
    "resolve_backend",
]

#: ``info["termination"]`` codes: 0 the episode goes on (or was truncated), 1 the ball left the
#: beam, 2 the plant's state turned non-finite (an injected uncertainty returned NaN or inf).
TERMINATION_NONE = 0
TERMINATION_BALL_OFF_BEAM = 1
TERMINATION_NON_FINITE = 2
#: The names of the codes, by code.
TERMINATIONS = ("none", "ball_off_beam", "non_finite_state")

_BACKENDS = ("auto", "python", "numba")


#: Observation layouts: ``"v0"`` (``BallBeam-v0``) ``[x1, x2, x3, x4, y_d]``; ``"v1"``
#: (``BallBeam-v1``) adds the setpoint's exact derivatives ẏ_d, ÿ_d and, with ``preview_steps``,
#: the next values of y_d.
OBSERVATIONS = ("v0", "v1")
#: The largest |ẏ_d| (m/s) and |ÿ_d| (m/s²) the v1 observation holds; a profile that moves faster
#: is refused with it (the tracking suite's fastest sine: 0.13 m/s and 0.16 m/s²).
REFERENCE_RATE_BOUND = 1.0
REFERENCE_ACCEL_BOUND = 10.0
#: The longest preview (values of y_d) the v1 observation may carry.
MAX_PREVIEW_STEPS = 500


def observation_bounds(
    params: BallBeamParams,
    dtype: type = np.float32,
    observation: str = "v0",
    preview_steps: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the observation.

    ``"v0"``: ``[x1, x2, x3, x4, y_d]``; ``"v1"``: then ẏ_d, ÿ_d (within
    +-:data:`REFERENCE_RATE_BOUND` and +-:data:`REFERENCE_ACCEL_BOUND`) and ``preview_steps``
    future values of y_d (within ``[0, l]``). x1 has a quarter of the beam's length of room on
    either side for the step on which the ball leaves the beam; x3 ends at the stops; x2 and x4
    contain every state reachable from a valid start while the ball is on the beam (see
    :data:`~ballbeam_gym.scenarios.X2_OBSERVATION_MAX`).

    Args:
        params: the plant.
        dtype: ``np.float32`` for the space; the envs clip in ``np.float64`` (float32's 0.095
            lies below the stop, and a beam resting on it is not clipped).
        observation: ``"v0"`` or ``"v1"``.
        preview_steps: the preview's length (``"v1"`` only).

    Returns:
        ``(low, high)``.
    """
    margin = 0.25 * params.l
    x2, x4 = X2_OBSERVATION_MAX, X4_OBSERVATION_MAX
    low = [-margin, -x2, -params.x3_stop, -x4, 0.0]
    high = [params.l + margin, x2, params.x3_stop, x4, params.l]
    if observation == "v1":
        low += [-REFERENCE_RATE_BOUND, -REFERENCE_ACCEL_BOUND] + [0.0] * preview_steps
        high += [REFERENCE_RATE_BOUND, REFERENCE_ACCEL_BOUND] + [params.l] * preview_steps
    return np.array(low, dtype=dtype), np.array(high, dtype=dtype)


def resolve_backend(backend: str) -> str:
    """``"python"`` or ``"numba"`` for a requested backend.

    Args:
        backend: ``"auto"`` (Numba when it is installed), ``"python"`` or ``"numba"``.

    Returns:
        The backend that will run.

    Raises:
        ValueError: for an unknown name, or ``"numba"`` when Numba is not installed.
    """
    if backend not in _BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends are {list(_BACKENDS)}")
    if backend == "python":
        return backend
    try:
        import numba  # noqa: F401
    except ImportError:
        if backend == "numba":
            raise ValueError(
                "backend='numba' needs Numba: pip install numba (the 'fast' extra), "
                "or use backend='python'"
            ) from None
        return "python"
    return "numba"


#: The largest ``frame_skip``: a control period of :data:`~ballbeam_gym.integrator.MAX_CONTROL_PERIOD_S`.
MAX_FRAME_SKIP = round(MAX_CONTROL_PERIOD_S / DT_INTERNAL)


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """A reset seed: None or an integer >= 0 (Python or NumPy), as a Python int.

    Raises:
        ValueError: naming the seed, for anything else (Gymnasium would raise its own error type).
    """
    return None if seed is None else integer(seed, name, low=0)


class SimulationSettings:
    """The settings both envs validate the same way (a mixin of :class:`BallBeamEnv` and the vector env)."""

    metadata: dict[str, Any]
    params: BallBeamParams
    frame_skip: int

    @property
    def dt(self) -> float:
        """Control period (s): ``frame_skip * 0.001``."""
        return self.frame_skip * DT_INTERNAL

    @property
    def max_episode_steps(self) -> int:
        """Steps after which the env truncates itself: ``ceil(episode_seconds / dt)``."""
        return -(-self._horizon_ticks // self.frame_skip)

    @property
    def horizon_s(self) -> float:
        """The latest time an episode observes y_d at (s): its last step, plus the preview.

        ``max_episode_steps * dt`` (>= ``episode_seconds``) plus ``preview_steps * preview_dt``.
        Setpoint profiles are checked against the beam up to this time.
        """
        preview = getattr(self, "preview_steps", 0) * getattr(self, "preview_dt", 0.0)
        return self.max_episode_steps * self.frame_skip * DT_INTERNAL + preview

    def _configure_observation(
        self, observation: str, preview_steps: int, preview_dt: float
    ) -> None:
        """Validate and store the observation's layout (see :data:`OBSERVATIONS`)."""
        if observation not in OBSERVATIONS:
            raise ValueError(f"unknown observation {observation!r}; valid are {list(OBSERVATIONS)}")
        self.observation = observation
        self.preview_steps = integer(
            preview_steps, "preview_steps", low=0, high=MAX_PREVIEW_STEPS, unit="samples"
        )
        if self.preview_steps and observation != "v1":
            raise ValueError(
                f"preview_steps = {self.preview_steps} needs observation='v1' (BallBeam-v1); "
                "BallBeam-v0's observation has no preview"
            )
        self.preview_dt = real(
            preview_dt, "preview_dt", low=0.0, low_open=True, high=MAX_CONTROL_PERIOD_S, unit="s"
        )
        #: The observation's width: 5 (v0), 7 + preview_steps (v1).
        self.observation_size = 5 if observation == "v0" else 7 + self.preview_steps
        self._derivative_bounds = (
            (REFERENCE_RATE_BOUND, REFERENCE_ACCEL_BOUND) if observation == "v1" else None
        )
        self._preview_offsets = self.preview_dt * np.arange(1, self.preview_steps + 1)

    def _configure(
        self,
        *,
        params: BallBeamParams | None,
        model: str,
        frame_skip: int,
        episode_seconds: float,
        omega: float,
        uncertainty: Uncertainty | None,
        reward_weights: RewardWeights | Mapping[str, float] | None,
        render_mode: str | None,
    ) -> None:
        """Validate and store the shared arguments (see :class:`BallBeamEnv`'s table)."""
        self.params = BallBeamParams() if params is None else params
        if not isinstance(self.params, BallBeamParams):
            raise ValueError(f"params must be a BallBeamParams, got {type(self.params).__name__}")
        self.model = model
        self._model = model_code(model)
        self.frame_skip = integer(
            frame_skip, "frame_skip", low=1, high=MAX_FRAME_SKIP,
            why=f"a control period of at most {MAX_CONTROL_PERIOD_S:g} s; see docs/limits.md",
        )  # fmt: skip
        self.episode_seconds = real(
            episode_seconds, "episode_seconds", low=self.dt, high=MAX_EPISODE_SECONDS, unit="s",
            why="at least one control period dt, at most MAX_EPISODE_SECONDS; see docs/limits.md",
        )  # fmt: skip
        self._horizon_ticks = round(self.episode_seconds / DT_INTERNAL)
        self.omega = real(omega, "omega", low=0.0, low_open=True, unit="rad/s")
        if uncertainty is not None and not callable(uncertainty):
            raise ValueError(
                f"uncertainty must be None or a callable f(t, x, u), got {describe(uncertainty)}"
            )
        self.uncertainty = uncertainty
        self.reward_weights = RewardWeights.resolve(reward_weights)
        self._w = self.reward_weights.as_tuple()
        modes = type(self).metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid modes are {modes}")
        self.render_mode = render_mode
        # As Gymnasium's frame-skipping envs do: one frame per control period of simulated time.
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.dt)}


class BallBeamEnv(SimulationSettings, gym.Env[np.ndarray, np.ndarray]):
    r"""The ball-and-beam of Chang, Chan and Chang's TSFADSC paper, driven by its motor voltage.

    ## Description

    From "T-S Fuzzy Model-Based Adaptive Dynamic Surface Control for Ball and Beam System".
    A ball rolls on a beam of length l = 0.4 m pivoted at one end (x1 = 0); a DC motor turns the
    beam's far end through a gear of radius d = 0.04 m and a lever, d sin(theta) = l sin(alpha).
    The task is to hold the ball at the setpoint y_d, constant or a profile y_d(t)
    (:mod:`ballbeam_gym.references`). The plant is the paper's nominal model (7) (or, by argument,
    the simplified model (8), the T-S fuzzy model (26)/(27) or this project's power-consistent
    model) with Table I's parameters, integrated by classical RK4 at 1 ms with the voltage held
    over the control period ``frame_skip`` ms. The beam rests on inelastic stops at
    ``|x3| = 0.095`` rad, inside the ``asin(d/l) = 0.1002`` rad where model (7) ends.

    ## Action Space

    ``Box(-u_max, u_max, (1,), float32)``: the motor voltage u (V), ``u_max = 12`` V by default.
    Actions outside the box are clipped (the applied voltage is ``info["voltage"]``); a non-finite
    or non-real action raises ``ValueError`` and leaves the state untouched.

    ## Observation Space

    ``BallBeam-v0``: ``Box((5,), float32)``, the rows 0-4 below. ``BallBeam-v1``
    (``observation="v1"``): ``Box((7 + preview_steps,), float32)``, all the rows: the setpoint's
    exact derivatives from its profile, and ``preview_steps`` future values of y_d, at
    ``t + preview_dt, t + 2 preview_dt, ...`` (the information a controller with preview gets).
    The true float64 state is ``env.unwrapped.state``.

    | Num | Observation                      | Min      | Max        | Unit  |
    |-----|----------------------------------|----------|------------|-------|
    | 0   | x1, ball position from the pivot | -0.1     | 0.5        | m     |
    | 1   | x2, ball velocity                | -5       | 5          | m/s   |
    | 2   | x3, beam angle alpha             | -x3_stop | x3_stop    | rad   |
    | 3   | x4, beam angular velocity        | -20      | 20         | rad/s |
    | 4   | y_d, the setpoint at this time   | 0        | l          | m     |
    | 5   | ẏ_d (v1)                        | -1       | 1          | m/s   |
    | 6   | ÿ_d (v1)                        | -10      | 10         | m/s²  |
    | 7+i | y_d(t + (i+1) preview_dt) (v1)   | 0        | l          | m     |

    Every state an episode can reach while the ball is on the beam lies inside these bounds (see
    :mod:`ballbeam_gym.scenarios`). Only on the step where the ball leaves the beam can x1 or x2
    fall outside; the observation is then clipped and ``info["observation_clipped"]`` is True.

    ## Rewards

    ``r = 0.5 exp(-|e| / 0.05 m) + 0.5 exp(-|e| / 0.005 m) - 0.01 (u / u_max)^2 - 2 s``
    per step with ``e = x1 - y_d`` and s the fraction of the step the beam spent on a stop, in
    ``[-2.01, 1]``, and -100 on the step where the episode terminates
    (:mod:`ballbeam_gym.transition`; weights by ``reward_weights``).

    ## Starting State

    ``case=1..4`` (argument or reset option) starts the paper's case: x(0) = [0.38, 0, 0, 0] with
    the nominal ball (1), [0.38, 0, -0.0873, 0] with the nominal ball (2), [0.38, 0, 0, 0] with the
    small ball (3), as 3 with a force pulse at t = 10 s (4). Without a case, x(0) is uniform between
    ``x0_low = [0.05, 0, -0.08, 0]`` and ``x0_high = [0.35, 0, 0.08, 0]``, the ball is the nominal
    one (or drawn, ``randomize_ball=True``) and y_d = 0.2 m. The reset options ``case``, ``x0``,
    ``ball``, ``target``, ``disturbance``, ``params`` (some plant fields, e.g. ``{"K_t": 0.16}``)
    and ``model`` override (see :class:`~ballbeam_gym.scenarios.ScenarioConfig`).

    ## Episode End

    * Termination: the ball leaves the beam, x1 outside [0, l] (``info["termination"] == 1``), or
      the plant's state turns non-finite (``info["termination"] == 2``; an injected ``uncertainty``
      returned NaN or inf; the observation then repeats the last finite state).
    * Truncation: ``episode_seconds`` (20 s) of simulated time, whatever ``frame_skip``; the env
      truncates itself after ``max_episode_steps`` steps, which its ``spec`` reports, so
      ``TimeAwareObservation`` and other time-limit-aware wrappers need no argument.

    ## Info

    Reset and every step return the same keys, each always a number of one type, so that libraries
    that preallocate buffers from the first info (TorchRL) can: ``t`` (s), ``voltage`` (V applied
    during the step, 0 at reset), ``beam_on_stop`` (bool), ``termination`` (int:
    :data:`TERMINATIONS`), ``observation_clipped`` (bool), ``target`` (y_d, m), ``case`` (int, 0 for
    none), ``ball_mass`` (kg) and ``ball_radius`` (m). The whole episode is ``env.unwrapped.scenario``.

    ## Arguments

    | Parameter           | Type                  | Default        | Description |
    |---------------------|-----------------------|----------------|-------------|
    | ``model``           | str                   | "nominal"      | (7); "simplified" (8), "fuzzy" (26), "consistent" |
    | ``frame_skip``      | int                   | 1              | 1 ms internal steps per control period, 1-1000 |
    | ``case``            | int or None           | None           | the paper's case 1-4 |
    | ``x0``              | sequence or None      | None           | fixed initial state [x1, x2, x3, x4] |
    | ``ball``            | str, dict, Ball, None | None           | ``"nominal"``, ``"small"``, ``{"mass": kg, "radius": m}`` |
    | ``target``          | float, str, Reference | 0.2            | y_d (m), ``"random"`` (in ``target_range``) or a profile |
    | ``disturbance``     | profile, "random", None | None         | force on the ball (:mod:`ballbeam_gym.disturbances`) |
    | ``randomize_ball``  | bool                  | False          | draw the ball per reset (without case or ball) |
    | ``ball_mass_range`` | (float, float)        | (0.018, 0.032) | kg |
    | ``ball_radius_range`` | (float, float)      | (0.008, 0.010) | m |
    | ``x0_low``          | sequence              | [0.05, 0, -0.08, 0] | random initial state, low corner |
    | ``x0_high``         | sequence              | [0.35, 0, 0.08, 0]  | random initial state, high corner |
    | ``target_range``    | (float, float)        | (0.1, 0.3)     | m |
    | ``randomize_motor`` | float                 | 0.0            | draw K_t = K_b and R_a per reset within +-this fraction |
    | ``model_mix``       | dict or None          | None           | ``{model: probability}`` drawn per reset |
    | ``reference_mix``   | dict or None          | None           | ``target="random"``: ``{kind: probability}`` of profiles |
    | ``params``          | BallBeamParams        | Table I        | the plant, its stops and supply |
    | ``omega``           | float                 | 0.6            | T-S sector bound on \|x4\| (rad/s), ``model="fuzzy"`` |
    | ``uncertainty``     | callable or None      | None           | ``f(t, x, u) -> (df1, df2, df3, df4)`` added to x' (27) |
    | ``episode_seconds`` | float                 | 20.0           | truncation time (s), dt to 3600 |
    | ``reward_weights``  | RewardWeights or dict | defaults       | see Rewards; a dict sets some fields |
    | ``backend``         | str                   | ``"auto"``     | ``"numba"`` when installed, else ``"python"``; same results |
    | ``render_mode``     | str or None           | None           | ``"rgb_array"`` or ``"human"`` |
    | ``observation``     | str                   | ``"v0"``       | ``"v0"`` (5 values) or ``"v1"`` (``BallBeam-v1``'s) |
    | ``preview_steps``   | int                   | 0              | future values of y_d in the v1 observation |
    | ``preview_dt``      | float                 | 0.02           | their spacing (s) |

    Every number, here and in the reset options, is read by :mod:`ballbeam_gym.validation`: a real
    number (Python or NumPy, never a bool or a string), an integer where one is needed; a bad
    one raises ``ValueError`` naming it. The sizes are bounded (``frame_skip <= MAX_FRAME_SKIP``,
    ``episode_seconds <= MAX_EPISODE_SECONDS``; every limit and its reason: ``docs/limits.md``).

    ## Version History

    * v1: the observation adds ẏ_d and ÿ_d of the setpoint (exact, from its profile) and an
      optional preview of y_d (``preview_steps``, ``preview_dt``); otherwise as v0.
    * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": 1000,
    }

    def __init__(
        self,
        *,
        model: str = "nominal",
        frame_skip: int = 1,
        case: int | None = None,
        x0: Any = None,
        ball: Any = None,
        target: Any = 0.2,
        disturbance: Any = None,
        randomize_ball: bool = False,
        ball_mass_range: tuple[float, float] = (0.018, 0.032),
        ball_radius_range: tuple[float, float] = (0.008, 0.010),
        x0_low: Any = (0.05, 0.0, -0.08, 0.0),
        x0_high: Any = (0.35, 0.0, 0.08, 0.0),
        target_range: tuple[float, float] = (0.1, 0.3),
        randomize_motor: float = 0.0,
        model_mix: Mapping[str, float] | None = None,
        reference_mix: Mapping[str, float] | None = None,
        params: BallBeamParams | None = None,
        omega: float = OMEGA,
        uncertainty: Uncertainty | None = None,
        episode_seconds: float = 20.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        backend: str = "auto",
        render_mode: str | None = None,
        observation: str = "v0",
        preview_steps: int = 0,
        preview_dt: float = 0.02,
    ) -> None:
        self._configure_observation(observation, preview_steps, preview_dt)
        self._configure(
            params=params, model=model, frame_skip=frame_skip, episode_seconds=episode_seconds,
            omega=omega, uncertainty=uncertainty, reward_weights=reward_weights,
            render_mode=render_mode,
        )  # fmt: skip
        self.scenarios = ScenarioConfig(
            self.params,
            case=case,
            x0=x0,
            ball=ball,
            target=target,
            disturbance=disturbance,
            randomize_ball=randomize_ball,
            ball_mass_range=ball_mass_range,
            ball_radius_range=ball_radius_range,
            x0_low=x0_low,
            x0_high=x0_high,
            target_range=target_range,
            model=model,
            randomize_motor=randomize_motor,
            model_mix=model_mix,
            horizon_s=self.horizon_s,
            derivative_bounds=self._derivative_bounds,
            reference_mix=reference_mix,
        )
        self.backend = resolve_backend(backend)
        self._integrate: Callable[..., tuple[float, float, float, float, int]] = integrate
        if self.backend == "numba" and uncertainty is None:
            from ._numba import integrate_scalar

            self._integrate = integrate_scalar

        u_max = self.params.u_max
        self.action_space = spaces.Box(-u_max, u_max, shape=(1,), dtype=np.float32)
        layout = (self.observation, self.preview_steps)
        low, high = observation_bounds(self.params, np.float32, *layout)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        low64, high64 = observation_bounds(self.params, np.float64, *layout)
        self._obs_low = tuple(low64.tolist())
        self._obs_high = tuple(high64.tolist())

        self.scenario: Scenario | None = None
        self._x: tuple[float, float, float, float] | None = None
        self._tick = 0
        self._target = 0.0
        self._constant_target = True
        self._disturbance = (0, 0, 0.0)
        self._c = self.params.coefficients()
        self._renderer: Any = None
        self._spec: EnvSpec | None = None

    # --- properties -------------------------------------------------------------------------------
    @property
    def spec(self) -> EnvSpec | None:  # type: ignore[override]
        """The env's spec; its ``max_episode_steps`` is the env's own step limit.

        ``gym.make`` sets the spec after construction with ``max_episode_steps=None`` (the
        registration cannot know ``frame_skip``); the env fills in :attr:`max_episode_steps`, at
        which it truncates itself, so that time-limit-aware wrappers read the truth.
        """
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.max_episode_steps)
        self._spec = value

    @property
    def t(self) -> float:
        """Simulated time since reset (s)."""
        return self._tick * DT_INTERNAL

    @property
    def state(self) -> np.ndarray:
        """The true state ``[x1 m, x2 m/s, x3 rad, x4 rad/s]``, float64 (a copy)."""
        if self._x is None:
            raise RuntimeError("call reset() before reading the state")
        return np.array(self._x, dtype=np.float64)

    @property
    def target(self) -> float:
        """The setpoint y_d at the current time (m)."""
        if self.scenario is None:
            raise RuntimeError("call reset() before reading the target")
        return self._target

    # --- Gymnasium API ----------------------------------------------------------------------------
    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply the voltage ``action`` (V) for one control period of ``frame_skip`` ms.

        Args:
            action: the voltage, shape ``(1,)`` (or a scalar).

        Returns:
            ``(observation, reward, terminated, truncated, info)``; see the class docstring, Info.

        Raises:
            ValueError: for an action of another shape, a non-real or a non-finite one; nothing
                changes then.
            RuntimeError: before the first reset.
        """
        if self._x is None or self.scenario is None:
            raise RuntimeError("call reset() before step()")
        u = self._voltage(action)
        x1, x2, x3, x4, stop_ticks = self._integrate(
            self._model, *self._x, u, self._tick, self.frame_skip, self._disturbance, self._c,
            self.omega, DT_INTERNAL, self.params.x3_stop, self.uncertainty,
        )  # fmt: skip
        self._tick += self.frame_skip
        if not self._constant_target:
            self._target = float(self.scenario.reference.value(self._tick * DT_INTERNAL))
        params = self.params
        if math.isfinite(x1) and math.isfinite(x2) and math.isfinite(x3) and math.isfinite(x4):
            self._x = (x1, x2, x3, x4)
            r, terminated, truncated, on_stop = step_outcome(
                x1, stop_ticks / self.frame_skip, self._target, u, self._tick,
                self._horizon_ticks, params.l, params.u_max, self._w,
            )  # fmt: skip
            reason = TERMINATION_BALL_OFF_BEAM if terminated else TERMINATION_NONE
        else:  # the state stays at its last finite value; the episode ends
            r, terminated, truncated, on_stop = -self._w[5], True, False, stop_ticks > 0
            reason = TERMINATION_NON_FINITE
        obs, clipped = self._observation()
        info = self._info(u, bool(on_stop), reason, clipped)
        if self.render_mode == "human":
            self.render()
        return obs, float(r), bool(terminated), bool(truncated), info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode.

        Args:
            seed: seed of the env's generator (``np_random``), the only source of randomness.
            options: ``case``, ``x0``, ``ball``, ``target``, ``disturbance``, ``params``,
                ``model``; see the class docstring.

        Returns:
            ``(observation, info)``; ``info`` as for :meth:`step` (``voltage`` 0).

        Raises:
            ValueError: for an unknown option or an invalid value; the env, its generator
                included, stays as it was.
        """
        resolved = self.scenarios.resolve(options)
        seed = check_seed(seed)
        rng, rng_seed = self._np_random, self._np_random_seed
        rng_state = None if rng is None else rng.bit_generator.state
        super().reset(seed=seed)
        try:
            scenario = self.scenarios.draw(self.np_random, resolved)
        except Exception:  # a sampler's bad draw: the generator goes back to where it was
            self._np_random, self._np_random_seed = rng, rng_seed
            if rng is not None:
                rng.bit_generator.state = rng_state
            raise
        self._start(scenario)
        if self.render_mode == "human":
            self.render()
        obs, clipped = self._observation()
        on_stop = abs(self._x[2]) >= self.params.x3_stop  # type: ignore[index]
        return obs, self._info(0.0, on_stop, TERMINATION_NONE, clipped)

    def render(self) -> np.ndarray | None:
        """Draw the beam, the ball, the setpoint and the stops.

        Returns:
            An ``(400, 600, 3)`` uint8 frame in ``"rgb_array"`` mode, ``None`` in ``"human"`` mode.
        """
        if self.render_mode is None:
            gym.logger.warn(
                'render() without a render_mode; use gym.make("BallBeam-v0", render_mode="rgb_array")'
            )
            return None
        if self._x is None or self.scenario is None:
            raise RuntimeError("call reset() before render()")
        from .render import BallBeamRenderer

        if self._renderer is None:
            self._renderer = BallBeamRenderer(
                self.params, self.render_mode, self.metadata["render_fps"]
            )
        return self._renderer.render(self._x, self._target, self.scenario.ball, self.t)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- helpers ----------------------------------------------------------------------------------
    def _start(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._c = ball_coefficients(scenario.params, scenario.ball)
        self._model = model_code(scenario.model)
        self._disturbance = scenario.disturbance.ticks()
        self._x = scenario.x0
        self._tick = 0
        self._constant_target = scenario.reference.is_constant
        self._target = scenario.target

    def _info(self, u: float, on_stop: bool, reason: int, clipped: bool) -> dict[str, Any]:
        s = self.scenario
        assert s is not None
        return {
            "t": self._tick * DT_INTERNAL,
            "voltage": u,
            "beam_on_stop": on_stop,
            "termination": reason,
            "observation_clipped": clipped,
            "target": self._target,
            "case": 0 if s.case is None else s.case,
            "ball_mass": s.ball.mass,
            "ball_radius": s.ball.radius,
        }

    def _voltage(self, action: Any) -> float:
        if isinstance(action, np.ndarray) and action.shape == (1,) and action.dtype.kind == "f":
            u = float(action[0])
        else:
            arr = np.asarray(action)
            if arr.dtype.kind not in "fiu":
                raise ValueError(
                    f"action must be a real voltage (V), shape (1,), got {action!r} of dtype {arr.dtype}"
                )
            if arr.shape not in ((1,), ()):
                raise ValueError(f"action must have shape (1,) (volts), got shape {arr.shape}")
            u = float(arr.reshape(-1)[0])
        if not math.isfinite(u):
            raise ValueError(
                f"action must be a finite voltage in [-{self.params.u_max}, {self.params.u_max}] V, "
                f"got {u!r}"
            )
        u_max = self.params.u_max
        return -u_max if u < -u_max else (u_max if u > u_max else u)

    def _observation(self) -> tuple[np.ndarray, bool]:
        """The observation and whether any component was clipped to the space."""
        assert self._x is not None
        x1, x2, x3, x4 = self._x
        lo, hi = self._obs_low, self._obs_high
        clipped = not (
            lo[0] <= x1 <= hi[0] and lo[1] <= x2 <= hi[1] and lo[2] <= x3 <= hi[2]
            and lo[3] <= x4 <= hi[3]
        )  # fmt: skip
        state = observation(x1, x2, x3, x4, self._target, lo, hi)
        if self.observation == "v0":
            return np.array(state, dtype=np.float32), clipped
        return np.array([*state, *self._reference_columns()], dtype=np.float32), clipped

    def _reference_columns(self) -> list[float]:
        """The v1 observation's ẏ_d, ÿ_d and preview at the current time (exact, from the profile)."""
        assert self.scenario is not None
        if self._constant_target:
            return [0.0, 0.0] + [self._target] * self.preview_steps
        reference, t = self.scenario.reference, self._tick * DT_INTERNAL
        preview = reference.value(t + self._preview_offsets) if self.preview_steps else ()
        return [float(reference.rate(t)), float(reference.accel(t)), *np.asarray(preview).tolist()]

    def __repr__(self) -> str:
        return f"BallBeamEnv(model={self.model!r}, frame_skip={self.frame_skip}, backend={self.backend!r})"
