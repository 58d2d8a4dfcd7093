import numpy as np
import pytest
from numpy.testing import assert_array_equal

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.vec_env import VecMonitor

from ballbeam_gym import BallBeamEnv
from ballbeam_gym.sb3 import SB3VecEnv
from ballbeam_gym.vector_env import BallBeamVectorEnv
from ballbeam_gym.wrappers import RigVectorWrapper, RigWrapper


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


def test_set_options_with_a_bad_option_raises_at_once_and_stores_nothing():
    venv = SB3VecEnv.make(3)
    venv.set_options({"case": 2})
    for bad, message in [
        ({"case": 7}, "valid cases are"),
        ({"speed": 1.0}, "valid options are"),
        ({"reset_mask": [True, False, True]}, "valid options are"),
        ([{"case": 1}, {"case": 2}], "a list of 3 dicts"),
        ([{"case": 1}, {"case": 2}, {"target": 0.2}], "the same option keys"),
        ("case", "a list of 3 dicts"),
    ]:
        with pytest.raises(ValueError, match=message):
            venv.set_options(bad)
    venv.reset()
    assert [i["case"] for i in venv.reset_infos] == [2, 2, 2]  # the last good options
    venv.reset()
    assert [i["case"] for i in venv.reset_infos] == [0, 0, 0]  # used once, as SB3 does


class ProportionalVoltage:
    """Holds the beam and pushes the measured ball towards y_d: the measurements steer the plant."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(obs)
        u = 2.15 + 20.0 * (obs[:, 0] - obs[:, 4]) + 5.0 * obs[:, 1] + 10.0 * obs[:, 2]
        return u.reshape(-1, 1).astype(np.float32), state


RIG = {"noise": True, "delay_steps": (0, 3), "adc_bits": 10}


def test_evaluate_policy_on_the_rig_adapter_matches_single_rig_envs():
    venv = VecMonitor(SB3VecEnv.make(2, rig=RIG, episode_seconds=0.4))
    venv.seed(7)
    rewards, lengths = evaluate_policy(
        ProportionalVoltage(), venv, n_eval_episodes=2, return_episode_rewards=True
    )
    expected = []
    for seed in (7, 8):
        env = RigWrapper(BallBeamEnv(episode_seconds=0.4), **RIG)
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            action, _ = ProportionalVoltage().predict(obs)
            obs, r, term, trunc, _ = env.step(action[0])
            total, done = total + r, term or trunc
        expected.append(total)
    assert lengths == [400, 400]
    assert rewards == pytest.approx(expected, rel=1e-6)


def test_rig_adapter_terminal_observation_is_measured():
    venv = SB3VecEnv.make(2, rig={"adc_bits": 6}, x0=[0.39, 0, 0, 0], episode_seconds=2.0)
    venv.reset()
    assert venv.get_attr("adc_bits") == [6, 6] and venv.get_attr("dt") == [0.001, 0.001]
    for _ in range(1000):
        obs, _, dones, infos = venv.step(np.array([[-12.0], [2.2]]))
        if dones[0]:
            break
    single = RigWrapper(BallBeamEnv(x0=[0.39, 0, 0, 0]), adc_bits=6)
    single.reset(seed=0)
    while True:
        final, _, term, _, info = single.step(np.array([-12.0]))
        if term:
            break
    assert dones[0] and not dones[1] and infos[0]["TimeLimit.truncated"] is False
    assert_array_equal(infos[0]["terminal_observation"], final)
    assert info["true_observation"][0] > 0.4 >= final[0]  # measured: the ADC saturates at l
    assert obs[0, 1] == 0.0  # the reset row's filters restarted
    assert_array_equal(venv.reset_infos[0]["true_observation"][:4], np.float32([0.39, 0, 0, 0]))


def test_rig_adapter_arguments():
    with pytest.raises(ValueError, match="rig must be None or a dict"):
        SB3VecEnv.make(2, rig=True)
    with pytest.raises(ValueError, match="noise must be True or False"):
        SB3VecEnv.make(2, rig={"noise": "yes"})
    with pytest.raises(ValueError, match="SAME_STEP"):
        SB3VecEnv(RigVectorWrapper(BallBeamVectorEnv(2)))


# --- episode statistics, as SB3's Monitor reports them (issue 19) -------------------------------
def test_finished_episodes_are_reported_as_monitor_does():
    venv = SB3VecEnv.make(2, x0=[0.2, 0, 0, 0], episode_seconds=0.05, frame_skip=10)
    venv.reset()
    returns, steps, reported = np.zeros(2), 0, []
    for _ in range(12):
        _, rewards, dones, infos = venv.step(np.full((2, 1), 2.15))
        returns += rewards
        steps += 1
        assert all(
            ("episode" in info) == bool(done) for info, done in zip(infos, dones, strict=True)
        )
        if dones.any():
            reported.append([info["episode"] for info in infos])
            assert [e["l"] for e in reported[-1]] == [steps, steps] == [5, 5]
            assert [e["r"] for e in reported[-1]] == pytest.approx(returns.tolist(), abs=1e-5)
            assert all(e["t"] >= 0.0 for e in reported[-1])
            returns, steps = np.zeros(2), 0
    assert len(reported) == 2  # two episodes of five steps in twelve steps


class _EpisodeCount(BaseCallback):
    """Counts the episodes that end during learning."""

    episodes = 0

    def _on_step(self):
        self.episodes += int(np.sum(self.locals["dones"]))
        return True


class _Records(KVWriter):
    """Keeps every record the logger dumps."""

    def __init__(self):
        self.records = []

    def write(self, key_values, key_excluded, step=0):
        self.records.append(dict(key_values))

    def close(self):
        pass


@pytest.mark.parametrize("wrap", [False, True], ids=["plain", "VecMonitor"])
def test_ppo_logs_episode_returns_once_with_or_without_vecmonitor(wrap):
    venv = SB3VecEnv.make(4, frame_skip=20, episode_seconds=0.1, randomize_ball=True)
    venv = VecMonitor(venv) if wrap else venv
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu")
    records, count = _Records(), _EpisodeCount()
    model.set_logger(Logger(folder=None, output_formats=[records]))
    model.learn(128, callback=count)  # 32 steps of each of 4 envs: 6 episodes of 5 steps each
    assert count.episodes == 24
    assert len(model.ep_info_buffer) == count.episodes  # one entry per episode, never two
    logged = [r for r in records.records if "rollout/ep_rew_mean" in r]
    assert len(logged) == 2 and all(np.isfinite(r["rollout/ep_rew_mean"]) for r in logged)
    assert all(r["rollout/ep_len_mean"] == 5 for r in logged)
