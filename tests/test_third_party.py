"""``BallBeam-v0`` with the libraries themselves: RL Zoo, TorchRL, Gymnasium's wrappers, headless pygame.

RL Zoo and TorchRL run in subprocesses: RL Zoo as its command line, TorchRL because importing it
sets the process-wide multiprocessing start method to "spawn" and its vector env runs workers.
"""

import inspect
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3
import yaml
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import RecordVideo, TimeAwareObservation

import ballbeam_gym  # noqa: F401
from ballbeam_gym import BallBeamParams
from ballbeam_gym.dynamics import equilibrium_voltage
from ballbeam_gym.features import FeatureWrapper, features, volts
from ballbeam_gym.vector_env import INFO_KEYS

REPO = Path(__file__).resolve().parents[1]
#: RL Zoo's own hyperparameter files for this env (examples/rl_zoo), one per algorithm.
ZOO_FILES = REPO / "examples" / "rl_zoo"
ALGOS = sorted(p.stem for p in ZOO_FILES.glob("*.yml"))
#: The keys RL Zoo's ExperimentManager takes out of a hyperparameter block before the rest goes to
#: the algorithm (rl_zoo3/exp_manager.py: _preprocess_hyperparams, _preprocess_action_noise).
ZOO_KEYS = {
    "n_envs", "n_timesteps", "normalize", "policy_kwargs", "replay_buffer_class",
    "replay_buffer_kwargs", "monitor_kwargs", "env_kwargs", "frame_stack", "env_wrapper",
    "vec_env_wrapper", "callback", "noise_type", "noise_std",
}  # fmt: skip
#: Overrides of the smoke runs (RL Zoo's -params; the files stay as they are): PPO's 64 envs
#: would collect 16 384 steps before its first update, so 2 here; the off-policy algorithms
#: start learning after 100 steps, not 5000, so that their updates run too.
SMOKE_PARAMS = {"ppo": ["n_envs:2"], "sac": ["learning_starts:100"], "td3": ["learning_starts:100"]}


def _block(algo):
    return yaml.safe_load((ZOO_FILES / f"{algo}.yml").read_text())["BallBeam-v0"]


def _quiet_env(**extra):
    """The environment of a subprocess: one thread per process, no progress bars."""
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **extra}


# --- RL Zoo ------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ALGOS)
def test_every_key_of_the_shipped_files_is_one_rl_zoo_understands(algo):
    block = _block(algo)
    algo_params = set(
        inspect.signature(getattr(stable_baselines3, algo.upper()).__init__).parameters
    )
    unknown = set(block) - ZOO_KEYS - algo_params
    assert not unknown, f"{algo}.yml: RL Zoo would pass {sorted(unknown)} to {algo.upper()}"
    assert block["env_wrapper"] == "ballbeam_gym.features.FeatureWrapper"
    assert block["env_kwargs"]["frame_skip"] == 20


@pytest.fixture(scope="module")
def zoo_runs(tmp_path_factory):
    """Train every shipped file with RL Zoo for 300 steps, the three runs side by side."""
    pytest.importorskip("rl_zoo3")
    folder = tmp_path_factory.mktemp("zoo")
    runs = {}
    for algo in ALGOS:
        command = [
            sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", "BallBeam-v0",
            "--gym-packages", "ballbeam_gym", "--conf-file", f"examples/rl_zoo/{algo}.yml",
            "-n", "300", "--eval-freq", "-1", "-f", str(folder), "--seed", "0", "--device", "cpu",
            "--num-threads", "1", "-params", *SMOKE_PARAMS[algo],
        ]  # fmt: skip
        log = (folder / f"{algo}.log").open("w")
        runs[algo] = (
            subprocess.Popen(
                command, cwd=REPO, env=_quiet_env(), stdout=log, stderr=subprocess.STDOUT
            ),
            log,
        )
    yield folder, runs
    for process, log in runs.values():
        if process.poll() is None:
            process.kill()
        log.close()


@pytest.mark.parametrize("algo", ALGOS)
def test_rl_zoo_trains_each_shipped_file_unchanged(zoo_runs, algo):
    from ballbeam_gym.lab.resolve import resolve_policy

    folder, runs = zoo_runs
    process, log = runs[algo]
    returncode = process.wait(timeout=300)
    log.flush()
    output = (folder / f"{algo}.log").read_text()
    assert returncode == 0, output[-3000:]
    run = folder / algo / "BallBeam-v0_1"
    assert (run / "BallBeam-v0.zip").is_file()
    # RL Zoo kept the file's env kwargs (the training distribution) and its wrapper.
    config = yaml.unsafe_load((run / "BallBeam-v0" / "config.yml").read_text())
    block = _block(algo)
    assert dict(config["env_kwargs"]) == block["env_kwargs"]
    assert config["env_wrapper"] == block["env_wrapper"]
    # The resolver runs the RL Zoo model on raw observations and returns volts.
    policy = resolve_policy(str(run))
    assert policy.kind == "zoo" and policy.batched
    assert policy.provenance["obs"] == "features" and policy.provenance["frame_skip"] == 20
    obs = np.array([0.3, 0.05, -0.02, 0.4, 0.22], dtype=np.float32)
    u, state = policy.predict(obs, episode_start=np.array([True]))
    assert u.shape == (1,) and u.dtype == np.float32 and abs(u[0]) <= 12.0
    model = getattr(stable_baselines3, algo.upper()).load(run / "BallBeam-v0.zip", device="cpu")
    action, _ = model.predict(features(obs), deterministic=True)
    np.testing.assert_allclose(u, volts(action, 12.0), rtol=1e-6)
    held, _ = policy.predict(obs + 0.01, state=state)  # within its 20 ms: the same voltage
    np.testing.assert_array_equal(held, u)


@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
def test_the_feature_wrapper_is_what_the_agents_train_on():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = FeatureWrapper(gym.make("BallBeam-v0", frame_skip=20, backend="python"))
    check_env(env, skip_render_check=True)
    sb3_check_env(env)
    obs, _ = env.reset(seed=0)
    raw, _ = gym.make("BallBeam-v0", frame_skip=20, backend="python").reset(seed=0)
    np.testing.assert_array_equal(obs, features(raw))
    assert env.observation_space.contains(obs) and env.action_space.shape == (1,)
    low, high = env.unwrapped.observation_space.low, env.unwrapped.observation_space.high
    for corner in (
        low,
        high,
        np.where([1, 0, 0, 0, 0], low, high),
        np.where([1, 0, 0, 0, 0], high, low),
    ):
        assert env.observation_space.contains(features(corner))
    _, _, _, _, info = env.step(np.array([-0.25], dtype=np.float32))
    assert info["voltage"] == pytest.approx(-3.0)


# --- TorchRL -----------------------------------------------------------------------------------
TORCHRL_SCRIPT = """
import json
import ballbeam_gym  # registers BallBeam-v0; spawned workers re-import this module

def main():
    from torchrl.envs import GymEnv

    env = GymEnv("BallBeam-v0", num_envs=4)
    try:
        data = env.rollout(10)
    finally:
        env.close()
    print(json.dumps({
        "batch_size": list(data.batch_size),
        "root": sorted(data.keys()),
        "next": sorted(data["next"].keys()),
        "dtypes": {k: str(data["next", k].dtype) for k in data["next"].keys()},
    }))

if __name__ == "__main__":
    main()
"""


def test_torchrl_runs_the_env_in_an_async_vector_env(tmp_path):
    pytest.importorskip("torchrl")
    script = tmp_path / "torchrl_rollout.py"
    script.write_text(textwrap.dedent(TORCHRL_SCRIPT))
    done = subprocess.run(
        [sys.executable, str(script)], cwd=REPO, env=_quiet_env(), capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["batch_size"] == [4, 10]
    for where in ("root", "next"):
        assert set(INFO_KEYS) <= set(result[where]), (where, result[where])
    assert {"observation", "reward", "terminated", "truncated"} <= set(result["next"])
    assert result["dtypes"]["termination"] == "torch.int64"
    assert result["dtypes"]["observation_clipped"] == "torch.bool"


# --- Gymnasium's wrappers ----------------------------------------------------------------------
U_HOLD = np.array([equilibrium_voltage(0.2, 0.0, BallBeamParams().coefficients())])


def test_record_video_writes_the_simulated_time(tmp_path):
    pytest.importorskip("moviepy")
    imageio = pytest.importorskip("imageio.v2")
    env = gym.make(
        "BallBeam-v0",
        render_mode="rgb_array",
        frame_skip=20,
        episode_seconds=2.0,
        x0=[0.2, 0, 0, 0],
        backend="python",
    )
    env = RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True
    )
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, _ = env.step(U_HOLD)
        assert not terminated
        if truncated:
            break
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    reader = imageio.get_reader(video)
    fps = reader.get_meta_data()["fps"]
    frames = reader.count_frames()
    reader.close()
    assert fps == 50  # one frame per 20 ms control period
    assert abs(frames / fps - 2.0) <= 1.0 / fps + 1e-9, (frames, fps)  # the reset's frame too


@pytest.mark.parametrize("frame_skip", [1, 20, 7])
@pytest.mark.parametrize("normalize_time", [False, True])
def test_time_aware_observation_needs_no_argument_and_reaches_the_horizon(
    frame_skip, normalize_time
):
    env = TimeAwareObservation(
        gym.make("BallBeam-v0", frame_skip=frame_skip, x0=[0.2, 0, 0, 0], backend="python"),
        normalize_time=normalize_time,
    )
    horizon = -(-20_000 // frame_skip)
    assert env.spec.max_episode_steps == horizon and env.observation_space.shape == (6,)
    obs, _ = env.reset(seed=0)
    assert obs[-1] == 0.0
    steps = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(U_HOLD)
        steps += 1
        assert not terminated
        if truncated:
            break
    assert steps == horizon
    assert obs[-1] == (1.0 if normalize_time else horizon)


# --- headless machines -------------------------------------------------------------------------
HEADLESS_SCRIPT = """
import gymnasium as gym
import ballbeam_gym
from gymnasium.utils.env_checker import check_env

# The Python backend only spares the Numba compile; it draws the same.
check_env(gym.make("BallBeam-v0", backend="python").unwrapped)  # renders both modes, "human" too
env = gym.make("BallBeam-v0", render_mode="rgb_array", backend="python")
env.reset(seed=0)
assert env.render().shape == (400, 600, 3)
print("done")
"""


def test_check_env_and_rendering_say_nothing_about_audio_displays_or_pygame():
    pytest.importorskip("pygame")
    removed = ("DISPLAY", "WAYLAND_DISPLAY", "XDG_RUNTIME_DIR", "PYGAME_HIDE_SUPPORT_PROMPT")
    env = {k: v for k, v in os.environ.items() if not k.startswith("SDL_") and k not in removed}
    done = subprocess.run(
        [sys.executable, "-c", HEADLESS_SCRIPT], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    assert done.stdout.strip().endswith("done")
    for word in ("alsa", "xdg", "pygame", "sdl"):
        assert word not in output.lower(), output
