"""``BallBeamVectorEnv``: many ball-and-beams in arrays, the ``vector_entry_point`` of ``BallBeam-v0``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .env import SimulationSettings, observation_bounds, resolve_backend
from .fuzzy import OMEGA
from .integrator import DT_INTERNAL, Uncertainty, integrate
from .params import BallBeamParams, Coefficients, ball_coefficients
from .scenarios import RESET_OPTIONS, Scenario, ScenarioConfig
from .transition import RewardWeights, observation, step_outcome

__all__ = ["BallBeamVectorEnv"]

_PER_ENV_KWARGS = ("case", "x0", "ball", "target", "disturbance")


def _is_per_env(name: str, value: Any, n: int) -> bool:
    """Whether a scenario setting holds one value per env."""
    if value is None or isinstance(value, (str, dict)):
        return False
    if name == "x0":
        return np.ndim(value) == 2
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != n:
            raise ValueError(
                f"a per-env {name!r} needs one entry per env ({n}), got {len(value)} entries"
            )
        return True
    return False


def _split(settings: dict[str, Any], n: int) -> list[dict[str, Any]] | None:
    """One dict of settings per env where any setting is per-env, else ``None``."""
    per_env = [k for k, v in settings.items() if k in _PER_ENV_KWARGS and _is_per_env(k, v, n)]
    if not per_env:
        return None
    if "x0" in per_env and np.shape(settings["x0"]) != (n, 4):
        raise ValueError(
            f"a per-env x0 must have shape ({n}, 4), got shape {np.shape(settings['x0'])}"
        )
    return [{k: (v[i] if k in per_env else v) for k, v in settings.items()} for i in range(n)]


class BallBeamVectorEnv(SimulationSettings, VectorEnv):
    """``num_envs`` copies of ``BallBeam-v0`` advanced together, the state held in arrays.

    Row i behaves exactly like a :class:`~ballbeam_gym.env.BallBeamEnv` built with the same
    arguments and reset with ``seed + i`` (the convention of Gymnasium's ``SyncVectorEnv``): the
    same equations (:func:`ballbeam_gym.integrator.integrate` on arrays, or compiled by Numba over
    the rows), the same episode draws (:class:`~ballbeam_gym.scenarios.ScenarioConfig` on a
    generator per row), the same reward. The tests hold the two to 1e-12.

    The scenario arguments ``case``, ``ball``, ``target`` and ``disturbance`` may hold one value
    per env (a sequence of length ``num_envs``), ``x0`` an array ``(num_envs, 4)``; so may the
    same keys of ``reset(options=...)``. Autoreset follows Gymnasium's modes; the default
    ``NEXT_STEP`` resets a finished row on the following ``step`` (ignoring its action, reward 0).
    ``SAME_STEP`` resets it at once and puts the last observation in ``infos["final_obs"]``;
    ``DISABLED`` leaves it to ``reset(options={"reset_mask": mask})``.

    Args:
        num_envs: number of rows.
        autoreset_mode: an :class:`gymnasium.vector.AutoresetMode` or its value.
        **kwargs: the arguments of :class:`~ballbeam_gym.env.BallBeamEnv` (``render_mode`` only
            ``"rgb_array"``). ``uncertainty`` is called with arrays and runs on the NumPy backend.

    Example:
        >>> import gymnasium as gym, numpy as np, ballbeam_gym
        >>> envs = gym.make_vec("BallBeam-v0", num_envs=4, vectorization_mode="vector_entry_point")
        >>> obs, infos = envs.reset(seed=0, options={"case": [1, 2, 3, 4]})
        >>> obs, rewards, terminations, truncations, infos = envs.step(np.full((4, 1), 2.0))
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        model: str = "nominal",
        frame_skip: int = 1,
        case: Any = None,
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
        params: BallBeamParams | None = None,
        omega: float = OMEGA,
        uncertainty: Uncertainty | None = None,
        episode_seconds: float = 20.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        backend: str = "auto",
        render_mode: str | None = None,
    ) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        n = self.num_envs = int(num_envs)
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"unknown autoreset_mode {autoreset_mode!r}; valid modes are "
                f"{[m.value for m in AutoresetMode]}"
            ) from None
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._configure(
            params=params, model=model, frame_skip=frame_skip, episode_seconds=episode_seconds,
            omega=omega, uncertainty=uncertainty, reward_weights=reward_weights,
            render_mode=render_mode,
        )  # fmt: skip
        self.backend = resolve_backend(backend)
        if uncertainty is not None:
            self.backend = "python"
        self._kernel: Any = None
        if self.backend == "numba":
            from ._numba import step_rows

            self._kernel = step_rows

        settings = dict(
            case=case, x0=x0, ball=ball, target=target, disturbance=disturbance,
            randomize_ball=randomize_ball, ball_mass_range=ball_mass_range,
            ball_radius_range=ball_radius_range, x0_low=x0_low, x0_high=x0_high,
            target_range=target_range,
        )  # fmt: skip
        rows = _split(settings, n)
        if rows is None:
            shared = ScenarioConfig(self.params, **settings)
            self._configs = [shared] * n
        else:
            self._configs = [ScenarioConfig(self.params, **row) for row in rows]

        u_max = self.params.u_max
        self.single_action_space = spaces.Box(-u_max, u_max, shape=(1,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, n)
        low, high = observation_bounds(self.params)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._obs_low = low.astype(np.float64)
        self._obs_high = high.astype(np.float64)

        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(n)]
        self._x = np.zeros((4, n), dtype=np.float64)
        self._tick = np.zeros(n, dtype=np.int64)
        self._target = np.full(n, 0.2)
        self._dist_start = np.zeros(n, dtype=np.int64)
        self._dist_end = np.zeros(n, dtype=np.int64)
        self._dist_force = np.zeros(n, dtype=np.float64)
        base = self.params.coefficients()
        self._c = Coefficients(*(np.full(n, float(v)) for v in base))
        self._scenarios: list[Scenario | None] = [None] * n
        self._row_ball: list[Any] = [self.params.ball] * n  # the ball each row's coefficients hold
        self._done = np.zeros(n, dtype=bool)
        self._started = False
        self._renderer: Any = None

    # --- properties -------------------------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        """Simulated time since each row's reset (s)."""
        return self._tick * DT_INTERNAL

    @property
    def state(self) -> np.ndarray:
        """The true states, ``(num_envs, 4)`` float64 (a copy)."""
        return self._x.T.copy()

    @property
    def target(self) -> np.ndarray:
        """The setpoints y_d of the rows' episodes (m)."""
        return self._target.copy()

    @property
    def scenarios(self) -> list[Scenario | None]:
        """Each row's current episode."""
        return list(self._scenarios)

    # --- Gymnasium API ----------------------------------------------------------------------------
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every row, or the rows of ``options["reset_mask"]``.

        Args:
            seed: ``None``, an int (row i gets ``seed + i``) or one seed per row.
            options: the single env's reset options, each a single value or one per row, plus
                ``reset_mask`` (bool array ``(num_envs,)``) to reset only some rows.

        Returns:
            ``(observations, infos)``; ``infos`` has ``case`` (0 for none), ``target``,
            ``ball_mass``, ``ball_radius`` for the reset rows (masks ``_case``, ...).

        Raises:
            ValueError: for bad seeds or options; no row is changed then.
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be None, an int or {n} seeds, got {len(seeds)} seeds")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(n)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},) with a True, "
                    f"got {mask!r}"
                )
            rows = np.flatnonzero(mask)
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; valid options are {list(RESET_OPTIONS)}"
            )
        per_row = _split(options, n) or [options] * n
        # Draw every row first (all validation happens here), then commit.
        drawn = []
        for i in rows:
            rng = self._rngs[i] if seeds[i] is None else seeding.np_random(seeds[i])[0]
            drawn.append((i, rng, self._configs[i].draw(rng, per_row[i])))
        for i, rng, scenario in drawn:
            self._rngs[i] = rng
            self._start_row(i, scenario)
        self._done[rows] = False
        self._started = True
        return self._observations(), self._episode_infos(rows)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Apply one voltage per row for one control period.

        Args:
            actions: volts, shape ``(num_envs, 1)`` (or ``(num_envs,)``).

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``; ``infos`` has
            ``voltage`` and ``beam_on_stop`` per row, the episode keys of :meth:`reset` for rows
            that were reset, and ``final_obs`` in ``SAME_STEP`` mode.

        Raises:
            ValueError: for actions of another shape or with non-finite entries; nothing changes.
            RuntimeError: before the first reset.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        u = np.asarray(actions, dtype=np.float64)
        if u.shape not in ((n, 1), (n,)):
            raise ValueError(f"actions must have shape ({n}, 1) (volts), got shape {u.shape}")
        u = u.reshape(n)
        if not np.isfinite(u).all():
            bad = np.flatnonzero(~np.isfinite(u))
            raise ValueError(
                f"actions must be finite voltages in [-{self.params.u_max}, {self.params.u_max}] V; "
                f"rows {bad.tolist()} are not"
            )
        if self.autoreset_mode == AutoresetMode.DISABLED and self._done.any():
            raise RuntimeError(
                "rows "
                f"{np.flatnonzero(self._done).tolist()} have ended; reset them with "
                "reset(options={'reset_mask': mask}) (autoreset_mode DISABLED)"
            )
        u_max = self.params.u_max
        u = np.minimum(np.maximum(u, -u_max), u_max)
        restart = self._done.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else None

        obs, rewards, terminated, truncated, on_stop = self._advance(u)
        infos: dict[str, Any] = {
            "voltage": u,
            "_voltage": np.ones(n, dtype=bool),
            "beam_on_stop": on_stop,
            "_beam_on_stop": np.ones(n, dtype=bool),
        }
        done = terminated | truncated
        if restart is not None and restart.any():
            rows = np.flatnonzero(restart)
            for i in rows:
                self._start_row(i, self._configs[i].draw(self._rngs[i]))
            rewards[rows] = 0.0
            terminated[rows] = False
            truncated[rows] = False
            done[rows] = False
            infos.update(self._episode_infos(rows))
            obs[rows] = self._observations(rows)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            infos["final_obs"] = obs.copy()
            infos["_final_obs"] = done.copy()
            rows = np.flatnonzero(done)
            for i in rows:
                self._start_row(i, self._configs[i].draw(self._rngs[i]))
            infos.update(self._episode_infos(rows))
            obs[rows] = self._observations(rows)
            self._done[:] = False
        else:
            self._done = done
        return obs, rewards, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``(400, 600, 3)`` frame per row in ``"rgb_array"`` mode."""
        if self.render_mode is None:
            return None
        from .render import BallBeamRenderer

        if self._renderer is None:
            self._renderer = BallBeamRenderer(self.params, "rgb_array", self.metadata["render_fps"])
        frames = []
        for i, scenario in enumerate(self._scenarios):
            if scenario is None:
                raise RuntimeError("call reset() before render()")
            frames.append(
                self._renderer.render(tuple(self._x[:, i]), scenario.target, scenario.ball, 0.0)
            )
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- helpers ----------------------------------------------------------------------------------
    def _advance(
        self, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One control period of every row: observations, rewards, terminated, truncated, on_stop."""
        c, x, p, n = self._c, self._x, self.params, self.num_envs
        if self._kernel is not None:
            obs = np.empty((n, 5), dtype=np.float32)
            rewards = np.empty(n)
            flags = np.empty((3, n), dtype=np.bool_)
            self._kernel(
                self._model, x, u, self._tick, self.frame_skip, self._dist_start, self._dist_end,
                self._dist_force, c, self.omega, DT_INTERNAL, p.x3_stop, self._target,
                self._horizon_ticks, p.l, p.u_max, self._w, self._obs_low, self._obs_high,
                obs, rewards, flags,
            )  # fmt: skip
            return obs, rewards, flags[0], flags[1], flags[2]
        x[0], x[1], x[2], x[3], stop_ticks = integrate(
            self._model, x[0], x[1], x[2], x[3], u, self._tick, self.frame_skip,
            (self._dist_start, self._dist_end, self._dist_force), c, self.omega,
            DT_INTERNAL, p.x3_stop, self.uncertainty,
        )  # fmt: skip
        self._tick += self.frame_skip
        rewards, terminated, truncated, on_stop = step_outcome(
            x[0], stop_ticks / self.frame_skip, self._target, u, self._tick, self._horizon_ticks,
            p.l, p.u_max, self._w,
        )  # fmt: skip
        return self._observations(), rewards, terminated, truncated, on_stop

    def _start_row(self, i: int, scenario: Scenario) -> None:
        self._scenarios[i] = scenario
        self._x[:, i] = scenario.x0
        self._tick[i] = 0
        self._target[i] = scenario.target
        self._dist_start[i], self._dist_end[i], self._dist_force[i] = scenario.disturbance.ticks()
        if scenario.ball is not self._row_ball[i]:  # the same ball object: same coefficients
            for column, value in zip(
                self._c, ball_coefficients(self.params, scenario.ball), strict=True
            ):
                column[i] = value
            self._row_ball[i] = scenario.ball

    def _observations(self, rows: Any = slice(None)) -> np.ndarray:
        if isinstance(rows, np.ndarray) and len(rows) <= 8:  # a few autoreset rows: on floats
            low, high = self._obs_low.tolist(), self._obs_high.tolist()
            return np.array(
                [
                    observation(*self._x[:, i].tolist(), float(self._target[i]), low, high)
                    for i in rows
                ],
                dtype=np.float32,
            ).reshape(len(rows), 5)
        x = self._x[:, rows]
        columns = observation(
            x[0], x[1], x[2], x[3], self._target[rows], self._obs_low, self._obs_high
        )
        return np.stack(columns, axis=1).astype(np.float32)

    def _episode_infos(self, rows: np.ndarray) -> dict[str, Any]:
        n = self.num_envs
        mask = np.zeros(n, dtype=bool)
        mask[rows] = True
        case = np.zeros(n, dtype=np.int64)
        mass = np.zeros(n)
        radius = np.zeros(n)
        target = np.zeros(n)
        for i in rows:
            s = self._scenarios[i]
            assert s is not None
            case[i] = 0 if s.case is None else s.case
            mass[i], radius[i], target[i] = s.ball.mass, s.ball.radius, s.target
        out: dict[str, Any] = {}
        for key, value in (
            ("case", case),
            ("target", target),
            ("ball_mass", mass),
            ("ball_radius", radius),
        ):
            out[key] = value
            out[f"_{key}"] = mask.copy()
        return out

    def __repr__(self) -> str:
        return (
            f"BallBeamVectorEnv(num_envs={self.num_envs}, model={self.model!r}, "
            f"frame_skip={self.frame_skip}, backend={self.backend!r})"
        )
