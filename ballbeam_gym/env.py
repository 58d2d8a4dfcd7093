"""``BallBeam-v0``: the end-point driven ball-and-beam of Chang, Chan and Chang as a Gymnasium env."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .fuzzy import OMEGA
from .integrator import DT_INTERNAL, Uncertainty, integrate, model_code
from .params import BallBeamParams, ball_coefficients
from .scenarios import X2_MAX, X4_MAX, Scenario, ScenarioConfig
from .transition import RewardWeights, observation, step_outcome

__all__ = ["BallBeamEnv", "SimulationSettings", "observation_bounds", "resolve_backend"]

_BACKENDS = ("auto", "python", "numba")


def observation_bounds(params: BallBeamParams) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the observation ``[x1, x2, x3, x4, y_d]`` (float32).

    x1 has a quarter of the beam's length of room on either side for the step on which the ball
    leaves the beam; x3 ends at the stops.

    Args:
        params: the plant.

    Returns:
        ``(low, high)``.
    """
    margin = 0.25 * params.l
    low = np.array([-margin, -X2_MAX, -params.x3_stop, -X4_MAX, 0.0], dtype=np.float32)
    high = np.array([params.l + margin, X2_MAX, params.x3_stop, X4_MAX, params.l], dtype=np.float32)
    return low, high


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


class SimulationSettings:
    """The settings both envs validate the same way (a mixin of :class:`BallBeamEnv` and the vector env)."""

    metadata: ClassVar[dict[str, Any]]
    params: BallBeamParams
    frame_skip: int

    @property
    def dt(self) -> float:
        """Control period (s): ``frame_skip * 0.001``."""
        return self.frame_skip * DT_INTERNAL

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
        if (
            isinstance(frame_skip, bool)
            or not isinstance(frame_skip, (int, np.integer))
            or frame_skip < 1
        ):
            raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
        self.frame_skip = int(frame_skip)
        if not (math.isfinite(episode_seconds) and episode_seconds >= self.dt):
            raise ValueError(
                f"episode_seconds must be a finite number >= dt = {self.dt} s, got {episode_seconds!r}"
            )
        self.episode_seconds = float(episode_seconds)
        self._horizon_ticks = round(self.episode_seconds / DT_INTERNAL)
        if not (math.isfinite(omega) and omega > 0.0):
            raise ValueError(f"omega must be a finite number > 0 rad/s, got {omega!r}")
        self.omega = float(omega)
        if uncertainty is not None and not callable(uncertainty):
            raise ValueError(
                f"uncertainty must be None or a callable f(t, x, u), got {uncertainty!r}"
            )
        self.uncertainty = uncertainty
        self.reward_weights = RewardWeights.resolve(reward_weights)
        self._w = self.reward_weights.as_tuple()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid modes are {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode


class BallBeamEnv(SimulationSettings, gym.Env[np.ndarray, np.ndarray]):
    r"""The ball-and-beam of Chang, Chan and Chang's TSFADSC paper, driven by its motor voltage.

    ## Description

    From "T-S Fuzzy Model-Based Adaptive Dynamic Surface Control for Ball and Beam System".
    A ball rolls on a beam of length l = 0.4 m pivoted at one end (x1 = 0); a DC motor turns the
    beam's far end through a gear of radius d = 0.04 m and a lever, d sin(theta) = l sin(alpha).
    The task is to hold the ball at the setpoint y_d. The plant is the paper's nominal model (7)
    (or, by argument, the simplified model (8) or the T-S fuzzy model (26)/(27)) with Table I's
    parameters, integrated by classical RK4 at 1 ms with the voltage held over the control period
    ``frame_skip`` ms. The beam rests on inelastic stops at ``|x3| = 0.095`` rad, inside the
    ``asin(d/l) = 0.1002`` rad where model (7) ends.

    ## Action Space

    ``Box(-u_max, u_max, (1,), float32)``: the motor voltage u (V), ``u_max = 12`` V by default.
    Actions outside the box are clipped (the applied voltage is ``info["voltage"]``); a non-finite
    action raises ``ValueError`` and leaves the state untouched.

    ## Observation Space

    ``Box((5,), float32)``; the true float64 state is ``env.unwrapped.state``.

    | Num | Observation                      | Min      | Max        | Unit  |
    |-----|----------------------------------|----------|------------|-------|
    | 0   | x1, ball position from the pivot | -0.1     | 0.5        | m     |
    | 1   | x2, ball velocity                | -3       | 3          | m/s   |
    | 2   | x3, beam angle alpha             | -x3_stop | x3_stop    | rad   |
    | 3   | x4, beam angular velocity        | -10      | 10         | rad/s |
    | 4   | y_d, setpoint                    | 0        | l          | m     |

    ## Rewards

    ``r = 0.5 exp(-|e| / 0.05 m) + 0.5 exp(-|e| / 0.005 m) - 0.01 (u / u_max)^2 - 2 s``
    per step with ``e = x1 - y_d`` and s the fraction of the step the beam spent on a stop, in
    ``[-2.01, 1]``, and -100 on the step where the ball leaves the beam
    (:mod:`ballbeam_gym.transition`; weights by ``reward_weights``).

    ## Starting State

    ``case=1..4`` (argument or reset option) starts the paper's case: x(0) = [0.38, 0, 0, 0] with
    the nominal ball (1), [0.38, 0, -0.0873, 0] with the nominal ball (2), [0.38, 0, 0, 0] with the
    small ball (3), as 3 with a force pulse at t = 10 s (4). Without a case, x(0) is uniform between
    ``x0_low = [0.05, 0, -0.08, 0]`` and ``x0_high = [0.35, 0, 0.08, 0]``, the ball is the nominal
    one (or drawn, ``randomize_ball=True``) and y_d = 0.2 m. The reset options ``case``, ``x0``,
    ``ball``, ``target`` and ``disturbance`` override (see :class:`~ballbeam_gym.scenarios.ScenarioConfig`).

    ## Episode End

    * Termination: the ball leaves the beam, x1 outside [0, l] (``info["termination"] = "ball_off_beam"``).
    * Truncation: ``episode_seconds`` (20 s) of simulated time, whatever ``frame_skip``.

    ## Arguments

    | Parameter           | Type                  | Default        | Description |
    |---------------------|-----------------------|----------------|-------------|
    | ``model``           | str                   | ``"nominal"``  | ``"nominal"`` (7), ``"simplified"`` (8), ``"fuzzy"`` (26) |
    | ``frame_skip``      | int                   | 1              | 1 ms internal steps per control period |
    | ``case``            | int or None           | None           | the paper's case 1-4 |
    | ``x0``              | sequence or None      | None           | fixed initial state [x1, x2, x3, x4] |
    | ``ball``            | str, dict, Ball, None | None           | ``"nominal"``, ``"small"``, ``{"mass": kg, "radius": m}`` |
    | ``target``          | float or "random"     | 0.2            | setpoint y_d (m), or uniform in ``target_range`` |
    | ``disturbance``     | profile, "random", None | None         | force on the ball (:mod:`ballbeam_gym.disturbances`) |
    | ``randomize_ball``  | bool                  | False          | draw the ball per reset (without case or ball) |
    | ``ball_mass_range`` | (float, float)        | (0.018, 0.032) | kg |
    | ``ball_radius_range`` | (float, float)      | (0.008, 0.010) | m |
    | ``x0_low``          | sequence              | [0.05, 0, -0.08, 0] | random initial state, low corner |
    | ``x0_high``         | sequence              | [0.35, 0, 0.08, 0]  | random initial state, high corner |
    | ``target_range``    | (float, float)        | (0.1, 0.3)     | m |
    | ``params``          | BallBeamParams        | Table I        | the plant, its stops and supply |
    | ``omega``           | float                 | 0.6            | T-S sector bound on \|x4\| (rad/s), ``model="fuzzy"`` |
    | ``uncertainty``     | callable or None      | None           | ``f(t, x, u) -> (df1, df2, df3, df4)`` added to x' (27) |
    | ``episode_seconds`` | float                 | 20.0           | truncation time (s) |
    | ``reward_weights``  | RewardWeights or dict | defaults       | see Rewards; a dict sets some fields |
    | ``backend``         | str                   | ``"auto"``     | ``"numba"`` when installed, else ``"python"``; same results |
    | ``render_mode``     | str or None           | None           | ``"rgb_array"`` or ``"human"`` |

    ## Version History

    * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        *,
        model: str = "nominal",
        frame_skip: int = 1,
        case: int | None = None,
        x0: Any = None,
        ball: Any = None,
        target: float | str = 0.2,
        disturbance: Any = None,
        randomize_ball: bool = False,
        ball_mass_range: tuple[float, float] = (0.018, 0.032),
        ball_radius_range: tuple[float, float] = (0.008, 0.010),
        x0_low: Any = (0.05, 0.0, -0.08, 0.0),
        x0_high: Any = (0.35, 0.0, 0.08, 0.0),
        target_range: tuple[float, float] = (0.1, 0.3),
        params: BallBeamParams | None = None,
        omega: float = OMEGA,
        uncertainty: Uncertainty | None = None,
        episode_seconds: float = 20.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        backend: str = "auto",
        render_mode: str | None = None,
    ) -> None:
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
        )
        self.backend = resolve_backend(backend)
        self._integrate: Callable[..., tuple[float, float, float, float]] = integrate
        if self.backend == "numba" and uncertainty is None:
            from ._numba import integrate_scalar

            self._integrate = integrate_scalar

        u_max = self.params.u_max
        self.action_space = spaces.Box(-u_max, u_max, shape=(1,), dtype=np.float32)
        low, high = observation_bounds(self.params)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low = tuple(float(v) for v in low)
        self._obs_high = tuple(float(v) for v in high)

        self.scenario: Scenario | None = None
        self._x: tuple[float, float, float, float] | None = None
        self._tick = 0
        self._disturbance = (0, 0, 0.0)
        self._c = self.params.coefficients()
        self._renderer: Any = None

    # --- properties -------------------------------------------------------------------------------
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
        """The setpoint y_d of the current episode (m)."""
        if self.scenario is None:
            raise RuntimeError("call reset() before reading the target")
        return self.scenario.target

    # --- Gymnasium API ----------------------------------------------------------------------------
    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply the voltage ``action`` (V) for one control period of ``frame_skip`` ms.

        Args:
            action: the voltage, shape ``(1,)`` (or a scalar).

        Returns:
            ``(observation, reward, terminated, truncated, info)``; ``info`` has ``"t"`` (s),
            ``"voltage"`` (the applied, clipped voltage, V), ``"beam_on_stop"`` (the beam touched or
            rested on a stop during the step) and
            ``"termination"`` (``"ball_off_beam"`` or ``None``).

        Raises:
            ValueError: for an action of another shape or a non-finite one.
            RuntimeError: before the first reset.
        """
        if self._x is None or self.scenario is None:
            raise RuntimeError("call reset() before step()")
        u = self._voltage(action)
        x1, x2, x3, x4, stop_ticks = self._integrate(
            self._model, *self._x, u, self._tick, self.frame_skip, self._disturbance, self._c,
            self.omega, DT_INTERNAL, self.params.x3_stop, self.uncertainty,
        )  # fmt: skip
        self._x = (x1, x2, x3, x4)
        self._tick += self.frame_skip
        params = self.params
        r, off_beam, truncated, on_stop = step_outcome(
            x1, stop_ticks / self.frame_skip, self.scenario.target, u, self._tick,
            self._horizon_ticks, params.l, params.u_max, self._w,
        )  # fmt: skip
        info = {
            "t": self._tick * DT_INTERNAL,
            "voltage": u,
            "beam_on_stop": on_stop,
            "termination": "ball_off_beam" if off_beam else None,
        }
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(r), off_beam, truncated, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode.

        Args:
            seed: seed of the env's generator (``np_random``), the only source of randomness.
            options: ``case``, ``x0``, ``ball``, ``target``, ``disturbance``; see the class docstring.

        Returns:
            ``(observation, info)``; ``info`` describes the episode: ``"case"``, ``"ball"``
            (mass, radius, inertia), ``"target"``, ``"disturbance"``, ``"t"``.

        Raises:
            ValueError: for an unknown option or an invalid value; the env stays as it was.
        """
        super().reset(seed=seed)
        scenario = self.scenarios.draw(self.np_random, options)
        self._start(scenario)
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._episode_info()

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
        return self._renderer.render(self._x, self.scenario.target, self.scenario.ball, self.t)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- helpers ----------------------------------------------------------------------------------
    def _start(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._c = ball_coefficients(self.params, scenario.ball)
        self._disturbance = scenario.disturbance.ticks()
        self._x = scenario.x0
        self._tick = 0

    def _episode_info(self) -> dict[str, Any]:
        assert self.scenario is not None
        return {
            "t": 0.0,
            "case": self.scenario.case,
            "ball": self.scenario.ball.as_dict(),
            "target": self.scenario.target,
            "disturbance": self.scenario.disturbance,
        }

    def _voltage(self, action: Any) -> float:
        if isinstance(action, np.ndarray) and action.shape == (1,):
            u = float(action[0])
        else:
            arr = np.asarray(action, dtype=np.float64)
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

    def _observation(self) -> np.ndarray:
        assert self._x is not None and self.scenario is not None
        return np.array(
            observation(*self._x, self.scenario.target, self._obs_low, self._obs_high),
            dtype=np.float32,
        )

    def __repr__(self) -> str:
        return f"BallBeamEnv(model={self.model!r}, frame_skip={self.frame_skip}, backend={self.backend!r})"
