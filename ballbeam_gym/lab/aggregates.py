"""Aggregates of the normalised score with honest intervals, from rliable (extra ``stats``).

The conventions of rliable (Agarwal et al., "Deep Reinforcement Learning at the Edge of the
Statistical Precipice", NeurIPS 2021), and the library itself: a policy's normalised scores
(:func:`~ballbeam_gym.lab.cost.normalised_scores`) form a matrix ``(runs, episodes)``: the suite's
episodes are rliable's *tasks* and a learned family's training seeds its *runs*; a classical
controller is one run.

* :func:`iqm`: the interquartile mean (the mean of the middle 50 % of all runs x episodes,
  ``rliable.metrics.aggregate_iqm``) with a 95 % stratified-bootstrap percentile interval
  (``rliable.library.get_interval_estimates(..., task_bootstrap=True)``). ``task_bootstrap``
  resamples the episodes as well as the runs within each episode: without it a single run is
  resampled into itself and a classical controller would get an interval of width 0, as if the
  suite's episodes were all there is; with it the interval says how the aggregate would move on
  another draw of episodes from the same distribution.
* :func:`run_iqms`: the IQM of each run alone (the same ``aggregate_iqm`` on one row): a family's
  spread over its seeds (issue 22 reports max - min beside the family's interval).
* :func:`probability_of_improvement`: the probability that policy X scores above policy Y on an
  episode (``rliable.metrics.probability_of_improvement``: per episode the Mann-Whitney U of X's
  runs against Y's, divided by the number of run pairs; averaged over the episodes), with a 95 %
  percentile interval from resampling the episodes, the pair's per-episode values together
  (``arch.bootstrap.IIDBootstrap``, the bootstrap rliable is built on). rliable's own interval for
  a pair (``get_interval_estimates`` on two arrays) resamples only the runs within each episode:
  it has width 0 for two classical controllers and cannot resample episodes; the episodes are what
  varies most here, and a family's seeds enter through the Mann-Whitney fraction.
* :func:`performance_profiles` and :func:`performance_profile_figure`: the fraction of runs x
  episodes with a score above each threshold tau (``rliable.library.create_performance_profile``,
  stratified-bootstrap bands with ``task_bootstrap=True``), drawn with
  ``rliable.plot_utils.plot_performance_profiles`` into a PNG (matplotlib, extra ``plot``).

**Reproducible.** rliable 1.2's stratified bootstrap draws its indices from NumPy's global legacy
generator (``np.random.choice``), whatever ``random_state`` it is given (that argument only reaches
arch's own generator, which the stratified resampling does not use, and makes arch warn that
``random_state`` is deprecated). So each call here seeds the global generator with ``seed`` and
puts its previous state back afterwards, and passes no ``random_state``. Each policy (each pair) is
bootstrapped on its own from the same seed, so its interval does not depend on which other policies
are in the table. Not thread-safe: two threads bootstrapping at once share the global generator.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..validation import integer, real

__all__ = [
    "CONFIDENCE",
    "REPS",
    "TAU",
    "Curve",
    "Estimate",
    "iqm",
    "learning_curve_figure",
    "learning_curves",
    "performance_profile_figure",
    "performance_profiles",
    "probability_of_improvement",
    "run_iqms",
    "score_matrix",
    "scored_logs",
]

#: Bootstrap replications (rliable's default for performance profiles; its 50 000 for intervals
#: would take minutes for a table of 14 policies, for a Monte-Carlo error far below the
#: interval's width: about 0.01 of a score on the suites' tables).
REPS = 2000
#: The intervals' coverage.
CONFIDENCE = 0.95
#: The performance profile's thresholds: from as far below the floor as the oracle is above it
#: (-1) to past the oracle (1.5), in steps of 0.05.
TAU = np.round(np.linspace(-1.0, 1.5, 51), 10)


class Estimate(NamedTuple):
    """A point estimate with its interval."""

    value: float
    low: float
    high: float


def _rliable() -> tuple[Any, Any]:
    try:
        from rliable import library, metrics
    except ImportError as err:
        raise ImportError(
            f'the aggregates need rliable: pip install "ballbeam-tsfadsc[stats]" ({err})'
        ) from err
    return library, metrics


@contextmanager
def _global_seed(seed: int) -> Iterator[None]:
    """NumPy's global legacy generator seeded with ``seed``, its previous state restored after."""
    # rliable draws its indices from this generator, so it is the one to seed (module docstring).
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def score_matrix(scores: ArrayLike, name: str) -> np.ndarray:
    """A policy's scores as rliable's ``(runs, episodes)`` matrix.

    Args:
        scores: ``(episodes,)`` for one run, or ``(runs, episodes)``; finite.
        name: the policy, for messages.

    Returns:
        A float64 array ``(runs, episodes)``.

    Raises:
        ValueError: for another shape, an empty array or a value that is not finite.
    """
    x = np.asarray(scores)
    if x.dtype.kind not in "fiu" or x.ndim not in (1, 2) or x.size == 0:
        raise ValueError(
            f"scores of {name!r} must be real numbers, (episodes,) or (runs, episodes), got "
            f"{x.dtype} of shape {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        raise ValueError(f"scores of {name!r} must be finite")
    return x.reshape(-1, x.shape[-1]).astype(np.float64)


def _options(reps: int, confidence: float, seed: int) -> tuple[int, float, int]:
    return (
        integer(reps, "reps", low=1),
        real(confidence, "confidence", low=0.0, high=1.0, low_open=True, high_open=True),
        integer(seed, "seed", low=0, high=2**32 - 1),
    )


def iqm(
    scores: Mapping[str, ArrayLike],
    *,
    reps: int = REPS,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> dict[str, Estimate]:
    """Each policy's IQM of the normalised score with its stratified-bootstrap interval.

    Args:
        scores: each policy's scores, ``(episodes,)`` or ``(runs, episodes)``.
        reps: bootstrap replications.
        confidence: the interval's coverage.
        seed: the bootstrap's seed (every policy's bootstrap starts from it).

    Returns:
        ``{policy: Estimate(iqm, low, high)}``.

    Raises:
        ValueError: for scores that are not a finite matrix or invalid options.
    """
    library, metrics = _rliable()
    reps, confidence, seed = _options(reps, confidence, seed)
    out = {}
    for name, values in scores.items():
        x = score_matrix(values, name)
        with _global_seed(seed):
            point, interval = library.get_interval_estimates(
                {name: x},
                lambda s: np.array([metrics.aggregate_iqm(s)]),
                task_bootstrap=True,
                reps=reps,
                confidence_interval_size=confidence,
            )
        low, high = interval[name][:, 0]
        out[name] = Estimate(float(point[name][0]), float(low), float(high))
    return out


def run_iqms(scores: ArrayLike, name: str = "scores") -> np.ndarray:
    """The IQM of each run's scores on its own: a family's spread over its training seeds.

    Args:
        scores: ``(episodes,)`` for one run, or ``(runs, episodes)``; finite.
        name: the policy, for messages.

    Returns:
        ``(runs,)``: per run, rliable's ``aggregate_iqm`` of that run's episodes (the mean of
        its middle 50 %).

    Raises:
        ValueError: for scores that are not a finite matrix.
    """
    _, metrics = _rliable()
    x = score_matrix(scores, name)
    return np.array([float(metrics.aggregate_iqm(row[np.newaxis, :])) for row in x])


def _same_episodes(x: np.ndarray, y: np.ndarray, what: str) -> None:
    if x.shape[1] != y.shape[1]:
        raise ValueError(
            f"{what} need the same episodes, got {x.shape[1]} and {y.shape[1]} episodes"
        )


def probability_of_improvement(
    x: ArrayLike,
    y: ArrayLike,
    *,
    reps: int = REPS,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> Estimate:
    """The probability that X scores above Y on an episode, with its interval (module docstring).

    Args:
        x: X's scores, ``(episodes,)`` or ``(runs, episodes)``.
        y: Y's scores on the same episodes (any number of runs).
        reps: bootstrap replications.
        confidence: the interval's coverage.
        seed: the bootstrap's seed.

    Returns:
        ``Estimate(P(X > Y), low, high)``; 0.5 means neither is better.

    Raises:
        ValueError: for scores that are not finite matrices of the same episodes, or invalid
            options.
    """
    from arch.bootstrap import IIDBootstrap

    _, metrics = _rliable()
    reps, confidence, seed = _options(reps, confidence, seed)
    sx, sy = score_matrix(x, "x"), score_matrix(y, "y")
    _same_episodes(sx, sy, "x and y")
    point = float(metrics.probability_of_improvement(sx, sy))
    per_episode = np.array(
        [metrics.probability_of_improvement(sx[:, [m]], sy[:, [m]]) for m in range(sx.shape[1])]
    )
    low, high = IIDBootstrap(per_episode, seed=seed).conf_int(
        np.mean, reps=reps, method="percentile", size=confidence
    )[:, 0]
    return Estimate(point, float(low), float(high))


def performance_profiles(
    scores: Mapping[str, ArrayLike],
    tau: ArrayLike | None = None,
    *,
    reps: int = REPS,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each policy's performance profile: the fraction of runs x episodes scoring above tau.

    Args:
        scores: each policy's scores, ``(episodes,)`` or ``(runs, episodes)``.
        tau: the thresholds (default :data:`TAU`).
        reps: bootstrap replications of the bands.
        confidence: the bands' coverage.
        seed: the bootstrap's seed (every policy's starts from it).

    Returns:
        ``{policy: (profile (len(tau),), band (2, len(tau)): lower and upper)}``.

    Raises:
        ValueError: for scores that are not finite matrices, thresholds that are not finite and
            increasing, or invalid options.
    """
    library, _ = _rliable()
    reps, confidence, seed = _options(reps, confidence, seed)
    t = TAU if tau is None else np.asarray(tau, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError(f"tau must be finite increasing thresholds, got {tau!r}")
    out = {}
    for name, values in scores.items():
        x = score_matrix(values, name)
        with _global_seed(seed):
            profile, band = library.create_performance_profile(
                {name: x},
                t,
                task_bootstrap=True,
                reps=reps,
                confidence_interval_size=confidence,
            )
        out[name] = (np.asarray(profile[name], dtype=np.float64), np.asarray(band[name]))
    return out


def _save_figure(fig: Any, path: str | Path) -> Path:
    """Save a figure as a PNG without a timestamp or software tag (equal runs, equal bytes)."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, metadata={"Software": None})
    return path


def performance_profile_figure(
    scores: Mapping[str, ArrayLike],
    path: str | Path,
    tau: ArrayLike | None = None,
    *,
    reps: int = REPS,
    confidence: float = CONFIDENCE,
    seed: int = 0,
    title: str = "",
) -> Path:
    """Draw the policies' performance profiles with their bands into a PNG.

    Args:
        scores: each policy's scores, ``(episodes,)`` or ``(runs, episodes)``.
        path: the PNG to write (its folder is created).
        tau: the thresholds (default :data:`TAU`).
        reps: bootstrap replications of the bands.
        confidence: the bands' coverage.
        seed: the bootstrap's seed.
        title: the figure's title.

    Returns:
        The path.

    Raises:
        ValueError: as :func:`performance_profiles`, or for no policies.
    """
    if not scores:
        raise ValueError("performance_profile_figure needs at least one policy's scores")
    profiles = performance_profiles(scores, tau, reps=reps, confidence=confidence, seed=seed)
    t = TAU if tau is None else np.asarray(tau, dtype=np.float64)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import seaborn as sns
    from rliable import plot_utils

    # rliable's default palette has 10 colours: past ten policies the line style tells them apart
    palette = sns.color_palette("colorblind", n_colors=10)
    names = list(profiles)
    colors = {n: palette[i % 10] for i, n in enumerate(names)}
    styles = {n: ("solid", "dashed", "dotted")[(i // 10) % 3] for i, n in enumerate(names)}
    fig, ax = plt.subplots(figsize=(9, 4.5))
    try:
        plot_utils.plot_performance_profiles(
            {n: p for n, (p, _) in profiles.items()},
            t,
            performance_profile_cis={n: b for n, (_, b) in profiles.items()},
            ax=ax,
            colors=colors,
            linestyles=styles,
            xlabel=r"normalised score $\tau$ (0: floor, 1: oracle)",
            ylabel=r"fraction of episodes with score $> \tau$",
        )
        ax.axvline(0.0, color="0.6", linewidth=0.8, linestyle=":")
        ax.axvline(1.0, color="0.6", linewidth=0.8, linestyle=":")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
        if title:
            ax.set_title(title)
        return _save_figure(fig, path)
    finally:
        plt.close(fig)


# --- learning curves ---------------------------------------------------------------------------------
class Curve(NamedTuple):
    """A family's learning curve: the IQM of a per-episode value over seeds x episodes at each point."""

    env_s: np.ndarray  #: the training's simulated env-seconds at each evaluation ``(points,)``.
    value: np.ndarray  #: the IQM at each point ``(points,)``.
    low: np.ndarray  #: the interval's lower end ``(points,)``.
    high: np.ndarray  #: its upper end ``(points,)``.
    seeds: int  #: the runs (training seeds) it aggregates.


def learning_curves(
    logs: Mapping[str, list[list[Mapping[str, Any]]]],
    key: str = "J",
    *,
    reps: int = REPS,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> dict[str, Curve]:
    """Each family's learning curve from its seeds' validation logs, with rliable's intervals.

    A seed's log is the trainer's ``validation.json``: one record per evaluation with
    ``training_env_s`` and the per-episode values under ``key`` (the cost J, m, per validation
    episode). At each evaluation the matrix ``(seeds, episodes)`` is aggregated by its IQM with a
    stratified-bootstrap interval over seeds and episodes, as rliable's sample-efficiency curves
    are (``get_interval_estimates`` on ``(runs, tasks, points)``).

    Args:
        logs: per family, per seed, the evaluation records.
        key: the per-episode values' key.
        reps: bootstrap replications.
        confidence: the interval's coverage.
        seed: the bootstrap's seed.

    Returns:
        ``{family: Curve}``.

    Raises:
        ValueError: for a family without seeds, or seeds evaluated at different points or on
            different numbers of episodes.
    """
    library, metrics = _rliable()
    reps, confidence, seed = _options(reps, confidence, seed)
    out = {}
    for family, runs in logs.items():
        if not runs or any(not run for run in runs):
            raise ValueError(f"family {family!r} needs at least one seed with evaluations")
        points = [tuple(float(r["training_env_s"]) for r in run) for run in runs]
        if len(set(points)) != 1:
            raise ValueError(
                f"family {family!r}: its seeds were evaluated at different env-seconds "
                f"({[p[:3] for p in points]}...); a curve needs the same points"
            )
        try:
            x = np.array([[r[key] for r in run] for run in runs], dtype=np.float64)
        except (KeyError, ValueError) as err:
            raise ValueError(
                f"family {family!r}: records need {key!r} lists of one length: {err}"
            ) from None
        if x.ndim != 3 or not np.isfinite(x).all():
            raise ValueError(f"family {family!r}: {key!r} must be finite, one value per episode")
        x = np.transpose(x, (0, 2, 1))  # (runs, episodes, points)
        with _global_seed(seed):
            point, interval = library.get_interval_estimates(
                {family: x},
                lambda s: np.array([metrics.aggregate_iqm(s[..., t]) for t in range(s.shape[-1])]),
                task_bootstrap=True,
                reps=reps,
                confidence_interval_size=confidence,
            )
        low, high = interval[family]
        out[family] = Curve(np.array(points[0]), point[family], low, high, len(runs))
    return out


def scored_logs(
    runs: list[list[Mapping[str, Any]]],
    episodes: list[list[int]],
    J_floor: ArrayLike,
    J_oracle: ArrayLike,
) -> list[list[dict[str, Any]]]:
    """The seeds' validation logs with each evaluation's normalised scores added as ``"score"``.

    Args:
        runs: per seed, the trainer's ``validation.json`` records (``"J"``: the cost per episode,
            m, in the order of the episodes' suite indices).
        episodes: per seed, the suite indices of those episodes (the export's
            ``validation_episodes``, in any order: the trainer runs them sorted).
        J_floor: the floor's cost per episode of the whole suite, by suite index (m).
        J_oracle: the oracle's (m).

    Returns:
        Copies of the records with ``"score"`` (:func:`~ballbeam_gym.lab.cost.normalised_scores`)
        beside ``"J"``; :func:`learning_curves` with ``key="score"`` draws them.

    Raises:
        ValueError: for a seed whose records and episodes do not match, or an index outside the
            suite.
    """
    from .cost import normalised_scores

    floor, oracle = np.asarray(J_floor, dtype=np.float64), np.asarray(J_oracle, dtype=np.float64)
    if len(runs) != len(episodes):
        raise ValueError(f"{len(runs)} seeds' logs but {len(episodes)} lists of episodes")
    out = []
    for seed, (run, indices) in enumerate(zip(runs, episodes, strict=True)):
        order = sorted(int(i) for i in indices)
        if any(not 0 <= i < floor.size for i in order):
            raise ValueError(
                f"seed {seed}: episode indices {order} outside the suite's {floor.size} episodes"
            )
        records = []
        for record in run:
            J = record["J"]
            if len(J) != len(order):
                raise ValueError(
                    f"seed {seed}: a record holds {len(J)} costs for {len(order)} episodes"
                )
            score = normalised_scores(J, floor[order], oracle[order])
            records.append({**record, "score": [float(v) for v in score]})
        out.append(records)
    return out


def learning_curve_figure(
    curves: Mapping[str, Curve], path: str | Path, ylabel: str = "IQM of the cost J (mm)",
    scale: float = 1e3, title: str = "", log: bool = True,
    ylim: tuple[float, float] | None = None,
) -> Path:  # fmt: skip
    """Draw learning curves with their bands into a PNG (rliable's ``plot_sample_efficiency_curve``).

    Args:
        curves: from :func:`learning_curves`.
        path: the PNG.
        ylabel: the y axis' label.
        scale: applied to the values (1e3: J in mm).
        title: the figure's title.
        log: a logarithmic y axis (J spans orders of magnitude early in training).
        ylim: the y axis' limits (after ``scale``); None: matplotlib's.

    Returns:
        The path.
    """
    if not curves:
        raise ValueError("learning_curve_figure needs at least one curve")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    fig, ax = plt.subplots(figsize=(7, 4))
    try:
        for k, (name, c) in enumerate(curves.items()):
            label = f"{name} ({c.seeds} seeds)"
            plot_utils.plot_sample_efficiency_curve(
                c.env_s / 1e3,
                {label: c.value * scale},
                {label: np.stack([c.low, c.high]) * scale},
                algorithms=[label],
                colors={label: f"C{k % 10}"},
                xlabel="training (simulated env-ks)",
                ylabel=ylabel,
                ax=ax,
            )
        if log:
            ax.set_yscale("log")
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.legend(fontsize="small", frameon=False)
        if title:
            ax.set_title(title)
        return _save_figure(fig, path)
    finally:
        plt.close(fig)
