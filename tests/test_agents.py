"""The agents: one policy format, one training env, one trainer, one quality check."""

import itertools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from ballbeam_gym.agents import families
from ballbeam_gym.agents.envs import DecisionVecEnv
from ballbeam_gym.agents.export import export
from ballbeam_gym.agents.policy import AgentInterface, AgentPolicy, AgentSpec, PolicyFileError
from ballbeam_gym.agents.quality import check
from ballbeam_gym.agents.train import (
    CONFIG_DIR,
    load_config,
    parse_seeds,
    run_exports,
    ship,
    train,
    train_seed,
)
from numpy.testing import assert_allclose, assert_array_equal
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

from ballbeam_gym import agents
from ballbeam_gym.lab import registry
from ballbeam_gym.lab.rig_study import band_holds
from ballbeam_gym.lab.rollout import rollout, rollout_batch
from ballbeam_gym.sb3 import SB3VecEnv

ROOT = Path(__file__).resolve().parents[1]
BEST = "sac@0"  # the best plain shipped policy
RIG = {"noise": True, "delay_steps": (0, 3)}
#: Every kind of input and output an agent can have.
SPECS = {
    "plain": AgentSpec(observation="last", previous_output=False),
    "lowpass-history": AgentSpec(observation="mean", history=2, action="lowpass", lowpass_alpha=0.3),
    "incremental-both": AgentSpec(observation="both", history=1, action="incremental", max_step_v=1.0),
    "integral": AgentSpec(error_integral=True, history=1),
    "residual": AgentSpec(
        history=1, action="lowpass", lowpass_alpha=0.5, residual_base="tsfadsc",
        residual_bound_v=2.0,
    ),
}  # fmt: skip
#: Makes ``import torch`` (and Stable-Baselines3) fail in a subprocess. Not ``sys.modules["torch"] =
#: None``: SciPy's array-API helpers getattr() whatever that entry holds, and fail on None.
_NO_TORCH = """
import importlib.abc, sys
class _Blocked(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3", "sb3_contrib"):
            raise ImportError(f"{name} is blocked")
sys.meta_path.insert(0, _Blocked())
"""


def _random_policy(spec, seed=0, scale=0.5, dt=0.001, squash="tanh"):
    rng = np.random.default_rng(seed)
    sizes = [AgentInterface(spec, dt).input_size, 16, 16, 1]
    weights = [
        (rng.normal(0.0, scale, (o, i)), rng.normal(0.0, 0.1, o))
        for i, o in itertools.pairwise(sizes)
    ]
    return AgentPolicy(weights, "relu", spec, dt=dt, squash=squash)


def _zeroed(policy):
    weights = [(w.copy(), b.copy()) for w, b in policy.weights]
    weights[-1] = (np.zeros_like(weights[-1][0]), np.zeros_like(weights[-1][1]))
    return AgentPolicy(weights, policy.activation, policy.spec, dt=policy.dt)


# --- the shipped agents ----------------------------------------------------------------------------
#: Issue 22's training time per seed (s).
TRAINING_SECONDS_TARGET = 1800.0
#: Families whose shipped provenance is above the target, and why (docs/agents.md has the numbers).
TRAINING_TIME_MISSES = {
    "sac-rig-v2": "trained beside up to three other runs: 31-33 min of CPU per seed; seed 4 "
    "retrained alone on the idle 2-core machine took 26.4 min, byte-identical weights",
}


def _members():
    return [f"{f}@{s}" for f in agents.available() for s in agents.seeds(f)]


@pytest.mark.parametrize("name", _members())
def test_every_shipped_agent_loads_and_acts_single_batched_and_through_evaluate_policy(name):
    policy = agents.load(name)
    # an agent of BallBeam-v0's five values, or of v1's seven (the setpoint's derivatives)
    width = policy.spec.observation_width
    env_id = "BallBeam-v0" if width == 5 else "BallBeam-v1"
    obs = np.array([0.38, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0][:width], dtype=np.float32)
    u, state = policy.predict(obs)
    assert u.shape == (1,) and np.isfinite(u).all()
    ub, _ = policy.predict(np.tile(obs, (3, 1)))
    assert ub.shape == (3, 1) and np.isfinite(ub).all()
    kwargs = dict(episode_seconds=0.5)
    single = [
        evaluate_policy(policy, gym.make(env_id, case=c, **kwargs), n_eval_episodes=1,
                        return_episode_rewards=True)[0][0]
        for c in (1, 3)
    ]  # fmt: skip
    venv = DummyVecEnv([lambda c=c: gym.make(env_id, case=c, **kwargs) for c in (1, 3)])
    rewards, _ = evaluate_policy(policy, venv, n_eval_episodes=2, return_episode_rewards=True)
    assert sorted(rewards) == pytest.approx(sorted(single), rel=1e-9)
    info = agents.info(name)
    assert info["timesteps"] > 0
    # issue 22's target: at most 30 minutes per seed; a family timed above it is named above
    family = name.split("@")[0]
    if family in TRAINING_TIME_MISSES:
        assert info["train_cpu_seconds"] > TRAINING_SECONDS_TARGET  # the record still says so
    else:
        assert info["train_seconds"] <= TRAINING_SECONDS_TARGET


@pytest.mark.parametrize("family", agents.available())
def test_shipped_agents_load_and_run_without_torch(family):
    code = _NO_TORCH + (
        "import numpy as np\n"
        "from ballbeam_gym import agents\n"
        f"p = agents.load({family + '@0'!r})\n"
        "o = np.array([0.38, 0, 0, 0, 0.2, 0, 0], dtype=np.float32)[: p.spec.observation_width]\n"
        "u, s = p.predict(o)\n"
        "ub, sb = p.predict(np.tile(o, (3, 1)))\n"
        "assert u.shape == (1,) and ub.shape == (3, 1) and np.isfinite(ub).all()\n"
        "assert not any(m.split('.')[0] == 'torch' for m in sys.modules)\n"
        "print(float(u[0]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert abs(float(done.stdout.split()[-1])) <= 12.0


def test_a_family_is_named_by_its_seeds():
    assert agents.seeds("sac") == registry.family_seeds("sac")
    with pytest.raises(ValueError, match=r"family of 1 seed\(s\) \(0,\); load one as 'sac@0'"):
        agents.load("sac")
    with pytest.raises(ValueError, match=r"'sac' has no seed 7; its seeds are \(0,\)"):
        agents.load("sac@7")
    with pytest.raises(ValueError, match="unknown agent family 'a2c'; shipped families are"):
        agents.load("a2c@0")


def test_best_plain_agent_meets_the_band_on_case_1():
    result = band_holds(rollout(agents.load(BEST), case=1), from_s=8.0)
    assert result["holds"], result


def test_zero_order_hold_equals_the_coarse_env():
    fine = rollout(agents.load(BEST, dt=0.001), case=1, episode_seconds=2.0)
    coarse = rollout(agents.load(BEST, dt=0.02), case=1, episode_seconds=2.0, frame_skip=20)
    assert_allclose(fine.states[::20], coarse.states, rtol=0, atol=1e-12)
    u = fine.inputs[:-1].reshape(-1, 20)
    assert (u == u[:, :1]).all()  # held for 20 ms


def test_hold_requires_a_dividing_period():
    with pytest.raises(
        ValueError,
        match=r"must divide the agent's control period 0.02 s.*dt = 0.001, 0.002, 0.004, 0.005, 0.01, 0.02",
    ):
        agents.load(BEST, dt=0.003)


def test_missing_and_corrupt_files_give_clear_errors(tmp_path, monkeypatch):
    with pytest.raises(PolicyFileError, match=r"runs/nothing/policy\.npz is missing"):
        agents.load(path="runs/nothing/policy")
    shipped = tmp_path / "shipped"
    shutil.copytree(families.SHIPPED_DIR, shipped)
    monkeypatch.setattr(families, "SHIPPED_DIR", shipped)
    (shipped / "sac" / "0.npz").write_bytes(b"not a zip file")
    with pytest.raises(PolicyFileError, match=r"0\.npz .* corrupt .*--config sac --seeds 0"):
        agents.load("sac@0")
    meta = shipped / "ppo" / "0.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "layers": 10**8}))
    with pytest.raises(PolicyFileError, match=r"layers must be an integer in \[1, 64\]"):
        agents.load("ppo@0")


# --- the policy and its interface ------------------------------------------------------------------
@pytest.mark.parametrize("kind", sorted(SPECS))
def test_batched_predict_equals_row_by_row(kind):
    policy = _random_policy(SPECS[kind])
    rng = np.random.default_rng(1)
    n, steps = 3, 70
    obs = rng.uniform([0.05, -0.2, -0.08, -1.0, 0.1], [0.35, 0.2, 0.08, 1.0, 0.3], (steps, n, 5))
    starts = np.zeros((steps, n), dtype=bool)
    starts[0] = True
    starts[33, 1] = True  # a row that starts a new episode within a hold
    state, rows = None, [None] * n
    for k in range(steps):
        u, state = policy.predict(obs[k], state=state, episode_start=starts[k])
        for i in range(n):
            ui, rows[i] = policy.predict(
                obs[k, i], state=rows[i], episode_start=starts[k, i : i + 1]
            )
            assert_array_equal(ui, u[i])
            assert_array_equal(rows[i][0], state[i])
    assert policy.state_dict(state).keys() == set(policy.state_fields)


@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_a_rows_action_does_not_depend_on_its_batch(activation):
    """The network's rows are matrix-vector products: each row equals itself alone, bit for bit."""
    rng = np.random.default_rng(3)
    spec = AgentSpec()
    width = AgentInterface(spec, 0.001).input_size
    # the dagger agents' hidden widths: a BLAS matrix product sums these in another order
    sizes = [width, 256, 256, 1]
    weights = [(rng.normal(0.0, 0.2, (o, i)), rng.normal(0.0, 0.1, o))
               for i, o in itertools.pairwise(sizes)]  # fmt: skip
    policy = AgentPolicy(weights, activation, spec, squash="tanh")
    x = rng.normal(0.0, 1.0, (203, width))
    batch = policy.network(x)
    alone = np.array([policy.network(x[i : i + 1])[0] for i in range(len(x))])
    assert_array_equal(batch, alone)
    assert_array_equal(policy.network(x[57:190]), batch[57:190])


@pytest.mark.parametrize("kind", sorted(SPECS))
def test_training_env_computes_what_the_policy_runs(kind):
    """The training env driven by the exported network gives the rollout's decisions, bit for bit."""
    policy = _random_policy(SPECS[kind])
    kwargs = dict(randomize_ball=True, target="random", randomize_motor=0.15, episode_seconds=1.0)
    n = 3
    env = DecisionVecEnv(SB3VecEnv.make(n, rig=RIG, frame_skip=1, **kwargs), policy.interface)
    env.seed(5)
    x = env.reset()
    held, ended = [], np.zeros(n, dtype=bool)
    for _ in range(50):  # one 1 s episode per row, or less when the ball leaves the beam
        a = policy.network(x)
        held.append(np.where(ended, np.nan, policy.interface.output(a, env._rows[:, 2])))
        env.step_async(a.reshape(n, 1))
        x, _, dones, _ = env.step_wait()
        ended |= dones
    assert ended.all()
    for i, traj in enumerate(rollout_batch(policy, n, seed=5, rig=RIG, **kwargs)):
        decisions = traj.diagnostics["y"][:-1:20]
        assert_array_equal(decisions, np.array(held)[: len(decisions), i])


def test_an_episode_that_ends_inside_a_hold_restarts_at_a_decision():
    spec = AgentSpec(observation="last", previous_output=False)
    full_tilt = AgentPolicy([(np.zeros((1, 5)), np.array([5.0]))], "identity", spec)  # +12 V
    venv = SB3VecEnv.make(1, rig=RIG, frame_skip=1, x0=[0.2, 0.0, 0.0, 0.0])
    env = DecisionVecEnv(venv, full_tilt.interface)
    env.seed(0)
    x = env.reset()
    for _ in range(200):
        env.step_async(full_tilt.network(x))
        x, rewards, dones, infos = env.step_wait()
        if dones.any():
            break
    assert dones[0] and infos[0]["end_step_ms"] < 20  # the ball ran off the beam within a hold
    assert not infos[0]["TimeLimit.truncated"] and infos[0]["terminal_observation"].shape == (5,)
    assert rewards[0] < -99.0  # the termination penalty in full
    assert_array_equal(venv.venv.unwrapped.t, [0.0])  # a new episode, at its first decision
    assert_allclose(x[:, 0], 0.0, atol=0.02)  # it starts at y_d


def test_hold_must_divide_the_episode():
    venv = SB3VecEnv.make(1, frame_skip=1, episode_seconds=1.01)
    with pytest.raises(ValueError, match="whole number of the agent's"):
        DecisionVecEnv(venv, AgentInterface(AgentSpec()))


@pytest.mark.parametrize("name", ["residual-tsfadsc@0", "random"])
def test_residual_correction_stays_within_its_bound(name):
    if name == "random":
        policy = _random_policy(SPECS["residual"], scale=5.0)  # saturating actions
    else:
        policy = agents.load(name)
    bound = policy.spec.residual_bound_v
    for traj in rollout_batch(policy, 2, options={"case": [1, 3]}, rig=RIG, episode_seconds=3.0):
        y = traj.diagnostics["y"]
        assert np.abs(y).max() <= bound + 1e-12
        u_base = np.clip(traj.diagnostics["u_base"], -12.0, 12.0)
        commanded = np.clip(u_base + y, -12.0, 12.0)
        assert np.all(np.abs(commanded - u_base) <= bound + 1e-9)


def test_zeroed_correction_is_its_base_controller():
    residual = _zeroed(agents.load("residual-tsfadsc@0"))
    kwargs = dict(options={"case": [1, 2, 3, 4]}, rig=RIG, seed=3, episode_seconds=4.0)
    mine = rollout_batch(residual, 4, **kwargs)
    base = rollout_batch(registry.make("tsfadsc"), 4, **kwargs)
    for a, b in zip(mine, base, strict=True):
        assert_array_equal(a.inputs, b.inputs)
        assert_array_equal(a.states, b.states)
        assert_array_equal(a.diagnostics["y"], 0.0)
    single = rollout(residual, case=1, episode_seconds=0.5)
    reference = rollout(registry.make("tsfadsc"), case=1, episode_seconds=0.5)
    assert_allclose(single.inputs, reference.inputs, rtol=0, atol=1e-6)  # float path vs arrays


@pytest.mark.parametrize("squash", ["tanh", "clip"])
def test_files_round_trip(tmp_path, squash):
    spec = SPECS["residual"] if squash == "tanh" else SPECS["plain"]
    policy = _random_policy(spec, squash=squash)
    policy.metadata.update(algo="sac", command="pytest")
    policy.save(tmp_path / "p")
    loaded = agents.load(path=tmp_path / "p")
    assert loaded.spec == policy.spec and loaded.squash == squash
    obs = np.random.default_rng(0).uniform(0, 0.3, (4, 5))
    assert_allclose(loaded.predict(obs)[0], policy.predict(obs)[0], atol=1e-4)
    meta = json.loads((tmp_path / "p.json").read_text())
    meta["spec"]["action"] = "bang-bang"
    (tmp_path / "p.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError, match="unknown action 'bang-bang'"):
        agents.load(path=tmp_path / "p")
    (tmp_path / "p.npz").unlink()
    with pytest.raises(PolicyFileError, match=r"p\.npz is missing"):
        AgentPolicy.from_files(tmp_path / "p")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"action": "lowpass", "lowpass_alpha": 0.0}, "lowpass_alpha"),
        ({"residual_base": "tsfadsc"}, "residual_bound_v"),
        ({"residual_bound_v": 1.0}, "need a residual_base"),
        ({"history": 10**8}, r"history must be an integer .*100"),
        ({"history": True}, "history must be an integer"),
        ({"agent_dt": 1e9}, r"agent_dt must be a finite control period in \(0, 1\] s"),
        ({"agent_dt": True}, "agent_dt must be a finite control period"),
        ({"u_max": "12"}, "u_max must be a finite real number"),
        ({"error_integral": 1}, "error_integral"),
    ],
)
def test_spec_checks_its_fields(kwargs, message):
    with pytest.raises(ValueError, match=message):
        AgentSpec(**kwargs)


def test_a_residual_base_must_be_a_registered_policy_with_state_rows():
    with pytest.raises(ValueError, match="no policy is registered as 'nope'"):
        AgentInterface(AgentSpec(residual_base="nope", residual_bound_v=1.0))
    assert AgentInterface(AgentSpec(residual_base="smc", residual_bound_v=1.0)).base is not None
    with pytest.raises(ValueError, match="unknown spec field"):
        AgentSpec.from_dict({"observation": "mean", "colour": "pink"})


# --- the trainer -----------------------------------------------------------------------------------
def _tiny_config(name):
    cfg = load_config(name)
    cfg["n_envs"] = 2
    cfg["env_kwargs"]["episode_seconds"] = 1.0
    cfg["validation_per_category"] = 1
    kwargs = cfg["algo_kwargs"]
    if cfg["algo"] == "ppo":
        kwargs.update(n_steps=64, batch_size=64, n_epochs=1)
    else:
        kwargs.update(learning_starts=100, batch_size=32, buffer_size=2000, gradient_steps=1)
    return cfg


#: The configs whose short run is in the default test run (one on-policy, one off-policy); the
#: others' (residual-tsfadsc alone takes 85 s) run with -m slow.
QUICK_CONFIGS = ("ppo", "td3")


@pytest.mark.parametrize(
    "name",
    [
        n if n in QUICK_CONFIGS else pytest.param(n, marks=pytest.mark.slow)
        for n in sorted(p.stem for p in CONFIG_DIR.glob("*.yml"))
        if load_config(n)["algo"] != "dagger"  # no SB3 model: tests/test_dagger.py
        and "init" not in load_config(n)  # starts from a shipped actor: tests/test_finetune.py
    ],
)
def test_short_training_run_of_each_config_exports_what_the_model_does(name, tmp_path):
    cfg = _tiny_config(name)
    stem = train_seed(
        cfg, 0, tmp_path / "run", timesteps=400, eval_freq=200, command="pytest",
        validation_seconds=0.5,
    )  # fmt: skip
    for f in ("policy.npz", "policy.json", "final_model.zip", "best_model.zip", "validation.json"):
        assert (tmp_path / "run" / f).is_file(), f
    policy = agents.load(path=stem)
    meta = json.loads(stem.with_suffix(".json").read_text())
    assert meta["timesteps"] == 400 and meta["command"] == "pytest" and meta["evaluations"] == 2
    assert meta["config"]["agent"] == cfg["agent"] and meta["seed"] == 0
    # the training's decisions and the validation episodes' simulated seconds (10 of 0.5 s, twice)
    assert meta["budget_env_s"] == pytest.approx(400 * 0.02 + 2 * 10 * 0.5)
    log = json.loads((tmp_path / "run" / "validation.json").read_text())
    assert [e["timesteps"] for e in log] == [200, 400] and len(log[0]["J"]) == 10
    assert meta["best_validation_mean_J"] == min(e["mean_J"] for e in log)
    from ballbeam_gym.agents.train import _algorithm

    model = _algorithm(cfg["algo"]).load(tmp_path / "run" / "best_model.zip", device="cpu")
    x = np.random.default_rng(0).uniform(-1, 1, (16, policy.interface.input_size))
    expected, _ = model.predict(x.astype(np.float32), deterministic=True)
    assert_allclose(policy.network(x), np.clip(expected[:, 0], -1, 1), atol=1e-5)
    again = export(model, policy.spec)
    assert_allclose(again.network(x), policy.network(x), atol=1e-6)


def test_every_config_trains_on_the_common_distribution():
    from ballbeam_gym.agents.train import environment

    from ballbeam_gym.lab.distribution import ENV_KWARGS, RIG

    for path in CONFIG_DIR.glob("*.yml"):
        cfg = load_config(path)
        env_kwargs, rig = environment(cfg)
        assert cfg["distribution"] == "common" and rig == RIG, path.name
        assert {k: env_kwargs[k] for k in ENV_KWARGS} == ENV_KWARGS, path.name
        assert env_kwargs["observation"] == "v1" and cfg["quality"] in ("plain", "rig")


def test_a_seed_alone_and_in_a_family_train_the_same_weights(tmp_path):
    cfg = _tiny_config("ppo")
    short = dict(timesteps=256, eval_freq=128, validation_seconds=0.2)
    stems = train(cfg, [3, 4], tmp_path / "two", **short)
    alone = train_seed(cfg, 3, tmp_path / "alone", **short)
    a, b = AgentPolicy.from_files(stems[3]), AgentPolicy.from_files(alone)
    for (wa, ba), (wb, bb) in zip(a.weights, b.weights, strict=True):
        assert_array_equal(wa, wb)
        assert_array_equal(ba, bb)
    assert not all(
        np.array_equal(w3, w4)
        for (w3, _), (w4, _) in zip(
            a.weights, AgentPolicy.from_files(stems[4]).weights, strict=True
        )
    )


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("0-4", [0, 1, 2, 3, 4]), ("3", [3]), ("0,2,7", [0, 2, 7]), ("1-2,2", [1, 2])],
)
def test_seed_lists(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "-1", "4-2", "0-1000", "1.5"])
def test_bad_seed_lists_are_refused(text):
    with pytest.raises(ValueError, match="seed"):
        parse_seeds(text)


def test_shipping_refuses_a_worse_agent_and_an_unevaluated_one(tmp_path):
    folder = tmp_path / "shipped"
    shutil.copytree(families.SHIPPED_DIR / "sac", folder / "sac")
    before = {p.name: p.read_bytes() for p in (folder / "sac").iterdir()}
    bad = _random_policy(AgentSpec(observation="last", previous_output=False))
    bad.metadata.update(evaluations=1, timesteps=1, eval_freq=1)
    bad.save(tmp_path / "bad" / "policy")
    with pytest.raises(ValueError, match=r"not shipped \(--force ships anyway\)"):
        ship({0: tmp_path / "bad" / "policy"}, "sac", "plain", folder=folder)
    never = _random_policy(AgentSpec(observation="last", previous_output=False))
    never.metadata.update(evaluations=0, timesteps=100, eval_freq=25000)
    never.save(tmp_path / "never" / "policy")
    with pytest.raises(ValueError, match="never evaluated"):
        ship({0: tmp_path / "never" / "policy"}, "sac", "plain", folder=folder, force=True)
    assert {p.name: p.read_bytes() for p in (folder / "sac").iterdir()} == before
    # forced, it ships, and the shipped JSON says which bar it failed
    ship({0: tmp_path / "bad" / "policy"}, "sac", "plain", folder=folder, force=True)
    record = json.loads((folder / "sac" / "0.json").read_text())["shipping"]
    assert record["bar"] == "plain" and not record["holds"] and record["forced"]
    assert record["passed"] < record["checks"] and record["summary"].startswith("plain bar fails")
    assert (folder / "sac" / "0.npz").read_bytes() == (tmp_path / "bad" / "policy.npz").read_bytes()
    assert families.load(path=folder / "sac" / "0").metadata["shipping"] == record


def _finished_run(folder, seeds, config, complete=True):
    """A results folder as ``ballbeam-train`` leaves it: run.json and one export per seed."""
    for seed in seeds:
        policy = _random_policy(AgentSpec(observation="last", previous_output=False), seed=seed)
        policy.metadata.update(config=config, evaluations=1, timesteps=1, eval_freq=1)
        policy.save(folder / str(seed) / "policy")
    record = {"tool": "train", "complete": complete, "config": config["name"], "seeds": seeds}
    (folder / "run.json").write_text(json.dumps(record))
    return folder


def test_the_seeds_of_finished_runs_ship_as_one_family(tmp_path):
    cfg = {"name": "sac", "algo": "sac", "quality": "plain"}
    a = _finished_run(tmp_path / "a", [0, 1], cfg)
    b = _finished_run(tmp_path / "b", [2], cfg)
    stems, config = run_exports([a, b])
    assert stems == {0: a / "0" / "policy", 1: a / "1" / "policy", 2: b / "2" / "policy"}
    assert config == cfg
    other = _finished_run(tmp_path / "other", [3], {**cfg, "quality": "rig"})
    with pytest.raises(ValueError, match=r"other was trained with another config than .*a"):
        run_exports([a, other])
    with pytest.raises(ValueError, match=r"seed 2 is in .*b and in .*b"):
        run_exports([b, b])
    half = _finished_run(tmp_path / "half", [4], cfg, complete=False)
    with pytest.raises(ValueError, match="half is not a finished ballbeam-train run"):
        run_exports([half])
    (a / "1" / "policy.npz").unlink()
    with pytest.raises(ValueError, match=r"seed 1 has no export"):
        run_exports([a])
    # the command line: --from needs --ship, refuses --config, ships nothing on a bad run
    before = sorted(p.name for p in families.SHIPPED_DIR.rglob("*"))
    for extra, code, message in [
        ([], 2, "give --ship FAMILY"),
        (["--ship", "sac", "--config", "sac"], 2, "no --config or --timesteps"),
        (["--ship", "sac"], 1, "is not a finished ballbeam-train run"),
    ]:
        done = subprocess.run(
            [sys.executable, "-m", "ballbeam_gym.agents.train", "--from", str(half), *extra],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert done.returncode == code and message in done.stderr, done.stderr
    assert sorted(p.name for p in families.SHIPPED_DIR.rglob("*")) == before


@pytest.mark.slow  # 33-52 s each: whole rig episodes of two agents
@pytest.mark.parametrize("name", ["sac-rig@0", "residual-tsfadsc@0"])
def test_shipped_rig_agents_meet_the_rig_bar(name):
    quality = check(agents.load(name), "rig")
    assert quality.holds, quality.summary()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ppo", "sac", "td3"])
def test_full_training_reproduces_a_policy_that_balances(name, tmp_path):
    stem = train_seed(load_config(name), 0, tmp_path / name)
    assert band_holds(rollout(agents.load(path=stem), case=1))["holds"]


def test_the_benchmarks_decision_cost_times_the_decision_calls():
    import time

    from ballbeam_gym.lab.benchmark import decision_cost

    policy = agents.load("sac-rig@0")
    network = policy.network

    def slow(x):
        time.sleep(0.002)  # only decisions run the network
        return network(x)

    policy.network = slow
    cost = decision_cost(policy, policy.hold, calls=200, repeats=1)
    assert cost["decision_us"] >= 2000 and cost["p99_decision_us"] >= 2000
    assert cost["all_us"] < 2000  # the median call is a hold
