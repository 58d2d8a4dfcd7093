import json
import shutil

import ballbeam_gym.agents
import gymnasium as gym
import numpy as np
import pytest
import yaml
from ballbeam_gym.agents.policy import LearnedPolicy, PolicyFileError
from ballbeam_gym.agents.quality import bar_holds
from ballbeam_gym.agents.train import ALGORITHMS, HYPERPARAMS_DIR, train
from numpy.testing import assert_allclose, assert_array_equal
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

from ballbeam_gym.features import features
from ballbeam_gym.lab.rollout import rollout

BEST = "sac"  # the best shipped policy (see the README's table)


def _tiny_hyperparams(algo, tmp_path):
    hp = yaml.safe_load((HYPERPARAMS_DIR / f"{algo}.yml").read_text())["BallBeam-v0"]
    hp.update(n_timesteps=400, n_envs=2)
    if algo == "ppo":
        hp.update(n_steps=64, batch_size=64, n_epochs=1)
    else:
        hp.update(learning_starts=100, batch_size=32, buffer_size=1000, gradient_steps=1)
    path = tmp_path / f"{algo}.yml"
    path.write_text(yaml.safe_dump({"BallBeam-v0": hp}))
    return path


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_training_smoke_run_writes_a_loadable_model(algo, tmp_path):
    out = tmp_path / "run"
    stem = train(algo, None, 0, out, hyperparams=_tiny_hyperparams(algo, tmp_path), eval_freq=200,
                 progress_bar=False, command="pytest smoke")  # fmt: skip
    for name in (
        "policy.npz",
        "policy.json",
        "final_model.zip",
        "best_model.zip",
        "evaluations.npz",
    ):
        assert (out / name).is_file(), name
    policy = ballbeam_gym.agents.load(path=stem)
    meta = json.loads((out / "policy.json").read_text())
    assert meta["algo"] == algo and meta["timesteps"] == 400 and meta["command"] == "pytest smoke"
    # The NumPy export acts like the SB3 model itself (features in, normalised action out).
    model = ALGORITHMS[algo].load(out / "best_model.zip", device="cpu")
    obs = np.random.default_rng(0).uniform(
        [0, -0.3, -0.09, -1, 0.1], [0.4, 0.3, 0.09, 1, 0.3], size=(32, 5)
    )
    sb3_action, _ = model.predict(features(obs), deterministic=True)
    assert_allclose(policy.network(obs), np.clip(sb3_action[:, 0], -1, 1), atol=1e-5)
    u, _ = policy.predict(obs)
    assert u.shape == (32, 1) and np.isfinite(u).all() and np.abs(u).max() <= 12.0


def test_training_is_reproducible_with_a_seed(tmp_path):
    hp = _tiny_hyperparams("ppo", tmp_path)
    a = ballbeam_gym.agents.load(
        path=train("ppo", None, 3, tmp_path / "a", hyperparams=hp, progress_bar=False)
    )
    b = ballbeam_gym.agents.load(
        path=train("ppo", None, 3, tmp_path / "b", hyperparams=hp, progress_bar=False)
    )
    for (wa, ba), (wb, bb) in zip(a.weights, b.weights, strict=True):
        assert_array_equal(wa, wb) and assert_array_equal(ba, bb)


def test_shipped_agents_are_listed():
    assert set(ballbeam_gym.agents.available()) == {
        "ppo",
        "sac",
        "td3",
        "sac-rig",
        "residual-tsfadsc",
    }
    assert ballbeam_gym.agents.policy_names()[:4] == ["dsc", "tsfadsc", "smc", "lqr"]


@pytest.mark.parametrize("name", ballbeam_gym.agents.available())
def test_every_shipped_policy_loads_and_acts_single_batched_and_through_evaluate_policy(name):
    policy = ballbeam_gym.agents.load(name)
    obs = np.array([0.38, 0.0, 0.0, 0.0, 0.2], dtype=np.float32)
    u, state = policy.predict(obs)
    assert u.shape == (1,) and np.isfinite(u).all()
    ub, _ = policy.predict(np.tile(obs, (3, 1)))
    assert ub.shape == (3, 1) and np.isfinite(ub).all()
    kwargs = dict(episode_seconds=0.5)
    single = [
        evaluate_policy(policy, gym.make("BallBeam-v0", case=c, **kwargs), n_eval_episodes=1,
                        return_episode_rewards=True)[0][0]
        for c in (1, 3)
    ]  # fmt: skip
    venv = DummyVecEnv([lambda c=c: gym.make("BallBeam-v0", case=c, **kwargs) for c in (1, 3)])
    rewards, _ = evaluate_policy(policy, venv, n_eval_episodes=2, return_episode_rewards=True)
    assert sorted(rewards) == pytest.approx(sorted(single), rel=1e-9)
    info = ballbeam_gym.agents.info(name)
    assert info["command"].startswith(
        ("python -m ballbeam_gym.agents.train", "python -m ballbeam_gym.agents.rig_train")
    )
    assert info["train_seconds"] <= 1800


def test_best_shipped_policy_meets_the_quality_bar_on_case_1():
    result = bar_holds(rollout(ballbeam_gym.agents.load(BEST), case=1), from_s=8.0)
    assert result["holds"], result


def test_zero_order_hold_equals_the_coarse_env():
    policy_fine = ballbeam_gym.agents.load(BEST, dt=0.001)
    policy_coarse = ballbeam_gym.agents.load(BEST, dt=0.02)
    fine = rollout(policy_fine, case=1, episode_seconds=2.0)
    coarse = rollout(policy_coarse, case=1, episode_seconds=2.0, frame_skip=20)
    assert_allclose(fine.states[::20], coarse.states, rtol=0, atol=1e-12)
    u = fine.inputs[:-1].reshape(-1, 20)
    assert (u == u[:, :1]).all()  # held for 20 ms


def test_hold_requires_a_dividing_period():
    with pytest.raises(ValueError, match="must divide the agent's control period"):
        ballbeam_gym.agents.load(BEST, dt=0.003)


def test_missing_and_corrupt_files_give_clear_errors(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="unknown agent 'a2c'; shipped agents are"):
        ballbeam_gym.agents.load("a2c")
    with pytest.raises(PolicyFileError, match=r"runs/nothing/policy\.npz is missing"):
        ballbeam_gym.agents.load(path="runs/nothing/policy")
    shipped = tmp_path / "shipped"
    shutil.copytree(ballbeam_gym.agents.SHIPPED_DIR, shipped)
    monkeypatch.setattr(ballbeam_gym.agents, "SHIPPED_DIR", shipped)
    (shipped / "sac.npz").write_bytes(b"not a zip file")
    with pytest.raises(
        PolicyFileError,
        match=r"sac\.npz .* corrupt .*python -m ballbeam_gym.agents.train --algo sac",
    ):
        ballbeam_gym.agents.load("sac")
    (shipped / "ppo.npz").unlink()
    with pytest.raises(
        PolicyFileError, match=r"ppo\.npz is missing\. Retrain it with .*--algo ppo"
    ):
        ballbeam_gym.agents.load("ppo")


def test_learned_policy_validates_its_weights():
    with pytest.raises(ValueError, match="do not chain"):
        LearnedPolicy(
            [(np.zeros((4, 6)), np.zeros(4)), (np.zeros((1, 4)), np.zeros(1))],
            "relu",
            "tanh",
            0.02,
            12.0,
        )
    with pytest.raises(ValueError, match="1 output"):
        LearnedPolicy([(np.zeros((2, 5)), np.zeros(2))], "relu", "tanh", 0.02, 12.0)


@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_full_training_reproduces_a_policy_that_balances(algo, tmp_path):
    stem = train(algo, None, 0, tmp_path / algo, progress_bar=False)
    policy = ballbeam_gym.agents.load(path=stem)
    assert bar_holds(rollout(policy, case=1))["holds"]
