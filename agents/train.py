"""Train an agent family (one config, one or more seeds) and export each seed as a NumPy policy.

    python -m ballbeam_gym.agents.train --config sac-rig --seeds 0-4 --out runs/sac-rig
    python -m ballbeam_gym.agents.train --config sac --seeds 0 --timesteps 20000 --out runs/quick
    python -m ballbeam_gym.agents.train --config sac-rig --seeds 0-4 --executor ray --address auto

A config is one of this project's YAML files ``agents/configs/<name>.yml`` (or a path):

| Key | What |
|-----|------|
| ``algo`` | ``ppo``, ``sac``, ``td3``, ``tqc`` (sb3_contrib), or ``dagger`` (:mod:`~ballbeam_gym.agents.dagger`) |
| ``n_timesteps``, ``n_envs``, ``eval_freq`` | decisions in all, envs in parallel, decisions between evaluations |
| ``quality`` | the bar ``--ship`` applies (:mod:`ballbeam_gym.agents.quality`: ``plain`` or ``rig``) |
| ``agent`` | the :class:`~ballbeam_gym.agents.policy.AgentSpec`: observation, history, action map, residual |
| ``objective`` | :class:`~ballbeam_gym.agents.envs.DecisionVecEnv`'s ``rate_l1``, ``rate_l2``, ``output_l2`` |
| ``rig`` | :class:`~ballbeam_gym.wrappers.RigVectorWrapper`'s arguments (``noise``, ``delay_steps``); null: the plant |
| ``env_kwargs`` | the 1 ms :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`'s (``frame_skip`` is 1) |
| ``policy_kwargs``, ``algo_kwargs`` | the algorithm's (``use_sde`` for gSDE, ``gradient_steps``, ...) |
| ``action_noise`` | ``null``, ``{type: normal, std}`` or ``{type: ornstein-uhlenbeck, std, theta}`` |
| ``zero_init_output`` | start the actor's last layer at zero: a residual starts as its base policy |
| ``dagger`` | with ``algo: dagger``: :class:`~ballbeam_gym.agents.dagger.DaggerSettings` |
| ``init`` | with ``algo: ppo``: the actor starts as a shipped member (:mod:`~ballbeam_gym.agents.finetune`) |

Training runs :class:`~ballbeam_gym.agents.envs.DecisionVecEnv` over ``SB3VecEnv.make(n_envs,
rig=..., frame_skip=1, **env_kwargs)``: the agent decides every 20 ms and its output is held over
the 1 ms plant (under the rig model when the config has one). A :class:`ValidationCallback`
exports the actor every ``eval_freq`` decisions, runs it on 30 episodes of the ``validation``
suite (three of each category) and keeps the model of the lowest mean cost J: model selection on
the validation split only, never on the test or stress suites.

A ``dagger`` config has no RL env: its student is fitted to the privileged NMPC's voltages on the
episodes it collects (:mod:`ballbeam_gym.agents.dagger`), scored on the same validation episodes
after every iteration, and leaves no SB3 model (``final_model.zip``, ``best_model.zip``).

**Outputs.** ``--out`` (default: a new folder ``runs/<config>-<date>-<time>``; a folder that
holds an earlier run is refused unless ``--overwrite``, which deletes that run's files first, see
:mod:`ballbeam_gym.lab.outputs`) gets one folder per seed, ``<seed>/``: the SB3 models
(``final_model.zip``, ``best_model.zip``), the validation log (``validation.json``) and the export
``policy.npz`` / ``policy.json`` of the best model of this very run, with its provenance (command,
config, seed, decisions, env-seconds of training and evaluation, wall and CPU time). The seeds run
as tasks on an executor (the local process pool by default, Ray across machines), each seed's
outputs the same as the seed trained alone.

**Shipping.** ``--ship FAMILY`` installs each seed's export as ``agents/shipped/FAMILY/<seed>``.
Every seed must hold its config's quality bar and be at least as good as the seed it replaces on
the same check (:meth:`~ballbeam_gym.agents.quality.Quality.at_least`), and must have been
evaluated at least once during training; otherwise nothing is shipped (``--force`` ships a
seed that fails the bar or the comparison, never one that was not evaluated). The shipped folder
is checked for writability before training starts. ``--ship FAMILY --from RUN ...`` ships the
seeds of finished runs without training (a family trained one seed per run, or shipped after a
look at its validation): the same checks, the config read from the exports.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ballbeam_gym.integrator import MAX_EPISODE_SECONDS
from ballbeam_gym.validation import real

from .families import SHIPPED_DIR
from .policy import AgentInterface, AgentPolicy, AgentSpec

__all__ = [
    "ALGORITHMS",
    "CONFIG_DIR",
    "MAX_SEEDS",
    "VALIDATION_PER_CATEGORY",
    "ValidationCallback",
    "load_config",
    "main",
    "make_envs",
    "parse_seeds",
    "provenance",
    "run_exports",
    "ship",
    "train",
    "train_seed",
]

CONFIG_DIR = Path(__file__).parent / "configs"
#: The algorithms a config may name.
ALGORITHMS = ("ppo", "sac", "td3", "tqc", "dagger")
#: The most seeds one run trains.
MAX_SEEDS = 100
_KEYS = (
    "algo", "n_timesteps", "n_envs", "eval_freq", "quality", "agent", "objective", "rig",
    "env_kwargs", "policy_kwargs", "algo_kwargs", "action_noise", "zero_init_output",
    "distribution", "validation_per_category", "dagger", "init",
)  # fmt: skip
#: The distributions a config may name (``distribution``): the lab's one training distribution.
DISTRIBUTIONS = ("common",)
#: Validation episodes per category that select the best model (3 of each of the 10: 30).
VALIDATION_PER_CATEGORY = 3
_REQUIRED = ("algo", "n_timesteps", "n_envs", "agent", "quality")
#: What a seed's folder holds.
SEED_OUTPUTS = ("final_model.zip", "best_model.zip", "validation.json", "policy.npz", "policy.json")
#: Provenance fields that hold wall-clock values (the only ones two runs of a seed may differ in).
TIMING_FIELDS = (
    "train_seconds", "train_cpu_seconds", "load_average_1min", "cpu_count", "teacher_cpu_seconds",
)  # fmt: skip


def _algorithm(name: str) -> Any:
    if name == "tqc":
        from sb3_contrib import TQC

        return TQC
    import stable_baselines3

    return getattr(stable_baselines3, name.upper())


def config_names() -> list[str]:
    """The shipped configs' names."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yml"))


def load_config(config: str | Path) -> dict[str, Any]:
    """A config by name (``agents/configs/<name>.yml``) or path, checked.

    Raises:
        ValueError: for a missing or unreadable file, unknown or missing keys, an unknown
            algorithm or bar, or a bad agent spec (naming the file).
    """
    from .quality import BARS

    path = Path(config)
    if not path.suffix:
        path = CONFIG_DIR / f"{config}.yml"
    if not path.is_file():
        raise ValueError(f"no config {config!r} ({path}); the shipped configs are {config_names()}")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ValueError(f"{path} is not readable YAML ({type(err).__name__}: {err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping of {list(_KEYS)}")
    unknown = set(data) - set(_KEYS)
    missing = set(_REQUIRED) - set(data)
    if unknown or missing:
        raise ValueError(
            f"{path}: unknown keys {sorted(unknown)}, missing keys {sorted(missing)}; valid keys "
            f"are {list(_KEYS)}"
        )
    if data["algo"] not in ALGORITHMS:
        raise ValueError(f"{path}: algo must be one of {list(ALGORITHMS)}, got {data['algo']!r}")
    if data["quality"] not in BARS:
        raise ValueError(f"{path}: quality must be one of {list(BARS)}, got {data['quality']!r}")
    for key in ("n_timesteps", "n_envs", "eval_freq"):
        value = data.get(key, 1)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{path}: {key} must be an integer >= 1, got {value!r}")
    if "frame_skip" in (data.get("env_kwargs") or {}):
        raise ValueError(f"{path}: the agents train on the 1 ms env; frame_skip is not a setting")
    if data.get("distribution") is not None and data["distribution"] not in DISTRIBUTIONS:
        raise ValueError(
            f"{path}: distribution must be one of {list(DISTRIBUTIONS)}, got {data['distribution']!r}"
        )
    _check_block(path, "agent", AgentSpec.from_dict, data["agent"])
    if data["algo"] == "dagger":
        from .dagger import DaggerSettings

        _check_block(path, "dagger", DaggerSettings.from_dict, data.get("dagger"))
    elif "dagger" in data:
        raise ValueError(f"{path}: a dagger block needs algo: dagger, not {data['algo']!r}")
    if "init" in data:
        from .finetune import ALGORITHMS as INIT_ALGORITHMS
        from .finetune import InitSettings

        if data["algo"] not in INIT_ALGORITHMS:
            raise ValueError(
                f"{path}: an init block needs algo in {list(INIT_ALGORITHMS)}, not {data['algo']!r}"
            )
        _check_block(path, "init", InitSettings.from_dict, data["init"])
    data["name"] = path.stem
    return data


def _check_block(path: Path, name: str, parse: Any, block: Any) -> None:
    """Parse a config's block ``name`` with ``parse``; its error, naming the file and the block."""
    try:
        parse(block)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: {name}: {err}") from None


def environment(config: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The 1 ms env's arguments and the rig's a config trains on.

    ``distribution: common``: the lab's one training and tuning distribution
    (:mod:`ballbeam_gym.lab.distribution`), with the config's ``env_kwargs`` on top (the reward's
    weights, say) and its ``rig`` if it has one; else the config's own ``env_kwargs`` and ``rig``.
    An agent that reads the reference (``reference_rates``) gets ``BallBeam-v1``'s observation,
    with the preview it reads.
    """
    env_kwargs = dict(config.get("env_kwargs") or {})
    rig = _rig(config)
    if config.get("distribution") == "common":
        from ballbeam_gym.lab.distribution import ENV_KWARGS, RIG

        env_kwargs = {**ENV_KWARGS, **env_kwargs}
        rig = dict(RIG) if "rig" not in config else rig
    spec = AgentSpec.from_dict(config["agent"])
    if spec.reference_rates:
        env_kwargs["observation"] = "v1"
        if spec.preview:
            env_kwargs.setdefault("preview_steps", spec.preview * spec.preview_stride)
    return env_kwargs, rig


def _rig(config: dict[str, Any]) -> dict[str, Any] | None:
    if config.get("rig") is None:
        return None
    rig = dict(config["rig"])
    if isinstance(rig.get("delay_steps"), list):
        rig["delay_steps"] = tuple(rig["delay_steps"])
    return rig


def make_envs(config: dict[str, Any], n_envs: int, seed: int) -> tuple[Any, AgentInterface]:
    """The training envs and the interface."""
    from stable_baselines3.common.vec_env import VecMonitor

    from ballbeam_gym.sb3 import SB3VecEnv

    from .envs import DecisionVecEnv

    spec = AgentSpec.from_dict(config["agent"])
    interface = AgentInterface(spec, dt=0.001)
    objective = dict(config.get("objective") or {})
    env_kwargs, rig = environment(config)
    train_env = DecisionVecEnv(
        SB3VecEnv.make(n_envs, rig=rig, frame_skip=1, **env_kwargs), interface, **objective
    )
    train_env.seed(seed)
    return VecMonitor(train_env), interface


def _zero_output(model: Any) -> None:
    """Zero the actor's last linear layer, so that its deterministic action starts at 0."""
    import torch
    from torch import nn

    actors = [model.policy.actor]
    if getattr(model.policy, "actor_target", None) is not None:
        actors.append(model.policy.actor_target)
    with torch.no_grad():
        for actor in actors:
            last = [m for m in actor.mu.modules() if isinstance(m, nn.Linear)][-1]
            last.weight.zero_()
            last.bias.zero_()


def _action_noise(config: dict[str, Any]) -> Any:
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    noise = config.get("action_noise")
    if noise is None:
        return None
    kind, std = noise.get("type"), float(noise.get("std", 0.1))
    if kind == "normal":
        return NormalActionNoise(np.zeros(1), np.full(1, std))
    if kind == "ornstein-uhlenbeck":
        return OrnsteinUhlenbeckActionNoise(
            np.zeros(1), np.full(1, std), theta=float(noise.get("theta", 0.15)), dt=1.0
        )
    raise ValueError(f"action_noise type must be normal or ornstein-uhlenbeck, got {kind!r}")


def validation_episodes(per_category: int = VALIDATION_PER_CATEGORY) -> list[Any]:
    """The model-selection episodes: the first ``per_category`` of each category of ``validation``.

    Only the validation split selects models (protocol v2); the test and stress suites never do.
    """
    from ballbeam_gym.lab.suites import get_suite

    chosen: dict[str, list[Any]] = {}
    for e in get_suite("validation").episodes:
        group = chosen.setdefault(e.tags[0], [])
        if len(group) < per_category:
            group.append(e)
    return [e for group in chosen.values() for e in group]


class ValidationCallback:
    """Every ``eval_freq`` decisions: the current actor in NumPy on the validation episodes, by J.

    The actor is exported as the :class:`~ballbeam_gym.agents.policy.AgentPolicy` it would ship
    as and run by the lab (:func:`ballbeam_gym.lab.runner.run_episodes`, ``BallBeam-v1``'s
    observation); each episode's cost J (:func:`ballbeam_gym.lab.cost.episode_cost`) is logged and
    the model with the lowest mean J is saved as ``best_model.zip``. The log, ``validation.json``
    (decisions, training env-seconds, mean J, every episode's J), makes the learning curve.

    Args:
        spec: the agent's spec (the export's).
        episodes: the validation episodes.
        env_kwargs: what the env observes.
        eval_freq: decisions between evaluations (counted over all envs).
        out: the run's folder.
    """

    def __init__(
        self,
        spec: AgentSpec,
        episodes: list[Any],
        env_kwargs: dict[str, Any],
        eval_freq: int,
        out: Path,
    ) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        outer = self

        class _Callback(BaseCallback):
            def _on_step(self) -> bool:
                if self.num_timesteps - outer.last >= outer.eval_freq:
                    outer.evaluate(self.model, self.num_timesteps)
                return True

        self.callback = _Callback()
        self.spec = spec
        self.episodes = episodes
        self.env_kwargs = {
            k: v for k, v in env_kwargs.items() if k in ("observation", "preview_steps")
        }
        self.eval_freq = eval_freq
        self.out = out
        self.last = 0
        self.log: list[dict[str, Any]] = []
        self.best = float("inf")

    def evaluate(self, model: Any, timesteps: int) -> float:
        """Export, run, log; save the model if it is the best so far. Returns its mean J (m)."""
        from .export import export

        self.last = timesteps
        before = self.best
        mean = self.evaluate_policy(export(model, self.spec), timesteps)
        if mean < before:
            model.save(self.out / "best_model")
        return mean

    def evaluate_policy(self, policy: AgentPolicy, timesteps: int) -> float:
        """Run ``policy`` on the episodes and log it (``timesteps``: decisions so far); its mean J."""
        from ballbeam_gym.lab.cost import episode_cost
        from ballbeam_gym.lab.runner import run_episodes

        results = run_episodes(policy, self.episodes, env_kwargs=self.env_kwargs)
        costs = [
            episode_cost(r.metrics, e.seconds)
            for r, e in zip(results, sorted(self.episodes, key=lambda e: e.index), strict=True)
        ]
        mean = float(np.mean(costs))
        self.log.append({
            "timesteps": int(timesteps), "training_env_s": round(timesteps * self.spec.agent_dt, 3),
            "mean_J": mean, "J": [round(c, 9) for c in costs],
            "success": int(sum(bool(r.metrics["success"]) for r in results)),
        })  # fmt: skip
        self.best = min(self.best, mean)
        (self.out / "validation.json").write_text(json.dumps(self.log, indent=1) + "\n")
        return mean

    @property
    def env_seconds(self) -> float:
        """The env-seconds the evaluations simulated."""
        return float(len(self.log) * sum(e.seconds for e in self.episodes))


def provenance(
    config: dict[str, Any],
    seed: int,
    decisions: int,
    agent_dt: float,
    n_envs: int,
    validation: ValidationCallback,
    episodes: list[Any],
    *,
    command: str,
    note: str,
    wall: float,
    cpu: float,
    load_before: float,
    torch_threads: int,
    inherited_env_s: float = 0.0,
    **extra: Any,
) -> dict[str, Any]:
    """A trained seed's export metadata: config, budget in env-seconds, validation, timing.

    ``inherited_env_s`` is the budget of what the run started from (an ``init`` actor's), added
    to ``budget_env_s``. ``extra`` (e.g. ``eval_freq``, a trainer's own records) goes before the
    wall-clock fields (:data:`TIMING_FIELDS`).
    """
    return {
        "command": command,
        **({"note": note} if note else {}),
        "config": {k: v for k, v in config.items() if k != "name"},
        "config_name": config.get("name"),
        "family": config.get("name"),
        "seed": seed,
        "timesteps": decisions,
        "decision_period_s": agent_dt,
        "n_envs": n_envs,
        "budget_env_s": round(decisions * agent_dt + validation.env_seconds + inherited_env_s, 3),
        "training_env_s": round(decisions * agent_dt, 3),
        "validation_env_s": round(validation.env_seconds, 3),
        "evaluations": len(validation.log),
        "best_validation_mean_J": validation.best,
        "validation_episodes": [e.index for e in episodes],
        **extra,
        "train_seconds": round(wall, 1),
        "train_cpu_seconds": round(cpu, 1),
        "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
        "cpu_count": os.cpu_count(),
        "torch_threads": int(torch_threads),
    }


def train_seed(
    config: dict[str, Any],
    seed: int,
    out: str | Path,
    *,
    timesteps: int | None = None,
    n_envs: int | None = None,
    eval_freq: int | None = None,
    progress_bar: bool = False,
    verbose: int = 0,
    torch_threads: int = 1,
    command: str = "",
    note: str = "",
    validation_seconds: float | None = None,
) -> Path:
    """Train one seed into the folder ``out``, keep its best model, export it.

    Args:
        config: a loaded config (:func:`load_config`).
        seed: seed of the model and the training envs.
        out: the seed's folder (created; it must not hold another run: see :func:`main`).
        timesteps: decisions in all (default: the config's ``n_timesteps``), >= 1.
        n_envs: envs in parallel (default: the config's).
        eval_freq: decisions between evaluations (default: the config's, else 25 000).
        progress_bar: show SB3's progress bar.
        verbose: SB3 verbosity.
        torch_threads: torch's intra-op threads. One by default: the networks are small, and on
            a shared 2-core machine two threads made each gradient step ten times slower
            (14.5 ms against 1.4 ms for a 128x128 MLP on a batch of 256, at a load average of 5).
        command: the command line, recorded in the export.
        note: a remark recorded in the export.
        validation_seconds: shorten the validation episodes to this (s), for a quick look;
            None: their 20 s.

    Returns:
        The stem of the export, ``out/policy``.
    """
    import torch

    from .export import export

    torch.set_num_threads(int(torch_threads))
    total = int(timesteps if timesteps is not None else config["n_timesteps"])
    if total < 1:
        raise ValueError(f"timesteps must be >= 1 decision, got {total}")
    n = int(n_envs if n_envs is not None else config["n_envs"])
    freq = int(eval_freq if eval_freq is not None else config.get("eval_freq", 25_000))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if config["algo"] == "dagger":  # no RL env: the teacher labels its own collections
        interface = AgentInterface(AgentSpec.from_dict(config["agent"]), dt=0.001)
    else:
        train_env, interface = make_envs(config, n, seed)
    env_kwargs, _ = environment(config)
    episodes = validation_episodes(
        int(config.get("validation_per_category", VALIDATION_PER_CATEGORY))
    )
    if validation_seconds is not None:
        seconds = real(
            validation_seconds, "validation_seconds", low=0.0, low_open=True, high=MAX_EPISODE_SECONDS,
            unit="s",
        )  # fmt: skip
        episodes = [dataclasses.replace(e, seconds=seconds) for e in episodes]
    validation = ValidationCallback(interface.spec, episodes, env_kwargs, freq, out)
    if config["algo"] == "dagger":
        from . import dagger

        return dagger.train_seed(
            config, seed, out, timesteps=total, n_envs=n, episodes=episodes,
            validation=validation, command=command, note=note, torch_threads=torch_threads,
        )  # fmt: skip
    algo = _algorithm(config["algo"])
    kwargs = dict(config.get("algo_kwargs") or {})
    if config.get("action_noise") is not None:
        kwargs["action_noise"] = _action_noise(config)
    init, start_policy, critic_decisions = None, None, 0
    network = config.get("policy_kwargs")
    if config.get("init") is not None:
        from . import finetune

        init = finetune.InitSettings.from_dict(config["init"])
        start_policy = finetune.initial_policy(init, seed, interface.spec)
        network = finetune.policy_kwargs(start_policy, network)
        critic_decisions = min(init.critic_decisions, total)
    model = algo(
        "MlpPolicy",
        train_env,
        seed=seed,
        device="cpu",
        verbose=verbose,
        policy_kwargs=network,
        **kwargs,
    )
    if config.get("zero_init_output"):
        _zero_output(model)
    if start_policy is not None:
        finetune.load_actor(model, start_policy)
    plain = {
        "features": AgentSpec(observation="last", previous_output=False).input_names,
        "features-v1": AgentSpec(
            observation="last", previous_output=False, reference_rates=True
        ).input_names,
    }
    for layout, names in plain.items():
        if interface.spec.input_names == names:
            # The zips saw the env's observation's features: say so for the resolver
            # (ballbeam_gym.lab.resolve.TRAINING_ATTRIBUTE), which then feeds them observations.
            model.ballbeam_training = {
                "obs": layout,
                "frame_skip": round(interface.spec.agent_dt * 1e3),
            }
    load_before = os.getloadavg()[0]
    start, cpu_start = time.perf_counter(), time.process_time()
    if start_policy is not None:
        # The student as it starts is a candidate: no fine-tuned actor is kept unless it is better.
        validation.evaluate(model, 0)
    if critic_decisions:
        finetune.freeze_actor(model, True)
        model.learn(total_timesteps=critic_decisions, progress_bar=progress_bar)
        finetune.freeze_actor(model, False)
        validation.last = model.num_timesteps  # the actor has not moved: nothing to evaluate
    if total > model.num_timesteps:
        model.learn(
            total_timesteps=total - model.num_timesteps, callback=validation.callback,
            progress_bar=progress_bar, reset_num_timesteps=model.num_timesteps == 0,
        )  # fmt: skip
    if validation.last < total:  # the final model is always evaluated, the best always known
        validation.evaluate(model, model.num_timesteps)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    model.save(out / "final_model")
    best = out / "best_model.zip"
    chosen = algo.load(best, device="cpu")
    extra: dict[str, Any] = {}
    if start_policy is not None and init is not None:
        first = validation.log[0]["mean_J"]
        extra = {
            "init": {
                "family": init.family, "seed": seed, "critic_decisions": critic_decisions,
                "budget_env_s": float(start_policy.metadata.get("budget_env_s", 0.0)),
                "validation_mean_J": first, "improved": validation.best < first,
            },
        }  # fmt: skip
    meta = provenance(
        config, seed, total, interface.spec.agent_dt, n, validation, episodes,
        command=command, note=note, wall=wall, cpu=cpu, load_before=load_before,
        torch_threads=torch_threads, eval_freq=freq,
        inherited_env_s=extra["init"]["budget_env_s"] if extra else 0.0, **extra,
    )  # fmt: skip
    policy = export(chosen, interface.spec, metadata=meta)
    stem = out / "policy"
    policy.save(stem)
    train_env.close()
    return stem


def _seed_task(task: tuple[dict[str, Any], int, dict[str, Any]]) -> dict[str, bytes]:
    """One seed trained in a folder of its own; its files come back as bytes (any executor)."""
    config, seed, kwargs = task
    with tempfile.TemporaryDirectory(prefix=f"ballbeam-train-{seed}-") as tmp:
        train_seed(config, seed, tmp, **kwargs)
        return {
            name: (Path(tmp) / name).read_bytes()
            for name in SEED_OUTPUTS
            if (Path(tmp) / name).is_file()
        }


def train(
    config: str | Path | dict[str, Any],
    seeds: Sequence[int],
    out: str | Path,
    *,
    executor: Any = None,
    progress: bool | None = None,
    **kwargs: Any,
) -> dict[int, Path]:
    """Train ``seeds`` of a config, each into ``out/<seed>`` (see the module docstring).

    Args:
        config: a config name, path, or the loaded mapping.
        seeds: the seeds, each trained as one task.
        out: the folder the seeds' folders go into (created).
        executor: where the seeds run (:mod:`ballbeam_gym.lab.executors`; default: this process).
        progress: draw a bar of the seeds done (None: when stderr is a terminal).
        **kwargs: :func:`train_seed`'s keyword arguments.

    Returns:
        ``{seed: the stem of its export}``.
    """
    from ballbeam_gym.lab.executors import SerialExecutor
    from ballbeam_gym.lab.progress import progress_bar

    cfg = load_config(config) if not isinstance(config, dict) else config
    executor = executor or SerialExecutor()
    out = Path(out)
    tasks = [(cfg, int(s), kwargs) for s in seeds]
    stems: dict[int, Path] = {}
    with progress_bar(len(tasks), f"training {cfg['name']}", unit="seed", force=progress) as bar:

        def done(i: int, files: dict[str, bytes]) -> None:
            folder = out / str(tasks[i][1])
            folder.mkdir(parents=True, exist_ok=True)
            for name, data in files.items():
                (folder / name).write_bytes(data)
            stems[tasks[i][1]] = folder / "policy"
            bar.update(1)

        executor.map(_seed_task, tasks, on_result=done)
    return {s: stems[s] for s in seeds}


def parse_seeds(text: str) -> list[int]:
    """``"0-4"``, ``"0,2,7"`` or ``"3"`` as a list of distinct seeds.

    Raises:
        ValueError: for anything else, negative seeds, or more than :data:`MAX_SEEDS`.
    """
    seeds: list[int] = []
    for part in str(text).split(","):
        low, sep, high = part.strip().partition("-")
        if not (low.isdigit() and (not sep or high.isdigit())):
            raise ValueError(f"seeds must look like 0-4, 0,2,7 or 3; got {text!r}")
        first, last = int(low), int(high) if sep else int(low)
        if last < first or last - first >= MAX_SEEDS:
            raise ValueError(f"bad seed range {part!r} in {text!r}")
        seeds += [s for s in range(first, last + 1) if s not in seeds]
    if len(seeds) > MAX_SEEDS:
        raise ValueError(f"at most {MAX_SEEDS} seeds per run, got {len(seeds)}")
    return seeds


def ship(
    stems: dict[int, Path],
    family: str,
    bar: str,
    *,
    force: bool = False,
    folder: Path = SHIPPED_DIR,
) -> list[str]:
    """Install each seed's export as ``folder/family/<seed>`` after the quality checks.

    The shipped JSON is the export's with a ``shipping`` record: the bar, whether the seed holds
    it, the checks passed, the summary line and whether ``force`` shipped it against its bar or
    the seed it replaced.

    Args:
        stems: ``{seed: export stem}`` of this run.
        family: the shipped family's name.
        bar: the config's quality bar.
        force: ship a seed that fails the bar or the comparison with the seed it replaces.
        folder: the shipped agents' folder.

    Returns:
        One line per seed: its verdict.

    Raises:
        ValueError: when a seed was never evaluated, or (without ``force``) fails its bar or is
            worse than the seed it replaces; nothing is shipped then.
    """
    from .quality import check

    lines, infos, records = [], {}, {}
    for seed, stem in sorted(stems.items()):
        info = json.loads(stem.with_suffix(".json").read_text())
        if not info.get("evaluations"):
            raise ValueError(
                f"seed {seed} was never evaluated during training ({info['timesteps']} decisions, "
                f"an evaluation every {info['eval_freq']}); train longer or lower --eval-freq. "
                "Nothing was shipped"
            )
        new = check(AgentPolicy.from_files(stem), bar)
        old_stem = folder / family / str(seed)
        old = None
        if old_stem.with_suffix(".json").is_file():
            old = check(AgentPolicy.from_files(old_stem), bar)
        ok = new.holds and (old is None or new.at_least(old))
        infos[seed] = info
        records[seed] = {"bar": bar, "holds": new.holds, "passed": new.passed,
                         "checks": new.total, "summary": new.summary(), "forced": not ok}  # fmt: skip
        lines.append(
            f"seed {seed}: {new.summary()}"
            + ("" if old is None else f"; the shipped seed {seed}: {old.summary()}")
        )
    failed = [line for line, r in zip(lines, records.values(), strict=True) if r["forced"]]
    if failed and not force:
        raise ValueError("not shipped (--force ships anyway):\n  " + "\n  ".join(failed))
    target = folder / family
    target.mkdir(parents=True, exist_ok=True)
    for seed, stem in stems.items():
        shutil.copyfile(stem.with_suffix(".npz"), (target / str(seed)).with_suffix(".npz"))
        info = {**infos[seed], "shipping": records[seed]}  # the bar's verdict travels with it
        (target / str(seed)).with_suffix(".json").write_text(json.dumps(info, indent=2) + "\n")
    return lines


def _check_init_seeds(config: dict[str, Any], seeds: Sequence[int]) -> None:
    """Refuse, before any work, seeds that the config's ``init`` family does not hold."""
    if config.get("init") is None:
        return
    from . import families
    from .finetune import InitSettings

    family = InitSettings.from_dict(config["init"]).family
    if family not in families.available():
        raise ValueError(
            f"init family {family!r} is not shipped; shipped families are {families.available()}"
        )
    held = families.seeds(family)
    missing = [s for s in seeds if s not in held]
    if missing:
        raise ValueError(
            f"init family {family!r} has no seed {missing}: seed s starts from {family}@s, and "
            f"its seeds are {list(held)}"
        )


def _check_ship_target(family: str, folder: Path = SHIPPED_DIR) -> str | None:
    """Why ``--ship FAMILY`` cannot write (None when it can)."""
    import re

    if not re.fullmatch(r"[a-z0-9][a-z0-9-]*", family):
        return f"--ship {family!r}: a family's name is lower-case letters, digits and '-'"
    target = folder / family
    probe = target if target.is_dir() else folder
    if not (probe.is_dir() and os.access(probe, os.W_OK | os.X_OK)):
        return f"--ship {family!r}: {probe} is not a writable folder"
    return None


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``ballbeam-train``)."""
    from ballbeam_gym.lab.cli import command

    return command(_main)(argv)


def _main(argv: list[str] | None = None) -> int:
    from ballbeam_gym.lab.cli import (
        add_executor_arguments,
        add_output_arguments,
        command_line,
        executor_from_args,
        positive_float,
        positive_int,
        results_folder,
    )

    parser = argparse.ArgumentParser(
        prog="python -m ballbeam_gym.agents.train", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--config", default=None, help=f"a name in agents/configs ({config_names()}) or a path"
    )
    parser.add_argument(
        "--from", dest="from_runs", nargs="+", default=None, metavar="RUN",
        help="with --ship: ship the seeds of these finished runs of one config (no training)",
    )  # fmt: skip
    parser.add_argument("--seeds", default="0", help="seeds: 0-4, 0,2,7 or 3 (default: 0)")
    parser.add_argument("--seed", dest="seeds", help=argparse.SUPPRESS)
    parser.add_argument(
        "--timesteps", type=positive_int, default=None, help="decisions (default: the config's)"
    )
    add_output_arguments(parser, "train")
    parser.add_argument("--n-envs", type=positive_int, default=None)
    parser.add_argument("--eval-freq", type=positive_int, default=None)
    parser.add_argument(
        "--ship", metavar="FAMILY", default=None, help="install as the shipped family FAMILY"
    )
    parser.add_argument(
        "--force", action="store_true", help="--ship even if a seed fails its bar or comparison"
    )
    parser.add_argument(
        "--validation-seconds", type=positive_float, default=None, metavar="S",
        help="shorten the validation episodes to S seconds, for a quick look (default: their 20 s)",
    )  # fmt: skip
    parser.add_argument("--torch-threads", type=positive_int, default=1, help="default: 1")
    parser.add_argument("--note", default="", help="a remark recorded in the exports' JSON")
    parser.add_argument("-v", "--verbose", type=int, default=0)
    add_executor_arguments(parser)
    args = parser.parse_args(argv)
    if args.from_runs is not None:
        return _ship_runs(parser, args)
    if args.config is None:
        parser.error("--config is required (unless --ship FAMILY --from RUN ...)")
    try:
        cfg = load_config(args.config)
        seeds = parse_seeds(args.seeds)
        _check_init_seeds(cfg, seeds)
    except ValueError as err:
        parser.error(str(err))
    if args.ship:
        why = _check_ship_target(args.ship)
        if why:
            parser.error(why)
    if args.out is None:
        from ballbeam_gym.lab.outputs import default_out

        args.out = str(default_out(cfg["name"], root="runs"))
    folder = results_folder(parser, args, "train", [str(s) for s in seeds], replace_earlier=False)
    command = command_line(argv, "ballbeam-train")
    executor = executor_from_args(args, parser) if len(seeds) > 1 else None
    serial = executor is None or getattr(executor, "workers", 1) == 1
    kwargs = {
        "timesteps": args.timesteps, "n_envs": args.n_envs, "eval_freq": args.eval_freq,
        "progress_bar": serial and sys.stderr.isatty(), "verbose": args.verbose,
        "torch_threads": args.torch_threads, "command": command, "note": args.note,
        "validation_seconds": args.validation_seconds,
    }  # fmt: skip
    start = time.perf_counter()
    with folder as tmp:
        stems = train(cfg, seeds, tmp, executor=executor, **kwargs)
        lines = []
        for seed, stem in stems.items():
            info = json.loads(stem.with_suffix(".json").read_text())
            lines.append(
                f"seed {seed}: {info['timesteps']} decisions ({info['budget_env_s']:.0f} env-s) "
                f"in {info['train_seconds']} s; best validation mean J "
                f"{1e3 * info['best_validation_mean_J']:.2f} mm over {info['evaluations']} "
                "evaluations"
            )
        folder.record.update(
            command=command, config=cfg["name"], seeds=seeds,
            seconds=round(time.perf_counter() - start, 1),
        )  # fmt: skip
        final = {s: Path(args.out) / str(s) / "policy" for s in stems}
    print("\n".join(lines))
    print(f"exported {', '.join(f'{p}.npz/.json' for p in final.values())}")
    return _ship_and_report(final, args.ship, cfg["quality"], args.force) if args.ship else 0


def _ship_and_report(stems: dict[int, Path], family: str, bar: str, force: bool) -> int:
    """:func:`ship` with the command's output: each seed's verdict, or why nothing shipped (1)."""
    try:
        lines = ship(stems, family, bar, force=force)
    except ValueError as err:
        print(str(err), file=sys.stderr)
        return 1
    print("\n".join(lines))
    print(f"shipped as {SHIPPED_DIR / family}/<seed>.npz / .json: {sorted(stems)}")
    return 0


def run_exports(runs: Sequence[str | Path]) -> tuple[dict[int, Path], dict[str, Any]]:
    """The seeds' exports of finished ``ballbeam-train`` runs of one config, and that config.

    Args:
        runs: results folders that ``ballbeam-train`` completed (each a ``run.json`` with
            ``"tool": "train"`` and ``"complete": true``, a ``<seed>/policy`` export per seed).

    Returns:
        ``({seed: export stem}, the config the seeds were trained with)``.

    Raises:
        ValueError: for a folder that is not a complete training run, a missing export, runs of
            different configs, or a seed in two runs (naming them).
    """
    stems: dict[int, Path] = {}
    where: dict[int, Path] = {}
    config: dict[str, Any] | None = None
    first: Path | None = None
    for run in map(Path, runs):
        try:
            record = json.loads((run / "run.json").read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            record = None
        if (
            not isinstance(record, dict)
            or record.get("tool") != "train"
            or not record.get("complete")
        ):
            raise ValueError(f"{run} is not a finished ballbeam-train run (no complete run.json)")
        for seed in record.get("seeds", []):
            stem = run / str(seed) / "policy"
            if not stem.with_suffix(".json").is_file() or not stem.with_suffix(".npz").is_file():
                raise ValueError(f"{run}: seed {seed} has no export {stem}.npz/.json")
            if seed in stems:
                raise ValueError(f"seed {seed} is in {where[seed]} and in {run}")
            mine = json.loads(stem.with_suffix(".json").read_text())["config"]
            if config is None:
                config, first = mine, run
            elif mine != config:
                raise ValueError(
                    f"{run} was trained with another config than {first}; a family is one config"
                )
            stems[seed], where[seed] = stem, run
    if config is None:
        raise ValueError(f"no seed in {[str(r) for r in runs]}")
    return stems, config


def _ship_runs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``--ship FAMILY --from RUN ...``: the quality checks and the install, no training."""
    if not args.ship:
        parser.error("--from ships finished runs: give --ship FAMILY")
    if args.config is not None or args.timesteps is not None:
        parser.error("--from ships finished runs as they were trained: no --config or --timesteps")
    why = _check_ship_target(args.ship)
    if why:
        parser.error(why)
    try:
        stems, config = run_exports(args.from_runs)
    except ValueError as err:
        print(str(err), file=sys.stderr)
        return 1
    return _ship_and_report(stems, args.ship, config["quality"], args.force)


if __name__ == "__main__":
    raise SystemExit(main())
