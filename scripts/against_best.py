"""Issue 23's smoothness targets of a learned family against a reference policy, from comparisons.

    python scripts/against_best.py results/v2-test-a results/v2-test-dagger \\
        --learned dagger --against nmpc --suite test

Reads the ``episodes.csv`` of ``ballbeam-compare`` folders (the leaderboard's source too) and,
for each seed of the learned family (labels ``FAMILY@SEED``) on the episodes it shares with the
reference:

* the voltage's total variation, mean over the episodes, over the reference's on the same
  episodes (target: at most 1.5);
* the beam's RMS rate over the last seconds (``beam_rate_rms``) on the episodes with the rig's
  position noise that the seed balanced: median and largest (target: at most 0.1 rad/s).

With ``--by-category``, where the gap is instead: per category of the suite (an episode's first
tag; on ``stress``, whose episodes combine two or three, each feature: an episode counts in the
row of every feature it has), the reference's and the family's success (the family's pooled over its seeds), how the
family's failures fail (the ball kept but outside the band at the end, or lost), and the median
of the family's J over the reference's on the same episodes.

The ranks, the IQM of the normalised score and the paired tests of J and success are the
leaderboard's (``ballbeam-leaderboard``); this adds what the leaderboard does not rank.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

from ballbeam_gym.lab.commands.leaderboard import read_run
from ballbeam_gym.lab.leaderboard import family_of, run_costs
from ballbeam_gym.lab.suites import get_suite


def _rows(folders: list[Path], suite: str) -> dict[str, dict[int, dict[str, str]]]:
    out: dict[str, dict[int, dict[str, str]]] = {}
    for folder in folders:
        path = folder / "episodes.csv"
        if not path.is_file():
            raise SystemExit(f"{folder}: no episodes.csv (not a ballbeam-compare folder)")
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                if row["suite"] == suite:
                    out.setdefault(row["policy"], {})[int(row["episode"])] = row
    return out


def by_category(folders: list[Path], suite_name: str, learned: str, against: str) -> list[str]:
    """The ``--by-category`` table's lines (Markdown); see the module docstring."""
    suite = get_suite(suite_name, check=False)
    runs = {}
    for folder in folders:
        for (label, name), run in read_run(folder)[1].items():
            if name == suite_name:
                runs[label] = run
    members = sorted(label for label in runs if family_of(label) == learned and "@" in label)
    J_ref, ok_ref = run_costs(runs[against], suite)
    costs = [run_costs(runs[m], suite) for m in members]
    finals = [{r.index: r.metrics for r in runs[m]} for m in members]
    features = [e.tags[0].split("+") for e in suite.episodes]
    categories = list(dict.fromkeys(f for fs in features for f in fs))
    lines = [
        f"| {suite_name} category | episodes | {against} success | {learned} success "
        f"({len(members)} seeds) | {learned} fails where {against} balances | kept, outside the "
        f"band / lost | median J / {against}'s |",
        "|---|---|---|---|---|---|---|",
    ]
    for category in [*categories, "all"]:
        idx = [i for i, fs in enumerate(features) if category == "all" or category in fs]
        ok = [bool(c[1][i]) for c in costs for i in idx]
        only_ref = sum(ok_ref[i] and not c[1][i] for c in costs for i in idx)
        lost = sum(
            bool(f[i]["terminated"])
            for c, f in zip(costs, finals, strict=True)
            for i in idx
            if not c[1][i]
        )
        ratios = [c[0][i] / J_ref[i] for c in costs for i in idx if J_ref[i] > 0]
        lines.append(
            f"| {category} | {len(idx)} | {statistics.fmean(ok_ref[idx]):.2f} | "
            f"{statistics.fmean(ok):.2f} | {only_ref} | {ok.count(False) - lost} / {lost} | "
            f"{statistics.median(ratios):.2f} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path, help="ballbeam-compare folders")
    parser.add_argument("--learned", required=True, help="the family (labels FAMILY@SEED)")
    parser.add_argument("--against", required=True, help="the reference policy's label")
    parser.add_argument("--suite", default="test")
    parser.add_argument(
        "--by-category", action="store_true", help="where the gap is, per episode category"
    )
    args = parser.parse_args(argv)
    rows = _rows(args.folders, args.suite)
    if args.against not in rows:
        raise SystemExit(f"no policy {args.against!r} on {args.suite!r}; found {sorted(rows)}")
    members = sorted(label for label in rows if family_of(label) == args.learned and "@" in label)
    if not members:
        raise SystemExit(f"no seed of {args.learned!r} on {args.suite!r}; found {sorted(rows)}")
    if args.by_category:
        print("\n".join(by_category(args.folders, args.suite, args.learned, args.against)))
        return 0
    noisy = {e.index for e in get_suite(args.suite).episodes if e.rig and e.rig.get("noise")}
    ref = rows[args.against]
    print(
        f"| {args.suite} | episodes | TV / {args.against}'s (mean over episodes) | noisy episodes "
        "balanced | beam rate RMS, median (rad/s) | largest (rad/s) |"
    )
    print("|---|---|---|---|---|---|")
    for label in [*members, args.against]:
        mine = rows[label]
        shared = sorted(set(mine) & set(ref))
        tv = sum(float(mine[i]["voltage_tv_per_s"]) for i in shared)
        tv_ref = sum(float(ref[i]["voltage_tv_per_s"]) for i in shared)
        rates = [
            float(mine[i]["beam_rate_rms"])
            for i in shared
            if i in noisy and mine[i]["success"] == "True"
        ]
        median = statistics.median(rates) if rates else float("nan")
        largest = max(rates) if rates else float("nan")
        print(
            f"| {label} | {len(shared)} | {tv / tv_ref:.2f} | {len(rates)} / "
            f"{len(noisy & set(shared))} | {median:.4f} | {largest:.4f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
