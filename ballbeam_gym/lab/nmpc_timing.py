"""Solve times of the model-predictive controller in closed loop, beside the machine's speed.

:func:`solve_time_stats` runs :class:`ballbeam_gym.controllers.NMPC` (or any object with its ``solve_log``
hook) on the paper's cases and returns the wall time of every solver call, timed with
:func:`time.perf_counter` around the call itself, together with Gymnasium's ``Pendulum-v1`` step
time measured in the same process between the cases, so that numbers from a noisy or a different
machine can be compared as ratios.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..env import BallBeamEnv
from ..integrator import DT_INTERNAL
from .benchmark import pendulum_step_time

__all__ = ["episode_solve_times", "solve_time_stats"]


def solve_time_stats(
    ctrl: Any,
    cases: Sequence[int] = (1, 2, 3, 4),
    episode_seconds: float = 20.0,
    pendulum_calls: int = 5_000,
) -> dict[str, Any]:
    """Every solve time of ``ctrl`` on closed loops of the paper's cases.

    Each case runs one episode on ``BallBeam-v0`` at the controller's ``dt`` (``frame_skip =
    dt / 1 ms``), the controller's voltage applied as it returns it. Before each case and after
    the last, Pendulum-v1's step is timed (median of 3 repeats of ``pendulum_calls`` steps).

    Args:
        ctrl: the controller, with a ``solve_log`` attribute (see :class:`ballbeam_gym.controllers.NMPC`);
            its previous value is restored afterwards.
        cases: the paper's cases to run.
        episode_seconds: length of each episode (s).
        pendulum_calls: Pendulum-v1 steps per timing repeat.

    Returns:
        dict: ``{"solve_ms": all solve times (ms, in order), "per_case": {case: solve times (ms)},
        "median_ms", "p99_ms", "max_ms", "solves", "fallbacks": total over the episodes,
        "pendulum_step_us": median Pendulum-v1 step (us), "pendulum_samples_us": each sample,
        "median_over_pendulum": the median solve in Pendulum-v1 steps}``.

    Raises:
        ValueError: for an empty ``cases``.
    """
    if len(cases) == 0:
        raise ValueError("cases must name at least one of the paper's cases 1-4, got none")
    frame_skip = max(1, round(ctrl.dt / DT_INTERNAL))
    previous = ctrl.solve_log
    per_case: dict[int, np.ndarray] = {}
    pendulum: list[float] = []
    fallbacks = 0.0
    fields = list(getattr(ctrl, "state_fields", ()))
    try:
        for case in cases:
            pendulum.append(pendulum_step_time(pendulum_calls, repeats=3))
            env = BallBeamEnv(case=case, frame_skip=frame_skip, episode_seconds=episode_seconds)
            obs, _ = env.reset(seed=0)
            ctrl.solve_log = []
            state, start = None, np.array([True])
            done = False
            while not done:
                action, state = ctrl.predict(obs, state=state, episode_start=start)
                start = np.array([False])
                obs, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
            per_case[case] = np.array(ctrl.solve_log) * 1e3
            if "fallbacks" in fields:
                fallbacks += float(state[0, fields.index("fallbacks")])
        pendulum.append(pendulum_step_time(pendulum_calls, repeats=3))
    finally:
        ctrl.solve_log = previous
    solve_ms = np.concatenate(list(per_case.values()))
    pendulum_us = statistics.median(pendulum) * 1e6
    median_ms = float(np.median(solve_ms))
    return {
        "solve_ms": solve_ms,
        "per_case": per_case,
        "median_ms": median_ms,
        "p99_ms": float(np.percentile(solve_ms, 99)),
        "max_ms": float(np.max(solve_ms)),
        "solves": len(solve_ms),
        "fallbacks": fallbacks,
        "pendulum_step_us": pendulum_us,
        "pendulum_samples_us": [p * 1e6 for p in pendulum],
        "median_over_pendulum": median_ms * 1e3 / pendulum_us,
    }


def episode_solve_times(ctrl: Any, episodes: Sequence[Any]) -> dict[str, Any]:
    """Every solve time of ``ctrl`` over suite episodes (e.g. the holdout suite's).

    The episodes run as the scorecard runs them (:func:`ballbeam_gym.lab.runner.run_episodes`:
    batched, the rows solved one after the other, the rig episodes under the vector rig), on the
    1 ms env, and every solver call is timed.

    Args:
        ctrl: the controller at the env's 1 ms, with a ``solve_log`` attribute.
        episodes: :class:`~ballbeam_gym.lab.suites.Episode` objects.

    Returns:
        ``{"solve_ms", "median_ms", "p99_ms", "max_ms", "solves", "fallbacks", "successes",
        "pendulum_step_us"}``.
    """
    from .runner import run_episodes

    previous = ctrl.solve_log
    pendulum = pendulum_step_time(5_000, repeats=3)
    try:
        ctrl.solve_log = []
        results = run_episodes(ctrl, episodes)
        solve_ms = np.array(ctrl.solve_log) * 1e3
    finally:
        ctrl.solve_log = previous
    return {
        "solve_ms": solve_ms,
        "median_ms": float(np.median(solve_ms)),
        "p99_ms": float(np.percentile(solve_ms, 99)),
        "max_ms": float(np.max(solve_ms)),
        "solves": len(solve_ms),
        "fallbacks": int(sum(r.metrics["fallbacks"] or 0 for r in results)),
        "successes": sum(bool(r.metrics["success"]) for r in results),
        "pendulum_step_us": pendulum * 1e6,
    }
