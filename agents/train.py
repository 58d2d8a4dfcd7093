"""Train a Stable-Baselines3 agent on ``BallBeam-v0`` and export it as a shippable policy.

    python -m ballbeam_gym.agents.train --algo sac --timesteps 200000 --seed 0 --out runs/sac

Hyperparameters come from ``agents/hyperparams/<algo>.yml`` or ``--hyperparams``: RL Zoo's files,
which ``python -m rl_zoo3.train`` reads unchanged (see :func:`load_hyperparams` for the keys).
Training runs ``n_envs`` envs at once on :class:`~ballbeam_gym.sb3.SB3VecEnv` (the batched vector
env) with the features and action scale of :mod:`ballbeam_gym.features` (what the files' ``env_wrapper``,
:class:`~ballbeam_gym.features.FeatureWrapper`, does for RL Zoo), randomised starts, setpoints, balls and
disturbance pulses (the ``env_kwargs`` of the file). An ``EvalCallback`` scores the deterministic
policy every :data:`EVAL_FREQ` env steps (``--eval-freq``) on the paper's cases 1-4 and four other
episodes (:data:`EVAL_EPISODES`) and keeps the best model. The run directory gets the
SB3 model (``final_model.zip``, ``best_model.zip``), the evaluation log, optional TensorBoard logs,
and the exported best policy (``policy.npz`` / ``policy.json``) that :func:`ballbeam_gym.agents.load` reads;
``--ship NAME`` also copies it into the package as the shipped agent ``NAME``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from gymnasium import spaces
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor

from ballbeam_gym.disturbances import CASE4_DISTURBANCE
from ballbeam_gym.features import features, volts
from ballbeam_gym.integrator import DT_INTERNAL
from ballbeam_gym.sb3 import SB3VecEnv

from .export import export_sb3

__all__ = ["ALGORITHMS", "EVAL_FREQ", "FeatureVecEnv", "load_hyperparams", "main", "train"]

ALGORITHMS = {"sac": SAC, "td3": TD3, "ppo": PPO}
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
SHIPPED_DIR = Path(__file__).parent / "shipped"
ENV_ID = "BallBeam-v0"
#: Env steps between two evaluations of the best-model selection, per algorithm (``--eval-freq``
#: overrides). A setting of this trainer, not a hyperparameter, so not in RL Zoo's files: RL Zoo
#: has its own ``--eval-freq``. The shipped agents were trained with these.
EVAL_FREQ = {"sac": 25_000, "td3": 25_000, "ppo": 100_000}
#: The RL Zoo keys this trainer reads itself; every other key of a file goes to the algorithm.
_ZOO_KEYS = (
    "n_timesteps", "policy", "n_envs", "env_kwargs", "policy_kwargs", "noise_type", "noise_std",
    "env_wrapper",
)  # fmt: skip
#: RL Zoo keys that this trainer does not implement (RL Zoo itself does).
_ZOO_ONLY_KEYS = (
    "normalize", "frame_stack", "vec_env_wrapper", "callback", "monitor_kwargs",
)  # fmt: skip
#: The env wrapper of the shipped files; this trainer applies its batched twin, FeatureVecEnv.
_FEATURE_WRAPPER = "ballbeam_gym.features.FeatureWrapper"


class FeatureVecEnv(VecEnvWrapper):
    """Observations to features, normalised actions in [-1, 1] to volts (:mod:`ballbeam_gym.features`).

    Args:
        venv: a VecEnv of ``BallBeam-v0``.
    """

    def __init__(self, venv: VecEnv) -> None:
        self.u_max = float(venv.action_space.high[0])
        super().__init__(
            venv,
            observation_space=spaces.Box(-10.0, 10.0, shape=(5,), dtype=np.float32),
            action_space=spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32),
        )

    def reset(self) -> np.ndarray:
        """Reset and return features."""
        return features(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        """Scale the actions to volts."""
        self.venv.step_async(volts(actions, self.u_max))

    def step_wait(self) -> Any:
        """Features of the observations, and of the terminal ones in the infos."""
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = features(info["terminal_observation"])
        return features(obs), rewards, dones, infos


def load_hyperparams(algo: str, path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``BallBeam-v0``.

    The file is one of RL Zoo's: a block per env id whose keys are RL Zoo's (``n_timesteps``,
    ``policy``, ``n_envs``, ``env_kwargs``, ``policy_kwargs``, ``noise_type``/``noise_std``,
    ``env_wrapper``) or the algorithm's constructor arguments. This trainer always trains on the
    features of :mod:`ballbeam_gym.features`, so ``env_wrapper`` may only name
    :class:`~ballbeam_gym.features.FeatureWrapper`; RL Zoo's ``normalize``, ``frame_stack``,
    ``vec_env_wrapper``, ``callback`` and ``monitor_kwargs`` are RL Zoo's alone.

    Args:
        algo: ``"sac"``, ``"td3"`` or ``"ppo"``.
        path: a YAML file in the RL Zoo's layout; default ``agents/hyperparams/<algo>.yml``.

    Returns:
        The block for ``BallBeam-v0``.

    Raises:
        ValueError: for an unknown algorithm, a file without that block, or a key this trainer
            cannot honour (naming it).
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algo {algo!r}; valid are {sorted(ALGORITHMS)}")
    file = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    data = yaml.safe_load(file.read_text())
    if not isinstance(data, dict) or not isinstance(data.get(ENV_ID), dict):
        raise ValueError(f"{file} has no {ENV_ID!r} block")
    hp = dict(data[ENV_ID])
    if "eval_freq" in hp:
        raise ValueError(
            f"{file}: eval_freq is not a hyperparameter (RL Zoo would pass it to "
            f"{ALGORITHMS[algo].__name__} and fail); give it as --eval-freq (train(eval_freq=...)), "
            f"default {EVAL_FREQ[algo]}"
        )
    unsupported = sorted(set(hp) & set(_ZOO_ONLY_KEYS))
    if unsupported:
        raise ValueError(
            f"{file}: {unsupported} are RL Zoo settings that python -m ballbeam_gym.agents.train does not "
            "implement; train such a file with python -m rl_zoo3.train"
        )
    wrapper = hp.get("env_wrapper")
    if wrapper is not None and wrapper != _FEATURE_WRAPPER:
        raise ValueError(
            f"{file}: env_wrapper {wrapper!r} is not supported; python -m ballbeam_gym.agents.train always "
            f"trains on the features of {_FEATURE_WRAPPER} (set that, or leave env_wrapper out)"
        )
    return hp


#: The episodes that pick the best model: the paper's cases 1-4 and four validation episodes with
#: other starts, setpoints and balls (not those of :data:`ballbeam_gym.agents.quality.OFF_CASE_SCENARIOS`).
EVAL_EPISODES: dict[str, list[Any]] = {
    "x0": [[0.38, 0, 0, 0], [0.38, 0, -0.0873, 0], [0.38, 0, 0, 0], [0.38, 0, 0, 0],
           [0.1, 0, 0.05, 0], [0.3, 0.05, -0.03, 0], [0.2, 0, 0.0, 0], [0.05, 0, -0.02, 0]],
    "ball": ["nominal", "nominal", "small", "small",
             {"mass": 0.024, "radius": 0.0088}, {"mass": 0.031, "radius": 0.0099}, "small", "nominal"],
    "target": [0.2, 0.2, 0.2, 0.2, 0.27, 0.14, 0.11, 0.3],
    "disturbance": [None, None, None, CASE4_DISTURBANCE, None, None, None, None],
}  # fmt: skip


def make_envs(n_envs: int, env_kwargs: dict[str, Any], seed: int) -> tuple[VecEnv, VecEnv]:
    """The training envs and the evaluation envs (:data:`EVAL_EPISODES`, at the training period)."""
    train_env = VecMonitor(FeatureVecEnv(SB3VecEnv.make(n_envs, **env_kwargs)))
    train_env.seed(seed)
    eval_kwargs = {"frame_skip": env_kwargs.get("frame_skip", 1), **EVAL_EPISODES}
    eval_kwargs["x0"] = np.array(eval_kwargs["x0"], dtype=np.float64)
    for key in ("params", "reward_weights"):  # evaluate on the plant and the reward it trains on
        if key in env_kwargs:
            eval_kwargs[key] = env_kwargs[key]
    eval_env = VecMonitor(
        FeatureVecEnv(SB3VecEnv.make(len(EVAL_EPISODES["target"]), **eval_kwargs))
    )
    eval_env.seed(seed + 10_000)
    return train_env, eval_env


def train(
    algo: str,
    timesteps: int | None,
    seed: int,
    out: str | Path,
    *,
    hyperparams: str | Path | None = None,
    n_envs: int | None = None,
    eval_freq: int | None = None,
    tensorboard: bool = False,
    progress_bar: bool = True,
    verbose: int = 0,
    command: str = "",
) -> Path:
    """Train, keep the best model, export it; see the module docstring.

    Args:
        algo: ``"sac"``, ``"td3"`` or ``"ppo"``.
        timesteps: total env steps (default: the file's ``n_timesteps``).
        seed: seed of the model, the training envs and the evaluation envs.
        out: run directory.
        hyperparams: YAML file (default: the shipped one).
        n_envs: number of training envs (default: the file's).
        eval_freq: env steps between evaluations (default: :data:`EVAL_FREQ` of the algorithm).
        tensorboard: write TensorBoard logs to ``out/tb``.
        progress_bar: show SB3's progress bar.
        verbose: SB3 verbosity.
        command: the command line, recorded in the policy's metadata.

    Returns:
        The stem of the exported policy, ``out/policy``.
    """
    hp = load_hyperparams(algo, hyperparams)
    total = int(timesteps if timesteps is not None else hp["n_timesteps"])
    n = int(n_envs if n_envs is not None else hp.get("n_envs", 1))
    env_kwargs = dict(hp.get("env_kwargs", {}))
    algo_kwargs = {k: v for k, v in hp.items() if k not in _ZOO_KEYS}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    train_env, eval_env = make_envs(n, env_kwargs, seed)
    freq = int(eval_freq if eval_freq is not None else EVAL_FREQ[algo])
    callback = EvalCallback(
        eval_env,
        n_eval_episodes=len(EVAL_EPISODES["target"]),
        eval_freq=max(freq // n, 1),
        best_model_save_path=str(out),
        log_path=str(out),
        deterministic=True,
        verbose=verbose,
    )
    if hp.get("noise_type") is not None:
        if hp["noise_type"] != "normal":
            raise ValueError(f"noise_type must be 'normal', got {hp['noise_type']!r}")
        algo_kwargs["action_noise"] = NormalActionNoise(
            np.zeros(1), np.full(1, float(hp.get("noise_std", 0.1)))
        )
    model = ALGORITHMS[algo](
        hp.get("policy", "MlpPolicy"),
        train_env,
        seed=seed,
        device="cpu",
        verbose=verbose,
        tensorboard_log=str(out / "tb") if tensorboard else None,
        policy_kwargs=hp.get("policy_kwargs"),
        **algo_kwargs,
    )
    # What the zips were trained on, for the resolver (ballbeam_gym.agents.resolve.TRAINING_ATTRIBUTE).
    model.ballbeam_training = {
        "obs": "features",
        "frame_skip": int(env_kwargs.get("frame_skip", 1)),
    }
    start = time.perf_counter()
    model.learn(total_timesteps=total, callback=callback, progress_bar=progress_bar)
    wall = time.perf_counter() - start
    model.save(out / "final_model")
    best = out / "best_model.zip"
    chosen = ALGORITHMS[algo].load(best, device="cpu") if best.is_file() else model
    agent_dt = env_kwargs.get("frame_skip", 1) * DT_INTERNAL
    u_max = float(train_env.venv.u_max)
    meta = {
        "command": command,
        "timesteps": total,
        "seed": seed,
        "n_envs": n,
        "train_seconds": round(wall, 1),
        "best_eval_mean_reward": float(callback.best_mean_reward),
        "eval_freq": freq,
        "hyperparams": hp,
    }
    policy = export_sb3(chosen, agent_dt=agent_dt, u_max=u_max, metadata=meta)
    stem = out / "policy"
    policy.save(stem)
    train_env.close()
    eval_env.close()
    return stem


def ship(stem: str | Path, name: str, folder: Path = SHIPPED_DIR) -> None:
    """Copy an exported policy (``.npz`` and ``.json``) into ``folder`` as the agent ``name``.

    ``folder`` is ``agents/shipped`` for the format-1 agents, ``agents/shipped/rig`` for the
    rig agents (:func:`ballbeam_gym.agents.rig_train.ship`).
    """
    folder.mkdir(parents=True, exist_ok=True)
    for suffix in (".npz", ".json"):
        shutil.copyfile(Path(stem).with_suffix(suffix), (folder / name).with_suffix(suffix))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m ballbeam_gym.agents.train", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), required=True)
    parser.add_argument(
        "--timesteps", type=int, default=None, help="default: the file's n_timesteps"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="run directory (default: runs/<algo>)")
    parser.add_argument("--hyperparams", default=None, help="YAML file (default: the shipped one)")
    parser.add_argument("--n-envs", type=int, default=None)
    parser.add_argument(
        "--eval-freq",
        type=int,
        default=None,
        help=f"env steps between evaluations (default: {EVAL_FREQ})",
    )
    parser.add_argument("--tensorboard", action="store_true", help="log to <out>/tb")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--ship", metavar="NAME", default=None, help="install as shipped agent NAME"
    )
    parser.add_argument("-v", "--verbose", type=int, default=0)
    args = parser.parse_args(argv)
    out = args.out or f"runs/{args.algo}"
    command = "python -m ballbeam_gym.agents.train " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    stem = train(
        args.algo,
        args.timesteps,
        args.seed,
        out,
        hyperparams=args.hyperparams,
        n_envs=args.n_envs,
        eval_freq=args.eval_freq,
        tensorboard=args.tensorboard,
        progress_bar=not args.no_progress,
        verbose=args.verbose,
        command=command,
    )
    info = json.loads(stem.with_suffix(".json").read_text())
    print(
        f"trained {args.algo} in {info['train_seconds']} s; best eval reward {info['best_eval_mean_reward']:.1f}"
    )
    print(f"exported {stem}.npz / .json")
    if args.ship:
        ship(stem, args.ship)
        print(f"shipped as agents/shipped/{args.ship}.npz / .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
