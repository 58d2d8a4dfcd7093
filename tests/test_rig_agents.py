import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from ballbeam_gym.agents.policy import LearnedPolicy, PolicyFileError
from ballbeam_gym.agents.rig_policy import (
    RIG_SHIPPED_DIR,
    RigInterface,
    RigPolicy,
    RigSpec,
    load_policy_files,
    load_rig,
    rig_available,
)
from ballbeam_gym.agents.rig_quality import rig_bar
from ballbeam_gym.agents.rig_train import CONFIG_DIR, export_rig, load_config, train
from ballbeam_gym.agents.smooth import RigHoldVecEnv
from ballbeam_gym.controllers import TSFADSC
from numpy.testing import assert_allclose, assert_array_equal

from ballbeam_gym.lab.rollout import rollout, rollout_batch
from ballbeam_gym.sb3 import SB3VecEnv

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ["sac-rig", "residual-tsfadsc"]
RIG = {"noise": True, "delay_steps": (0, 3)}
#: Every kind of input and output a rig agent can have.
SPECS = {
    "direct": RigSpec(observation="last", previous_output=False),
    "lowpass-history": RigSpec(observation="mean", history=2, action="lowpass", lowpass_alpha=0.3),
    "incremental-both": RigSpec(observation="both", history=1, action="incremental", max_step_v=1.0),
    "integral": RigSpec(error_integral=True, history=1),
    "residual": RigSpec(
        history=1, action="lowpass", lowpass_alpha=0.5, residual_base="tsfadsc",
        residual_bound_v=2.0,
    ),
}  # fmt: skip


def _random_policy(spec, seed=0, scale=0.5, dt=0.001):
    rng = np.random.default_rng(seed)
    sizes = [RigInterface(spec, dt).input_size, 16, 16, 1]
    weights = [
        (rng.normal(0.0, scale, (o, i)), rng.normal(0.0, 0.1, o))
        for i, o in itertools.pairwise(sizes)
    ]
    return RigPolicy(weights, "relu", spec, dt=dt)


def _zeroed(policy):
    weights = [(w.copy(), b.copy()) for w, b in policy.weights]
    weights[-1] = (np.zeros_like(weights[-1][0]), np.zeros_like(weights[-1][1]))
    return RigPolicy(weights, policy.activation, policy.spec, dt=policy.dt)


def test_the_new_agents_are_shipped():
    assert set(SHIPPED) <= set(rig_available())
    for name in SHIPPED:
        info = json.loads((RIG_SHIPPED_DIR / f"{name}.json").read_text())
        assert info["format"] == 2 and info["kind"] == "rig"
        assert info["command"].startswith("python -m ballbeam_gym.agents.rig_train")
        assert info["timesteps"] > 0 and info["train_seconds"] > 0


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


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_rig_agents_load_and_run_without_torch(name):
    code = _NO_TORCH + (
        "import numpy as np\n"
        "from ballbeam_gym.agents.rig_policy import load_rig\n"
        f"p = load_rig({name!r})\n"
        "u, s = p.predict(np.array([0.38, 0, 0, 0, 0.2], dtype=np.float32))\n"
        "ub, sb = p.predict(np.tile([0.38, 0, 0, 0, 0.2], (3, 1)))\n"
        "assert u.shape == (1,) and ub.shape == (3, 1) and np.isfinite(ub).all()\n"
        "assert not any(m.split('.')[0] == 'torch' for m in sys.modules)\n"
        "print(float(u[0]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert abs(float(done.stdout.split()[-1])) <= 12.0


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


@pytest.mark.parametrize("kind", sorted(SPECS))
def test_training_env_computes_what_the_policy_runs(kind):
    """The training env driven by the exported network gives the rollout's decisions, bit for bit."""
    policy = _random_policy(SPECS[kind])
    kwargs = dict(randomize_ball=True, target="random", randomize_motor=0.15, episode_seconds=1.0)
    n = 3
    env = RigHoldVecEnv(SB3VecEnv.make(n, rig=RIG, frame_skip=1, **kwargs), policy.interface)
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
    spec = RigSpec(observation="last", previous_output=False)
    full_tilt = RigPolicy([(np.zeros((1, 5)), np.array([5.0]))], "identity", spec)  # +12 V
    venv = SB3VecEnv.make(1, rig=RIG, frame_skip=1, x0=[0.2, 0.0, 0.0, 0.0])
    env = RigHoldVecEnv(venv, full_tilt.interface)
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
        RigHoldVecEnv(venv, RigInterface(RigSpec()))


@pytest.mark.parametrize("name", [*SHIPPED, "random"])
def test_residual_correction_stays_within_its_bound(name):
    policy = load_rig("residual-tsfadsc") if name != "random" else None
    if policy is None:
        policy = _random_policy(SPECS["residual"], scale=5.0)  # saturating actions
    elif policy.spec.residual_base is None:
        pytest.skip(f"{name} is not a residual")
    bound = policy.spec.residual_bound_v
    for traj in rollout_batch(policy, 2, options={"case": [1, 3]}, rig=RIG, episode_seconds=3.0):
        y = traj.diagnostics["y"]
        assert np.abs(y).max() <= bound + 1e-12
        u_base = np.clip(traj.diagnostics["u_base"], -12.0, 12.0)
        commanded = np.clip(u_base + y, -12.0, 12.0)
        assert np.all(np.abs(commanded - u_base) <= bound + 1e-9)


def test_zeroed_correction_is_its_base_controller():
    residual = _zeroed(load_rig("residual-tsfadsc"))
    options = {"case": [1, 2, 3, 4]}
    kwargs = dict(options=options, rig=RIG, seed=3, episode_seconds=4.0)
    mine = rollout_batch(residual, 4, **kwargs)
    base = rollout_batch(TSFADSC(), 4, **kwargs)
    for a, b in zip(mine, base, strict=True):
        assert_array_equal(a.inputs, b.inputs)
        assert_array_equal(a.states, b.states)
        assert_array_equal(a.diagnostics["y"], 0.0)
    single = rollout(residual, case=1, episode_seconds=0.5)
    reference = rollout(TSFADSC(), case=1, episode_seconds=0.5)
    assert_allclose(single.inputs, reference.inputs, rtol=0, atol=1e-6)  # float path vs arrays


def test_files_round_trip_and_dispatch(tmp_path):
    policy = _random_policy(SPECS["residual"])
    policy.metadata.update(algo="sac", command="pytest")
    policy.save(tmp_path / "p")
    loaded = load_policy_files(tmp_path / "p")
    assert isinstance(loaded, RigPolicy) and loaded.spec == policy.spec
    obs = np.random.default_rng(0).uniform(0, 0.3, (4, 5))
    assert_allclose(loaded.predict(obs)[0], policy.predict(obs)[0], atol=1e-4)
    assert isinstance(load_policy_files(ROOT / "agents" / "shipped" / "sac"), LearnedPolicy)
    meta = json.loads((tmp_path / "p.json").read_text())
    meta["rig"]["action"] = "bang-bang"
    (tmp_path / "p.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError, match="unknown action 'bang-bang'"):
        load_policy_files(tmp_path / "p", hint="retrain")
    (tmp_path / "p.npz").unlink()
    with pytest.raises(PolicyFileError, match=r"p\.npz is missing"):
        RigPolicy.from_files(tmp_path / "p")
    with pytest.raises(ValueError, match="unknown rig agent"):
        load_rig("sac")


def test_spec_checks_its_fields():
    with pytest.raises(ValueError, match="lowpass_alpha"):
        RigSpec(action="lowpass", lowpass_alpha=0.0)
    with pytest.raises(ValueError, match="residual_bound_v"):
        RigSpec(residual_base="tsfadsc")
    with pytest.raises(ValueError, match="unknown residual_base"):
        RigSpec(residual_base="smc", residual_bound_v=1.0)
    with pytest.raises(ValueError, match="need a residual_base"):
        RigSpec(residual_bound_v=1.0)
    with pytest.raises(ValueError, match="unknown rig field"):
        RigSpec.from_dict({"observation": "mean", "colour": "pink"})


def _tiny_config(name, tmp_path):
    cfg = load_config(name)
    cfg["n_envs"] = 4
    cfg["env_kwargs"]["episode_seconds"] = 1.0
    cfg["algo_kwargs"].update(
        learning_starts=200, batch_size=32, buffer_size=5000, gradient_steps=1
    )
    return cfg


@pytest.mark.parametrize("name", sorted(p.stem for p in CONFIG_DIR.glob("*.yml")))
def test_short_training_run_of_each_config_exports(name, tmp_path):
    from sb3_contrib import TQC
    from stable_baselines3 import SAC, TD3

    cfg = _tiny_config(name, tmp_path)
    stem = train(cfg, tmp_path / "run", timesteps=2000, eval_freq=1000, command="pytest")
    policy = load_policy_files(stem)
    meta = json.loads(stem.with_suffix(".json").read_text())
    assert isinstance(policy, RigPolicy) and meta["timesteps"] == 2000
    assert meta["command"] == "pytest" and meta["config"]["agent"] == cfg["agent"]
    algo = {"sac": SAC, "td3": TD3, "tqc": TQC}[cfg["algo"]]
    model = algo.load(tmp_path / "run" / "best_model.zip", device="cpu")
    x = np.random.default_rng(0).uniform(-1, 1, (16, policy.interface.input_size))
    expected, _ = model.predict(x.astype(np.float32), deterministic=True)
    assert_allclose(policy.network(x), expected[:, 0], atol=1e-5)
    again = export_rig(model, policy.spec)
    assert_allclose(again.network(x), policy.network(x), atol=1e-6)


def test_every_config_is_valid():
    for path in CONFIG_DIR.glob("*.yml"):
        cfg = load_config(path)
        assert cfg["rig"]["noise"] is True and tuple(cfg["rig"]["delay_steps"]) == (0, 3)
        assert cfg["env_kwargs"]["randomize_motor"] == 0.15
        assert cfg["env_kwargs"]["model_mix"]["consistent"] > 0
        assert yaml.safe_load(path.read_text())["algo"] in ("sac", "td3", "tqc")


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_rig_agents_meet_the_rig_bar(name):
    result = rig_bar(load_rig(name))
    failed = {
        (setting, case): row["checks"]
        for setting in ("rig", "noise")
        for case, row in result[setting].items()
        if not all(row["checks"].values())
    }
    assert result["holds"], failed


@pytest.mark.slow
@pytest.mark.parametrize("name", ["residual-tsfadsc"])  # sac-rig misses it (docs/rig_agents.md)
def test_shipped_rig_agents_holdout_success_overlaps_the_best_classical(name):
    from ballbeam_gym.lab.runner import run_episodes
    from ballbeam_gym.lab.stats import success_interval
    from ballbeam_gym.lab.suites import get_suite

    episodes = get_suite("holdout").episodes

    def interval(policy):
        ok = sum(bool(r.metrics["success"]) for r in run_episodes(policy, episodes))
        return success_interval(ok, len(episodes))

    from ballbeam_gym.agents import make_policy

    low, high = interval(load_rig(name))
    # the best classical controllers on the holdout suite (docs/leaderboard.md): NMPC and the
    # tuned TSFADSC succeed in all 240 episodes, TSFADSC in 233
    best_low = max(interval(make_policy(s))[0] for s in ("nmpc", "tsfadsc-tuned", "tsfadsc"))
    assert high >= best_low, (low, high, best_low)


def _row(policy, setting, case, **values):
    row = dict(
        policy=policy, setting=setting, case=case, holds_band=True, voltage_tv_per_s=10.0,
        control_energy=100.0, beam_rate_settled_rms=0.01,
    )  # fmt: skip
    row.update(values)
    return row


def _study(results, smoothness):
    from ballbeam_gym.agents.rig_report import RigStudy, paper_variants

    from ballbeam_gym.lab.suites import get_suite

    suites = {**paper_variants(), "holdout": get_suite("holdout")}
    return RigStudy({}, suites, results, smoothness, "", "", {1: 100.0, 2: 100.0})


def test_verdicts_say_when_a_learned_policy_misses_a_target():
    from ballbeam_gym.lab.runner import EpisodeResult

    def outcomes(ok, n=240):
        return [EpisodeResult(i, {"success": i < ok}) for i in range(n)]

    smooth = [
        _row("rl", "rig", 1), _row("rl", "rig", 2, voltage_tv_per_s=39.0),
        _row("rl", "noise", 1, control_energy=151.0), _row("rl", "noise", 2, holds_band=False),
        _row("good", "rig", 1), _row("good", "noise", 1, control_energy=149.0),
    ]  # fmt: skip
    results = {
        ("tsfadsc", "holdout"): outcomes(236),
        ("lqr", "holdout"): outcomes(200),
        ("rl", "holdout"): outcomes(200),
        ("good", "holdout"): outcomes(228),
    }
    text = _study(results, smooth).verdicts(["rl", "good"], ["lqr", "tsfadsc"])
    rl, good = text.splitlines()
    assert "200/240" in rl and "against tsfadsc's 236/240" in rl and "misses the target" in rl
    assert "default rig: bar met in 1/2 cases (missed: case 2 tv)" in rl
    assert "rig with noise: bar met in 0/2 cases (missed: case 1 energy; case 2 band)" in rl
    assert "meets the target" in good and "bar met in 1/1" in good and "missed" not in good


def test_rig_study_runs_the_paper_variants_and_marks_misses():
    from ballbeam_gym.agents.rig_report import rig_study

    study = rig_study(["tsfadsc", "sac"], holdout=False)  # sac: the bang-bang agent of format 1
    assert set(study.suites) == {"paper", "paper-noise", "paper-consistent"}
    settings = {(r["policy"], r["setting"]) for r in study.smoothness}
    assert settings == {(p, s) for p in ("tsfadsc", "sac") for s in ("rig", "noise", "consistent")}
    rows = [r for r in study.smoothness if r["policy"] == "tsfadsc" and r["setting"] == "rig"]
    assert [r["case"] for r in rows] == [1, 2, 3, 4] and all(r["holds_band"] for r in rows)
    assert study.reference == {
        r["case"]: r["control_energy"]
        for r in study.smoothness
        if r["policy"] == "tsfadsc" and r["setting"] == "noise"
    }
    assert "| sac | 1 |" in study.smoothness_md and " ×" in study.smoothness_md
    assert "default rig: bar met in 0/4 cases (missed: case 1 tv;" in study.verdicts(
        ["sac"], ["tsfadsc"]
    )
