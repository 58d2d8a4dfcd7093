"""Train a rig agent (smooth, history-aware, or residual) on the 1 ms rig model and export it.

    python -m ballbeam_gym.agents.rig_train --config sac-rig --out runs/sac-rig --ship sac-rig
    python -m ballbeam_gym.agents.rig_train --config residual-tsfadsc --timesteps 50000 --out runs/res

A config is one of this project's YAML files ``agents/rig_configs/<name>.yml`` (or a path):

| Key | What |
|-----|------|
| ``algo`` | ``sac``, ``td3`` or ``tqc`` (sb3_contrib) |
| ``n_timesteps``, ``n_envs``, ``eval_freq`` | decisions in all, envs in parallel, decisions between evaluations |
| ``agent`` | the :class:`~ballbeam_gym.agents.rig_policy.RigSpec`: observation, history, action map, residual |
| ``objective`` | :class:`~ballbeam_gym.agents.smooth.RigHoldVecEnv`'s ``rate_l1``, ``rate_l2``, ``output_l2`` |
| ``rig`` | :class:`~ballbeam_gym.wrappers.RigVectorWrapper`'s arguments (``noise``, ``delay_steps``) |
| ``env_kwargs`` | the 1 ms :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`'s (``frame_skip`` is 1) |
| ``policy_kwargs``, ``algo_kwargs`` | the algorithm's (``use_sde`` for gSDE, ``gradient_steps``, ...) |
| ``action_noise`` | ``null``, ``{type: normal, std}`` or ``{type: ornstein-uhlenbeck, std, theta}`` |
| ``zero_init_output`` | start the actor's last layer at zero: a residual starts as its base controller |

Training runs :class:`~ballbeam_gym.agents.smooth.RigHoldVecEnv` over ``SB3VecEnv.make(n_envs, rig=...,
frame_skip=1, **env_kwargs)``: the agent decides every 20 ms and its output is held over the
1 ms rig. An ``EvalCallback`` scores the deterministic policy every ``eval_freq`` decisions on
:data:`VALIDATION_EPISODES` (under the config's rig, seeded: not the holdout suite's episodes nor
its seeds) by the training objective and keeps the best model. The run directory gets the SB3
models, the evaluation log and the export ``policy.npz`` / ``policy.json`` (format 2, with the
command, the decisions trained, the wall time, the process's CPU time and the machine's load: on a
busy machine the CPU time is the better estimate of the wall time on an idle one); ``--ship NAME`` copies it
to ``agents/shipped/rig/NAME``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.vec_env import VecMonitor

from ballbeam_gym.disturbances import CASE4_DISTURBANCE
from ballbeam_gym.params import BallBeamParams
from ballbeam_gym.sb3 import SB3VecEnv

from .export import actor_layers
from .rig_policy import RIG_SHIPPED_DIR, RigInterface, RigPolicy, RigSpec
from .smooth import RigHoldVecEnv

__all__ = [
    "CONFIG_DIR",
    "VALIDATION_EPISODES",
    "export_rig",
    "load_config",
    "main",
    "make_envs",
    "train",
]

CONFIG_DIR = Path(__file__).parent / "rig_configs"
_KEYS = (
    "algo", "n_timesteps", "n_envs", "eval_freq", "agent", "objective", "rig", "env_kwargs",
    "policy_kwargs", "algo_kwargs", "action_noise", "zero_init_output",
)  # fmt: skip
_REQUIRED = ("algo", "n_timesteps", "n_envs", "agent")


def _algorithms() -> dict[str, Any]:
    from sb3_contrib import TQC
    from stable_baselines3 import SAC, TD3

    return {"sac": SAC, "td3": TD3, "tqc": TQC}


def _motor(k_t: float, k_b: float, r_a: float) -> dict[str, float]:
    table = BallBeamParams()
    return {"K_t": table.K_t * k_t, "K_b": table.K_b * k_b, "R_a": table.R_a * r_a}


#: The episodes that pick the best model (reset options; env i seeded with 7000 + i): the paper's
#: cases 1, 3 and 4 and five others with other starts, setpoints, balls, the power-consistent plant
#: and motors off Table I by up to 15 %. None is a holdout episode.
VALIDATION_EPISODES: list[dict[str, Any]] = [
    {"x0": [0.38, 0, 0, 0], "ball": "nominal", "target": 0.2, "disturbance": None, "params": None, "model": "nominal"},
    {"x0": [0.38, 0, 0, 0], "ball": "small", "target": 0.2, "disturbance": None, "params": None, "model": "nominal"},
    {"x0": [0.38, 0, 0, 0], "ball": "small", "target": 0.2, "disturbance": CASE4_DISTURBANCE, "params": None, "model": "nominal"},
    {"x0": [0.1, 0, 0.05, 0], "ball": {"mass": 0.024, "radius": 0.0088}, "target": 0.27, "disturbance": None,
     "params": _motor(1.1, 0.9, 1.12), "model": "nominal"},
    {"x0": [0.3, 0.05, -0.03, 0], "ball": {"mass": 0.031, "radius": 0.0099}, "target": 0.14, "disturbance": None,
     "params": None, "model": "consistent"},
    {"x0": [0.2, 0, 0, 0], "ball": "small", "target": 0.11, "disturbance": None,
     "params": _motor(0.88, 1.1, 0.9), "model": "nominal"},
    {"x0": [0.05, 0, -0.02, 0], "ball": "nominal", "target": 0.3, "disturbance": None, "params": None,
     "model": "consistent"},
    {"x0": [0.25, -0.05, 0.02, 0], "ball": {"mass": 0.02, "radius": 0.0085}, "target": 0.2,
     "disturbance": None, "params": _motor(0.9, 0.87, 1.14), "model": "consistent"},
]  # fmt: skip
VALIDATION_SEED = 7000


def load_config(config: str | Path) -> dict[str, Any]:
    """A rig config by name (``agents/rig_configs/<name>.yml``) or path, checked.

    Raises:
        ValueError: for a missing file, unknown or missing keys, or an unknown algorithm.
    """
    path = Path(config)
    if not path.suffix:
        path = CONFIG_DIR / f"{config}.yml"
    if not path.is_file():
        names = sorted(p.stem for p in CONFIG_DIR.glob("*.yml"))
        raise ValueError(f"no rig config {config!r} ({path}); the shipped configs are {names}")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a mapping of {list(_KEYS)}")
    unknown = set(data) - set(_KEYS)
    missing = set(_REQUIRED) - set(data)
    if unknown or missing:
        raise ValueError(
            f"{path}: unknown keys {sorted(unknown)}, missing keys {sorted(missing)}; valid keys "
            f"are {list(_KEYS)}"
        )
    if data["algo"] not in ("sac", "td3", "tqc"):
        raise ValueError(f"{path}: algo must be sac, td3 or tqc, got {data['algo']!r}")
    if "frame_skip" in (data.get("env_kwargs") or {}):
        raise ValueError(f"{path}: the rig runs at 1 ms; frame_skip is not a setting here")
    RigSpec.from_dict(data["agent"])  # fail early on a bad spec
    data["name"] = path.stem
    return data


def _rig(config: dict[str, Any]) -> dict[str, Any]:
    rig = dict(config.get("rig") or {})
    if isinstance(rig.get("delay_steps"), list):
        rig["delay_steps"] = tuple(rig["delay_steps"])
    return rig


def make_envs(
    config: dict[str, Any], n_envs: int, seed: int
) -> tuple[VecMonitor, VecMonitor, RigInterface]:
    """The training envs, the validation envs (:data:`VALIDATION_EPISODES`) and the interface."""
    spec = RigSpec.from_dict(config["agent"])
    interface = RigInterface(spec, dt=0.001)
    objective = dict(config.get("objective") or {})
    env_kwargs = dict(config.get("env_kwargs") or {})
    rig = _rig(config)
    train_env = RigHoldVecEnv(
        SB3VecEnv.make(n_envs, rig=rig, frame_skip=1, **env_kwargs), interface, **objective
    )
    train_env.seed(seed)
    eval_kwargs = {
        k: env_kwargs[k] for k in ("reward_weights", "episode_seconds") if k in env_kwargs
    }
    eval_env = RigHoldVecEnv(
        SB3VecEnv.make(len(VALIDATION_EPISODES), rig=rig, frame_skip=1, **eval_kwargs),
        interface,
        episodes=VALIDATION_EPISODES,
        episode_seed=VALIDATION_SEED,
        **objective,
    )
    return VecMonitor(train_env), VecMonitor(eval_env), interface


def export_rig(model: Any, spec: RigSpec, metadata: dict[str, Any] | None = None) -> RigPolicy:
    """The deterministic actor of a SAC, TQC or TD3 model as a NumPy :class:`RigPolicy`.

    Raises:
        ValueError: for another algorithm or network.
    """
    from torch import nn

    name = type(model).__name__
    actor = model.policy.actor
    if name in ("SAC", "TQC"):
        weights, acts, clip = actor_layers([actor.latent_pi, actor.mu])
    elif name == "TD3":
        modules = list(actor.mu)
        if not isinstance(modules[-1], nn.Tanh):
            raise ValueError("expected TD3's actor to end in a tanh squashing layer")
        weights, acts, clip = actor_layers(modules[:-1])
    else:
        raise ValueError(f"cannot export {name}; supported algorithms are SAC, TQC and TD3")
    if len(acts) > 1:
        raise ValueError(f"mixed hidden activations {sorted(acts)} are not supported")
    meta = {"algo": name.lower(), **(metadata or {})}
    return RigPolicy(
        weights, acts.pop() if acts else "identity", spec, pre_squash_clip=clip, metadata=meta
    )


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


def train(
    config: str | Path | dict[str, Any],
    out: str | Path,
    *,
    timesteps: int | None = None,
    seed: int = 0,
    n_envs: int | None = None,
    eval_freq: int | None = None,
    progress_bar: bool = False,
    verbose: int = 0,
    torch_threads: int = 1,
    command: str = "",
    note: str = "",
) -> Path:
    """Train, keep the best model on the validation episodes, export it; see the module docstring.

    Args:
        config: a config name, path, or the loaded mapping (:func:`load_config`).
        out: run directory.
        timesteps: decisions in all (default: the config's ``n_timesteps``).
        seed: seed of the model and the training envs.
        n_envs: envs in parallel (default: the config's).
        eval_freq: decisions between evaluations (default: the config's, else 25 000).
        progress_bar: show SB3's progress bar.
        verbose: SB3 verbosity.
        torch_threads: torch's intra-op threads. One by default: the networks are small, and on
            a shared 2-core machine two threads made each gradient step ten times slower
            (14.5 ms against 1.4 ms for a 128x128 MLP on a batch of 256, at a load average of 5).
        command: the command line, recorded in the export.
        note: a remark recorded in the export (e.g. that it is a short development run).

    Returns:
        The stem of the export, ``out/policy``.
    """
    import torch

    torch.set_num_threads(int(torch_threads))
    cfg = load_config(config) if not isinstance(config, dict) else config
    total = int(timesteps if timesteps is not None else cfg["n_timesteps"])
    n = int(n_envs if n_envs is not None else cfg["n_envs"])
    freq = int(eval_freq if eval_freq is not None else cfg.get("eval_freq", 25_000))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    train_env, eval_env, interface = make_envs(cfg, n, seed)
    callback = EvalCallback(
        eval_env,
        n_eval_episodes=len(VALIDATION_EPISODES),
        eval_freq=max(freq // n, 1),
        best_model_save_path=str(out),
        log_path=str(out),
        deterministic=True,
        verbose=verbose,
    )
    algo = _algorithms()[cfg["algo"]]
    model = algo(
        "MlpPolicy",
        train_env,
        seed=seed,
        device="cpu",
        verbose=verbose,
        policy_kwargs=cfg.get("policy_kwargs"),
        action_noise=_action_noise(cfg),
        **dict(cfg.get("algo_kwargs") or {}),
    )
    if cfg.get("zero_init_output"):
        _zero_output(model)
    load_before = os.getloadavg()[0]
    start, cpu_start = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=total, callback=callback, progress_bar=progress_bar)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    model.save(out / "final_model")
    best = out / "best_model.zip"
    chosen = algo.load(best, device="cpu") if best.is_file() else model
    meta = {
        "command": command,
        **({"note": note} if note else {}),
        "config": {k: v for k, v in cfg.items() if k != "name"},
        "config_name": cfg.get("name"),
        "timesteps": total,
        "decision_period_s": interface.spec.agent_dt,
        "seed": seed,
        "n_envs": n,
        "train_seconds": round(wall, 1),
        "train_cpu_seconds": round(cpu, 1),
        "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
        "cpu_count": os.cpu_count(),
        "torch_threads": int(torch_threads),
        "best_eval_mean_reward": float(callback.best_mean_reward),
        "eval_freq": freq,
        "validation_episodes": len(VALIDATION_EPISODES),
    }
    policy = export_rig(chosen, interface.spec, metadata=meta)
    stem = out / "policy"
    policy.save(stem)
    train_env.close()
    eval_env.close()
    return stem


def ship(stem: str | Path, name: str) -> None:
    """Copy an export into the package as the shipped rig agent ``name``."""
    from .train import ship as ship_files

    ship_files(stem, name, RIG_SHIPPED_DIR)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m ballbeam_gym.agents.rig_train", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--config", required=True, help="a name in agents/rig_configs or a path")
    parser.add_argument("--timesteps", type=int, default=None, help="default: the config's")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="run directory (default: runs/<config>)")
    parser.add_argument("--n-envs", type=int, default=None)
    parser.add_argument("--eval-freq", type=int, default=None)
    parser.add_argument("--progress", action="store_true", help="show a progress bar")
    parser.add_argument("--ship", metavar="NAME", default=None, help="install as rig agent NAME")
    parser.add_argument("--torch-threads", type=int, default=1, help="default: 1")
    parser.add_argument("--note", default="", help="a remark recorded in the export's JSON")
    parser.add_argument("-v", "--verbose", type=int, default=0)
    args = parser.parse_args(argv)
    cfg = load_config(args.config)
    out = args.out or f"runs/{cfg['name']}"
    command = "python -m ballbeam_gym.agents.rig_train " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    stem = train(
        cfg, out, timesteps=args.timesteps, seed=args.seed, n_envs=args.n_envs,
        eval_freq=args.eval_freq, progress_bar=args.progress, verbose=args.verbose,
        torch_threads=args.torch_threads, command=command, note=args.note,
    )  # fmt: skip
    info = json.loads(stem.with_suffix(".json").read_text())
    print(
        f"trained {cfg['name']} ({info['algo']}, {info['timesteps']} decisions) in "
        f"{info['train_seconds']} s; best validation reward {info['best_eval_mean_reward']:.1f}"
    )
    print(f"exported {stem}.npz / .json")
    if args.ship:
        ship(stem, args.ship)
        print(f"shipped as {RIG_SHIPPED_DIR / args.ship}.npz / .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
