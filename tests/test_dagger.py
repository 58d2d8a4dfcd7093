"""DAgger with the privileged NMPC teacher (ballbeam_gym.agents.dagger)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from ballbeam_gym.agents.dagger import SEED_BASE, DaggerSettings, Teacher, collect, fit
from ballbeam_gym.agents.policy import AgentInterface, AgentPolicy, AgentSpec
from ballbeam_gym.agents.train import (
    CONFIG_DIR,
    TIMING_FIELDS,
    environment,
    load_config,
    train_seed,
)
from numpy.testing import assert_allclose, assert_array_equal

from ballbeam_gym.lab import registry
from ballbeam_gym.lab.oracle import oracle_options
from ballbeam_gym.lab.suites import get_suite

SPEC = AgentSpec.from_dict(load_config("dagger")["agent"])


def _tiny(tmp_path, **dagger):
    cfg = yaml.safe_load((CONFIG_DIR / "dagger.yml").read_text())
    cfg.update(n_timesteps=200, n_envs=2, validation_per_category=1)
    cfg["env_kwargs"] = {"episode_seconds": 1.0}
    cfg["dagger"] = {**cfg["dagger"], "iterations": 2, "epochs": 2, "net_arch": [16], **dagger}
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ({"beta": [0.5, 0.0]}, "beta must start with 1.0"),
        ({"beta": [1.0, 1.5]}, "beta"),
        ({"iterations": 0}, "iterations"),
        ({"net_arch": []}, "net_arch"),
        ({"activation": "gelu"}, "unknown activation 'gelu'; valid are"),
        ({"horizon": 15}, r"unknown dagger settings \['horizon'\]"),
        ({"learning_rate": -1.0}, "learning_rate"),
    ],
)
def test_bad_settings_are_refused_by_name(block, message):
    with pytest.raises(ValueError, match=message):
        DaggerSettings.from_dict(block)


def test_a_config_with_bad_settings_is_refused_at_load(tmp_path):
    cfg = yaml.safe_load((CONFIG_DIR / "dagger.yml").read_text())
    cfg["dagger"]["epochs"] = 0
    (tmp_path / "bad.yml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(ValueError, match=r"bad\.yml: dagger: .*epochs"):
        load_config(tmp_path / "bad.yml")
    sac = yaml.safe_load((CONFIG_DIR / "sac.yml").read_text())
    sac["dagger"] = {}
    (tmp_path / "sac.yml").write_text(yaml.safe_dump(sac))
    with pytest.raises(ValueError, match="a dagger block needs algo: dagger"):
        load_config(tmp_path / "sac.yml")


def test_beta_repeats_its_last_value():
    s = DaggerSettings(iterations=5, beta=(1.0, 0.5))
    assert [s.beta_at(i) for i in range(5)] == [1.0, 0.5, 0.5, 0.5, 0.5]


def test_the_collected_episodes_seeds_are_no_suites_seeds():
    # batch b of seed s, row j: SEED_BASE + 1000 s + n_envs b + j, for seeds 0-99 and up to 1000
    # decisions per row: far below SEED_BASE + 100 000 + 1000.
    low, high = SEED_BASE, SEED_BASE + 1000 * 100 + 1000
    for name in ("validation", "test", "stress", "tracking", "holdout"):
        seeds = [e.seed for e in get_suite(name).episodes]
        assert not [s for s in seeds if low <= s < high], name


def test_the_labels_are_the_privileged_nmpcs_voltages():
    """With beta = 1 the episode is driven by the labels, and each label is the NMPC's on the truth."""
    interface = AgentInterface(SPEC, dt=0.001)
    teacher = Teacher(2, horizon=15)
    env_kwargs, rig = environment(load_config("dagger"))
    env_kwargs = {k: v for k, v in env_kwargs.items() if k not in ("observation", "preview_steps")}
    env_kwargs["episode_seconds"] = 0.2
    rng = np.random.default_rng(0)
    seeds = [SEED_BASE + 5, SEED_BASE + 6]
    X, Y, m = collect(interface, teacher, env_kwargs, rig, seeds, 1.0, rng, None)
    assert m == len(X) == len(Y) == 2 * 10 and X.shape[1] == interface.input_size
    assert np.isfinite(X).all() and (np.abs(Y) <= 1.0).all()
    assert teacher.solves == 20
    # Row 0 replayed alone: the NMPC told the plant, on the true (noise-free) v1 observation with
    # the preview, every 20 ms; the rig's measurements only reach the student's inputs.
    import gymnasium as gym

    from ballbeam_gym.wrappers import RigWrapper

    env = RigWrapper(
        gym.make(
            "BallBeam-v1", disable_env_checker=True, preview_steps=16, preview_dt=0.02,
            **env_kwargs,
        ),
        **rig,
    )  # fmt: skip
    _, info = env.reset(seed=seeds[0])
    scenario = env.unwrapped.scenario
    model = "consistent" if scenario.model == "consistent" else "nominal"
    nmpc = registry.make("nmpc", dt=0.02, **{**oracle_options(model), "horizon": 15})
    nmpc.set_plant(scenario.params.with_ball(scenario.ball))
    truth, state, labels = info["true_observation"], None, []
    for k in range(10):
        u, state = nmpc.predict(truth, state, episode_start=np.array([k == 0]))
        labels.append(float(np.clip(u[0] / SPEC.u_max, -1, 1)))
        for _ in range(20):
            _, _, term, trunc, info = env.step(np.float32(u).reshape(1))
        truth = info["true_observation"]
    rows0 = Y.reshape(10, 2)[:, 0]
    assert_allclose(rows0, labels, atol=1e-6)


def test_fitting_reduces_the_imitation_error():
    from ballbeam_gym.agents.dagger import _Network

    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (2000, 6)).astype(np.float32)
    Y = np.tanh(X @ np.array([0.5, -0.3, 0.2, 0.0, 0.1, -0.4], dtype=np.float32))
    net = _Network(6, DaggerSettings(net_arch=(32,), learning_rate=3e-3), seed=0)
    first = fit(net, X, Y, 1, rng)
    last = fit(net, X, Y, 30, rng)
    assert last < 0.2 * first
    # the NumPy policy runs the torch network's function
    policy = net.policy(AgentSpec(observation="last", previous_output=True))  # 5 + 1 inputs
    import torch

    with torch.no_grad():
        expected = net.module(torch.from_numpy(X[:50])).numpy()[:, 0]
    assert_allclose(policy.network(X[:50]), np.clip(expected, -1, 1), atol=1e-5)


def test_a_short_run_exports_a_policy_with_its_budget_and_is_reproducible(tmp_path):
    path = _tiny(tmp_path)
    cfg = load_config(path)
    runs = []
    for name in ("a", "b"):
        stem = train_seed(cfg, 2, tmp_path / name, command="pytest", validation_seconds=0.5)
        runs.append(stem)
    a, b = (AgentPolicy.from_files(s) for s in runs)
    for (wa, ba), (wb, bb) in zip(a.weights, b.weights, strict=True):
        assert_array_equal(wa, wb)
        assert_array_equal(ba, bb)
    meta = [json.loads(s.with_suffix(".json").read_text()) for s in runs]
    for m in meta:
        for key in TIMING_FIELDS:
            m.pop(key)
    assert meta[0] == meta[1]
    m = meta[0]
    # two iterations of one batch of two 1 s episodes (50 decisions each), ten validation
    # episodes of 0.5 s after each iteration
    assert m["algo"] == "dagger" and m["timesteps"] == 200 and m["teacher"]["solves"] == 200
    assert [h["beta"] for h in m["dagger"]] == [1.0, 0.5]
    assert m["budget_env_s"] == pytest.approx(200 * 0.02 + 2 * 10 * 0.5)
    assert m["best_validation_mean_J"] == min(h["validation_mean_J"] for h in m["dagger"])
    log = json.loads((tmp_path / "a" / "validation.json").read_text())
    assert [e["timesteps"] for e in log] == [100, 200]
    assert not (tmp_path / "a" / "best_model.zip").exists()  # no SB3 model: nothing to unpickle


def test_the_training_command_trains_dagger_seeds_on_the_default_executor(tmp_path):
    path = _tiny(tmp_path, iterations=1)
    out = tmp_path / "runs"
    done = subprocess.run(
        [sys.executable, "-m", "ballbeam_gym.agents.train", "--config", str(path), "--seeds",
         "0-1", "--out", str(out), "--timesteps", "100", "--validation-seconds", "0.5"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    for seed in (0, 1):
        policy = AgentPolicy.from_files(out / str(seed) / "policy")
        assert policy.metadata["algo"] == "dagger" and policy.metadata["seed"] == seed
        u, _ = policy.predict(np.zeros((3, 7)), None, episode_start=np.ones(3, dtype=bool))
        assert np.isfinite(u).all()


def test_a_budget_beyond_a_seeds_episodes_is_refused_before_any_work(tmp_path):
    cfg = load_config(_tiny(tmp_path))
    with pytest.raises(ValueError, match=r"more than 1000 episodes .* lower n_timesteps"):
        train_seed(cfg, 0, tmp_path / "big", timesteps=1000 * 50 + 1)
    assert not (tmp_path / "big" / "policy.json").exists()
