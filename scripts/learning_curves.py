"""Learning curves of agent families from their training folders' ``validation.json`` logs.

    python scripts/learning_curves.py ppo=runs/ppo-v2 --out docs/figures/learning-curves.png
    python scripts/learning_curves.py ppo=runs/ppo-v2 --score --out docs/figures/learning-curves-score.png

Each ``FAMILY=FOLDER`` names a ``ballbeam-train`` results folder whose seed sub-folders
(``0/``, ``1/``, ...) hold the trainer's validation log: the cost J of every validation episode at
every evaluation. A family named again adds that folder's seeds (a family trained one seed per
run: ``sac-rig=runs/sac-rig-v2-0 sac-rig=runs/sac-rig-v2-1 ...``); a seed given twice is
refused. The curve is the IQM of J over seeds x episodes at each evaluation, with its 95 %
stratified-bootstrap band (:func:`ballbeam_gym.lab.aggregates.learning_curves`, rliable),
against the simulated env-seconds of training. Prints the table of the curve too.

``--score`` draws protocol v2's normalised score instead (0: the floor, the default LQR; 1: the
oracle), from the floor's and the oracle's costs stored for the ``validation`` suite
(:mod:`ballbeam_gym.lab.oracle`) and each seed's ``validation_episodes`` (its export's JSON); a
run whose validation episodes were shortened (``--validation-seconds``) is refused.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ballbeam_gym.lab.aggregates import learning_curve_figure, learning_curves, scored_logs


def _seeds(folder: Path) -> list[Path]:
    seeds = sorted(
        (p for p in folder.iterdir() if p.is_dir() and (p / "validation.json").is_file()),
        key=lambda p: int(p.name) if p.name.isdigit() else p.name,
    )
    if not seeds:
        raise SystemExit(f"{folder}: no seed folder with a validation.json")
    return seeds


def _logs(folder: Path) -> list[list[dict]]:
    return [json.loads((p / "validation.json").read_text()) for p in _seeds(folder)]


def _scored(folder: Path, logs: list[list[dict]]) -> list[list[dict]]:
    """The logs with normalised scores, from the stored floor and oracle of ``validation``."""
    from ballbeam_gym.lab.oracle import stored_costs
    from ballbeam_gym.lab.suites import get_suite

    suite = get_suite("validation")
    floor, oracle = stored_costs(suite)
    episodes = []
    for seed in _seeds(folder):
        meta = json.loads((seed / "policy.json").read_text())
        indices = meta["validation_episodes"]
        full = sum(suite.episodes[i].seconds for i in indices) * meta["evaluations"]
        if abs(meta["validation_env_s"] - full) > 1e-6:
            raise SystemExit(
                f"{seed}: its validation episodes were shortened ({meta['validation_env_s']} env-s "
                f"in {meta['evaluations']} evaluations, full length {full}); the stored oracle "
                "scores full episodes"
            )
        episodes.append(indices)
    return scored_logs(logs, episodes, floor, oracle)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("families", nargs="+", help="FAMILY=FOLDER of ballbeam-train")
    parser.add_argument("--out", type=Path, required=True, help="the PNG")
    parser.add_argument(
        "--score", action="store_true", help="the normalised score (stored oracle) instead of J"
    )
    args = parser.parse_args(argv)
    logs: dict[str, list[list[dict]]] = {}
    seen: dict[str, dict[str, str]] = {}  # per family: seed -> the folder it came from
    for item in args.families:
        name, sep, folder = item.partition("=")
        if not sep or not name:
            parser.error(f"expected FAMILY=FOLDER, got {item!r}")
        for seed in _seeds(Path(folder)):
            if seed.name in seen.setdefault(name, {}):
                parser.error(
                    f"family {name!r}: seed {seed.name} is in {seen[name][seed.name]} and {folder}"
                )
            seen[name][seed.name] = folder
        found = _logs(Path(folder))
        logs.setdefault(name, []).extend(_scored(Path(folder), found) if args.score else found)
    key, what = ("score", "the normalised score") if args.score else ("J", "J (mm)")
    scale = 1.0 if args.score else 1e3
    curves = learning_curves(logs, key=key)
    for name, c in curves.items():
        print(f"## {name} ({c.seeds} seeds): IQM of {what} on the validation episodes")
        print(f"| training (env-s) | IQM {key} | 95 % interval |")
        print("|---|---|---|")
        for t, v, lo, hi in zip(c.env_s, c.value, c.low, c.high, strict=True):
            print(f"| {t:.0f} | {scale * v:.3f} | [{scale * lo:.3f}, {scale * hi:.3f}] |")
    if args.score:
        learning_curve_figure(
            curves, args.out, ylabel="IQM of the normalised score", scale=1.0, log=False,
            title="validation: IQM of the normalised score over seeds (1: the oracle)",
            ylim=(max(-1.0, min(float(c.low.min()) for c in curves.values()) - 0.05), 1.05),
        )  # fmt: skip
    else:
        learning_curve_figure(curves, args.out, title="validation: IQM of the cost J over seeds")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
