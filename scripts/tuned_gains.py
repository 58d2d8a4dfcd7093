"""What each tuned configuration gains over its default design, paired, from a leaderboard.

    python scripts/tuned_gains.py results/v2-leaderboard-4 results/v2-stress-lb-4

Reads the ``pairs.csv`` of ``ballbeam-compare`` or ``ballbeam-leaderboard`` folders and prints,
per suite, every pair ``X`` / ``X-tuned`` that both ranked: the episodes where each has the lower
J (the Wilcoxon test's Holm p), the episodes only one of them balances (McNemar's Holm p), and
the pair's verdict. The tests are the leaderboard's own, over the same episodes (the family of a
pair's tests is the pair's: the numbers do not depend on who else is in the table).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from ballbeam_gym.lab.verdicts import oriented


def gains(folders: list[Path]) -> list[str]:
    """The table's Markdown lines."""
    lines = [
        "| suite | default | tuned | J lower: default / tuned (of) | Holm p | balanced alone: "
        "default / tuned | Holm p | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for folder in folders:
        path = folder / "pairs.csv"
        if not path.is_file():
            raise SystemExit(f"{folder}: no pairs.csv (not a ballbeam-compare/-leaderboard folder)")
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
        tests: dict[tuple[str, str, str], dict[str, dict[str, str]]] = {}
        for r in rows:
            a, b = r["policy_a"], r["policy_b"]
            if b == f"{a}-tuned" or a == f"{b}-tuned":
                default, tuned = (a, b) if b == f"{a}-tuned" else (b, a)
                tests.setdefault((r["suite"], default, tuned), {})[r["test"]] = r
        for (suite, default, tuned), by_test in tests.items():
            j, s = (oriented(by_test[t], default) for t in ("J", "success"))
            lines.append(
                f"| {suite} | {default} | {tuned} | {j['a_better']} / {j['b_better']} "
                f"({j['episodes']}) | {float(j['p_holm']):.3g} | {s['a_better']} / "
                f"{s['b_better']} | {float(s['p_holm']):.3g} | {j['verdict']} |"
            )
    return lines


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path, help="comparison or leaderboard folders")
    args = parser.parse_args(argv)
    print("\n".join(gains(args.folders)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
