r"""Tune a classical controller on Optuna with a budget of simulated episode-seconds.

    ballbeam-tune --policy smc --trials 200 --storage sqlite:///runs/tune.db --study smc
    ballbeam-tune --policy smc --trials 200 --storage sqlite:///runs/tune.db --study smc   # resumes: 400 trials
    ballbeam-tune --policy tsfadsc --trials 1000 --budget 40000 --storage sqlite:///runs/tune.db \\
        --study tsfadsc --export controllers/configs/tsfadsc-tuned.json

The tuning distribution, the objective, the pruning, the budget and a study's identity are
documented in ``ballbeam_gym.lab.tuning``. ``--export`` writes the best complete trial as a tuned
configuration (``ballbeam_gym.controllers.tuned``) with its provenance; it then loads by name
(``tsfadsc-tuned``) in every script. An export into the package's own configurations
(``controllers/configs/``) must beat the controller's default design and the configuration it
replaces on the study's objective, over the study's episodes, or it is refused (``--force``
ships it anyway). Several tuner processes may share one study (same ``--storage`` and ``--study``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from ballbeam_gym.lab.cli import (
    add_executor_arguments,
    command,
    command_line,
    count,
    executor_from_args,
    positive_float,
    positive_int,
)
from ballbeam_gym.lab.progress import progress_bar
from ballbeam_gym.lab.resolve import PolicySpecError, parse_spec
from ballbeam_gym.lab.tuning import (
    BATCHES,
    EPISODES_PER_TRIAL,
    TUNING_SEED,
    check_options,
    controller_space,
    convergence,
    objective,
    run_design,
    tune,
)


def _storage_path(url: str) -> Path | None:
    for prefix in ("sqlite:///", "journal:"):
        if url.startswith(prefix):
            return Path(url[len(prefix) :])
    return None


def _writable_folder(path: Path) -> str | None:
    """Why files cannot be created in ``path``'s folder (None when they can)."""
    folder = path.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        return f"{folder} is not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{folder} is not writable"
    return None


#: The registered file format the tuner exports (:data:`ballbeam_gym.lab.registry.FILE_GROUP`).
FORMAT = "tuned-configuration"


def _format() -> Any:
    from ballbeam_gym.lab import registry

    loaders = registry.file_loaders()
    if FORMAT not in loaders:
        raise ValueError(f"no file format {FORMAT!r} is registered; is the package installed?")
    return loaders[FORMAT]


def _check_export(path: Path, name: str) -> str | None:
    """Why ``--export`` may not write ``path`` (None when it may)."""
    if path.suffix != ".json":
        return f"--export {path} must be a .json file"
    if path.exists():
        if not path.is_file():
            return f"--export {path} exists and is not a file"
        controller = _format().written_here(path)
        if controller is None:
            return f"--export {path} exists and is not a tuned configuration this project wrote"
        if controller != name:
            return f"--export {path} is a configuration of {controller!r}, not {name!r}"
        if not os.access(path, os.W_OK):
            return f"--export {path} is not writable"
    return _writable_folder(path)


@command
def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--policy",
        required=True,
        help="the controller to tune, with options fixed for every trial: dsc, tsfadsc, smc, "
        "lqr, nmpc (e.g. tsfadsc:adaptation=projection)",
    )
    parser.add_argument(
        "--trials",
        type=count,
        required=True,
        help="trials to add in this run (0: only report and export)",
    )
    parser.add_argument(
        "--storage",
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
    parser.add_argument(
        "--force",
        action="store_true",
        help="export into the package's configurations even if the best trial does not beat the "
        "default design and the configuration it replaces",
    )
    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    fmt = _format()
    try:
        spec = parse_spec(args.policy)
        name = spec.target
        controller_space(name)
        fixed = check_options(name, spec.options)
    except (PolicySpecError, ValueError) as err:
        parser.error(str(err))
    if args.batches > args.episodes:
        parser.error(f"--batches ({args.batches}) must not exceed --episodes ({args.episodes})")
    storage_file = _storage_path(args.storage)
    if storage_file is not None:
        why = _writable_folder(storage_file)
        if why is None and storage_file.exists() and not os.access(storage_file, os.W_OK):
            why = f"{storage_file} is not writable"
        if why:
            parser.error(f"--storage {args.storage}: {why}")
    export = Path(args.export) if args.export else None
    shipped = False
    if export is not None:
        why = _check_export(export, name)
        if why:
            parser.error(why)
        shipped = export.resolve().parent == Path(fmt.shipped_dir).resolve()
    study_name = args.study or name
    executor = executor_from_args(args, parser)
    parallel = args.parallel or getattr(executor, "workers", 1)
    start = time.perf_counter()
    bar = progress_bar(args.trials, f"tuning {name}", unit="trial")

    def report(trial) -> None:
        value = f"{trial.value:.4f}" if trial.state.name == "COMPLETE" else trial.state.name.lower()
        bar.update(1)
        bar.set_postfix_str(f"trial {trial.number}: {value}")
        if not sys.stderr.isatty():
            print(f"  trial {trial.number}: {value} {trial.params}", file=sys.stderr)

    try:
        with bar:
            study = tune(
                name, trials=args.trials, storage=args.storage, study_name=study_name,
                seed=args.seed, budget=args.budget, episodes=args.episodes, batches=args.batches,
                seconds=args.seconds, executor=executor, parallel=parallel, progress=report,
                command=command_line(argv, "ballbeam-tune"), options=fixed,
            )  # fmt: skip
    except ValueError as err:  # a study of another identity: refused before any trial
        parser.error(str(err))
    import optuna

    states = optuna.trial.TrialState
    complete = [t for t in study.trials if t.state == states.COMPLETE]
    pruned = [t for t in study.trials if t.state == states.PRUNED]
    failed = [t for t in study.trials if t.state == states.FAIL]
    spent = sum(t.user_attrs.get("episode_seconds", 0.0) for t in study.trials)
    print(
        f"study {study_name!r}: {len(study.trials)} trials ({len(complete)} complete, "
        f"{len(pruned)} pruned, {len(failed)} failed), "
        f"{spent:.0f} simulated episode-seconds, {time.perf_counter() - start:.0f} s in this run"
    )
    if not complete:
        print("no complete trial yet" + ("; nothing exported" if export else ""))
        return 1 if export else 0
    best = study.best_trial
    converged = convergence(study)
    print(f"best: trial {best.number}, mean J = {1e3 * best.value:.3f} mm, {best.params}")
    print(
        f"convergence: the best is complete trial {converged['best_position']} of "
        f"{converged['complete']}: "
        + (
            "converged (not in the last quarter)"
            if converged["converged"]
            else f"not converged (it improved by {1e3 * (converged['improvement_last_quarter'] or 0):.3f} "
            "mm in the last quarter)"
        )
    )
    if export is None:
        return 0
    from ballbeam_gym.space import build_kwargs

    cls, space = controller_space(name)
    params = {
        k: list(v) if isinstance(v, tuple) else v
        for k, v in {**fixed, **build_kwargs(cls, space, best.params)}.items()
    }
    checks = {}
    if shipped:
        # The same check for the new configuration, the default design and the one it replaces.
        checks["new"] = best.value
        checks["default"] = objective(
            run_design(name, fixed, args.episodes, args.seconds, executor), args.seconds
        )
        if export.exists():
            old_params = fmt.params(export)
            checks["replaced"] = objective(
                run_design(name, old_params, args.episodes, args.seconds, executor), args.seconds
            )
        worse = {k: v for k, v in checks.items() if k != "new" and v < best.value}
        print(", ".join(f"J {k} {v:.4f}" for k, v in checks.items()))
        if worse and not args.force:
            print(
                f"refused: the best trial (J = {best.value:.4f}) does not beat "
                + " and ".join(f"the {k} design (J = {v:.4f})" for k, v in worse.items())
                + f" on the study's {args.episodes} episodes; {export} is unchanged "
                "(--force exports it anyway)",
                file=sys.stderr,
            )
            return 1
    provenance = {
        "study": study_name,
        "storage": args.storage,
        "trials": len(study.trials),
        "complete_trials": len(complete),
        "pruned_trials": len(pruned),
        "failed_trials": len(failed),
        "best_trial": best.number,
        "score": best.value,
        "budget_episode_seconds": spent,
        "episodes_per_trial": args.episodes,
        "episode_seconds": args.seconds,
        "tuning_seed": TUNING_SEED,
        "sampler_seed": args.seed,
        "objective": "ballbeam_gym.lab.tuning.objective (mean cost J, m)",
        "convergence": converged,
        "export_checks": checks,
        "commands": study.user_attrs.get("commands", []),
        "exported_by": command_line(argv, "ballbeam-tune"),
    }
    path = fmt.write(export, name, params, provenance)
    print(f"wrote {path}")
    return 0
