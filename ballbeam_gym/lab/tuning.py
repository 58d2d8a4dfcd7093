"""Equal-budget tuning of the classical controllers on Optuna: fair baselines for the scorecard.

A study tunes one controller's search space (its ``search_space``, :mod:`ballbeam_gym.space`) on
the **one training and tuning distribution** (:mod:`ballbeam_gym.lab.distribution`): the episodes
the agents train on, drawn by that very env (the rig model in every episode, noise in half, 0-3
samples of delay, the motor off Table I, the power-consistent plant in a fifth, force pulses,
constant and time-varying setpoints), 20 s each, generator seed :data:`TUNING_SEED`, on
``BallBeam-v1``'s observation. The benchmark's ``validation``, ``test`` and ``stress`` suites move
their episodes outside that distribution (:mod:`ballbeam_gym.lab.suites`).

**Objective** (lower is better): the mean over a trial's episodes of protocol v2's cost J
(:func:`ballbeam_gym.lab.cost.episode_cost`, metres: the mean tracking error, the voltage's total
variation, the time on the stops and a lost ball charged as the beam's length for the rest of the
episode), the same cost every policy is scored by.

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
Tuner processes that start together on a new storage create its tables one at a time (a file lock
beside a SQLite or journal file; retries for a database server).

**A study knows what it is.** Its identity (:func:`study_identity`: the controller, the options
fixed for every trial, the search space, the budget, the episodes and their seed) is stored as
the study's user attribute ``identity`` when the study is created; a run that would resume it
with anything else is refused before any trial, naming the difference. Options that a search
space sets (``smc:pole=4`` while ``pole`` is tuned) are refused too; the others are passed to
every trial's controller. Each trial records the host and process that runs it; a trial left
``RUNNING`` by a process of this host that died (``SIGKILL``, a crash) is marked ``FAIL`` when
the study is next opened (its episode-seconds still count in the budget: they were spent).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import socket
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .executors import Executor, SerialExecutor
from .runner import run_episodes
from .suites import Episode

__all__ = [
    "BATCHES",
    "BUDGET_EPISODE_SECONDS",
    "EPISODES_PER_TRIAL",
    "OBJECTIVE",
    "TUNING_SEED",
    "controller_space",
    "convergence",
    "make_storage",
    "objective",
    "open_study",
    "run_design",
    "study_identity",
    "tunable_names",
    "tune",
    "tuning_episodes",
]

#: Seed of the tuning distribution's draw (the holdout suite's is 20261013, the tracking's 20261014).
TUNING_SEED = 20261217
#: Episodes per trial and the batches they are reported in (for pruning).
EPISODES_PER_TRIAL = 40
BATCHES = 4
#: The budget of every shipped tuned configuration: 40 000 simulated episode-seconds (2000 episodes
#: of 20 s), the env-seconds of the shipped PPO's training (2 M steps of 20 ms); SAC and TD3
#: trained on 6000 env-seconds (300 k steps of 20 ms).
BUDGET_EPISODE_SECONDS = 40_000.0
#: The objective's version: protocol v2's cost J (its weights are :mod:`ballbeam_gym.lab.cost`'s).
OBJECTIVE = "cost J v2"


def tuning_episodes(
    n: int = EPISODES_PER_TRIAL, seed: int = TUNING_SEED, seconds: float = 20.0
) -> list[Episode]:
    """The tuning episodes: the first ``n`` draws of the distribution (every trial gets the same).

    Args:
        n: episodes.
        seed: the draw's seed.
        seconds: each episode's length (s).

    Returns:
        The episodes (:func:`ballbeam_gym.lab.distribution.draw_episodes`).
    """
    from .distribution import draw_episodes

    return draw_episodes(n, seed=seed, seconds=seconds, tags=("tuning",))


def objective(metrics: Sequence[Mapping[str, Any]], seconds: float = 20.0) -> float:
    """The tuning objective: the mean cost J of the episodes (m; see the module docstring)."""
    from .cost import episode_cost

    return float(np.mean([episode_cost(m, seconds) for m in metrics]))


def _cost_weights() -> dict[str, float]:
    from . import cost

    return {"W_TV": cost.W_TV, "W_STOP": cost.W_STOP, "FAIL": cost.FAIL}


def convergence(study: Any) -> dict[str, Any]:
    """Whether a study's best value stopped improving: the best trial's place among the complete ones.

    A study counts as converged when its best complete trial is not in the last quarter of its
    complete trials (the issue's rule); otherwise the numbers say how far it was.

    Returns:
        ``{"complete", "best_position", "converged", "improvement_last_quarter"}``: how many
        complete trials, the best one's 1-based place among them, the verdict, and by how much
        the best value fell in the last quarter (0 when converged).
    """
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        return {
            "complete": 0,
            "best_position": None,
            "converged": False,
            "improvement_last_quarter": None,
        }
    values = [float(t.value) for t in done]
    best_position = int(np.argmin(values)) + 1
    quarter = max(1, len(done) // 4)
    before = min(values[: len(done) - quarter]) if len(done) > quarter else math.inf
    return {
        "complete": len(done),
        "best_position": best_position,
        "converged": best_position <= len(done) - quarter,
        "improvement_last_quarter": max(0.0, before - min(values))
        if math.isfinite(before)
        else None,
    }


def controller_space(name: str) -> tuple[type, tuple[Any, ...]]:
    """A classical controller's class and search space by its name.

    Raises:
        ValueError: for a name that is not a tunable controller.
    """
    from . import registry

    cls = registry.load(name) if name in registry.policies() else None
    space = getattr(cls, "search_space", None)
    if not (isinstance(cls, type) and space):
        raise ValueError(f"{name!r} is not a tunable controller; valid are {tunable_names()}")
    return cls, space


def tunable_names() -> list[str]:
    """The registered policies with a search space: classes that declare ``search_space``."""
    from . import registry

    names = []
    for name in registry.names():
        try:
            obj = registry.load(name)
        except ImportError:
            continue
        if isinstance(obj, type) and getattr(obj, "search_space", None):
            names.append(name)
    return names


def _evaluate(
    task: tuple[str, dict[str, Any], dict[str, Any], int, int, float],
) -> list[dict[str, Any]]:
    """One batch of one trial: plain arguments in, the episodes' metrics out."""
    from ballbeam_gym.space import build_kwargs

    name, fixed, values, first, count, seconds = task
    cls, space = controller_space(name)
    controller = cls(**fixed, **build_kwargs(cls, space, values))
    episodes = tuning_episodes(first + count, seconds=seconds)[first:]
    return [r.metrics for r in run_episodes(controller, episodes, env_kwargs={"observation": "v1"})]


@contextlib.contextmanager
def _creation_lock(url: str) -> Iterator[None]:
    """An exclusive lock beside a SQLite or journal file while its tables are created."""
    path = None
    if url.startswith("sqlite:///"):
        path = Path(url[len("sqlite:///") :])
    elif url.startswith("journal:"):
        path = Path(url[len("journal:") :])
    if path is None:
        yield
        return
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: retries only
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(f"{path}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def make_storage(url: str) -> Any:
    """An Optuna storage: ``journal:<path>`` for a journal file, anything else a database URL.

    Safe when several processes create the same new storage at once (see the module docstring).
    """
    import optuna

    if url.startswith("journal:"):
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        with _creation_lock(url):
            return JournalStorage(JournalFileBackend(url[len("journal:") :]))
    for attempt in range(5):
        try:
            with _creation_lock(url):
                return optuna.storages.RDBStorage(url)
        except Exception:  # two servers' clients creating the tables at once: the loser retries
            if attempt == 4:
                raise
            time.sleep(0.5 * (attempt + 1))
    raise AssertionError("unreachable")  # pragma: no cover


def study_identity(
    controller: str,
    fixed: Mapping[str, Any],
    budget: float | None,
    episodes: int,
    batches: int,
    seconds: float,
) -> dict[str, Any]:
    """What a study is, stored on creation and checked on every resume (plain JSON values)."""
    _cls, space = controller_space(controller)
    return json.loads(
        json.dumps(
            {
                "controller": controller,
                "fixed_options": dict(sorted(fixed.items())),
                "space": [
                    {
                        "name": d.name,
                        "low": d.low,
                        "high": d.high,
                        "log": d.log,
                        "integer": d.integer,
                        "argument": d.argument,
                        "index": d.index,
                    }
                    for d in space
                ],
                "budget_episode_seconds": budget,
                "episodes_per_trial": episodes,
                "batches": batches,
                "episode_seconds": seconds,
                "tuning_seed": TUNING_SEED,
                "objective": OBJECTIVE,
                "cost_weights": _cost_weights(),
            },
            default=list,
        )
    )


def check_options(controller: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The options fixed for every trial: refused where the search space sets them.

    Raises:
        ValueError: for an option the search space tunes, or one the controller does not take.
    """
    cls, space = controller_space(controller)
    tuned = sorted({d.argument for d in space} & set(options))
    if tuned:
        raise ValueError(
            f"{controller}:{','.join(tuned)} would be overridden by the search space, which tunes "
            f"{sorted({d.argument for d in space})}; fix only other options"
        )
    try:
        cls(**options)
    except TypeError as err:
        raise ValueError(f"bad option for {controller}: {err}") from None
    return dict(options)


def _differences(stored: Mapping[str, Any], wanted: Mapping[str, Any]) -> list[str]:
    keys = sorted(set(stored) | set(wanted))
    return [
        f"{k}: study has {stored.get(k)!r}, this run {wanted.get(k)!r}"
        for k in keys
        if stored.get(k) != wanted.get(k)
    ]


def _fail_dead_trials(study: Any) -> int:
    """Mark ``FAIL`` the trials left RUNNING by processes of this host that are gone."""
    import optuna

    host, failed = socket.gethostname(), 0
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        pid = t.user_attrs.get("pid")
        if t.user_attrs.get("host") != host or not isinstance(pid, int):
            continue
        try:
            os.kill(pid, 0)
            continue
        except ProcessLookupError:
            pass
        except PermissionError:
            continue
        study._storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)
        failed += 1
    return failed


def open_study(storage: str, study_name: str, identity: Mapping[str, Any], seed: int = 0) -> Any:
    """Create a study with its identity, or resume one that has the same identity.

    Raises:
        ValueError: when the study exists with another identity (naming every difference), or
            exists without one (made by something else).
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    store = make_storage(storage)
    names = {s.study_name for s in optuna.study.get_all_study_summaries(store)}
    if study_name in names:
        study = optuna.load_study(study_name=study_name, storage=store)
        stored = study.user_attrs.get("identity")
        if stored is None:
            raise ValueError(
                f"study {study_name!r} in {storage} was not made by this tuner (it has no identity); "
                "give another --study"
            )
        differences = _differences(stored, identity)
        if differences:
            raise ValueError(
                f"study {study_name!r} in {storage} is another study; resuming it with this run "
                f"would mix them: {'; '.join(differences)}. Give another --study, or the same "
                "settings"
            )
        _fail_dead_trials(study)
    else:
        study = optuna.create_study(
            study_name=study_name, storage=store, direction="minimize", load_if_exists=True
        )
        if "identity" not in study.user_attrs:
            study.set_user_attr("identity", dict(identity))
        elif _differences(study.user_attrs["identity"], identity):  # created at the same time
            raise ValueError(
                f"study {study_name!r} was just created by another run with other settings"
            )
    study.sampler = optuna.samplers.TPESampler(seed=seed + len(study.trials))
    study.pruner = optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0)
    return study


def run_design(
    controller: str,
    kwargs: Mapping[str, Any],
    episodes: int = EPISODES_PER_TRIAL,
    seconds: float = 20.0,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """The metrics of one design (constructor arguments) on the first ``episodes`` tuning episodes.

    What a study's trial measures, for a design given whole: the default design (``{}``) or a
    configuration an export would replace.
    """
    executor = executor or SerialExecutor()
    edges = np.linspace(0, episodes, max(1, getattr(executor, "workers", 1)) + 1).round()
    tasks = [
        (controller, dict(kwargs), {}, int(a), int(b - a), seconds)
        for a, b in itertools.pairwise(edges.astype(int))
        if b > a
    ]
    return [m for batch in executor.map(_evaluate, tasks) for m in batch]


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
    options: Mapping[str, Any] | None = None,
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
        options: constructor arguments fixed for every trial (not ones the space tunes).

    Returns:
        The Optuna study.

    Raises:
        ValueError: for options the space tunes, or a study that exists with another identity
            (see the module docstring), before any trial.
    """
    import optuna

    _cls, space = controller_space(controller)
    fixed = check_options(controller, options or {})
    identity = study_identity(controller, fixed, budget, episodes, batches, seconds)
    # A resumed study must not replay the random start-up proposals of its first run: the sampler's
    # seed moves on with the trials already in the study (a fresh study with a seed repeats itself).
    study = open_study(storage, study_name, identity, seed=seed)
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
        for trial in group:
            trial.set_user_attr("host", socket.gethostname())
            trial.set_user_attr("pid", os.getpid())
        asked += len(group)
        seen: dict[int, list[dict[str, Any]]] = {t.number: [] for t in group}
        alive = list(group)
        try:
            for step, (a, b) in enumerate(itertools.pairwise(edges)):
                tasks = [
                    (controller, fixed, dict(t.params), int(a), int(b - a), seconds) for t in alive
                ]
                for t, metrics in zip(alive, executor.map(_evaluate, tasks), strict=True):
                    seen[t.number] += metrics
                    t.set_user_attr("episode_seconds", len(seen[t.number]) * seconds)
                    t.report(objective(seen[t.number], seconds), step)
                survivors = []
                for t in alive:
                    if step < batches - 1 and t.should_prune():
                        study.tell(t, state=optuna.trial.TrialState.PRUNED)
                    else:
                        survivors.append(t)
                alive = survivors
        except BaseException:  # interrupted or failed: the unfinished trials are not left RUNNING
            for t in alive:
                with contextlib.suppress(Exception):
                    study.tell(t, state=optuna.trial.TrialState.FAIL)
            raise
        for t in alive:
            value = objective(seen[t.number], seconds)
            study.tell(t, value if math.isfinite(value) else float("inf"))
        if progress is not None:
            for t in group:
                progress(study.trials[t.number])
    return study
