"""Tune a classical controller on Optuna with a budget of simulated episode-seconds.

    python scripts/tune.py --policy smc --trials 200 --storage sqlite:///runs/tune.db --study smc
    python scripts/tune.py --policy smc --trials 200 --storage sqlite:///runs/tune.db --study smc   # resumes: 400 trials
    python scripts/tune.py --policy tsfadsc --trials 1000 --budget 40000 --storage sqlite:///runs/tune.db \\
        --study tsfadsc --export controllers/configs/tsfadsc-tuned.json

The tuning distribution, the objective, the pruning and the budget are documented in
``ballbeam_gym.lab.tuning``. ``--export`` writes the best complete trial as a tuned configuration
(``ballbeam_gym.controllers.tuned``) with its provenance; it then loads by name (``tsfadsc-tuned``) in every
script. Several tuner processes may share one study (same ``--storage`` and ``--study``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ballbeam_gym.agents.resolve import PolicySpecError, parse_spec

from ballbeam_gym.lab.cli import (
    add_executor_arguments,
    command_line,
    count,
    executor_from_args,
    positive_float,
    positive_int,
)
from ballbeam_gym.lab.tuning import (
    BATCHES,
    EPISODES_PER_TRIAL,
    TUNING_SEED,
    controller_space,
    make_storage,
    tune,
)


def _storage(text: str) -> str:
    if text.startswith("sqlite:///"):
        Path(text[len("sqlite:///") :]).parent.mkdir(parents=True, exist_ok=True)
    elif text.startswith("journal:"):
        Path(text[len("journal:") :]).parent.mkdir(parents=True, exist_ok=True)
    try:
        make_storage(text)
    except Exception as err:
        raise argparse.ArgumentTypeError(f"cannot open the storage {text!r}: {err}") from None
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--policy", required=True, help="the controller to tune: dsc, tsfadsc, smc, lqr, nmpc"
    )
    parser.add_argument(
        "--trials",
        type=count,
        required=True,
        help="trials to add in this run (0: only report and export)",
    )
    parser.add_argument(
        "--storage",
        type=_storage,
        default="sqlite:///runs/tune.db",
        help="Optuna storage URL, or journal:<path>",
    )
    parser.add_argument("--study", default=None, help="study name (default: the controller's name)")
    parser.add_argument("--seed", type=int, default=0, help="TPE sampler seed")
    parser.add_argument(
        "--budget",
        type=positive_float,
        default=None,
        help="stop at this many simulated episode-seconds in the study",
    )
    parser.add_argument(
        "--episodes", type=positive_int, default=EPISODES_PER_TRIAL, help="episodes per trial"
    )
    parser.add_argument(
        "--batches", type=positive_int, default=BATCHES, help="batches per trial (pruning points)"
    )
    parser.add_argument("--seconds", type=positive_float, default=20.0, help="episode length (s)")
    parser.add_argument(
        "--parallel",
        type=positive_int,
        default=None,
        help="trials at a time (default: the executor's workers)",
    )
    parser.add_argument(
        "--export",
        default=None,
        metavar="JSON",
        help="write the best trial as a tuned configuration",
    )
    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    try:
        name = parse_spec(args.policy).target
        controller_space(name)
    except (PolicySpecError, ValueError) as err:
        parser.error(str(err))
    if args.batches > args.episodes:
        parser.error(f"--batches ({args.batches}) must not exceed --episodes ({args.episodes})")
    study_name = args.study or name
    executor = executor_from_args(args)
    parallel = args.parallel or getattr(executor, "workers", 1)
    start = time.perf_counter()

    def report(trial) -> None:
        value = f"{trial.value:.4f}" if trial.state.name == "COMPLETE" else trial.state.name.lower()
        print(f"  trial {trial.number}: {value} {trial.params}", file=sys.stderr)

    study = tune(
        name, trials=args.trials, storage=args.storage, study_name=study_name, seed=args.seed,
        budget=args.budget, episodes=args.episodes, batches=args.batches, seconds=args.seconds,
        executor=executor, parallel=parallel, progress=report,
        command=command_line(argv, "scripts/tune.py"),
    )  # fmt: skip
    import optuna

    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    pruned = [t for t in study.trials if t.state == optuna.trial.TrialState.PRUNED]
    spent = sum(t.user_attrs.get("episode_seconds", 0.0) for t in study.trials)
    print(
        f"study {study_name!r}: {len(study.trials)} trials ({len(complete)} complete, "
        f"{len(pruned)} pruned), "
        f"{spent:.0f} simulated episode-seconds, {time.perf_counter() - start:.0f} s in this run"
    )
    if not complete:
        print("no complete trial yet")
        return 0
    best = study.best_trial
    print(f"best: trial {best.number}, J = {best.value:.4f}, {best.params}")
    if args.export:
        from ballbeam_gym.controllers.space import build_kwargs
        from ballbeam_gym.controllers.tuned import write_tuned

        cls, space = controller_space(name)
        params = {
            k: list(v) if isinstance(v, tuple) else v
            for k, v in build_kwargs(cls, space, best.params).items()
        }
        provenance = {
            "study": study_name,
            "storage": args.storage,
            "trials": len(study.trials),
            "complete_trials": len(complete),
            "pruned_trials": len(pruned),
            "best_trial": best.number,
            "score": best.value,
            "budget_episode_seconds": spent,
            "episodes_per_trial": args.episodes,
            "episode_seconds": args.seconds,
            "tuning_seed": TUNING_SEED,
            "sampler_seed": args.seed,
            "objective": "ballbeam_gym.lab.tuning.objective",
            "commands": study.user_attrs.get("commands", []),
            "exported_by": command_line(argv, "scripts/tune.py"),
        }
        path = write_tuned(args.export, name, params, provenance)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
