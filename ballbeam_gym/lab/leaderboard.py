"""The leaderboard: one row per policy (or family of seeds) and suite, ranked with ties.

:func:`leaderboard` turns the per-episode results of the entries on one suite into

* **rows** (:data:`LEADERBOARD_COLUMNS`): the policy, its family and number of seeds, the suite's
  information track (``causal`` or ``preview``), the episodes, the successes and the success rate
  with its 95 % Wilson interval (:func:`~ballbeam_gym.lab.stats.success_interval`), the IQM of
  the normalised score with its 95 % stratified-bootstrap interval
  (:func:`~ballbeam_gym.lab.aggregates.iqm`) and, for a family, the lowest and highest IQM of
  one seed alone (``iqm_seed_min``, ``iqm_seed_max``: the spread over seeds,
  :func:`~ballbeam_gym.lab.aggregates.run_iqms`), the mean and median cost J
  (:func:`~ballbeam_gym.lab.cost.episode_cost`), the rank (:mod:`ballbeam_gym.lab.ranking`), the
  design budget in simulated env-seconds (``budget_env_s``), the interface the policy used
  (decision period, measurement ``last`` or ``mean``), the median voltage TV and the mean time
  on the stops;
* **pairs** (:data:`PAIR_COLUMNS`): one row per pair and test of the suite's family: the counts
  of episodes each did better on and of ties, the statistic, the paired median difference of J,
  the p-value and its Holm adjustment within the pair's family, which side the test favours, the
  pair's winner and verdict, and the probability that A scores above B
  (:func:`~ballbeam_gym.lab.aggregates.probability_of_improvement`) with its interval;
* **scores**: each entry's normalised scores ``(runs, episodes)``, for
  :func:`~ballbeam_gym.lab.aggregates.performance_profile_figure`.

A family's row counts all its runs: ``successes`` of ``seeds x episodes``, the IQM, mean and
median J over all runs x episodes. Its success interval is the Wilson interval of the ``episodes``
with ``successes / seeds`` successes (rounded down for the lower end, up for the upper end): the
episodes, not the runs, are the independent draws (the seeds of one episode share it), so the
interval is at least as wide as the variance of the mean over seeds requires, where the Wilson
interval of ``seeds x episodes`` draws would be too narrow. For one run both are the same.

:func:`render_leaderboard` writes the tables in Markdown with a legend that states the rule, and
:func:`write_leaderboard` writes ``scorecard.csv``, ``pairs.csv`` and ``scorecard.md``
(:func:`~ballbeam_gym.lab.outputs.write_csv`: no wall-clock values, equal bytes for equal runs).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..validation import real
from .aggregates import REPS, iqm, probability_of_improvement, run_iqms
from .cost import EPS, episode_cost, normalised_scores
from .outputs import write_csv
from .ranking import ALPHA, DEFAULT_FAMILY, PairTest, pairwise_tests, ranks
from .runner import EpisodeResult
from .stats import success_interval
from .suites import Suite

__all__ = [
    "LEADERBOARD_COLUMNS",
    "MEASUREMENTS",
    "PAIR_COLUMNS",
    "TRACKS",
    "Entry",
    "SuiteBoard",
    "design_budget",
    "entries_from_results",
    "family_of",
    "leaderboard",
    "policy_interface",
    "render_leaderboard",
    "run_costs",
    "suite_board",
    "write_leaderboard",
    "write_profiles",
]

#: The suites' information tracks: the policy sees only the present (``causal``) or also the
#: reference's future (``preview``).
TRACKS = ("causal", "preview")
#: What a policy decides on: the last sample, the mean since the last decision, or both (agents).
MEASUREMENTS = ("last", "mean", "both")
LEADERBOARD_COLUMNS = (
    "suite", "suite_version", "track", "rank", "policy", "family", "seeds", "episodes",
    "successes", "success_rate", "success_low", "success_high", "iqm_score", "iqm_low",
    "iqm_high", "iqm_seed_min", "iqm_seed_max", "mean_j_m", "median_j_m", "budget_env_s",
    "decision_period_ms", "measurement", "voltage_tv_median_v_per_s", "time_on_stop_mean_s",
)  # fmt: skip
PAIR_COLUMNS = (
    "suite", "suite_version", "policy_a", "policy_b", "test", "metric", "episodes", "a_better",
    "b_better", "ties", "statistic", "median_difference_m", "p", "p_holm", "favours", "winner",
    "verdict", "prob_a_better", "prob_a_better_low", "prob_a_better_high",
)  # fmt: skip


@dataclass(frozen=True)
class Entry:
    """One row of the leaderboard: a policy (one run) or a family of training seeds (runs).

    Attributes:
        policy: the row's label.
        runs: per run (seed), the results of every episode of the suite
            (:class:`~ballbeam_gym.lab.runner.EpisodeResult`, any order; each episode once).
        family: the family's name for a learned entry of several seeds, else ``""``.
        budget_env_s: the design's cost in simulated env-seconds (tuning, training), or None.
        decision_period_ms: how often the policy decides (ms), or None.
        measurement: ``"last"``, ``"mean"`` or ``"both"`` (:data:`MEASUREMENTS`), or None.
    """

    policy: str
    runs: Sequence[Sequence[EpisodeResult]]
    family: str = ""
    budget_env_s: float | None = None
    decision_period_ms: float | None = None
    measurement: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.policy, str) or not self.policy:
            raise ValueError(f"an Entry needs a non-empty policy label, got {self.policy!r}")
        if not isinstance(self.family, str):
            raise ValueError(f"Entry {self.policy!r}: family must be a string, got {self.family!r}")
        object.__setattr__(self, "runs", tuple(tuple(run) for run in self.runs))
        if not self.runs:
            raise ValueError(f"Entry {self.policy!r} has no runs")
        if len(self.runs) > 1 and not self.family:
            raise ValueError(
                f"Entry {self.policy!r} has {len(self.runs)} runs: name its family (several "
                "runs are the seeds of one learned design)"
            )
        if self.budget_env_s is not None:
            real(self.budget_env_s, f"Entry {self.policy!r} budget_env_s", low=0.0, unit="s")
        if self.decision_period_ms is not None:
            real(
                self.decision_period_ms, f"Entry {self.policy!r} decision_period_ms", low=0.0,
                low_open=True, unit="ms",
            )  # fmt: skip
        if self.measurement is not None and self.measurement not in MEASUREMENTS:
            raise ValueError(
                f"Entry {self.policy!r}: unknown measurement {self.measurement!r}; valid are "
                f"{list(MEASUREMENTS)} or None"
            )


def policy_interface(policy: Any) -> tuple[float | None, str | None]:
    """A policy object's decision period (ms) and measurement (:data:`MEASUREMENTS`), as known.

    Read from the policy's ``control_period`` (the NMPC), its agent spec's ``agent_dt`` and
    ``observation`` (the agents), else its ``dt`` (a controller deciding every step, on the last
    sample); None where the object says nothing.
    """
    inner = getattr(policy, "policy", policy)
    spec = getattr(inner, "spec", None)
    period = next(
        (
            v
            for v in (
                getattr(inner, "control_period", None),
                getattr(spec, "agent_dt", None),
                getattr(inner, "dt", None),
            )
            if isinstance(v, (int, float)) and v > 0
        ),
        None,
    )
    measurement = getattr(inner, "measurement", None) or getattr(spec, "observation", None)
    if measurement not in MEASUREMENTS:
        measurement = "last" if measurement is None and period is not None else None
    return (None if period is None else round(1e3 * float(period), 6)), measurement


#: Where a design's cost in env-seconds is recorded: a trained export's ``budget_env_s``, a tuned
#: configuration's ``budget_episode_seconds`` (the episode-seconds its study spent).
BUDGET_KEYS = ("budget_env_s", "budget_episode_seconds")


def design_budget(provenance: Mapping[str, Any]) -> float | None:
    """A resolved policy's design cost (env-s) from its provenance, or None (a default design)."""
    sources, stack = [], [provenance]
    while stack:  # a file's own record, nested under "provenance" (shipped) or "metadata" (files)
        source = stack.pop()
        sources.append(source)
        stack += [
            source[k] for k in ("provenance", "metadata") if isinstance(source.get(k), Mapping)
        ]
    for source in reversed(sources):
        for key in BUDGET_KEYS:
            value = source.get(key)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return float(value)
    return None


_SEED_LABEL = re.compile(r"^(.+)@([0-9]+)$")


def family_of(label: str, family: str | None = None) -> str | None:
    """The family a row's label makes it a seed of, or None.

    A registered family's member (``ppo@3``, with its ``family``) and any label of the form
    ``NAME@SEED`` (``mine@0=runs/a/0 mine@1=runs/a/1``: the seeds of one design, trained apart)
    belong to the family ``NAME``.
    """
    match = _SEED_LABEL.match(label)
    if match is not None:
        return match.group(1)
    return family or None


def entries_from_results(
    resolved: Sequence[Any], results: Mapping[str, Sequence[EpisodeResult]]
) -> list[Entry]:
    """The leaderboard's entries of one suite from resolved policies and their results.

    The seeds of one family (``ppo@0``, ``ppo@1``, ... from one spec ``ppo``, or any labels
    ``NAME@SEED``, :func:`family_of`) become one entry labelled by the family's name, its runs
    the seeds'; its budget is the sum of the seeds' (each was trained). Every other policy is an
    entry of one run.

    Args:
        resolved: :class:`~ballbeam_gym.lab.resolve.ResolvedPolicy` objects (``label``,
            ``family``, ``provenance``, ``policy``).
        results: per resolved label, its results on every episode of the suite.

    Returns:
        The entries, in the order of the first policy of each.
    """
    groups: dict[str, list[Any]] = {}
    for r in resolved:
        groups.setdefault(family_of(r.label, r.family) or r.label, []).append(r)
    entries = []
    for label, members in groups.items():
        budgets = [design_budget(m.provenance) for m in members]
        period, measurement = policy_interface(members[0].policy)
        family = family_of(members[0].label, members[0].family) or ""
        entries.append(
            Entry(
                policy=label,
                runs=[results[m.label] for m in members],
                family=family,
                budget_env_s=None if None in budgets else float(sum(budgets)),  # type: ignore[arg-type]
                decision_period_ms=period,
                measurement=measurement,
            )
        )
    return entries


@dataclass(frozen=True)
class SuiteBoard:
    """The leaderboard of one suite.

    Attributes:
        rows: one per entry (:data:`LEADERBOARD_COLUMNS`), by rank, then by IQM score.
        pairs: one per pair and test (:data:`PAIR_COLUMNS`).
        scores: each entry's normalised scores, ``(runs, episodes)``.
    """

    rows: list[dict[str, Any]]
    pairs: list[dict[str, Any]]
    scores: dict[str, np.ndarray] = field(default_factory=dict)


def run_costs(run: Sequence[EpisodeResult], suite: Suite) -> tuple[np.ndarray, np.ndarray]:
    """One run's cost J (m) and success per episode, in the suite's episode order.

    Args:
        run: the results of every episode of the suite, each once.
        suite: the suite (its episodes' lengths).

    Returns:
        ``(J (episodes,), success (episodes,) bool)``.

    Raises:
        ValueError: for results that are not exactly the suite's episodes, or metrics J cannot
            be computed from (see :func:`~ballbeam_gym.lab.cost.episode_cost`).
    """
    n = len(suite.episodes)
    by_index = {r.index: r for r in run}
    if len(by_index) != len(run) or sorted(by_index) != list(range(n)):
        indices = sorted(r.index for r in run)
        raise ValueError(
            f"a run must hold each of suite {suite.name!r}'s {n} episodes (0..{n - 1}) once, "
            f"got indices {indices[:10]}{'...' if len(indices) > 10 else ''} ({len(indices)})"
        )
    J = np.empty(n)
    success = np.empty(n, dtype=bool)
    for i, e in enumerate(suite.episodes):
        m = by_index[i].metrics
        try:
            J[i] = episode_cost(m, e.seconds)
        except ValueError as err:
            raise ValueError(f"suite {suite.name!r} episode {i}: {err}") from err
        success[i] = bool(m["success"])
    return J, success


def _metric(runs: Sequence[Sequence[EpisodeResult]], key: str) -> np.ndarray:
    values = [r.metrics.get(key) for run in runs for r in run]
    return np.array([v for v in values if v is not None], dtype=np.float64)


def _success_interval(successes: int, seeds: int, episodes: int) -> tuple[float, float]:
    k = successes / seeds
    return (
        success_interval(math.floor(k), episodes)[0],
        success_interval(math.ceil(k), episodes)[1],
    )


def _costs(values: ArrayLike, name: str, n: int) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64)
    if x.shape != (n,):
        raise ValueError(f"{name} must hold one cost per episode ({n}), got shape {x.shape}")
    return x


def leaderboard(
    entries: Sequence[Entry],
    suite: Suite,
    *,
    track: str,
    j_floor: ArrayLike | None,
    j_oracle: ArrayLike | None,
    family: Sequence[PairTest] = DEFAULT_FAMILY,
    reps: int = REPS,
    seed: int = 0,
) -> SuiteBoard:
    """The leaderboard of one suite (see the module docstring).

    Args:
        entries: the rows' policies and families; their results on every episode of ``suite``.
        suite: the suite.
        track: the suite's information track, one of :data:`TRACKS`.
        j_floor: the floor's (the default LQR's) cost per episode (m), in the suite's order
            (:func:`run_costs`); None (with ``j_oracle``) for a suite without stored oracle
            results: its rows then have no normalised score (IQM and P(A > B) are None).
        j_oracle: the oracle's cost per episode (m), stored with the suite's version
            (:func:`~ballbeam_gym.lab.oracle.oracle_costs`), or None.
        family: the tests of each pair, fixed by the suite (:mod:`ballbeam_gym.lab.ranking`).
        reps: bootstrap replications of the intervals.
        seed: the bootstraps' seed.

    Returns:
        The :class:`SuiteBoard`.

    Raises:
        ValueError: for an unknown track, repeated labels, results that are not the suite's
            episodes, or costs of another length.
    """
    if track not in TRACKS:
        raise ValueError(f"unknown track {track!r}; valid are {list(TRACKS)}")
    labels = [e.policy for e in entries]
    if not labels or len(set(labels)) != len(labels):
        raise ValueError(f"the entries' labels must be unique and at least one, got {labels}")
    n = len(suite.episodes)
    if (j_floor is None) != (j_oracle is None):
        raise ValueError("j_floor and j_oracle go together: give both or neither")
    J: dict[str, np.ndarray] = {}
    success: dict[str, np.ndarray] = {}
    for e in entries:
        per_run = [run_costs(run, suite) for run in e.runs]
        J[e.policy] = np.stack([j for j, _ in per_run])
        success[e.policy] = np.stack([s for _, s in per_run])
    scores: dict[str, np.ndarray] = {}
    aggregate: dict[str, Any] = {}
    if j_floor is not None and j_oracle is not None:
        floor, oracle = _costs(j_floor, "j_floor", n), _costs(j_oracle, "j_oracle", n)
        scores = {p: normalised_scores(J[p], floor, oracle) for p in labels}
        aggregate = iqm(scores, reps=reps, seed=seed)
    comparisons = pairwise_tests(J, success, family)
    rank = ranks(comparisons, labels)
    none = (None, None, None)

    rows = []
    for e in entries:
        seeds, k = len(e.runs), int(success[e.policy].sum())
        low, high = _success_interval(k, seeds, n)
        tv, stop = _metric(e.runs, "voltage_tv_per_s"), _metric(e.runs, "time_on_stop_s")
        a = aggregate.get(e.policy, none)
        per_seed = run_iqms(scores[e.policy], e.policy) if scores and seeds > 1 else None
        rows.append({
            "suite": suite.name, "suite_version": suite.version, "track": track,
            "rank": rank[e.policy], "policy": e.policy, "family": e.family, "seeds": seeds,
            "episodes": n, "successes": k, "success_rate": k / (seeds * n),
            "success_low": low, "success_high": high, "iqm_score": a[0], "iqm_low": a[1],
            "iqm_high": a[2],
            "iqm_seed_min": None if per_seed is None else float(per_seed.min()),
            "iqm_seed_max": None if per_seed is None else float(per_seed.max()),
            "mean_j_m": float(J[e.policy].mean()),
            "median_j_m": float(np.median(J[e.policy])), "budget_env_s": e.budget_env_s,
            "decision_period_ms": e.decision_period_ms, "measurement": e.measurement,
            "voltage_tv_median_v_per_s": float(np.median(tv)) if tv.size else None,
            "time_on_stop_mean_s": float(stop.mean()) if stop.size else None,
        })  # fmt: skip
    rows.sort(key=lambda r: (r["rank"], -(r["iqm_score"] or 0.0), r["mean_j_m"]))

    pairs = []
    for c in comparisons:
        poi = (
            probability_of_improvement(scores[c.a], scores[c.b], reps=reps, seed=seed)
            if scores
            else none
        )
        for t in c.tests:
            pairs.append({
                "suite": suite.name, "suite_version": suite.version, "policy_a": c.a,
                "policy_b": c.b, "test": t.test.name, "metric": t.test.metric,
                "episodes": t.episodes, "a_better": t.a_better, "b_better": t.b_better,
                "ties": t.ties, "statistic": t.statistic,
                "median_difference_m": t.median_difference, "p": t.p, "p_holm": t.p_holm,
                "favours": t.favours, "winner": c.winner, "verdict": c.verdict,
                "prob_a_better": poi[0], "prob_a_better_low": poi[1],
                "prob_a_better_high": poi[2],
            })  # fmt: skip
    return SuiteBoard(rows, pairs, scores)


def _legend(family_names: Sequence[str]) -> str:
    others = ", ".join(f"`{n}`" for n in family_names if n != "J") or "none"
    return (
        "**Rank** = 1 + the number of policies that win over it; equal ranks are ties (listed "
        "by IQM, for display only). **A wins over B** when the Wilcoxon signed-rank test on the "
        "cost J over all the suite's episodes (paired; a lost ball is a large J, so failures "
        f"count) has a Holm-adjusted p < {ALPHA:g}, A's median paired difference of J is < 0, "
        f"and no other test of the pair's family (here: {others}) is significant in B's favour. "
        "`success` is McNemar's exact test (for a family of seeds, the sign test on the seeds' "
        "success fractions per episode), `J <tag>` the J test on that tag's episodes. Holm's "
        "correction runs over each pair's own family, so no verdict depends on which other "
        "policies are in the table. **J** (mm): the mean tracking error, with the voltage's "
        "total variation (100 V/s = 1 mm), the time on the stops (a whole episode = 50 mm) and "
        "a lost ball (the beam's length for the rest of the episode) charged in the same unit. "
        f"**Score** = (J_floor - J) / max(J_floor - J_oracle, {EPS * 1e3:g} mm): 0 is the floor "
        "(the default LQR), 1 the oracle. **IQM**: the interquartile mean of the score over "
        "seeds x episodes, with its 95 % stratified-bootstrap interval (rliable; episodes "
        "resampled too); **seeds' IQM**: a family's lowest and highest IQM of one seed alone "
        "(its spread over training seeds). **Success**: 95 % Wilson interval "
        "(continuity-corrected; a family's over its episodes). **P(A > B)**: the probability "
        "that A scores above B on an episode, with its 95 % interval (episodes resampled)."
    )


def _num(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    return "-" if value is None else f"{value * scale:.{digits}f}"


def _interface(row: Mapping[str, Any]) -> str:
    period, measurement = row["decision_period_ms"], row["measurement"]
    if period is None and measurement is None:
        return "-"
    return " ".join(x for x in (f"{period:g} ms" if period else "", measurement or "") if x)


def _interval(row: Mapping[str, Any], key: str) -> str:
    """``value [low, high]`` of ``key`` (``iqm`` or ``prob_a_better``), or ``-`` without one."""
    value = row["iqm_score" if key == "iqm" else key]
    if value is None:
        return "-"
    return f"{value:.3f} [{row[f'{key}_low']:.3f}, {row[f'{key}_high']:.3f}]"


def _seed_spread(row: Mapping[str, Any]) -> str:
    """``min–max`` of a family's per-seed IQM, or ``-`` for one run or no score."""
    low, high = row["iqm_seed_min"], row["iqm_seed_max"]
    return "-" if low is None else f"{low:.3f}–{high:.3f}"


def render_leaderboard(
    rows: Sequence[Mapping[str, Any]],
    pairs: Sequence[Mapping[str, Any]],
    header: str = "",
) -> str:
    """The leaderboard in Markdown: per suite, the ranked table, then every pair's verdict.

    Args:
        rows: the rows of one or more :class:`SuiteBoard`.
        pairs: their pairs.
        header: text under the title.

    Returns:
        The document.
    """
    out = ["# Scorecard", ""]
    if header:
        out += [header, ""]
    suites = list(dict.fromkeys((r["suite"], r["suite_version"]) for r in rows))
    tests = list(dict.fromkeys(p["test"] for p in pairs))
    out += [_legend(tests), ""]
    for name, version in suites:
        table = [r for r in rows if (r["suite"], r["suite_version"]) == (name, version)]
        out += [
            f"## {name} v{version} ({table[0]['episodes']} episodes, {table[0]['track']} track)",
            "",
            "| rank | policy | seeds | success | IQM score | seeds' IQM | mean J (mm) | "
            "median J (mm) | TV median (V/s) | on stops (s) | interface | budget (env s) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in table:
            budget = "-" if r["budget_env_s"] is None else f"{r['budget_env_s']:.0f}"
            out.append(
                f"| {r['rank']} | {r['policy']} | {r['seeds']} | {r['success_rate']:.3f} "
                f"[{r['success_low']:.3f}, {r['success_high']:.3f}] | {_interval(r, 'iqm')} | "
                f"{_seed_spread(r)} | {_num(r['mean_j_m'], 1e3)} | "
                f"{_num(r['median_j_m'], 1e3)} | {_num(r['voltage_tv_median_v_per_s'], digits=0)} | "
                f"{_num(r['time_on_stop_mean_s'], digits=3)} | {_interface(r)} | {budget} |"
            )
        mine = [p for p in pairs if (p["suite"], p["suite_version"]) == (name, version)]
        by_pair: dict[tuple[str, str], dict[str, Mapping[str, Any]]] = {}
        for p in mine:
            by_pair.setdefault((p["policy_a"], p["policy_b"]), {})[p["test"]] = p
        if by_pair:
            out += [
                "",
                "| A | B | J: A better / B better / ties | J Holm p | success: A / B only | "
                "success Holm p | P(A > B) | verdict |",
                "|---|---|---|---|---|---|---|---|",
            ]
        for (a, b), t in by_pair.items():
            j, s = t["J"], t.get("success")
            success_cells = (
                "- | -" if s is None
                else f"{s['a_better']} / {s['b_better']} | {s['p_holm']:.3g}"
            )  # fmt: skip
            out.append(
                f"| {a} | {b} | {j['a_better']} / {j['b_better']} / {j['ties']} | "
                f"{j['p_holm']:.3g} | {success_cells} | {_interval(j, 'prob_a_better')} | "
                f"{j['verdict']} |"
            )
        out.append("")
    return "\n".join(out)


def write_leaderboard(
    rows: Sequence[Mapping[str, Any]],
    pairs: Sequence[Mapping[str, Any]],
    out: str | Path,
    header: str = "",
) -> list[Path]:
    """Write ``scorecard.csv``, ``pairs.csv`` and ``scorecard.md`` into ``out``.

    Args:
        rows: the rows of one or more :class:`SuiteBoard`.
        pairs: their pairs.
        out: the folder.
        header: text under the Markdown's title.

    Returns:
        The paths written.
    """
    out = Path(out)
    paths = [
        write_csv(rows, out / "scorecard.csv", LEADERBOARD_COLUMNS),
        write_csv(pairs, out / "pairs.csv", PAIR_COLUMNS),
    ]
    md = out / "scorecard.md"
    md.write_text(render_leaderboard(rows, pairs, header) + "\n")
    return [*paths, md]


def suite_board(entries: Sequence[Entry], suite: Suite) -> SuiteBoard:
    """The suite's leaderboard, scored where its floor and oracle are stored, else J and ranks only.

    Why a suite has no score (no stored results for its version, or rliable missing) is printed
    to stderr.
    """
    import sys

    from .oracle import stored_costs

    try:
        j_floor, j_oracle = stored_costs(suite)
        return leaderboard(entries, suite, track=suite.track, j_floor=j_floor, j_oracle=j_oracle)
    except (ValueError, ImportError) as err:
        print(f"{suite.name}: no normalised score ({err})", file=sys.stderr)
        return leaderboard(entries, suite, track=suite.track, j_floor=None, j_oracle=None)


def write_profiles(boards: Mapping[str, SuiteBoard], folder: str | Path) -> list[Path]:
    """Each scored suite's performance profiles, ``<folder>/profile-<suite>.png``.

    Needs the ``stats`` extra (rliable, and matplotlib); a suite without normalised scores has
    no figure. Returns the paths written.
    """
    try:
        from .aggregates import performance_profile_figure
    except ImportError as err:  # pragma: no cover - the stats extra brings it
        print(f"no profile figures ({err})", file=__import__("sys").stderr)
        return []
    paths = []
    for name, board in boards.items():
        if board.scores:
            paths.append(
                performance_profile_figure(
                    board.scores,
                    Path(folder) / f"profile-{name}.png",
                    title=f"{name}: performance profiles",
                )
            )
    return paths
