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

The ranks, the IQM of the normalised score and the paired tests of J and success are the
leaderboard's (``ballbeam-leaderboard``); this adds what the leaderboard does not rank.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

from ballbeam_gym.lab.leaderboard import family_of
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


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path, help="ballbeam-compare folders")
    parser.add_argument("--learned", required=True, help="the family (labels FAMILY@SEED)")
    parser.add_argument("--against", required=True, help="the reference policy's label")
    parser.add_argument("--suite", default="test")
    args = parser.parse_args(argv)
    rows = _rows(args.folders, args.suite)
    if args.against not in rows:
        raise SystemExit(f"no policy {args.against!r} on {args.suite!r}; found {sorted(rows)}")
    members = sorted(label for label in rows if family_of(label) == args.learned and "@" in label)
    if not members:
        raise SystemExit(f"no seed of {args.learned!r} on {args.suite!r}; found {sorted(rows)}")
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
