"""RL fine-tuning from the imitation's weights (ballbeam_gym.agents.finetune, issue 23)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from ballbeam_gym.agents import families
from ballbeam_gym.agents.export import export
from ballbeam_gym.agents.finetune import (
    InitSettings,
    freeze_actor,
    initial_policy,
    load_actor,
    policy_kwargs,
)
from ballbeam_gym.agents.policy import AgentPolicy, AgentSpec
from ballbeam_gym.agents.train import CONFIG_DIR, _algorithm, load_config, make_envs
from numpy.testing import assert_array_equal


def _config(tmp_path, **changes):
    cfg = yaml.safe_load((CONFIG_DIR / "dagger-ppo.yml").read_text())
    cfg["algo_kwargs"].update(n_steps=64, batch_size=64, n_epochs=2)
    cfg.update(n_envs=2, n_timesteps=384, eval_freq=128)
    cfg["init"]["critic_decisions"] = 128
    cfg.update(changes)
    path = tmp_path / "tiny-finetune.yml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _model(cfg, seed=0):
    env, interface = make_envs(cfg, 2, seed)
    student = initial_policy(InitSettings.from_dict(cfg["init"]), seed, interface.spec)
    kwargs = {**cfg["algo_kwargs"], "n_steps": 64, "batch_size": 64}
    model = _algorithm("ppo")(
        "MlpPolicy", env, seed=seed, device="cpu",
        policy_kwargs=policy_kwargs(student, cfg["policy_kwargs"]), **kwargs,
    )  # fmt: skip
    load_actor(model, student)
    return model, student, interface


def test_the_shipped_config_starts_from_the_dagger_students_interface():
    cfg = load_config("dagger-ppo")
    spec = AgentSpec.from_dict(cfg["agent"])
    for seed in families.seeds("dagger"):
        assert families.load("dagger", seed=seed).spec == spec


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"algo": "sac"}, r"init block needs algo in \['ppo'\], not 'sac'"),
        ({"init": {"critic_decisions": 5}}, r"init needs a family"),
        (
            {"init": {"family": "dagger", "critics": 5}},
            r"takes only \['family', 'critic_decisions'\]",
        ),
        ({"init": {"family": "dagger", "critic_decisions": -1}}, r"critic_decisions"),
    ],
)
def test_bad_init_blocks_are_refused_at_load(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        load_config(_config(tmp_path, **changes))


def test_an_initial_actor_of_another_interface_is_refused_by_name():
    spec = AgentSpec(reference_rates=True, observation="last", previous_output=False)
    with pytest.raises(ValueError, match=r"dagger@0 reads another interface .*'history'"):
        initial_policy(InitSettings("dagger"), 0, spec)
    with pytest.raises(ValueError, match=r"no seed 7; its seeds are \(0, 1, 2, 3, 4\)"):
        initial_policy(InitSettings("dagger"), 7, spec)


def test_ppo_started_from_a_student_exports_as_that_student(tmp_path):
    model, student, interface = _model(load_config(_config(tmp_path)))
    x = np.random.default_rng(0).normal(size=(200, interface.input_size))
    exported = export(model, interface.spec)
    assert_array_equal(exported.network(x), student.network(x))
    assert exported.squash == student.squash == "clip"


def test_the_frozen_actor_does_not_move_while_the_critic_learns(tmp_path):
    model, student, interface = _model(load_config(_config(tmp_path)))
    before = {n: p.detach().clone() for n, p in model.policy.named_parameters()}
    freeze_actor(model, True)
    model.learn(128)
    moved = {n for n, p in model.policy.named_parameters() if (p.detach() != before[n]).any()}
    assert moved and all("value" in n for n in moved), moved
    freeze_actor(model, False)
    model.learn(128, reset_num_timesteps=False)
    moved = {n for n, p in model.policy.named_parameters() if (p.detach() != before[n]).any()}
    assert "action_net.weight" in moved and "log_std" in moved


def test_the_training_command_fine_tunes_seeds_on_the_default_executor(tmp_path):
    path = _config(tmp_path)
    out = tmp_path / "runs"
    done = subprocess.run(
        [sys.executable, "-m", "ballbeam_gym.agents.train", "--config", str(path), "--seeds",
         "0-1", "--out", str(out), "--validation-seconds", "0.5"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    for seed in (0, 1):
        policy = AgentPolicy.from_files(out / str(seed) / "policy")
        meta = policy.metadata
        student = families.load("dagger", seed=seed)
        log = json.loads((out / str(seed) / "validation.json").read_text())
        # the student is scored first; the frozen rollout is not scored again
        assert [e["timesteps"] for e in log] == [0, 256, 384]
        init = meta["init"]
        assert init["family"] == "dagger" and init["seed"] == seed
        assert init["validation_mean_J"] == log[0]["mean_J"]
        assert init["improved"] == (meta["best_validation_mean_J"] < log[0]["mean_J"])
        inherited = student.metadata["budget_env_s"]
        assert init["budget_env_s"] == inherited
        assert meta["budget_env_s"] == pytest.approx(384 * 0.02 + 3 * 30 * 0.5 + inherited)
        if not init["improved"]:
            for (w, b), (ws, bs) in zip(policy.weights, student.weights, strict=True):
                assert_array_equal(w, ws)
                assert_array_equal(b, bs)


def test_seeds_the_initial_family_lacks_are_refused_before_any_work(tmp_path):
    out = tmp_path / "runs"
    done = subprocess.run(
        [sys.executable, "-m", "ballbeam_gym.agents.train", "--config", str(_config(tmp_path)),
         "--seeds", "3-6", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert "init family 'dagger' has no seed [5, 6]" in done.stderr
    assert not out.exists()
