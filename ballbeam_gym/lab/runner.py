"""Running policies on a suite's episodes: batched where the policy allows, on any executor.

:func:`run_episodes` runs one policy on some episodes of a suite and returns their metrics (and,
on request, their trajectories). A policy whose ``predict`` takes a batch runs on the vector env,
the episodes grouped by what the env must share (rig or not, length, which reset options they
set) and cut into chunks of :data:`CHUNK` rows; a policy that takes one observation runs them one
after the other on the single env, unchanged. Row i of the vector env equals the single env
(tested), so both give the same numbers.

:func:`evaluate` spreads (policy, suite, chunk) tasks over an executor
(:mod:`ballbeam_gym.lab.executors`). A task is plain data, the policy's spec string and a chunk of
episodes; the worker resolves the spec itself. The chunks are the same whatever the executor or
the number of workers, so the results are too.
"""

from __future__ import annotations

import json
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..wrappers import RIG_OPTION_KEYS
from .executors import Executor, SerialExecutor
from .metrics import BAND_M, metrics
from .progress import progress_bar
from .rollout import PolicyStepError, Trajectory, rollout, rollout_batch
from .suites import Episode, Suite, get_suite

__all__ = [
    "CHUNK",
    "EpisodeResult",
    "PolicyRunError",
    "evaluate",
    "policy_timing",
    "run_episodes",
]


class PolicyRunError(RuntimeError):
    """A policy failed in a run; the message names the spec, the suite, the episode and the step."""


#: The most rows per vector-env run of a batched policy (fewer when a run would leave workers
#: idle; :func:`evaluate`); the results do not depend on it (a row's trajectory is the same in
#: any batch, and the comparison's files are the same bytes on one worker and on two: tested).
CHUNK = 200
#: The policy state columns the metrics read (the others are recorded only with ``record=True``).
_METRIC_DIAGNOSTICS = ("f", "f_infeasible", "fallbacks")


@dataclass
class EpisodeResult:
    """One policy on one episode.

    Attributes:
        index: the episode's index in its suite.
        metrics: :func:`~ballbeam_gym.lab.metrics.metrics` of the episode.
        trajectory: the trajectory (only with ``record=True``).
    """

    index: int
    metrics: dict[str, Any]
    trajectory: Trajectory | None = None


#: Reset options a row may leave out in a batch: the value that means "as if absent" for an
#: episode without a case (a case brings its own ball and disturbance).
_FILL = {"disturbance": None, "params": None, "ball": "nominal"}


def _shared_rig(rig: Mapping[str, Any] | None) -> Any:
    """The part of an episode's rig that one vector-env run must share.

    All but the per-episode noise switch and delay, which a row's reset option fixes
    (``options["rig"]``).
    """
    if rig is None:
        return None
    return {k: v for k, v in rig.items() if k not in RIG_OPTION_KEYS}


def _group_key(e: Episode) -> str:
    options = set(e.reset_options())
    if "case" not in options:
        options -= set(_FILL)
    return json.dumps([_shared_rig(e.rig), e.seconds, sorted(options)], sort_keys=True)


def _batch_rig(episodes: Sequence[Episode]) -> dict[str, Any] | None:
    """The rig of one vector-env run over episodes of one group.

    The shared arguments, noise on if any row's is, and a delay line as long as the longest
    row's delay.
    """
    if episodes[0].rig is None:
        return None
    rig = dict(_shared_rig(episodes[0].rig))
    noise = [bool(e.rig.get("noise", False)) for e in episodes]  # type: ignore[union-attr]
    delays = [e.rig.get("delay_steps", 0) for e in episodes]  # type: ignore[union-attr]
    if any(isinstance(d, (list, tuple)) for d in delays):  # a drawn delay: the rows must agree
        if len({json.dumps(d) for d in delays}) > 1:
            raise ValueError(f"the episodes' drawn delays differ: {delays}")
        return {**rig, "noise": any(noise), "delay_steps": tuple(delays[0])}
    rig["noise"] = any(noise)
    rig["delay_steps"] = max(delays) if len(set(delays)) == 1 else (0, max(delays))
    return rig


def _batched_options(episodes: Sequence[Episode]) -> dict[str, Any]:
    rows = [e.reset_options() for e in episodes]
    keys = {k for r in rows for k in r}
    out: dict[str, Any] = {}
    for key in sorted(keys):
        values = [r.get(key, _FILL.get(key)) for r in rows]
        out[key] = np.array(values, dtype=np.float64) if key == "x0" else values
    rig = _batch_rig(episodes)
    if rig is not None:
        fixed: dict[str, Any] = {}
        noise = [bool(e.rig.get("noise", False)) for e in episodes]  # type: ignore[union-attr]
        if len(set(noise)) > 1:
            fixed["noise"] = noise
        delays = [e.rig.get("delay_steps", 0) for e in episodes]  # type: ignore[union-attr]
        if isinstance(rig["delay_steps"], tuple) and not isinstance(delays[0], (list, tuple)):
            fixed["delay_steps"] = delays
        if fixed:
            out["rig"] = fixed
    return out


def _chunks(episodes: Sequence[Episode], chunk: int = CHUNK) -> list[list[Episode]]:
    """The vector-env runs of a batched policy: grouped, in index order, at most ``chunk`` rows."""
    groups: dict[str, list[Episode]] = {}
    for e in sorted(episodes, key=lambda e: e.index):
        groups.setdefault(_group_key(e), []).append(e)
    return [g[i : i + chunk] for g in groups.values() for i in range(0, len(g), chunk)]


def run_episodes(
    policy: Any,
    episodes: Sequence[Episode],
    *,
    success_rule: str = "band",
    record: bool = False,
    batched: bool | None = None,
    record_every: int = 1,
    chunk: int = CHUNK,
    label: str | None = None,
    suite: str = "",
    env_kwargs: Mapping[str, Any] | None = None,
) -> list[EpisodeResult]:
    """Run one policy on episodes and measure them.

    Args:
        policy: anything with ``predict`` at the env's 1 ms period (a
            :class:`~ballbeam_gym.lab.resolve.ResolvedPolicy`, a controller, an agent).
        episodes: the episodes.
        success_rule: see :func:`~ballbeam_gym.lab.metrics.metrics`.
        record: keep the trajectories (all of the policy's state columns included).
        batched: whether ``predict`` takes a batch (default: the policy's ``batched`` attribute,
            else True).
        record_every: keep every k-th sample of a batched run (see
            :func:`~ballbeam_gym.lab.rollout.rollout_batch`); the voltage's smoothness metrics
            need 1.
        chunk: rows per vector-env run.
        label: the policy's name in error messages (default: its ``spec`` or class name).
        suite: the suite's name in error messages.
        env_kwargs: what the env observes (a suite's :attr:`~ballbeam_gym.lab.suites.Suite.env_kwargs`;
            default: ``BallBeam-v1``'s observation without preview, the causal track).

    Returns:
        One result per episode, in index order.

    Raises:
        PolicyRunError: when the policy raises or returns anything but one finite voltage per
            observation, naming the policy, the suite, the episode's index and the step.
    """
    name = label or str(getattr(policy, "spec", None) or type(policy).__name__)
    observe = dict(env_kwargs or {"observation": "v1"})

    def failure(e: Episode, err: PolicyStepError) -> PolicyRunError:
        where = f" of suite {suite!r}" if suite else ""
        return PolicyRunError(f"policy {name!r} failed on episode {e.index}{where} {err}")

    if batched is None:
        batched = bool(getattr(policy, "batched", True))
    results: list[EpisodeResult] = []

    def keep(e: Episode, traj: Trajectory) -> None:
        m = metrics(traj, band=BAND_M, success_rule=success_rule)
        results.append(EpisodeResult(e.index, m, traj if record else None))

    def single(e: Episode) -> Trajectory:
        wrapper = None
        if e.rig is not None:
            from ..wrappers import RigWrapper

            def wrapper(env: Any, rig: dict[str, Any] = e.rig) -> Any:  # type: ignore[misc]
                return RigWrapper(env, **rig)

        return rollout(
            policy, seed=e.seed, options=e.reset_options(), wrapper=wrapper, mode=e.mode,
            episode_seconds=e.seconds, **observe,
        )  # fmt: skip

    if batched:
        for rows in _chunks(episodes, chunk):
            try:
                trajectories = rollout_batch(
                    policy,
                    len(rows),
                    options=_batched_options(rows),
                    seed=[e.seed for e in rows],
                    record_every=record_every,
                    rig=_batch_rig(rows),
                    diagnostics=None if record else _METRIC_DIAGNOSTICS,
                    observations=record,
                    episode_seconds=rows[0].seconds,
                    **observe,
                )
            except PolicyStepError as err:
                if err.rows:
                    raise failure(rows[err.rows[0]], err) from err
                # The policy raised for the whole batch: find its episode one row at a time.
                for e in rows:
                    try:
                        single(e)
                    except PolicyStepError as single_err:
                        raise failure(e, single_err) from err
                first, last = rows[0].index, rows[-1].index
                where = f" of suite {suite!r}" if suite else ""
                raise PolicyRunError(
                    f"policy {name!r} failed on the batch of episodes {first}-{last}{where} {err} "
                    "(no episode fails alone)"
                ) from err
            for e, traj in zip(rows, trajectories, strict=True):
                keep(e, traj)
    else:
        for e in sorted(episodes, key=lambda e: e.index):
            try:
                traj = single(e)
            except PolicyStepError as err:
                raise failure(e, err) from err
            keep(e, traj)
    return sorted(results, key=lambda r: r.index)


# --- tasks for an executor --------------------------------------------------------------------------
_POLICIES: dict[tuple[str, str], Any] = {}


def new_token() -> str:
    """A token for one evaluation; a worker resolves each spec once per token.

    So a file that changed between two evaluations (a retrained model, a new tuned configuration)
    is read anew, even by a worker that lives on (a Ray worker).
    """
    return uuid.uuid4().hex


def _resolved(spec: str, token: str = "") -> Any:
    key = (spec, token)
    if key not in _POLICIES:
        from .resolve import resolve_policy

        stale = [k for k in _POLICIES if k[1] != token]
        for k in stale:
            del _POLICIES[k]
        _POLICIES[key] = resolve_policy(spec)
    return _POLICIES[key]


def _task(
    task: tuple[str, list[Episode], str, bool, str, str, dict[str, Any]],
) -> list[EpisodeResult]:
    """One (policy, chunk of episodes) task: plain arguments in, plain results out."""
    spec, episodes, success_rule, record, token, suite, env_kwargs = task
    return run_episodes(
        _resolved(spec, token), episodes, success_rule=success_rule, record=record, label=spec,
        suite=suite, env_kwargs=env_kwargs,
    )  # fmt: skip


def evaluate(
    specs: Sequence[str],
    suites: Sequence[str | Suite],
    *,
    executor: Executor | None = None,
    record: Callable[[str], bool] | None = None,
    batched: dict[str, bool] | None = None,
    labels: dict[str, str] | None = None,
    progress: bool | None = None,
) -> dict[tuple[str, str], list[EpisodeResult]]:
    """Run every policy on every suite.

    Args:
        specs: policy specs (:mod:`ballbeam_gym.lab.resolve`), resolved in each worker.
        suites: suites, or the names of published ones.
        executor: where the tasks run (default: this process).
        record: ``record(suite name) -> bool``: keep that suite's trajectories (default: none).
        batched: ``{spec: whether its predict takes a batch}``, from the resolver's check; a
            policy that does not is run one episode at a time, each its own task.
        labels: ``{spec: row name}`` for the progress bar (default: the specs).
        progress: draw a progress bar of the episodes done (None: when stderr is a terminal).

    Returns:
        ``{(spec, suite name): results in episode order}``.

    Raises:
        PolicyRunError: naming the policy, the suite, the episode and the step of a failure.
    """
    executor = executor or SerialExecutor()
    token = new_token()
    tasks: list[tuple[str, list[Episode], str, bool, str, str, dict[str, Any]]] = []
    names: list[str] = []
    resolved = [get_suite(item) if isinstance(item, str) else item for item in suites]
    pairs = [(spec, suite) for spec in specs for suite in resolved]
    workers = max(1, executor.workers)

    def chunks_of(spec: str, suite: Suite, share: bool) -> list[list[Episode]]:
        if batched is not None and not batched.get(spec, True):
            return [[e] for e in suite.episodes]  # one observation at a time: spread them
        size = min(CHUNK, -(-len(suite.episodes) // workers)) if share else CHUNK
        return _chunks(suite.episodes, size)

    # Fewer than four chunks per worker (a policy or two run alone): each at most a worker's share
    # of its suite, so that no worker idles while another runs a large one (240 episodes on 2
    # workers: 120 + 71 + 49, not 191 + 49). With more, chunks of CHUNK: a chunk costs a step's
    # overhead at every step, whatever its rows.
    plain = [chunks_of(spec, suite, False) for spec, suite in pairs]
    share = workers > 1 and sum(map(len, plain)) < 4 * workers
    for (spec, suite), chunks in zip(pairs, plain, strict=True):
        keep = bool(record(suite.name)) if record else False
        if share:
            chunks = chunks_of(spec, suite, True)
        tasks += [
            (spec, c, suite.success, keep, token, suite.name, suite.env_kwargs) for c in chunks
        ]
        names += [suite.name] * len(chunks)
    # Longest tasks first keeps the workers busy to the end; the results are put back in order.
    order = sorted(range(len(tasks)), key=lambda i: -len(tasks[i][1]))
    totals: dict[tuple[str, str], int] = {}
    for task, name in zip(tasks, names, strict=True):
        totals[task[0], name] = totals.get((task[0], name), 0) + len(task[1])
    finished = dict.fromkeys(totals, 0)
    bar = progress_bar(sum(totals.values()), "episodes", force=progress)

    def on_result(j: int, results: list[EpisodeResult]) -> None:
        key = (tasks[order[j]][0], names[order[j]])
        finished[key] += len(results)
        label = (labels or {}).get(key[0], key[0])
        bar.set_postfix_str(f"{label} on {key[1]}: {finished[key]}/{totals[key]}")
        bar.update(len(results))

    with bar:
        done = executor.map(_task, [tasks[i] for i in order], on_result=on_result)
    out: dict[tuple[str, str], list[EpisodeResult]] = {}
    for i, results in sorted(zip(order, done, strict=True), key=lambda pair: pair[0]):
        out.setdefault((tasks[i][0], names[i]), []).extend(results)
    for key in out:
        out[key].sort(key=lambda r: r.index)
    return out


def policy_timing(policy: Any, seconds: float = 20.0, case: int = 1) -> dict[str, float]:
    """Wall time of the policy's ``predict`` on one observation per control step (µs).

    One episode of the paper's case ``case`` on the single env at 1 ms, every call timed with
    :func:`time.perf_counter`. A policy that decides at a coarser period (an agent, NMPC) holds in
    between, so its mean is its cost per step and its 99th percentile and maximum the cost of a
    decision.

    Args:
        policy: anything with ``predict``.
        seconds: the episode's length (s).
        case: the paper's case.

    Returns:
        ``{"mean_us", "median_us", "p99_us", "max_us", "steps"}``.
    """
    import gymnasium as gym

    env = gym.make("BallBeam-v1", case=case, episode_seconds=seconds, disable_env_checker=True)
    obs, _ = env.reset(seed=0)
    state, start, samples = None, np.array([True]), []
    while True:
        t0 = time.perf_counter()
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        samples.append(time.perf_counter() - t0)
        start = np.array([False])
        obs, _, terminated, truncated, _ = env.step(np.asarray(action, dtype=np.float32).reshape(1))
        if terminated or truncated:
            break
    us = np.array(samples) * 1e6
    return {
        "mean_us": float(np.mean(us)),
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(np.max(us)),
        "steps": len(us),
    }
