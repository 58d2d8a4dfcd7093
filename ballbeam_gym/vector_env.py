"""``BallBeamVectorEnv``: many ball-and-beams in arrays, the ``vector_entry_point`` of ``BallBeam-v0``."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .env import (
    TERMINATION_NONE,
    SimulationSettings,
    check_seed,
    observation_bounds,
    resolve_backend,
)
from .fuzzy import OMEGA
from .integrator import DT_INTERNAL, Uncertainty, integrate, model_code
from .params import BallBeamParams, Coefficients, ball_coefficients
from .references import Reference
from .scenarios import RESET_OPTIONS, Scenario, ScenarioConfig
from .transition import RewardWeights, observation, step_outcome
from .validation import describe, integer

__all__ = ["INFO_KEYS", "MAX_NUM_ENVS", "BallBeamVectorEnv"]

#: The most rows a vector env may hold: 2^18 = 262 144, 16 times the largest batch the benchmark
#: runs. Measured on one core, a row takes about 3 kB of resident memory at its peak (its arrays,
#: generator and episode) and 0.27 ms to build and reset, so the largest env takes about 0.8 GB
#: and 70 s to start (docs/limits.md).
MAX_NUM_ENVS = 2**18

_PER_ENV_KWARGS = ("case", "x0", "ball", "target", "disturbance", "params", "model")
#: The keys of every ``infos`` of :meth:`BallBeamVectorEnv.reset` and :meth:`BallBeamVectorEnv.step`
#: (each with its ``_key`` mask, all True): those of the single env's info, one entry per row.
INFO_KEYS = (
    "t", "voltage", "beam_on_stop", "termination", "observation_clipped", "target", "case",
    "ball_mass", "ball_radius",
)  # fmt: skip


def _is_per_env(name: str, value: Any, n: int) -> bool:
    """Whether a scenario setting holds one value per env."""
    if value is None or isinstance(value, (str, Mapping, Reference)):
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


def _check_threads(threads: Any, backend: str) -> int | None:
    """``threads`` as an int (or None) if the backend's kernels can run on that many threads."""
    if threads is None:
        return None
    if backend == "numba":
        import numba

        most, source = numba.config.NUMBA_NUM_THREADS, "NUMBA_NUM_THREADS"
    else:
        most, source = 1, "the NumPy backend runs on one"
    if (
        isinstance(threads, (int, np.integer))
        and not isinstance(threads, (bool, np.bool_))
        and 1 <= threads <= most
    ):
        return int(threads)
    raise ValueError(
        f"threads must be None (chosen by the machine's load) or an integer in [1, {most}] "
        f"({source}), got {threads!r}"
    )


def _split(settings: Mapping[str, Any], n: int) -> list[dict[str, Any]] | None:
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
    generator per row), the same reward, the same info. The tests hold the two to 1e-12.

    The scenario arguments ``case``, ``ball``, ``target``, ``disturbance``, ``params`` and
    ``model`` may hold one value per env (a sequence of length ``num_envs``), ``x0`` an array
    ``(num_envs, 4)``; so may the same keys of ``reset(options=...)``. Rows may run different
    models and plants. Autoreset follows Gymnasium's modes; the default ``NEXT_STEP`` resets a
    finished row on the following ``step`` (ignoring its action, reward 0). ``SAME_STEP`` resets
    it at once and puts the last observation in ``infos["final_obs"]``; ``DISABLED`` leaves it to
    ``reset(options={"reset_mask": mask})``.

    Args:
        num_envs: number of rows, an integer in ``[1, MAX_NUM_ENVS]`` (262 144).
        autoreset_mode: an :class:`gymnasium.vector.AutoresetMode` or its value.
        threads: threads of the Numba kernel: ``None`` (default) times one thread against
            :func:`~ballbeam_gym.threads.kernel_threads` threads as it steps and runs the faster
            (batches under 512 rows: one thread); an integer fixes the count. The results are the
            same on any count. See :class:`ballbeam_gym._numba.StepKernel` and docs/performance.md.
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
        "render_fps": 1000,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        model: Any = "nominal",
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
        randomize_motor: float = 0.0,
        model_mix: Mapping[str, float] | None = None,
        reference_mix: Mapping[str, float] | None = None,
        params: BallBeamParams | None = None,
        omega: float = OMEGA,
        uncertainty: Uncertainty | None = None,
        episode_seconds: float = 20.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        backend: str = "auto",
        threads: int | None = None,
        render_mode: str | None = None,
        observation: str = "v0",
        preview_steps: int = 0,
        preview_dt: float = 0.02,
    ) -> None:
        self._configure_observation(observation, preview_steps, preview_dt)
        n = self.num_envs = integer(
            num_envs, "num_envs", low=1, high=MAX_NUM_ENVS,
            why="MAX_NUM_ENVS: about 3 kB and 0.27 ms per row; see docs/limits.md",
        )  # fmt: skip
        try:
            mode = AutoresetMode(autoreset_mode)
        except (ValueError, TypeError):
            raise ValueError(
                f"unknown autoreset_mode {describe(autoreset_mode)}; valid modes are "
                f"{[m.value for m in AutoresetMode]}"
            ) from None
        self.autoreset_mode = mode
        per_row_model = _is_per_env("model", model, n)
        self._configure(
            params=params, model=model[0] if per_row_model else model, frame_skip=frame_skip,
            episode_seconds=episode_seconds, omega=omega, uncertainty=uncertainty,
            reward_weights=reward_weights, render_mode=render_mode,
        )  # fmt: skip
        self.metadata["autoreset_mode"] = mode
        self.backend = resolve_backend(backend)
        if uncertainty is not None:
            self.backend = "python"
        threads = _check_threads(threads, self.backend)
        self._kernel: Any = None
        if self.backend == "numba":
            from ._numba import StepKernel

            self._kernel = StepKernel(self._model, n, threads, self.frame_skip)

        settings = dict(
            case=case, x0=x0, ball=ball, target=target, disturbance=disturbance,
            randomize_ball=randomize_ball, ball_mass_range=ball_mass_range,
            ball_radius_range=ball_radius_range, x0_low=x0_low, x0_high=x0_high,
            target_range=target_range, model=model, randomize_motor=randomize_motor,
            model_mix=model_mix, reference_mix=reference_mix, horizon_s=self.horizon_s,
            derivative_bounds=self._derivative_bounds,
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
        layout = (self.observation, self.preview_steps)
        low, high = observation_bounds(self.params, np.float32, *layout)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        # The kernel clips the five state columns; v1's reference columns are appended after.
        self._obs_low, self._obs_high = (b[:5] for b in observation_bounds(self.params, np.float64))

        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(n)]
        self._x = np.zeros((4, n), dtype=np.float64)
        self._tick = np.zeros(n, dtype=np.int64)
        self._models = np.full(n, self._model, dtype=np.int64)
        self._target = np.full(n, 0.2)
        self._references: dict[int, Reference] = {}  # rows whose setpoint changes in time
        self._dist_start = np.zeros(n, dtype=np.int64)
        self._dist_end = np.zeros(n, dtype=np.int64)
        self._dist_force = np.zeros(n, dtype=np.float64)
        base = self.params.coefficients()
        # One column per row; the fields of Coefficients are views of its rows, so the NumPy path
        # and the compiled kernel (which takes the table) see the same numbers.
        self._c_table = np.repeat(np.array(base, dtype=np.float64)[:, None], n, axis=1)
        self._c = Coefficients(*self._c_table)
        self._scenarios: list[Scenario | None] = [None] * n
        self._row_plant: list[Any] = [(self.params, self.params.ball)] * n  # what _c holds
        self._case = np.zeros(n, dtype=np.int64)
        self._ball_mass = np.zeros(n)
        self._ball_radius = np.zeros(n)
        self._done = np.zeros(n, dtype=bool)
        self._t = np.zeros(n)  # the rows' times after the last step (s)
        self._all_rows = np.ones(n, dtype=bool)  # the infos' masks: every row, every key
        self._all_rows.setflags(write=False)
        self._started = False
        self._renderer: Any = None

    # --- properties -------------------------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        """Simulated time since each row's reset (s)."""
        return self._tick * DT_INTERNAL

    @property
    def threads(self) -> int:
        """The threads of the compiled kernel's last step (1 on the NumPy backend)."""
        return 1 if self._kernel is None else self._kernel.threads

    @property
    def state(self) -> np.ndarray:
        """The true states, ``(num_envs, 4)`` float64 (a copy)."""
        return self._x.T.copy()

    @property
    def target(self) -> np.ndarray:
        """The setpoints y_d of the rows at their current times (m)."""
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
            ``(observations, infos)``; ``infos`` has :data:`INFO_KEYS` for every row.

        Raises:
            ValueError: for bad seeds or options, or a row whose episode cannot be drawn; no row
                changes then (state, episode, generator), whichever row is at fault.
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != n:
                raise ValueError(f"seed must be None, an int or {n} seeds, got {len(seed)} seeds")
            seeds = [check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        else:
            first = check_seed(seed)
            seeds = [first + i for i in range(n)]  # type: ignore[operator]
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a dict, got {describe(options)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(n)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},) with a True, "
                    f"got {describe(mask)}"
                )
            rows = np.flatnonzero(mask)
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {describe(sorted(map(str, unknown)))}; valid options are "
                f"{list(RESET_OPTIONS)}"
            )
        per_row = _split(options, n) or [options] * n
        # Validate every row and every seed first, then draw every row's episode (restoring the
        # generators if a draw fails), and only then commit.
        resolved = [(i, self._configs[i].resolve(per_row[i])) for i in rows]
        generators = {i: seeding.np_random(seeds[i])[0] for i in rows if seeds[i] is not None}
        kept = {i: self._rngs[i].bit_generator.state for i in rows if seeds[i] is None}
        drawn = []
        try:
            for i, r in resolved:
                rng = generators.get(i, self._rngs[i])
                drawn.append((i, rng, self._configs[i].draw(rng, r)))
        except Exception:
            for i, state in kept.items():
                self._rngs[i].bit_generator.state = state
            raise
        for i, rng, scenario in drawn:
            self._rngs[i] = rng
            self._start_row(i, scenario)
        self._done[rows] = False
        self._started = True
        infos = self._infos(
            np.zeros(n), np.abs(self._x[2]) >= self.params.x3_stop, np.zeros(n, dtype=np.int64),
            self._clipped(),
        )  # fmt: skip
        return self._with_reference(self._observations()), infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Apply one voltage per row for one control period.

        Args:
            actions: volts, shape ``(num_envs, 1)`` (or ``(num_envs,)``), real numbers.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``; ``infos`` has
            :data:`INFO_KEYS` for every row; in ``SAME_STEP`` mode, when rows end, their last
            observation in ``final_obs`` and their last info (the same keys) in ``final_info``,
            while the top level describes the episodes they start.

        Raises:
            ValueError: for actions of another shape, dtype, or with non-finite entries; nothing
                changes then.
            RuntimeError: before the first reset.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        raw = np.asarray(actions)
        if raw.dtype.kind not in "fiu":
            raise ValueError(
                f"actions must be real voltages (V), got an array of dtype {raw.dtype}"
            )
        u = raw.astype(np.float64, copy=False)
        if u.shape not in ((n, 1), (n,)):
            raise ValueError(f"actions must have shape ({n}, 1) (volts), got shape {u.shape}")
        u = u.reshape(n)
        # A finite sum settles it in one pass; only a non-finite one needs the elementwise check.
        if not (math.isfinite(float(u.sum())) or np.isfinite(u).all()):
            bad = np.flatnonzero(~np.isfinite(u))
            raise ValueError(
                f"actions must be finite voltages in [-{self.params.u_max}, {self.params.u_max}] V; "
                f"rows {bad.tolist()} are not"
            )
        ended = self._done.any()
        if ended and self.autoreset_mode == AutoresetMode.DISABLED:
            raise RuntimeError(
                "rows "
                f"{np.flatnonzero(self._done).tolist()} have ended; reset them with "
                "reset(options={'reset_mask': mask}) (autoreset_mode DISABLED)"
            )
        restart = self._done if ended and self.autoreset_mode == AutoresetMode.NEXT_STEP else None

        obs, rewards, terminated, truncated, on_stop, clipped, done, reason, u = self._advance(u)
        if restart is not None:
            rows = np.flatnonzero(restart)
            for i in rows:
                self._start_row(i, self._configs[i].draw(self._rngs[i]))
            rewards[rows] = 0.0
            terminated[rows] = False
            truncated[rows] = False
            done[rows] = False
            u[rows] = 0.0
            reason[rows] = TERMINATION_NONE
            on_stop[rows] = np.abs(self._x[2, rows]) >= self.params.x3_stop
            obs[rows], clipped[rows] = self._observations(rows), self._clipped(rows)
        final: tuple[np.ndarray, dict[str, Any]] | None = None
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            # As Gymnasium's SyncVectorEnv: the finished rows' last observation and info go to
            # final_obs / final_info, the top level describes the episodes they start.
            final = (
                self._with_reference(obs.copy()),
                self._infos(u.copy(), on_stop.copy(), reason.copy(), clipped.copy(), self._t),
            )
            rows = np.flatnonzero(done)
            for i in rows:
                self._start_row(i, self._configs[i].draw(self._rngs[i]))
            obs[rows], clipped[rows] = self._observations(rows), self._clipped(rows)
            u[rows], reason[rows] = 0.0, TERMINATION_NONE
            on_stop[rows] = np.abs(self._x[2, rows]) >= self.params.x3_stop
            self._done[:] = False
        else:
            self._done = done
        # The kernel's times hold unless rows were reset in this step.
        infos = self._infos(
            u, on_stop, reason, clipped, self._t if restart is None and final is None else None
        )
        if final is not None:
            infos["final_obs"], infos["_final_obs"] = final[0], done.copy()
            infos["final_info"], infos["_final_info"] = final[1], done.copy()
        return self._with_reference(obs), rewards, terminated, truncated, infos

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
                self._renderer.render(
                    tuple(self._x[:, i]), float(self._target[i]), scenario.ball, 0.0
                )
            )
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- helpers ----------------------------------------------------------------------------------
    def _advance(self, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """One control period of every row, the voltages ``u`` (finite) clipped to the supply.

        Returns:
            ``(observations, rewards, terminated, truncated, on_stop, clipped, done, reason,
            applied voltages)``; ``reason`` is the termination code of each row.
        """
        c, x, p, n = self._c, self._x, self.params, self.num_envs
        if self._references:
            t_next = (self._tick + self.frame_skip) * DT_INTERNAL
            for i, reference in self._references.items():
                self._target[i] = reference.value(float(t_next[i]))
        if self._kernel is not None:
            obs = np.empty((n, 5), dtype=np.float32)
            rewards, applied, self._t = np.empty(n), np.empty(n), np.empty(n)
            flags = np.empty((6, n), dtype=np.bool_)
            reason = np.empty(n, dtype=np.int64)
            self._kernel(
                self._models, x, u, self._tick, self.frame_skip, self._dist_start, self._dist_end,
                self._dist_force, self._c_table, self.omega, DT_INTERNAL, p.x3_stop, self._target,
                self._horizon_ticks, p.l, p.u_max, self._w, self._obs_low, self._obs_high,
                obs, rewards, flags, applied, reason, self._t,
            )  # fmt: skip
            return obs, rewards, flags[0], flags[1], flags[2], flags[4], flags[5], reason, applied
        u = np.clip(u, -p.u_max, p.u_max)
        before = x.copy()
        stop_ticks = np.zeros(n, dtype=np.int64)
        models = np.unique(self._models)
        for code in models:
            rows = slice(None) if len(models) == 1 else np.flatnonzero(self._models == code)
            rc = c if len(models) == 1 else Coefficients(*(field[rows] for field in c))
            x1, x2, x3, x4, stops = integrate(
                int(code), x[0, rows], x[1, rows], x[2, rows], x[3, rows], u[rows],
                self._tick[rows], self.frame_skip,
                (self._dist_start[rows], self._dist_end[rows], self._dist_force[rows]), rc,
                self.omega, DT_INTERNAL, p.x3_stop, self.uncertainty,
            )  # fmt: skip
            x[0, rows], x[1, rows], x[2, rows], x[3, rows] = x1, x2, x3, x4
            stop_ticks[rows] = stops
        self._tick += self.frame_skip
        non_finite = ~np.isfinite(x).all(axis=0)
        if non_finite.any():
            x[:, non_finite] = before[:, non_finite]
        rewards, terminated, truncated, on_stop = step_outcome(
            x[0], stop_ticks / self.frame_skip, self._target, u, self._tick, self._horizon_ticks,
            p.l, p.u_max, self._w,
        )  # fmt: skip
        if non_finite.any():
            rewards = np.where(non_finite, -self._w[5], rewards)
            terminated = terminated | non_finite
            truncated = truncated & ~non_finite
        # TERMINATION_BALL_OFF_BEAM (1) for a terminated row, TERMINATION_NON_FINITE (2) when its
        # state also turned non-finite (a non-finite row is always terminated).
        reason = terminated.astype(np.int64) + non_finite
        self._t = self._tick * DT_INTERNAL
        return (
            self._observations(), rewards, terminated, truncated, on_stop, self._clipped(),
            terminated | truncated, reason, u,
        )  # fmt: skip

    def _start_row(self, i: int, scenario: Scenario) -> None:
        self._scenarios[i] = scenario
        self._x[:, i] = scenario.x0
        self._tick[i] = 0
        self._target[i] = scenario.target
        if scenario.reference.is_constant:
            self._references.pop(i, None)
        else:
            self._references[i] = scenario.reference
        self._models[i] = model_code(scenario.model)
        self._dist_start[i], self._dist_end[i], self._dist_force[i] = scenario.disturbance.ticks()
        plant = (scenario.params, scenario.ball)
        held = self._row_plant[i]
        if plant[0] is not held[0] or plant[1] is not held[1]:  # same objects: same coefficients
            for column, value in zip(self._c, ball_coefficients(*plant), strict=True):
                column[i] = value
            self._row_plant[i] = plant
        self._case[i] = 0 if scenario.case is None else scenario.case
        self._ball_mass[i] = scenario.ball.mass
        self._ball_radius[i] = scenario.ball.radius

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

    def _with_reference(self, obs: np.ndarray) -> np.ndarray:
        """The observations with v1's reference columns: ẏ_d, ÿ_d and the preview, row by row.

        The rows whose setpoint is constant get 0, 0 and their y_d; the others their profile's
        values at the row's time (as the single env, :meth:`BallBeamEnv._reference_columns`).
        """
        if self.observation == "v0":
            return obs
        n, k = self.num_envs, self.preview_steps
        extra = np.zeros((n, 2 + k))
        extra[:, 2:] = self._target[:, None]
        times = self._tick * DT_INTERNAL
        for i, reference in self._references.items():
            t = float(times[i])
            extra[i, 0], extra[i, 1] = float(reference.rate(t)), float(reference.accel(t))
            if k:
                extra[i, 2:] = reference.value(t + self._preview_offsets)
        return np.concatenate([obs, extra.astype(np.float32)], axis=1)

    def _clipped(self, rows: Any = slice(None)) -> np.ndarray:
        """Whether each row's observation is clipped to the space."""
        x = self._x[:, rows]
        lo, hi = self._obs_low[:4, None], self._obs_high[:4, None]
        return ((x < lo) | (x > hi)).any(axis=0)

    def _infos(
        self,
        u: np.ndarray,
        on_stop: np.ndarray,
        reason: np.ndarray,
        clipped: np.ndarray,
        t: np.ndarray | None = None,
    ) -> dict[str, Any]:
        """The infos of a step.

        The arrays given (owned by the caller's step) and copies of the episode columns, each key
        with the same all-True mask (read-only, shared).
        """
        values = (
            self._tick * DT_INTERNAL if t is None else t, u, on_stop, reason, clipped,
            self._target.copy(),
            self._case.copy(), self._ball_mass.copy(), self._ball_radius.copy(),
        )  # fmt: skip
        mask = self._all_rows
        out: dict[str, Any] = {}
        for key, value in zip(INFO_KEYS, values, strict=True):
            out[key] = value
            out[f"_{key}"] = mask
        return out

    def __repr__(self) -> str:
        return (
            f"BallBeamVectorEnv(num_envs={self.num_envs}, model={self.model!r}, "
            f"frame_skip={self.frame_skip}, backend={self.backend!r})"
        )
