"""The experiments behind the scripts: the paper table, and the Monte-Carlo robustness sweep.

:func:`paper_rows` turns the ``paper`` suite's results into the reproduction report's table (one
row per policy, case and mode). :func:`sweep_episodes` draws Monte-Carlo episodes (ball, start,
setpoint, disturbance) and :func:`sweep` runs policies on all of them, batched on the vector env
and spread over an executor; :func:`sweep_summary` gives success rates with their Wilson
intervals, overall and per band of disturbance impulse.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .executors import Executor, SerialExecutor
from .metrics import METRIC_COLUMNS
from .runner import EpisodeResult, new_token, run_episodes
from .stats import success_interval
from .suites import Episode, Suite

__all__ = [
    "CSV_COLUMNS",
    "EPISODE_KEYS",
    "SWEEP_CHUNK",
    "SweepRanges",
    "paper_rows",
    "success_grid",
    "sweep",
    "sweep_episodes",
    "sweep_summary",
]

#: The parameters of a sweep episode, in the order of ``sweep.csv``.
EPISODE_KEYS = (
    "ball_mass",
    "ball_radius",
    "x1",
    "x2",
    "x3",
    "target",
    "disturbance_start",
    "disturbance_impulse",
)
#: The columns of the paper table ``metrics.csv``.
CSV_COLUMNS = ("controller", "case", "mode", *METRIC_COLUMNS)
#: Rows per vector-env run of the sweep (its episodes are recorded every 20 ms: success and
#: errors only, so far larger batches than the suites' fit in memory).
SWEEP_CHUNK = 1000


def paper_rows(
    results: Mapping[tuple[str, str], Sequence[EpisodeResult]],
    suite: Suite,
    labels: Mapping[str, str],
) -> list[dict[str, Any]]:
    """The reproduction report's table from the ``paper`` suite's results.

    Args:
        results: ``{(spec, "paper"): results}`` (other suites are ignored).
        suite: the paper suite.
        labels: the row label of each spec.

    Returns:
        One row of :data:`CSV_COLUMNS` per (policy, case, mode), the policy named by its label.
    """
    rows = []
    for (spec, name), per_episode in results.items():
        if name != suite.name:
            continue
        for r in per_episode:
            e = suite.episodes[r.index]
            rows.append({"controller": labels[spec], "case": e.case, "mode": e.mode, **r.metrics})
    return rows


@dataclass(frozen=True)
class SweepRanges:
    """Ranges of the Monte-Carlo sweep; every value is drawn uniformly.

    The disturbance is a 0.1 s pulse whose impulse (N s) is drawn in ``disturbance_impulse`` with a
    random sign; case 4's pulse is 0.003 N s. The ball's inertia follows its mass and radius with
    the nominal inertia factor.
    """

    ball_mass: tuple[float, float] = (0.018, 0.032)
    ball_radius: tuple[float, float] = (0.008, 0.010)
    x1: tuple[float, float] = (0.02, 0.38)
    x2: tuple[float, float] = (-0.1, 0.1)
    x3: tuple[float, float] = (-0.08, 0.08)
    target: tuple[float, float] = (0.1, 0.3)
    disturbance_start: tuple[float, float] = (5.0, 12.0)
    disturbance_impulse: tuple[float, float] = (0.0, 0.016)
    disturbance_duration: float = 0.1


def sweep_episodes(
    n: int, ranges: SweepRanges | None = None, seed: int = 0
) -> list[dict[str, Any]]:
    """Draw ``n`` episodes.

    Args:
        n: number of episodes.
        ranges: the ranges (default :class:`SweepRanges`).
        seed: seed of the draw; the same seed gives every policy the same episodes.

    Returns:
        One dict per episode: ``ball_mass``, ``ball_radius``, ``x1``, ``x2``, ``x3``, ``target``,
        ``disturbance_start``, ``disturbance_impulse`` (signed).
    """
    r = ranges or SweepRanges()
    rng = np.random.default_rng(seed)
    spec = asdict(r)
    draws = {k: rng.uniform(*spec[k], size=n) for k in EPISODE_KEYS}
    signs = np.where(rng.random(n) < 0.5, 1.0, -1.0)
    draws["disturbance_impulse"] = draws["disturbance_impulse"] * signs
    return [{k: float(draws[k][i]) for k in EPISODE_KEYS} for i in range(n)]


def _as_episode(i: int, e: Mapping[str, Any], ranges: SweepRanges, seed: int) -> Episode:
    duration = ranges.disturbance_duration
    return Episode(
        index=i,
        x0=(e["x1"], e["x2"], e["x3"], 0.0),
        ball={"mass": e["ball_mass"], "radius": e["ball_radius"]},
        target=e["target"],
        disturbance={
            "kind": "pulse",
            "start": e["disturbance_start"],
            "duration": duration,
            "magnitude": e["disturbance_impulse"] / duration,
        },
        seed=seed + i,
    )


def _sweep_task(
    task: tuple[str, int, SweepRanges, int, int, str],
) -> list[tuple[int, dict[str, Any]]]:
    """One chunk of one policy's sweep: plain arguments in, plain rows out."""
    from .runner import _resolved

    spec, n, ranges, seed, first, token = task
    drawn = sweep_episodes(n, ranges, seed)
    chunk = [
        _as_episode(i, drawn[i], ranges, seed) for i in range(first, min(first + SWEEP_CHUNK, n))
    ]
    results = run_episodes(_resolved(spec, token), chunk, record_every=20, chunk=SWEEP_CHUNK)
    return [
        (
            r.index,
            {
                "success": r.metrics["success"],
                "terminated": r.metrics["terminated"],
                "final_error_m": r.metrics["final_error_m"],
                "steady_state_error_m": r.metrics["steady_state_error_m"],
            },
        )
        for r in results
    ]


def sweep(
    specs: Sequence[str],
    n: int,
    ranges: SweepRanges | None = None,
    seed: int = 0,
    executor: Executor | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Run policies on the same ``n`` Monte-Carlo episodes.

    An episode succeeds when the ball never leaves the beam and stays within 3.6 mm of y_d over
    its last second. The episodes are cut into chunks of :data:`SWEEP_CHUNK`, the same for every
    executor, so the rows do not depend on where they ran.

    Args:
        specs: policy specs (:mod:`ballbeam_gym.lab.resolve`), each resolved in the worker that runs it.
        n: episodes.
        ranges: the ranges (default :class:`SweepRanges`).
        seed: seed of the draw and of the resets.
        executor: where the chunks run (default: this process).
        progress: called with the spec of each policy as its rows come in.

    Returns:
        ``{spec: one row per episode}``: the episode's parameters with ``success``,
        ``terminated``, ``final_error_m`` and ``steady_state_error_m``.
    """
    r = ranges or SweepRanges()
    executor = executor or SerialExecutor()
    drawn = sweep_episodes(n, r, seed)
    token = new_token()
    tasks = [
        (spec, n, r, seed, first, token) for spec in specs for first in range(0, n, SWEEP_CHUNK)
    ]
    done = executor.map(_sweep_task, tasks)
    out: dict[str, list[dict[str, Any]]] = {spec: [] for spec in specs}
    for (spec, *_), rows in zip(tasks, done, strict=True):
        out[spec] += [{**drawn[i], **row} for i, row in rows]
        if progress is not None:
            progress(spec)
    return out


def sweep_summary(
    rows: Sequence[Mapping[str, Any]], impulse_edges: Sequence[float]
) -> dict[str, Any]:
    """Success rates of one policy's sweep, with 95 % Wilson intervals.

    Args:
        rows: the policy's rows from :func:`sweep`.
        impulse_edges: bin edges of |disturbance impulse| (N s).

    Returns:
        ``{"n", "success", "low", "high", "terminated", "bins": [(lo, hi, n, rate, low, high)]}``.
    """
    ok = np.array([bool(r["success"]) for r in rows])
    imp = np.abs(np.array([r["disturbance_impulse"] for r in rows]))
    low, high = success_interval(int(ok.sum()), len(ok))
    bins = []
    for a, b in itertools.pairwise(impulse_edges):
        inside = (imp >= a) & ((imp < b) | (b == impulse_edges[-1]))
        k, m = int(ok[inside].sum()), int(inside.sum())
        lo, hi = success_interval(k, m) if m else (float("nan"), float("nan"))
        bins.append((float(a), float(b), m, k / m if m else float("nan"), lo, hi))
    return {
        "n": len(ok),
        "success": float(ok.mean()),
        "low": low,
        "high": high,
        "terminated": float(np.mean([bool(r["terminated"]) for r in rows])),
        "bins": bins,
    }


def success_grid(
    rows: Sequence[Mapping[str, Any]],
    x_key: str,
    y_key: str,
    x_edges: Sequence[float],
    y_edges: Sequence[float],
    y_abs: bool = True,
) -> np.ndarray:
    """Success rate per bin of two episode parameters (NaN for empty bins).

    Args:
        rows: from :func:`sweep`.
        x_key: parameter along x (e.g. ``"ball_mass"``).
        y_key: parameter along y (e.g. ``"disturbance_impulse"``).
        x_edges: bin edges along x.
        y_edges: bin edges along y.
        y_abs: bin ``|y|`` (the disturbance's size, whatever its sign).

    Returns:
        ``(len(y_edges) - 1, len(x_edges) - 1)`` rates.
    """
    x = np.array([r[x_key] for r in rows])
    y = np.array([r[y_key] for r in rows])
    y = np.abs(y) if y_abs else y
    ok = np.array([bool(r["success"]) for r in rows], dtype=float)
    ix = np.clip(np.digitize(x, x_edges) - 1, 0, len(x_edges) - 2)
    iy = np.clip(np.digitize(y, y_edges) - 1, 0, len(y_edges) - 2)
    total = np.zeros((len(y_edges) - 1, len(x_edges) - 1))
    good = np.zeros_like(total)
    np.add.at(total, (iy, ix), 1.0)
    np.add.at(good, (iy, ix), ok)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, good / np.maximum(total, 1.0), np.nan)
