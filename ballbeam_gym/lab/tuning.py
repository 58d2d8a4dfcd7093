"""Equal-budget tuning of the classical controllers on Optuna: fair baselines for the scorecard.

A study tunes one controller's search space (its ``search_space``, :mod:`ballbeam_gym.controllers.space`) on
the **tuning distribution**: episodes drawn from the box the shipped agents trained on
(:data:`~ballbeam_gym.lab.suites.TRAINING_BOX`; x(0), ball, setpoint, and a force pulse of up to
0.04 N in half the episodes), 20 s each, generator seed :data:`TUNING_SEED`. Every holdout
episode lies outside that box (:mod:`ballbeam_gym.lab.suites`), so the two are disjoint.

**Objective** (lower is better; success first, then accuracy, smoothness and the stops), over a
trial's episodes:

``J = 100 (1 - success rate) + 10 mean(IAE / m s) + 10 mean(time on stops / s)
+ 0.01 mean(voltage total variation / (V/s))``

so that one failed episode in 40 (2.5) outweighs any IAE difference the designs show (0.2-0.5 m s,
2-5), 0.1 s on a stop costs 1 and 40 V/s of chatter 0.4.

**Search**: Optuna's TPE sampler, seeded (with ``seed + the trials already in the study``, so a
resumed study does not replay its first proposals); a trial's 40 episodes run in 4 batches of 10, each batch
reported as an intermediate value of the running objective, and Optuna's median pruner stops a
trial whose running objective is worse than the median of earlier trials at the same batch (after
5 complete trials). Trials run ``parallel`` at a time: the batches of every running trial go to the
executor together (process pool or Ray), pruning happens in between. **Budget**: every simulated
episode-second of every trial, pruned or not, is counted in the trial's user attribute
``episode_seconds``; a study stops asking for trials once the sum reaches ``budget``
(:data:`BUDGET_EPISODE_SECONDS` for the shipped configurations, the same for every controller).

**Storage**: any Optuna storage: a database URL (``sqlite:///runs/tune.db`` here; PostgreSQL or
MySQL for several machines) or ``journal:<path>`` for a journal file. A study with the same name
in the same storage resumes; several tuner processes, on one machine or many, can share it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .executors import Executor, SerialExecutor
from .runner import run_episodes
from .suites import TRAINING_BOX, Episode

__all__ = [
    "BATCHES",
    "BUDGET_EPISODE_SECONDS",
    "EPISODES_PER_TRIAL",
    "TUNING_SEED",
    "controller_space",
    "make_storage",
    "objective",
    "tune",
    "tuning_episodes",
]

#: Seed of the tuning distribution's draw (the holdout suite's is 20261013, the tracking's 20261014).
TUNING_SEED = 20261015
#: Episodes per trial and the batches they are reported in (for pruning).
EPISODES_PER_TRIAL = 40
BATCHES = 4
#: The budget of every shipped tuned configuration: 40 000 simulated episode-seconds (2000 episodes
#: of 20 s), the env-seconds of the shipped PPO's training (2 M steps of 20 ms); SAC and TD3
#: trained on 6000 env-seconds (300 k steps of 20 ms).
BUDGET_EPISODE_SECONDS = 40_000.0
#: Objective weights: failure rate, mean IAE (m s), mean time on stops (s), mean voltage TV (V/s).
WEIGHTS = (100.0, 10.0, 10.0, 0.01)


def tuning_episodes(
    n: int = EPISODES_PER_TRIAL, seed: int = TUNING_SEED, seconds: float = 20.0
) -> list[Episode]:
    """The tuning distribution's first ``n`` episodes (every trial gets the same ones).

    Args:
        n: episodes.
        seed: the draw's seed.
        seconds: each episode's length (s).

    Returns:
        The episodes, inside :data:`~ballbeam_gym.lab.suites.TRAINING_BOX`.
    """
    rng = np.random.default_rng(seed)
    box = TRAINING_BOX
    episodes = []
    for i in range(n):
        x = [float(rng.uniform(*box[k])) for k in ("x1", "x2", "x3", "x4")]
        mass, radius = (
            float(rng.uniform(*box["ball_mass"])),
            float(rng.uniform(*box["ball_radius"])),
        )
        target = float(rng.uniform(*box["target"]))
        pulse, start, duration, magnitude, sign = rng.random(5)
        disturbance = None
        if pulse < 0.5:
            disturbance = {
                "kind": "pulse",
                "start": round(2.0 + 14.0 * float(start), 3),
                "duration": round(0.05 + 0.15 * float(duration), 3),
                "magnitude": round(
                    box["pulse_magnitude"][1] * float(magnitude) * (1.0 if sign < 0.5 else -1.0), 6
                ),
            }
        episodes.append(
            Episode(
                index=i,
                x0=tuple(round(v, 6) for v in x),  # type: ignore[arg-type]
                ball={"mass": round(mass, 6), "radius": round(radius, 7)},
                target=round(target, 6),
                disturbance=disturbance,
                seed=3000 + i,
                seconds=seconds,
                tags=("tuning",),
            )
        )
    return episodes


def objective(metrics: Sequence[Mapping[str, Any]]) -> float:
    """The tuning objective J of a set of episodes (see the module docstring)."""
    failure = 1.0 - float(np.mean([bool(m["success"]) for m in metrics]))
    iae = float(np.mean([m["iae"] for m in metrics]))
    stops = float(np.mean([m["time_on_stop_s"] for m in metrics]))
    tv = float(np.mean([m["voltage_tv_per_s"] or 0.0 for m in metrics]))
    w = WEIGHTS
    return w[0] * failure + w[1] * iae + w[2] * stops + w[3] * tv


def controller_space(name: str) -> tuple[type, tuple[Any, ...]]:
    """A classical controller's class and search space by its name.

    Raises:
        ValueError: for a name that is not a tunable controller.
    """
    from ballbeam_gym.controllers import CONTROLLERS

    cls = CONTROLLERS.get(name)
    space = getattr(cls, "search_space", None)
    if cls is None or not space:
        tunable = sorted(n for n, c in CONTROLLERS.items() if getattr(c, "search_space", None))
        raise ValueError(f"{name!r} is not a tunable controller; valid are {tunable}")
    return cls, space


def _evaluate(task: tuple[str, dict[str, Any], int, int, float]) -> list[dict[str, Any]]:
    """One batch of one trial: plain arguments in, the episodes' metrics out."""
    from ballbeam_gym.controllers.space import build_kwargs

    name, values, first, count, seconds = task
    cls, space = controller_space(name)
    controller = cls(**build_kwargs(cls, space, values))
    episodes = tuning_episodes(first + count, seconds=seconds)[first:]
    return [r.metrics for r in run_episodes(controller, episodes)]


def make_storage(url: str) -> Any:
    """An Optuna storage: ``journal:<path>`` for a journal file, anything else a database URL."""
    import optuna

    if url.startswith("journal:"):
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        return JournalStorage(JournalFileBackend(url[len("journal:") :]))
    return optuna.storages.RDBStorage(url)


def _spent(study: Any) -> float:
    return float(sum(t.user_attrs.get("episode_seconds", 0.0) for t in study.trials))


def tune(
    controller: str,
    *,
    trials: int,
    storage: str,
    study_name: str,
    seed: int = 0,
    budget: float | None = None,
    episodes: int = EPISODES_PER_TRIAL,
    batches: int = BATCHES,
    seconds: float = 20.0,
    executor: Executor | None = None,
    parallel: int = 1,
    progress: Callable[[Any], None] | None = None,
    command: str = "",
) -> Any:
    """Run (or resume) a study of one controller.

    Args:
        controller: ``"dsc"``, ``"tsfadsc"``, ``"smc"``, ``"lqr"``, ``"nmpc"``.
        trials: trials to add to the study in this call.
        storage: an Optuna storage URL (see :func:`make_storage`).
        study_name: the study's name; an existing one resumes.
        seed: the TPE sampler's seed.
        budget: stop asking once the study's simulated episode-seconds reach it (None: no limit).
        episodes: episodes per trial.
        batches: batches per trial (pruning points).
        seconds: episode length (s).
        executor: where the batches run (default: this process).
        parallel: trials evaluated at a time.
        progress: called with each finished trial.
        command: the command line, recorded in the study's user attribute ``commands`` (one entry
            per run that adds trials).

    Returns:
        The Optuna study.
    """
    import optuna

    _cls, space = controller_space(controller)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        study_name=study_name,
        storage=make_storage(storage),
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=seed),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0),
        load_if_exists=True,
    )
    # A resumed study must not replay the random start-up proposals of its first run: the sampler's
    # seed moves on with the trials already in the study (a fresh study with a seed repeats itself).
    study.sampler = optuna.samplers.TPESampler(seed=seed + len(study.trials))
    study.set_user_attr("controller", controller)
    study.set_user_attr("episodes_per_trial", episodes)
    study.set_user_attr("episode_seconds", seconds)
    study.set_user_attr("tuning_seed", TUNING_SEED)
    if command and trials > 0:
        study.set_user_attr("commands", [*study.user_attrs.get("commands", []), command])
    executor = executor or SerialExecutor()
    edges = np.linspace(0, episodes, batches + 1).round().astype(int)
    distributions = {
        d.name: (
            optuna.distributions.IntDistribution(int(d.low), int(d.high), log=d.log)
            if d.integer
            else optuna.distributions.FloatDistribution(d.low, d.high, log=d.log)
        )
        for d in space
    }
    asked = 0
    while asked < trials and (budget is None or _spent(study) < budget):
        group = [study.ask(distributions) for _ in range(min(parallel, trials - asked))]
        asked += len(group)
        seen: dict[int, list[dict[str, Any]]] = {t.number: [] for t in group}
        alive = list(group)
        for step, (a, b) in enumerate(itertools.pairwise(edges)):
            tasks = [(controller, dict(t.params), int(a), int(b - a), seconds) for t in alive]
            for t, metrics in zip(alive, executor.map(_evaluate, tasks), strict=True):
                seen[t.number] += metrics
                t.set_user_attr("episode_seconds", len(seen[t.number]) * seconds)
                t.report(objective(seen[t.number]), step)
            survivors = []
            for t in alive:
                if step < batches - 1 and t.should_prune():
                    study.tell(t, state=optuna.trial.TrialState.PRUNED)
                else:
                    survivors.append(t)
            alive = survivors
        for t in alive:
            value = objective(seen[t.number])
            study.tell(t, value if math.isfinite(value) else float("inf"))
        if progress is not None:
            for t in group:
                progress(study.trials[t.number])
    return study
