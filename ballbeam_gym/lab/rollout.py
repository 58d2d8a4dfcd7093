"""Running a policy on the plant and recording what it did.

:func:`rollout` runs any object with Stable-Baselines3's ``predict`` (a controller, a shipped
agent, an SB3 model fed raw observations) for one episode on ``BallBeam-v0`` and returns a
:class:`Trajectory`; :func:`rollout_batch` runs many episodes at once on the vector env with one
batched ``predict`` per step. :mod:`ballbeam_gym.lab.metrics` turns a trajectory into numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from ..scenarios import Scenario

__all__ = [
    "PolicyStepError",
    "PredictPolicy",
    "Trajectory",
    "checked_actions",
    "episode_info",
    "rollout",
    "rollout_batch",
]


class PolicyStepError(RuntimeError):
    """A policy's ``predict`` raised, or returned actions that are not one finite voltage per row.

    Attributes:
        step: the control step (0 is the first ``predict`` of the episode).
        time_s: the simulated time of that step (s).
        rows: the rows of a batch that failed (``None``: the policy raised, for the whole batch).
        reason: what was wrong.
    """

    def __init__(self, step: int, time_s: float, rows: list[int] | None, reason: str) -> None:
        super().__init__(f"at step {step} (t = {time_s:.3f} s): {reason}")
        self.step = step
        self.time_s = time_s
        self.rows = rows
        self.reason = reason

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.step, self.time_s, self.rows, self.reason))


def checked_actions(action: Any, n: int | None) -> tuple[np.ndarray | None, list[int] | None, str]:
    """One finite voltage per observation, or why not.

    Args:
        action: what ``predict`` returned as actions.
        n: rows of the batch, or None for a single observation.

    Returns:
        ``(actions as float32 of shape (1,) or (n, 1), None, "")`` when they are good, else
        ``(None, failing rows or None, reason)``.
    """
    try:
        arr = np.asarray(action)
    except Exception as err:
        return None, None, f"predict() returned {type(action).__name__}, not an array ({err})"
    if arr.dtype.kind not in "fiu":
        return None, None, f"predict() returned {arr.dtype} actions, not real volts"
    valid = {(), (1,), (1, 1)} if n is None else {(n, 1), (n,)}
    if arr.shape not in valid:
        expected = "(1,)" if n is None else f"({n}, 1)"
        return None, None, f"predict() returned actions of shape {arr.shape}, expected {expected}"
    flat = arr.astype(np.float64).reshape(-1)
    bad = np.flatnonzero(~np.isfinite(flat))
    if bad.size:
        rows = bad.tolist() if n is not None else None
        return None, rows, f"predict() returned a non-finite voltage {flat[bad[0]]!r}"
    shape = (1,) if n is None else (n, 1)
    return flat.astype(np.float32).reshape(shape), None, ""


def _predict(
    policy: Any, obs: Any, state: Any, start: Any, n: int | None, step: int, t: float
) -> tuple[np.ndarray, Any]:
    """``policy.predict`` with its failures as :class:`PolicyStepError`."""
    try:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
    except Exception as err:
        raise PolicyStepError(
            step, t, None, f"predict() raised {type(err).__name__}: {err}"
        ) from err
    checked, rows, reason = checked_actions(action, n)
    if checked is None:
        raise PolicyStepError(step, t, rows, reason)
    return checked, state


class PredictPolicy(Protocol):
    """Anything with Stable-Baselines3's ``predict``."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for observations."""


@dataclass
class Trajectory:
    """One episode, sampled at the env's control period.

    Row k of every array is the time ``time[k]`` (s since reset); ``inputs[k]`` is the voltage
    applied from ``time[k]`` to ``time[k + 1]`` (the last row repeats the last voltage).

    Attributes:
        time: (N,) s.
        states: (N, 4) true states ``[x1 m, x2 m/s, x3 rad, x4 rad/s]``.
        inputs: (N,) applied voltage (V).
        observations: (N, w) what the policy saw (differs from the states under a rig wrapper):
            ``BallBeam-v1``'s observation (w = 7 + its preview) or v0's (w = 5).
        target: (N,) setpoint y_d (m).
        beam_on_stop: (N,) whether the beam rests on a stop.
        disturbance: (N,) external force on the ball (N).
        diagnostics: per-step columns of the policy's state that it exposes by name (``f``,
            ``f_infeasible`` for DSC, ``rho1..rho4`` for TSFADSC), each (N,).
        terminated: whether the ball left the beam.
        truncated: whether the time limit ended the episode.
        info: the reset info (case, ball, target, disturbance) plus ``dt`` and ``mode``.
        name: the policy's name.
    """

    time: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    observations: np.ndarray
    target: np.ndarray
    beam_on_stop: np.ndarray
    disturbance: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    terminated: bool = False
    truncated: bool = False
    info: dict[str, Any] = field(default_factory=dict)
    name: str = ""

    @property
    def outputs(self) -> np.ndarray:
        """The ball position x1 (m), the plant's output."""
        return self.states[:, 0]

    @property
    def error(self) -> np.ndarray:
        """``x1 - y_d`` (m)."""
        return self.states[:, 0] - self.target

    @property
    def dt(self) -> float:
        """Sampling period (s)."""
        return float(
            self.info.get("dt", self.time[1] - self.time[0] if len(self.time) > 1 else 0.0)
        )


def episode_info(scenario: Scenario, dt: float, mode: str) -> dict[str, Any]:
    """What a trajectory records of its episode.

    Args:
        scenario: the episode.
        dt: the env's control period (s).
        mode: ``"sim"`` or ``"rig"``.

    Returns:
        ``{"case", "ball" (mass, radius, inertia), "target" (y_d at 0), "reference",
        "disturbance", "model", "params", "dt", "mode"}``.
    """
    return {
        "case": scenario.case,
        "ball": scenario.ball.as_dict(),
        "target": scenario.target,
        "reference": scenario.reference,
        "disturbance": scenario.disturbance,
        "model": scenario.model,
        "params": scenario.params,
        "dt": dt,
        "mode": mode,
    }


def _policy_name(policy: Any) -> str:
    return str(getattr(policy, "name", type(policy).__name__))


def _diagnostics(
    policy: Any, state: Any, keep: set[str] | None = None
) -> dict[str, np.ndarray] | None:
    """The policy's state columns by name (those in ``keep``, default all but ``initialised``)."""
    fields = getattr(policy, "state_fields", None)
    if fields is None or not isinstance(state, np.ndarray) or state.ndim != 2:
        return None
    return {
        name: state[:, i]
        for i, name in enumerate(fields)
        if name != "initialised" and (keep is None or name in keep)
    }


def rollout(
    policy: PredictPolicy,
    env: gym.Env | None = None,
    *,
    case: int | None = None,
    seed: int = 0,
    options: Mapping[str, Any] | None = None,
    wrapper: Callable[[gym.Env], gym.Env] | None = None,
    mode: str = "sim",
    **env_kwargs: Any,
) -> Trajectory:
    """Run ``policy`` for one episode and record it.

    Args:
        policy: anything with ``predict``; its ``state`` is carried from step to step and it gets
            ``episode_start=True`` on the first step.
        env: an env to use (``BallBeam-v0``, possibly wrapped); default: a new one from
            ``env_kwargs``.
        case: the paper's case, as a reset option.
        seed: reset seed.
        options: further reset options.
        wrapper: applied to a new env (e.g. :class:`~ballbeam_gym.wrappers.RigWrapper`).
        mode: a label stored in ``info["mode"]`` (``"sim"`` or ``"rig"``).
        **env_kwargs: arguments of ``gym.make("BallBeam-v1", ...)`` when ``env`` is None (the
            benchmark's interface: the v1 observation; ``observation="v0"`` for the old one).

    Returns:
        The trajectory.
    """
    if env is None:
        env = gym.make("BallBeam-v1", disable_env_checker=True, **env_kwargs)
        if wrapper is not None:
            env = wrapper(env)
    base = env.unwrapped
    opts = dict(options or {})
    if case is not None:
        opts["case"] = case
    obs, _ = env.reset(seed=seed, options=opts or None)
    times, states, inputs, observations, targets, stops = [], [], [], [], [], []
    diag: dict[str, list[float]] = {}
    state: Any = None
    start = np.array([True])
    scenario = base.scenario
    terminated = truncated = False
    u = 0.0

    def record(o: np.ndarray, on_stop: bool) -> None:
        times.append(base.t)
        states.append(base.state)
        observations.append(np.asarray(o, dtype=np.float64))
        targets.append(base.target)
        stops.append(on_stop)

    record(obs, abs(base.state[2]) >= base.params.x3_stop)
    step = 0
    while True:
        action, state = _predict(policy, obs, state, start, None, step, base.t)
        step += 1
        start = np.array([False])
        d = _diagnostics(policy, state)
        if d is not None:
            for key, value in d.items():
                diag.setdefault(key, []).append(float(value[0]))
        obs, _, terminated, truncated, step_info = env.step(action)
        u = float(step_info["voltage"])
        inputs.append(u)
        record(obs, bool(step_info["beam_on_stop"]))
        if terminated or truncated:
            break
    inputs.append(u)
    for values in diag.values():
        values.append(values[-1])
    return Trajectory(
        time=np.array(times),
        states=np.array(states),
        inputs=np.array(inputs),
        observations=np.array(observations),
        target=np.array(targets),
        beam_on_stop=np.array(stops, dtype=bool),
        disturbance=np.asarray(scenario.disturbance.force(np.array(times)), dtype=np.float64),
        diagnostics={k: np.array(v) for k, v in diag.items()},
        terminated=bool(terminated),
        truncated=bool(truncated),
        info=episode_info(scenario, base.dt, mode),
        name=_policy_name(policy),
    )


def rollout_batch(
    policy: PredictPolicy,
    n_episodes: int,
    *,
    options: Mapping[str, Any] | None = None,
    seed: int | Sequence[int] = 0,
    record_every: int = 1,
    rig: Mapping[str, Any] | None = None,
    diagnostics: Sequence[str] | None = None,
    observations: bool = True,
    progress: Callable[[int, int], None] | None = None,
    **env_kwargs: Any,
) -> list[Trajectory]:
    """Run ``n_episodes`` episodes at once on :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`.

    The policy gets the whole batch in one ``predict`` per step. Each row is recorded until its
    episode ends; rows that end early go on (the vector env resets them) until the last row ends,
    and what they do then is not recorded. Row i equals :func:`rollout` with ``seed + i`` (or the
    i-th seed) and the i-th per-row options.

    Args:
        policy: anything with a batched ``predict``.
        n_episodes: number of episodes (rows).
        options: reset options, each one value or one per row (see the vector env).
        seed: row i is reset with ``seed + i``, or with ``seed[i]`` for a sequence.
        record_every: keep every k-th sample (and the last one of each episode), to bound the
            memory of large sweeps; 1 keeps them all.
        rig: run under the rig model, :class:`~ballbeam_gym.wrappers.RigVectorWrapper` with these
            arguments (``{}``: the default rig); ``None`` for the plant as it is.
        diagnostics: the policy's state columns to record (``None``: all of them).
        observations: record what the policy saw (else ``Trajectory.observations`` has no columns).
        progress: called every 100 steps with ``(steps done, steps of the longest episode)``.
        **env_kwargs: arguments of the vector env (by default with ``BallBeam-v1``'s observation).

    Returns:
        One trajectory per row.
    """
    from ..vector_env import BallBeamVectorEnv

    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")

    base = BallBeamVectorEnv(n_episodes, **{"observation": "v1", **env_kwargs})
    venv: Any = base
    if rig is not None:
        from ..wrappers import RigVectorWrapper

        venv = RigVectorWrapper(base, **rig)
    seeds = seed if isinstance(seed, int) else [int(s) for s in seed]
    obs, _ = venv.reset(seed=seeds, options=dict(options) if options else None)
    scenarios = base.scenarios
    n = n_episodes
    stop = base.params.x3_stop
    keep_diag = None if diagnostics is None else set(diagnostics)

    horizon = round(base.episode_seconds / base.dt)
    capacity = horizon // record_every + n + 2  # every kept sample, plus one per ending row
    width = base.single_observation_space.shape[0] if observations else 0
    time_buf = np.zeros((capacity, n))
    state_buf = np.zeros((capacity, n, 4))
    obs_buf = np.zeros((capacity, n, width))
    target_buf = np.zeros((capacity, n))
    stop_buf = np.zeros((capacity, n), dtype=bool)
    input_buf = np.zeros((capacity, n))
    diag_buf: dict[str, np.ndarray] = {}

    def record(m: int, o: np.ndarray, on_stop: np.ndarray) -> None:
        time_buf[m] = base.t
        state_buf[m] = base.state
        if width:
            obs_buf[m] = o
        target_buf[m] = base.target
        stop_buf[m] = on_stop

    def record_diagnostics(m: int, state: Any) -> None:
        for key, value in (_diagnostics(policy, state, keep_diag) or {}).items():
            if key not in diag_buf:
                diag_buf[key] = np.zeros((capacity, n))
            diag_buf[key][m] = value

    active = np.ones(n, dtype=bool)
    length = np.zeros(n, dtype=np.int64)
    terminated = np.zeros(n, dtype=bool)
    truncated = np.zeros(n, dtype=bool)
    record(0, obs, np.abs(base.state[:, 2]) >= stop)
    m = 0  # samples recorded after the first
    state: Any = None
    start = np.ones(n, dtype=bool)
    done_before = np.zeros(n, dtype=bool)
    k = 0
    while active.any():
        actions, state = _predict(policy, obs, state, start, n, k, float(base.t.max()))
        keep = k % record_every == 0
        obs, _, term, trunc, step_infos = venv.step(actions)
        k += 1
        if progress is not None and k % 100 == 0:
            progress(k, horizon)
        # NEXT_STEP autoreset: a row done at step k is reset by step k + 1, whose observation
        # starts its new episode.
        start, done_before = done_before, term | trunc
        ending = active & done_before
        if keep or ending.any():
            # a row that ends between recorded samples gets this step recorded too
            record_diagnostics(m, state)
            input_buf[m] = step_infos["voltage"]
            m += 1
            record(m, obs, step_infos["beam_on_stop"])
            length[active] += 1
        terminated |= ending & term
        truncated |= ending & trunc
        active &= ~done_before
    out = []
    for i in range(n):
        end = length[i] + 1
        s = scenarios[i]
        assert s is not None
        time = time_buf[:end, i]
        u = input_buf[: end - 1, i]
        info = episode_info(s, base.dt, "sim" if rig is None else "rig")
        info["record_every"] = record_every
        out.append(
            Trajectory(
                time=time,
                states=state_buf[:end, i],
                inputs=np.append(u, u[-1]),
                observations=obs_buf[:end, i],
                target=target_buf[:end, i],
                beam_on_stop=stop_buf[:end, i],
                disturbance=np.asarray(s.disturbance.force(time), dtype=np.float64),
                diagnostics={
                    key: np.append(v[: end - 1, i], v[end - 2, i]) for key, v in diag_buf.items()
                },
                terminated=bool(terminated[i]),
                truncated=bool(truncated[i]),
                info=info,
                name=_policy_name(policy),
            )
        )
    return out
