import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from ballbeam_gym.controllers import DSC, LQR, SMC
from ballbeam_gym.controllers.tuned import load_tuned_file, write_tuned
from numpy.testing import assert_allclose, assert_array_equal

import ballbeam_gym  # noqa: F401
from ballbeam_gym.lab import runner
from ballbeam_gym.lab.resolve import PolicySpecError, builtin_names, parse_spec, resolve_policy
from ballbeam_gym.lab.suites import Episode, get_suite

ROOT = Path(__file__).resolve().parents[1]
MODULE = "bb_test_policies"  # written by the fixture below, importable as module:attr
OBS = (
    np.random.default_rng(0)
    .uniform([0.02, -0.3, -0.09, -1.0, 0.1], [0.38, 0.3, 0.09, 1.0, 0.3], size=(16, 5))
    .astype(np.float32)
)
#: A short episode every kind of spec runs end to end: the ball near the setpoint, 0.2 s.
SHORT = Episode(index=0, x0=(0.22, 0.0, 0.0, 0.0), target=0.2, seconds=0.2)

POLICY_MODULE = '''
import numpy as np
from ballbeam_gym.controllers import LQR


class MyController:
    """A class the resolver calls with dt= and the options."""

    def __init__(self, dt, gain=1.0):
        self.inner = LQR(dt=dt)
        self.gain = gain

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        u, state = self.inner.predict(observation, state=state, episode_start=episode_start)
        return u * self.gain, state


def make(dt, **options):
    return MyController(dt, **options)


ready = MyController(dt=0.001)


class OneObservation:
    """LQR that refuses a batch."""

    def __init__(self, dt):
        self.inner = LQR(dt=dt)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if np.ndim(observation) != 1:
            raise ValueError("one observation at a time")
        return self.inner.predict(observation, state=state, episode_start=episode_start)


class TwoActions:
    def __init__(self, dt):
        pass

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        n = 1 if np.ndim(observation) == 1 else len(observation)
        return np.zeros((n, 2) if np.ndim(observation) == 2 else 2, dtype=np.float32), None


class NonFinite:
    def __init__(self, dt):
        pass

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.full(1, np.nan, dtype=np.float32), None


class NoPredict:
    def __init__(self, dt):
        pass


def no_dt():
    return ready


not_a_policy = 42
'''


@pytest.fixture(scope="module")
def policy_module(tmp_path_factory):
    folder = tmp_path_factory.mktemp("policies")
    (folder / f"{MODULE}.py").write_text(POLICY_MODULE)
    sys.path.insert(0, str(folder))
    yield MODULE
    sys.path.remove(str(folder))
    sys.modules.pop(MODULE, None)


@pytest.fixture(scope="module")
def ppo_zip(tmp_path_factory):
    """An SB3 PPO trained by the test on BallBeam-v0 itself at frame_skip=20 (raw observations)."""
    from stable_baselines3 import PPO

    env = gym.make("BallBeam-v0", frame_skip=20)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    path = tmp_path_factory.mktemp("sb3") / "ppo.zip"
    model.save(path)
    return path


@pytest.fixture(scope="module")
def dqn_zip(tmp_path_factory):
    """A DQN zip: discrete actions, not one voltage."""
    from stable_baselines3 import DQN

    class Discrete(gym.Env):
        observation_space = gym.make("BallBeam-v0").observation_space
        action_space = gym.spaces.Discrete(3)

    model = DQN("MlpPolicy", Discrete(), buffer_size=100, learning_starts=10**6, device="cpu")
    path = tmp_path_factory.mktemp("dqn") / "dqn.zip"
    model.save(path)
    return path


@pytest.fixture(scope="module")
def train_run(tmp_path_factory):
    """A seed's folder of a training run with tiny timesteps, as tests/test_agents.py makes them."""
    from ballbeam_gym.agents.train import load_config, train_seed

    tmp = tmp_path_factory.mktemp("train")
    cfg = load_config("ppo")
    cfg["n_envs"] = 2
    cfg["algo_kwargs"].update(n_steps=64, batch_size=64, n_epochs=1)
    train_seed(cfg, 0, tmp / "run", timesteps=128, eval_freq=64)
    return tmp / "run", 20


@pytest.fixture(scope="module", autouse=True)
def _zoo_process(tmp_path_factory):
    """RL Zoo's own training, started in a subprocess when the module starts (it takes ~15 s)."""
    tmp = tmp_path_factory.mktemp("zoo")
    conf = {"BallBeam-v0": {"n_timesteps": 300, "policy": "MlpPolicy", "n_steps": 64,
                            "batch_size": 64, "n_envs": 2, "n_epochs": 1}}  # fmt: skip
    (tmp / "ppo.yml").write_text(yaml.safe_dump(conf))
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "BallBeam-v0",
        "--gym-packages", "ballbeam_gym", "--env-kwargs", "frame_skip:20", "-f", str(tmp / "logs"),
        "--eval-freq", "-1", "--seed", "0", "--conf-file", str(tmp / "ppo.yml"),
    ]  # fmt: skip
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    process = subprocess.Popen(
        command, cwd=tmp, env={**os.environ, "PYTHONPATH": path}, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    yield process, tmp / "logs" / "ppo" / "BallBeam-v0_1"
    if process.poll() is None:  # the test that waits for it did not run
        process.kill()
    process.communicate()


@pytest.fixture(scope="module")
def zoo_run(_zoo_process):
    """The run folder RL Zoo made."""
    process, folder = _zoo_process
    output, _ = process.communicate(timeout=300)
    assert process.returncode == 0, output[-3000:]
    return folder


def _short_run(policy, episode=SHORT):
    (result,) = runner.run_episodes(policy, [episode], record=True)
    traj = result.trajectory
    assert traj.truncated and not traj.terminated
    assert traj.time[-1] == pytest.approx(episode.seconds)
    assert np.isfinite(traj.inputs).all() and np.abs(traj.inputs).max() <= 12.0
    return traj


def _assert_holds(inputs, hold):
    """The voltage changes only every ``hold`` steps (the model's own control period)."""
    u = inputs[:-1]
    blocks = u[: len(u) // hold * hold].reshape(-1, hold)
    assert_array_equal(blocks, np.repeat(blocks[:, :1], hold, axis=1))
    assert len(np.unique(blocks[:, 0])) > 1  # and it does change at the block boundaries


# --- parse_spec --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "label", "target", "options"),
    [
        ("mine=mypkg.ctrl:MyController", "mine", "mypkg.ctrl:MyController", {}),
        ("mypkg.ctrl:MyController", "MyController", "mypkg.ctrl:MyController", {}),
        ("smc:pole=4:k=25", "smc", "smc", {"pole": 4, "k": 25}),
        ("z=runs/x/model.zip:frame_skip=20", "z", "runs/x/model.zip", {"frame_skip": 20}),
        ("runs/x/model.zip", "model", "runs/x/model.zip", {}),
        ("dsc:k=(0.5,1,30,30)", "dsc", "dsc", {"k": (0.5, 1, 30, 30)}),
        ("fast=tuned/smc.json:phi=0.02:mode=fast", "fast", "tuned/smc.json",
         {"phi": 0.02, "mode": "fast"}),
        ("logs/ppo/BallBeam-v0_1:model=best", "BallBeam-v0_1", "logs/ppo/BallBeam-v0_1",
         {"model": "best"}),
        ("a.b-c+1=tsfadsc", "a.b-c+1", "tsfadsc", {}),
    ],
)  # fmt: skip
def test_parse_spec(text, label, target, options):
    spec = parse_spec(text)
    assert (spec.text, spec.label, spec.target, spec.options) == (text, label, target, options)
    assert list(spec.options) == list(options)  # in the order given


@pytest.mark.parametrize("text", ["", "   ", ":k=1", None, 3])
def test_parse_spec_refuses_an_empty_spec(text):
    with pytest.raises(PolicySpecError):
        parse_spec(text)


def test_builtin_options_reach_the_constructor():
    smc = resolve_policy("smc:pole=4:k=25")
    assert (smc.kind, smc.label, smc.batched) == ("builtin", "smc", True)
    assert isinstance(smc.policy, SMC) and (smc.policy.pole, smc.policy.k) == (4.0, 25.0)
    dsc = resolve_policy("slow=dsc:k=(0.6,1,30,30)")
    assert dsc.label == "slow" and dsc.policy.k == (0.6, 1.0, 30.0, 30.0)
    assert {"dsc", "tsfadsc", "smc", "lqr", "sac"} <= set(builtin_names())


# --- every kind of spec, end to end on a short episode ---------------------------------------------
def test_module_attr_specs(policy_module):
    expected = _short_run(LQR()).inputs
    for target, kind in (("MyController", "object"), ("make", "object"), ("ready", "object")):
        resolved = resolve_policy(f"mine={policy_module}:{target}")
        assert (resolved.label, resolved.kind, resolved.batched) == ("mine", kind, True)
        assert_array_equal(_short_run(resolved).inputs, expected)  # it is LQR with gain 1
    doubled = resolve_policy(f"{policy_module}:MyController:gain=2.0")
    assert doubled.label == "MyController" and doubled.policy.gain == 2.0


def test_sb3_zip_at_frame_skip_20_holds_its_action_for_20_ms(ppo_zip):
    from stable_baselines3 import PPO

    resolved = resolve_policy(f"z={ppo_zip}:frame_skip=20")
    assert (resolved.label, resolved.kind, resolved.batched) == ("z", "sb3", True)
    assert resolved.provenance["algo"] == "PPO" and resolved.provenance["frame_skip"] == 20
    assert resolved.provenance["obs"] == "raw"
    traj = _short_run(resolved)
    _assert_holds(traj.inputs, 20)
    # Its decisions are the model's own on the env's raw observations.
    model = PPO.load(ppo_zip, device="cpu")
    first, _ = model.predict(traj.observations[0, :5].astype(np.float32), deterministic=True)
    assert traj.inputs[0] == pytest.approx(float(first[0]), abs=1e-6)
    # A bare zip records no period: it must be named, never assumed.
    with pytest.raises(PolicySpecError, match=r"does not record its control period.*frame_skip=20"):
        resolve_policy(str(ppo_zip))


def test_agents_train_run_and_its_export_stem(train_run):
    folder, frame_skip = train_run
    resolved = resolve_policy(str(folder))
    assert (resolved.label, resolved.kind, resolved.batched) == ("run", "agent-export", True)
    traj = _short_run(resolved)
    _assert_holds(traj.inputs, frame_skip)  # the export holds over its training period
    stem = resolve_policy(f"stem={folder / 'policy'}")
    assert stem.kind == "agent-export"
    assert_array_equal(_short_run(stem).inputs, traj.inputs)
    # The run's SB3 zip records what it saw (the features, every 20 ms) and equals the export.
    zipped = resolve_policy(str(folder / "final_model.zip"))
    assert (zipped.provenance["obs"], zipped.provenance["frame_skip"]) == (
        "features-v1", frame_skip
    )  # fmt: skip
    best = resolve_policy(str(folder / "best_model.zip"))
    start = np.ones(len(OBS), dtype=bool)
    rates = np.random.default_rng(1).uniform(-0.1, 0.1, (len(OBS), 2)).astype(np.float32)
    v1 = np.hstack([OBS, rates])  # the trainer's designs read BallBeam-v1's reference rates
    assert_allclose(
        best.predict(v1, episode_start=start)[0].reshape(-1),
        resolved.predict(v1, episode_start=start)[0].reshape(-1),
        atol=1e-3,
    )
    with pytest.raises(ValueError, match="reads 7 values of the observation"):
        best.predict(OBS, episode_start=start)


# --- bad specs -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("no_such_policy", "is not a built-in name"),
        ("no_such_module_xyz:Thing", "cannot import module"),
        ("{module}:missing", "has no attribute"),
        ("missing/model.zip", "does not exist"),
        ("missing/tuned.json", "does not exist"),
        ("missing/run", "does not exist"),
        ("{module}:not_a_policy", "expected an object with predict"),
        ("{module}:NoPredict", "has no predict"),
        ("{module}:no_dt", "must accept dt="),
        ("{module}:ready:gain=2", "options apply to a class or factory"),
        ("{module}:TwoActions", r"shape \(2,\); expected one voltage"),
        ("{module}:NonFinite", "non-finite voltage"),
        ("{dqn}", "not one voltage"),
        ("{ppo}:frame_skip=0", r"frame_skip must be an integer in \[1, 100000\]"),
        ("{ppo}:frame_skip=2.5", r"frame_skip must be an integer in \[1, 100000\]"),
        ("{ppo}:lr=3", "unknown option"),
        ("{ppo}:obs=pixels", "obs must be"),
        ("{not_a_zip}", "not a Stable-Baselines3 model zip"),
        ("{folder}", "neither an RL Zoo run"),
        ("smc:polee=4", "bad option for smc"),
        ("smc:pole=-4", "pole"),
        ("sac@0:hold=2", "takes no options"),
    ],
)
def test_bad_specs_are_refused_naming_the_spec(
    spec, message, policy_module, dqn_zip, ppo_zip, tmp_path
):
    (tmp_path / "fake.zip").write_text("not a zip")
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder" / "notes.txt").write_text("")
    text = spec.format(
        module=policy_module, dqn=dqn_zip, ppo=ppo_zip, not_a_zip=tmp_path / "fake.zip",
        folder=tmp_path / "folder",
    )  # fmt: skip
    with pytest.raises(PolicySpecError, match=message) as err:
        resolve_policy(text)
    assert repr(text) in str(err.value)


def test_a_policy_that_takes_one_observation_runs_row_by_row_like_the_batched_one(policy_module):
    single = resolve_policy(f"{policy_module}:OneObservation")
    assert single.kind == "object" and not single.batched
    with pytest.raises(ValueError, match="one observation"):
        single.predict(OBS)
    suite = get_suite("paper")
    episodes = [dataclasses.replace(e, seconds=1.0) for e in suite.episodes]  # sim and rig
    one_by_one = runner.run_episodes(single, episodes)
    batched = runner.run_episodes(resolve_policy("lqr"), episodes)
    assert [r.index for r in one_by_one] == [r.index for r in batched] == list(range(8))
    for a, b in zip(one_by_one, batched, strict=True):
        assert a.metrics == b.metrics


# --- tuned configurations ----------------------------------------------------------------------------
def test_write_tuned_then_resolve_the_file_by_path(tmp_path):
    path = write_tuned(
        tmp_path / "smc-fast.json", "smc", {"pole": 4.0, "k": 25.0}, {"study": "test", "seed": 0}
    )
    resolved = resolve_policy(str(path))
    assert (resolved.label, resolved.kind, resolved.batched) == (
        "smc-fast",
        "tuned-configuration",
        True,
    )
    assert isinstance(resolved.policy, SMC) and (resolved.policy.pole, resolved.policy.k) == (
        4.0,
        25.0,
    )
    assert resolved.provenance["params"] == {"pole": 4.0, "k": 25.0}
    assert resolved.provenance["provenance"] == {"study": "test", "seed": 0}
    assert resolve_policy(f"{path}:k=30").policy.k == 30.0  # options override the file's
    dsc = write_tuned(tmp_path / "dsc.json", "dsc", {"k": (0.6, 1.0, 30.0, 30.0)}, {})
    assert json.loads(dsc.read_text())["params"] == {"k": [0.6, 1.0, 30.0, 30.0]}
    assert isinstance(resolve_policy(str(dsc)).policy, DSC)
    assert resolve_policy(str(dsc)).policy.k == (0.6, 1.0, 30.0, 30.0)


def test_a_tuned_configuration_loads_by_name(tmp_path, monkeypatch):
    import ballbeam_gym.controllers.tuned

    monkeypatch.setattr(ballbeam_gym.controllers.tuned, "CONFIGS_DIR", tmp_path)
    write_tuned(tmp_path / "smc-tuned.json", "smc", {"pole": 3.5}, {"study": "smc"})
    assert "smc-tuned" in builtin_names()  # the registry's entry point
    resolved = resolve_policy("smc-tuned")
    assert resolved.kind == "tuned" and resolved.policy.pole == 3.5
    assert resolved.provenance["provenance"]["params"] == {"pole": 3.5}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"format": 1, "controller": "smc", "params": {}, "extra": 1}, r"unknown field\(s\) \['extra'\]"),
        ({"format": 1, "controller": "smc"}, r"missing \['params'\]"),
        ({"format": 2, "controller": "smc", "params": {}}, "format 2, expected 1"),
        ({"format": 1, "controller": "pid", "params": {}}, "unknown controller 'pid'"),
        ({"format": 1, "controller": "smc", "params": {"polee": 4.0}}, "polee"),
        ({"format": 1, "controller": "smc", "params": {"pole": -4.0}}, "pole"),
        ({"format": 1, "controller": "smc", "params": [4.0]}, "params must be an object"),
        ([1, 2], "must be a JSON object"),
    ],
)  # fmt: skip
def test_bad_tuned_configurations_are_clear_errors(data, message, tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=message) as err:
        load_tuned_file(path)
    assert str(path) in str(err.value)
    with pytest.raises(ValueError, match=message):
        resolve_policy(str(path))


def test_write_tuned_checks_before_writing(tmp_path):
    with pytest.raises(ValueError, match="polee"):
        write_tuned(tmp_path / "x.json", "smc", {"polee": 4.0}, {})
    with pytest.raises(ValueError, match="unknown controller"):
        write_tuned(tmp_path / "y.json", "pid", {}, {})
    assert not any(tmp_path.iterdir())
    unreadable = tmp_path / "z.json"
    unreadable.write_text("{not json")
    with pytest.raises(ValueError, match="cannot be read"):
        load_tuned_file(unreadable)


# --- last, so that RL Zoo has trained meanwhile ---------------------------------------------------
def test_rl_zoo_run_folder_made_by_rl_zoo(zoo_run):
    from stable_baselines3 import PPO

    resolved = resolve_policy(str(zoo_run))
    assert (resolved.label, resolved.kind, resolved.batched) == ("BallBeam-v0_1", "zoo", True)
    p = resolved.provenance
    assert (p["algo"], p["frame_skip"], p["obs"], p["env_id"]) == ("PPO", 20, "raw", "BallBeam-v0")
    assert p["env_kwargs"] == {"frame_skip": 20} and p["vecnormalize"] is None
    traj = _short_run(resolved)
    _assert_holds(traj.inputs, 20)
    model = PPO.load(zoo_run / "BallBeam-v0.zip", device="cpu")
    expected, _ = model.predict(OBS, deterministic=True)
    actions, _ = resolved.predict(OBS, episode_start=np.ones(len(OBS), dtype=bool))
    assert_allclose(actions.reshape(-1), expected.reshape(-1), atol=1e-6)
    with pytest.raises(PolicySpecError, match=r"best_model\.zip"):
        resolve_policy(f"{zoo_run}:model=best")  # --eval-freq -1: RL Zoo kept no best model


def test_compare_ranks_every_kind_of_spec_as_a_subprocess_on_the_default_executor(
    policy_module, ppo_zip, zoo_run, tmp_path
):
    """``ballbeam-compare`` as a user runs it (a subprocess, the default process pool of up to 2
    workers) with a built-in, a module:attr, an SB3 zip and an RL Zoo folder in one table: it
    finishes (a user's SB3 model once hung the default executor) and ranks each of them."""
    import csv
    import importlib

    folder = str(Path(importlib.import_module(policy_module).__file__).parent)
    out = tmp_path / "mine"
    command = [
        sys.executable, "-m", "ballbeam_gym.lab", "compare", "--suite", "paper", "--seconds", "1",
        "--policy", "lqr", f"mine={policy_module}:make", f"z={ppo_zip}:frame_skip=20",
        f"zoo={zoo_run}", "--out", str(out), "--no-figures", "--no-timing",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([folder, str(ROOT)])}
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    with (out / "scorecard.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["policy"] for r in rows) == ["lqr", "mine", "z", "zoo"]
    assert {r["episodes"] for r in rows} == {"8"}
    record = json.loads((out / "run.json").read_text())
    kinds = {p["label"]: p["kind"] for p in record["policies"]}
    assert kinds == {"lqr": "builtin", "mine": "object", "z": "sb3", "zoo": "zoo"}
    assert record["complete"] is True
    from ballbeam_gym.lab.executors import default_jobs

    assert (record["arguments"]["executor"], record["arguments"]["jobs"]) == (
        "process", min(2, default_jobs())
    )  # fmt: skip
