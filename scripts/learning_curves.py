"""Learning curves of agent families from their training folders' ``validation.json`` logs.

    python scripts/learning_curves.py ppo=runs/ppo-v2 --out docs/figures/learning-curves.png

Each ``FAMILY=FOLDER`` names a ``ballbeam-train`` results folder whose seed sub-folders
(``0/``, ``1/``, ...) hold the trainer's validation log: the cost J of every validation episode at
every evaluation. The curve is the IQM of J over seeds x episodes at each evaluation, with its
95 % stratified-bootstrap band (:func:`ballbeam_gym.lab.aggregates.learning_curves`, rliable),
against the simulated env-seconds of training. Prints the table of the curve too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ballbeam_gym.lab.aggregates import learning_curve_figure, learning_curves


def _logs(folder: Path) -> list[list[dict]]:
    seeds = sorted(
        (p for p in folder.iterdir() if p.is_dir() and (p / "validation.json").is_file()),
        key=lambda p: int(p.name) if p.name.isdigit() else p.name,
    )
    if not seeds:
        raise SystemExit(f"{folder}: no seed folder with a validation.json")
    return [json.loads((p / "validation.json").read_text()) for p in seeds]


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("families", nargs="+", help="FAMILY=FOLDER of ballbeam-train")
    parser.add_argument("--out", type=Path, required=True, help="the PNG")
    args = parser.parse_args(argv)
    logs = {}
    for item in args.families:
        name, sep, folder = item.partition("=")
        if not sep or not name:
            parser.error(f"expected FAMILY=FOLDER, got {item!r}")
        logs[name] = _logs(Path(folder))
    curves = learning_curves(logs)
    for name, c in curves.items():
        print(f"## {name} ({c.seeds} seeds): IQM of J on the validation episodes (mm)")
        print("| training (env-s) | IQM J | 95 % interval |")
        print("|---|---|---|")
        for t, v, lo, hi in zip(c.env_s, c.value, c.low, c.high, strict=True):
            print(f"| {t:.0f} | {1e3 * v:.2f} | [{1e3 * lo:.2f}, {1e3 * hi:.2f}] |")
    learning_curve_figure(curves, args.out, title="validation: IQM of the cost J over seeds")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
