"""The scorecard: one row per (policy, suite, mode), intervals, and paired tests where it ranks.

Superseded by :mod:`ballbeam_gym.lab.leaderboard` (one cost J, ranks with ties from paired tests
in a family fixed by the suite, rliable's aggregates); this module goes once ``ballbeam-compare``
and ``ballbeam-report`` use that one.

:func:`scorecard_rows` aggregates the per-episode metrics of :func:`ballbeam_gym.lab.runner.evaluate`:
the success rate with its 95 % Wilson interval (:func:`~ballbeam_gym.lab.stats.success_interval`),
then the median and 90th percentile of the settling time (the RMS tracking error for the
``tracking`` suite), the steady-state error, the peak voltage, the voltage's total variation per
second, its power above 10 Hz and the time on the stops. Quantiles are empirical, without
interpolation (``numpy.quantile(method="inverted_cdf")``), so a policy that never settles in most
episodes gets ``inf``, not NaN.

:func:`paired_tests` ranks the policies of each (suite, mode) by success rate, then by median IAE
(RMS error for ``tracking``), and tests each policy against the next one down on the same
episodes: McNemar's exact test on success, the Wilcoxon signed-rank test on IAE (RMS error) over the
episodes both succeeded in, both Holm-adjusted over the table's comparisons. A difference is
called real at a Holm-adjusted p below 0.05.

Compute time per step is wall-clock, so it lives in the run record (``run.json``,
``timing.md``), not in these tables: two runs with the same seeds give identical CSV files.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .outputs import write_csv
from .runner import EpisodeResult
from .stats import holm, mcnemar, success_interval, wilcoxon_paired
from .suites import Suite

__all__ = [
    "PAIR_COLUMNS",
    "SCORECARD_COLUMNS",
    "paired_tests",
    "render_scorecard",
    "scorecard_rows",
    "write_scorecard",
]

#: Metrics summarised by median and 90th percentile; the first is the suite's "speed" metric.
_SUMMARISED = (
    "settling_time_s", "rms_error_m", "steady_state_error_m", "max_abs_voltage_v",
    "voltage_tv_per_s", "voltage_hf_fraction", "time_on_stop_s", "iae",
)  # fmt: skip
SCORECARD_COLUMNS = (
    "policy", "suite", "suite_version", "mode", "episodes", "successes", "success_rate",
    "success_low", "success_high", "terminated",
    *(f"{m}_{q}" for m in _SUMMARISED for q in ("median", "p90")),
    "fallbacks",
)  # fmt: skip
PAIR_COLUMNS = (
    "suite", "suite_version", "mode", "rank", "policy", "next_policy", "policy_only",
    "next_only", "mcnemar_p", "mcnemar_p_holm", "paired_episodes", "median_difference",
    "wilcoxon_p", "wilcoxon_p_holm", "metric", "verdict",
)  # fmt: skip
ALPHA = 0.05


def _quantile(values: Sequence[Any], q: float) -> float | None:
    x = np.array([v for v in values if v is not None], dtype=np.float64)
    if len(x) == 0:
        return None
    return float(np.quantile(x, q, method="inverted_cdf"))


def _modes(suite: Suite) -> list[str]:
    return [*suite.modes, "all"] if len(suite.modes) > 1 else list(suite.modes)


def _select(results: Sequence[EpisodeResult], suite: Suite, mode: str) -> list[EpisodeResult]:
    if mode == "all":
        return list(results)
    return [r for r in results if suite.episodes[r.index].mode == mode]


def scorecard_rows(
    results: Mapping[tuple[str, str], Sequence[EpisodeResult]],
    suites: Mapping[str, Suite],
    labels: Mapping[str, str],
) -> list[dict[str, Any]]:
    """One row per (policy, suite, mode), in the order policies, suites, modes were given.

    Args:
        results: from :func:`~ballbeam_gym.lab.runner.evaluate`, keyed by (spec, suite name).
        suites: the suites by name.
        labels: the row label of each spec.

    Returns:
        Rows with :data:`SCORECARD_COLUMNS`.
    """
    rows = []
    for (spec, name), per_episode in results.items():
        suite = suites[name]
        for mode in _modes(suite):
            chosen = _select(per_episode, suite, mode)
            if not chosen:
                continue
            m = [r.metrics for r in chosen]
            k, n = sum(bool(x["success"]) for x in m), len(m)
            low, high = success_interval(k, n)
            row: dict[str, Any] = {
                "policy": labels[spec], "suite": name, "suite_version": suite.version,
                "mode": mode, "episodes": n, "successes": k, "success_rate": k / n,
                "success_low": low, "success_high": high,
                "terminated": sum(bool(x["terminated"]) for x in m),
            }  # fmt: skip
            for metric in _SUMMARISED:
                values = [x.get(metric) for x in m]
                row[f"{metric}_median"] = _quantile(values, 0.5)
                row[f"{metric}_p90"] = _quantile(values, 0.9)
            fallbacks = [x.get("fallbacks") for x in m if x.get("fallbacks") is not None]
            row["fallbacks"] = int(sum(fallbacks)) if fallbacks else None
            rows.append(row)
    return rows


def _rank_metric(suite: Suite) -> str:
    return "rms_error_m" if suite.success == "tracking" else "iae"


def _rank_key(results: Sequence[EpisodeResult], metric: str) -> tuple[float, float]:
    """Higher success rate first, then the lower median of ``metric`` over the successes."""
    m = [r.metrics for r in results]
    rate = sum(bool(x["success"]) for x in m) / len(m)
    med = _quantile([x[metric] for x in m if x["success"]], 0.5)
    return (-rate, math.inf if med is None else med)


def paired_tests(
    results: Mapping[tuple[str, str], Sequence[EpisodeResult]],
    suites: Mapping[str, Suite],
    labels: Mapping[str, str],
) -> list[dict[str, Any]]:
    """Rank each (suite, mode) and test each policy against the next one down.

    Returns:
        Rows with :data:`PAIR_COLUMNS`, one per adjacent pair of the ranking.
    """
    out = []
    for name, suite in suites.items():
        metric = _rank_metric(suite)
        specs = [spec for (spec, s) in results if s == name]
        for mode in _modes(suite):
            table = {}
            for spec in specs:
                chosen = sorted(_select(results[(spec, name)], suite, mode), key=lambda r: r.index)
                if chosen:
                    table[spec] = chosen
            if len(table) < 2:
                continue

            ranking = sorted(table, key=lambda spec: _rank_key(table[spec], metric))
            pairs = []
            for a, b in itertools.pairwise(ranking):
                ra, rb = table[a], table[b]
                sa = [bool(r.metrics["success"]) for r in ra]
                sb = [bool(r.metrics["success"]) for r in rb]
                both = [x and y for x, y in zip(sa, sb, strict=True)]
                va = [r.metrics[metric] if ok else math.nan for r, ok in zip(ra, both, strict=True)]
                vb = [r.metrics[metric] if ok else math.nan for r, ok in zip(rb, both, strict=True)]
                pairs.append((a, b, mcnemar(sa, sb), wilcoxon_paired(va, vb)))
            mc_holm = holm([p[2]["p"] for p in pairs])
            wx_holm = holm([p[3]["p"] for p in pairs])
            for rank, ((a, b, mc, wx), mh, wh) in enumerate(
                zip(pairs, mc_holm, wx_holm, strict=True)
            ):
                if mh < ALPHA:
                    verdict = "success differs"
                elif wh < ALPHA:
                    verdict = f"same success; {metric} differs"
                else:
                    verdict = "no significant difference"
                out.append({
                    "suite": name, "suite_version": suite.version, "mode": mode, "rank": rank + 1,
                    "policy": labels[a], "next_policy": labels[b], "policy_only": mc["a_only"],
                    "next_only": mc["b_only"], "mcnemar_p": mc["p"], "mcnemar_p_holm": mh,
                    "paired_episodes": wx["n"], "median_difference": wx["median_difference"],
                    "wilcoxon_p": wx["p"], "wilcoxon_p_holm": wh, "metric": metric,
                    "verdict": verdict,
                })  # fmt: skip
    return out


def _num(value: Any, scale: float = 1.0, digits: int = 2, unit: str = "") -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "never"
    return f"{value * scale:.{digits}f}{unit}"


def render_scorecard(
    rows: Sequence[Mapping[str, Any]],
    pairs: Sequence[Mapping[str, Any]],
    suites: Mapping[str, Suite],
    header: str = "",
) -> str:
    """The scorecard in Markdown: per suite and mode, the ranked table with its paired tests.

    Args:
        rows: from :func:`scorecard_rows`.
        pairs: from :func:`paired_tests`.
        suites: the suites by name.
        header: text under the title.

    Returns:
        The document.
    """
    out = ["# Scorecard", ""]
    if header:
        out += [header, ""]
    out += [
        "Success: the 95 % Wilson interval in brackets. Medians / 90th percentiles over the "
        "episodes. 'vs next': McNemar's exact test on success and the Wilcoxon signed-rank test "
        "on IAE (RMS error for tracking) against the next policy down, on the same episodes, "
        "Holm-adjusted p-values; '*' marks p < 0.05.",
        "",
    ]
    for name, suite in suites.items():
        out += [
            f"## {name} v{suite.version} ({len(suite.episodes)} episodes; fingerprint "
            f"{suite.fingerprint()[:12]})",
            "",
            suite.description + ".",
            "",
        ]
        speed = "RMS error" if suite.success == "tracking" else "settling"
        speed_key = "rms_error_m" if suite.success == "tracking" else "settling_time_s"
        for mode in _modes(suite):
            table = [r for r in rows if r["suite"] == name and r["mode"] == mode]
            if not table:
                continue
            ranked = [p for p in pairs if p["suite"] == name and p["mode"] == mode]
            order = [p["policy"] for p in ranked] + ([ranked[-1]["next_policy"]] if ranked else [])
            if order:
                table.sort(key=lambda r: order.index(r["policy"]))
            vs = {p["policy"]: p for p in ranked}
            out += [
                f"### {mode} ({table[0]['episodes']} episodes)",
                "",
                f"| rank | policy | success | {speed} | ss error (mm) | peak \\|u\\| (V) | "
                "TV (V/s) | power > 10 Hz | on stops (s) | vs next: success p / IAE p |",
                "|---|---|---|---|---|---|---|---|---|---|",
            ]
            for rank, r in enumerate(table, start=1):
                if suite.success == "tracking":
                    speed_cell = f"{_num(r[f'{speed_key}_median'], 1e3, 1)} / {_num(r[f'{speed_key}_p90'], 1e3, 1)} mm"
                else:
                    speed_cell = (
                        f"{_num(r[f'{speed_key}_median'])} / {_num(r[f'{speed_key}_p90'])} s"
                    )
                p = vs.get(r["policy"])
                test = "-" if p is None else (
                    f"{p['mcnemar_p_holm']:.3g}{'*' if p['mcnemar_p_holm'] < ALPHA else ''} / "
                    f"{p['wilcoxon_p_holm']:.3g}{'*' if p['wilcoxon_p_holm'] < ALPHA else ''}"
                )  # fmt: skip
                out.append(
                    f"| {rank} | {r['policy']} | {r['success_rate']:.3f} "
                    f"[{r['success_low']:.3f}, {r['success_high']:.3f}] | {speed_cell} | "
                    f"{_num(r['steady_state_error_m_median'], 1e3)} / {_num(r['steady_state_error_m_p90'], 1e3)} | "
                    f"{_num(r['max_abs_voltage_v_median'], digits=1)} / {_num(r['max_abs_voltage_v_p90'], digits=1)} | "
                    f"{_num(r['voltage_tv_per_s_median'], digits=0)} / {_num(r['voltage_tv_per_s_p90'], digits=0)} | "
                    f"{_num(r['voltage_hf_fraction_median'], digits=3)} | "
                    f"{_num(r['time_on_stop_s_median'], digits=3)} / {_num(r['time_on_stop_s_p90'], digits=3)} | "
                    f"{test} |"
                )
            out.append("")
    return "\n".join(out)


def write_scorecard(
    rows: Sequence[Mapping[str, Any]],
    pairs: Sequence[Mapping[str, Any]],
    suites: Mapping[str, Suite],
    out: str | Path,
    header: str = "",
) -> list[Path]:
    """Write ``scorecard.csv``, ``pairs.csv`` and ``scorecard.md`` into ``out``."""
    out = Path(out)
    paths = [
        write_csv(rows, out / "scorecard.csv", SCORECARD_COLUMNS),
        write_csv(pairs, out / "pairs.csv", PAIR_COLUMNS),
    ]
    md = out / "scorecard.md"
    md.write_text(render_scorecard(rows, pairs, suites, header) + "\n")
    return [*paths, md]
