import numpy as np
import pytest
from numpy.testing import assert_array_equal

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecMonitor

from ballbeam_gym import BallBeamEnv
from ballbeam_gym.sb3 import SB3VecEnv
from ballbeam_gym.vector_env import BallBeamVectorEnv


class ConstantVoltage:
    def __init__(self, u):
        self.u = u

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((len(obs), 1), self.u, dtype=np.float32), state


def test_terminal_observation_and_time_limit_flags():
    venv = SB3VecEnv.make(2, x0=[0.39, 0, 0, 0], episode_seconds=0.2)
    obs = venv.reset()
    assert obs.shape == (2, 5)
    for _ in range(200):
        obs, rewards, dones, infos = venv.step(np.array([[-12.0], [2.2]]))
        if dones.any():
            break
    assert dones[0] and not dones[1]
    assert infos[0]["terminal_observation"][0] > 0.4 and infos[0]["TimeLimit.truncated"] is False
    assert_array_equal(obs[0, :4], np.float32([0.39, 0, 0, 0]))  # already reset
    for _ in range(200):
        obs, rewards, dones, infos = venv.step(np.array([[2.2], [2.2]]))
        if dones[1]:
            break
    assert infos[1]["TimeLimit.truncated"] is True
    assert rewards.dtype == np.float32


def test_seed_and_options_reach_the_rows():
    venv = SB3VecEnv.make(3)
    venv.seed(5)
    venv.set_options({"case": 2})
    obs = venv.reset()
    assert_array_equal(obs[:, 2], np.float32([-0.0873] * 3))
    venv.set_options([{"case": 1}, {"case": 2}, {"case": 3}])
    venv.reset()
    assert [i["case"] for i in venv.reset_infos] == [1, 2, 3]
    venv.seed(5)
    a = SB3VecEnv.make(3)
    a.seed(5)
    assert_array_equal(a.reset(), venv.reset())


def test_requires_same_step_mode():
    with pytest.raises(ValueError, match="SAME_STEP"):
        SB3VecEnv(BallBeamVectorEnv(2))


def test_evaluate_policy_on_the_adapter_matches_the_single_env():
    venv = VecMonitor(SB3VecEnv.make(2, case=1, episode_seconds=0.5))
    mean, std = evaluate_policy(ConstantVoltage(2.15), venv, n_eval_episodes=2)
    env = BallBeamEnv(case=1, episode_seconds=0.5)
    env.reset(seed=0)
    total = 0.0
    while True:
        _, r, term, trunc, _ = env.step(np.array([2.15], dtype=np.float32))
        total += r
        if term or trunc:
            break
    assert mean == pytest.approx(total, rel=1e-6) and std == pytest.approx(0.0, abs=1e-6)


def test_short_ppo_run_on_the_adapter(tmp_path):
    venv = VecMonitor(SB3VecEnv.make(4, frame_skip=20, randomize_ball=True))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    model.save(tmp_path / "ppo")
    loaded = PPO.load(tmp_path / "ppo", device="cpu")
    action, _ = loaded.predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 1) and np.isfinite(action).all()
