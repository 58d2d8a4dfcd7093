import collections
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml
from ballbeam_gym.agents.train import CONFIG_DIR

import ballbeam_gym  # noqa: F401
from ballbeam_gym.disturbances import RandomPulse
from ballbeam_gym.lab import suites as suites_module
from ballbeam_gym.lab.runner import EpisodeResult
from ballbeam_gym.lab.scorecard import paired_tests, scorecard_rows
from ballbeam_gym.lab.suites import (
    FINGERPRINTS,
    HOLDOUT_CATEGORIES,
    TRAINING_BOX,
    Episode,
    get_suite,
    suite_names,
)
from ballbeam_gym.params import BallBeamParams
from ballbeam_gym.references import reference_from_dict
from ballbeam_gym.scenarios import ScenarioConfig
from ballbeam_gym.wrappers import RigWrapper

ROOT = Path(__file__).resolve().parents[1]
SIZES = {
    "paper": 8, "holdout": 240, "tracking": 30, "tracking-causal": 30, "validation": 120,
    "test": 240, "stress": 120,
}  # fmt: skip
#: Every published (version, fingerprint), kept here so that a suite whose episodes change
#: without a new version fails a test (FINGERPRINTS alone moves with the code). Append, never edit.
PUBLISHED = {
    "paper": {"1": "a8169daf6ae96a748362cf9f34e7e5a9dbb26802fb167d50062039b74e11f84a"},
    "holdout": {"1": "7c3b6322849c912f00b9f0e8d8ccf1ca9d59ee711e88688326f3b7d1efeedc49"},
    "tracking": {
        "1": "7606ed6c243c8f421e1cecb446f46390428019190b906910d11c7d625217a5a7",
        "2": "7606ed6c243c8f421e1cecb446f46390428019190b906910d11c7d625217a5a7",  # the preview track
    },
    "tracking-causal": {"1": "7606ed6c243c8f421e1cecb446f46390428019190b906910d11c7d625217a5a7"},
    "validation": {"1": "7dca23a2a05405c8d5d45784f2e219a2e9b41571c29a3be40ad17fd1ae0239b8"},
    "test": {"2": "bcd0315f0a074bc3d239a8041975e7cbb0045d29d18696ff042b65d49f3af802"},
    "stress": {"1": "4e12c1c889dc468b668454ef17e4016a27be63586ae74cac126d0b0e966cce3f"},
}
BUILD = (
    "import json; from ballbeam_gym.lab.suites import get_suite, suite_names; "
    "print(json.dumps({n: [get_suite(n, check=False).version, "
    "get_suite(n, check=False).fingerprint()] for n in suite_names()}))"
)


@pytest.fixture(scope="module")
def holdout():
    return get_suite("holdout")


def _features(e: Episode) -> dict[str, float]:
    """A holdout episode's features, in the names of TRAINING_BOX."""
    x1, x2, x3, x4 = e.x0
    magnitude = abs(e.disturbance["magnitude"]) if e.disturbance else 0.0
    return {
        "x1": x1, "x2": x2, "x3": x3, "x4": x4, "ball_mass": e.ball["mass"],
        "ball_radius": e.ball["radius"], "target": e.target, "pulse_magnitude": magnitude,
    }  # fmt: skip


def _inside(feature: str, value: float) -> bool:
    low, high = TRAINING_BOX[feature]
    return low <= value <= high


# --- determinism and versions ------------------------------------------------------------------------
def test_suites_build_the_same_episodes_in_another_process():
    env = {**os.environ, "PYTHONHASHSEED": "12345", "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", BUILD], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )
    there = json.loads(out.stdout)
    here = {n: [get_suite(n).version, get_suite(n).fingerprint()] for n in suite_names()}
    assert there == here == {n: list(FINGERPRINTS[n]) for n in suite_names()}


@pytest.mark.parametrize("name", suite_names())
def test_published_suites_match_their_fingerprints(name):
    suite = get_suite(name)
    assert (suite.version, suite.fingerprint()) == FINGERPRINTS[name]
    assert PUBLISHED[name].get(suite.version) == suite.fingerprint(), (
        "a new version needs a new number"
    )
    assert len(suite.episodes) == SIZES[name]
    assert [e.index for e in suite.episodes] == list(range(SIZES[name]))
    assert get_suite(name).episodes == suite.episodes  # building twice gives equal episodes
    # The episodes are plain data: their JSON rebuilds them, and the fingerprint with them.
    for e in suite.episodes:
        data = json.loads(json.dumps(e.as_dict()))
        rebuilt = Episode(
            **{**data, "x0": None if data["x0"] is None else tuple(data["x0"]),
               "tags": tuple(data["tags"])}
        )  # fmt: skip
        assert rebuilt == e


def test_a_suite_whose_episodes_changed_without_a_new_version_is_refused(monkeypatch):
    monkeypatch.setitem(suites_module.FINGERPRINTS, "paper", ("1", "0" * 64))
    with pytest.raises(ValueError, match="differ from the published ones"):
        get_suite("paper")
    assert len(get_suite("paper", check=False).episodes) == 8
    with pytest.raises(ValueError, match="unknown suite 'nope'"):
        get_suite("nope")


def test_results_record_the_suite_version():
    suites = {n: get_suite(n) for n in ("paper", "tracking")}
    results = {}
    metric = {"iae": 1.0, "rms_error_m": 0.01}
    for spec, ok in (("a", True), ("b", False)):
        for name, suite in suites.items():
            results[(spec, name)] = [
                EpisodeResult(e.index, dict(metric, success=ok, terminated=not ok))
                for e in suite.episodes
            ]
    rows = scorecard_rows(results, suites, {"a": "a", "b": "b"})
    pairs = paired_tests(results, suites, {"a": "a", "b": "b"})
    assert rows and pairs
    for row in [*rows, *pairs]:
        assert row["suite_version"] == FINGERPRINTS[row["suite"]][0]


@pytest.mark.parametrize("name", suite_names())
def test_every_episode_is_a_valid_reset(name):
    config = ScenarioConfig(BallBeamParams())
    suite = get_suite(name)
    for e in suite.episodes:
        config.resolve(e.reset_options())  # raises for an invalid option
        assert e.seconds == 20.0 and e.mode == ("sim" if e.rig is None else "rig")
    env = gym.make("BallBeam-v0", disable_env_checker=True)
    for rig in {json.dumps(e.rig) for e in suite.episodes if e.rig is not None}:
        RigWrapper(env, **json.loads(rig))


# --- the suites' contents, as documented ---------------------------------------------------------------
def test_paper_suite_is_the_four_cases_in_simulation_and_on_the_rig():
    suite = get_suite("paper")
    assert suite.success == "band" and suite.modes == ["sim", "rig"]
    assert [(e.case, e.mode) for e in suite.episodes] == [
        (c, m) for m in ("sim", "rig") for c in (1, 2, 3, 4)
    ]
    assert all(e.rig in (None, {}) and e.target == 0.2 for e in suite.episodes)


def test_tracking_suite_profiles_and_starts():
    suite = get_suite("tracking")
    assert suite.success == "tracking"
    kinds = [e.target["kind"] for e in suite.episodes]
    assert kinds == ["sine"] * 12 + ["square"] * 9 + ["ramp"] * 9
    assert [e.tags for e in suite.episodes] == [(k,) for k in kinds]
    length = BallBeamParams().l
    for e in suite.episodes:
        profile = reference_from_dict(e.target)
        low, high = profile.bounds()
        assert 0.0 < low <= high < length
        # The ball starts on the reference, moving with it.
        assert e.x0[0] == pytest.approx(profile.value(0.0), abs=1e-6)
        assert e.x0[1] == pytest.approx(profile.rate(0.0), abs=1e-6)
        if e.target["kind"] == "sine":
            assert 5.0 <= e.target["period"] <= 20.0 and 0.03 <= e.target["amplitude"] <= 0.1
        if e.target["kind"] == "ramp":
            assert abs(e.target["end"] - e.target["start"]) >= 0.08


def test_training_box_is_the_v1_training_distribution_and_v2_configs_use_the_common_one():
    pulse = RandomPulse()
    assert TRAINING_BOX["pulse_magnitude"] == pulse.magnitude_range and pulse.probability == 0.5
    for path in sorted(CONFIG_DIR.glob("*.yml")):  # protocol v2: the one distribution
        data = yaml.safe_load(path.read_text())
        assert data["distribution"] == "common", path.name
        assert set(data.get("env_kwargs", {})) <= {"reward_weights", "frame_skip"}, path.name
    zoo = sorted((ROOT / "examples" / "rl_zoo").glob("*.yml"))
    assert zoo
    for path in zoo:
        data = yaml.safe_load(path.read_text())
        kwargs = (data["BallBeam-v0"] if "BallBeam-v0" in data else data)["env_kwargs"]
        scenario = {k: v for k, v in kwargs.items() if k not in ("frame_skip", "reward_weights")}
        config = ScenarioConfig(BallBeamParams(), **scenario)
        for i, name in enumerate(("x1", "x2", "x3", "x4")):
            assert (config.x0_low[i], config.x0_high[i]) == TRAINING_BOX[name], (path.name, name)
        assert config.ball_mass_range == TRAINING_BOX["ball_mass"]
        assert config.ball_radius_range == TRAINING_BOX["ball_radius"]
        assert config.target_range == TRAINING_BOX["target"] and config.target_is_random
        assert kwargs["disturbance"] == "random" and kwargs["randomize_ball"] is True


def test_every_holdout_episode_lies_outside_the_training_box_by_its_category(holdout):
    outside_by = {
        "end": ("x1",), "rolling": ("x2",), "light": ("ball_mass",), "heavy": ("ball_mass",),
        "radius": ("ball_radius",), "setpoint": ("target",),
    }  # fmt: skip
    for e in holdout.episodes:
        category = e.tags[0]
        assert category == HOLDOUT_CATEGORIES[e.index % 6]
        features = _features(e)
        outside = {f for f, v in features.items() if not _inside(f, v)}
        assert outside, f"episode {e.index} lies inside the training box"
        # ... in its own category's feature, and the others are drawn inside the box
        assert outside == set(outside_by[category]), (e.index, category, outside)


def test_holdout_features_lie_in_their_documented_ranges(holdout):
    for e in holdout.episodes:
        f, category = _features(e), e.tags[0]
        in_range = {
            "end": 0.005 <= f["x1"] < 0.02 or 0.38 < f["x1"] <= 0.395,
            "rolling": 0.12 <= abs(f["x2"]) <= 0.25,
            "light": 0.012 <= f["ball_mass"] <= 0.016,
            "heavy": 0.034 <= f["ball_mass"] <= 0.040,
            "radius": 0.0070 <= f["ball_radius"] <= 0.0077 or 0.0103 <= f["ball_radius"] <= 0.0110,
            "setpoint": 0.08 <= f["target"] < 0.095 or 0.305 < f["target"] <= 0.32,
        }
        assert in_range[category], (e.index, category, f)
        if category != "end":
            assert 0.05 <= f["x1"] <= 0.35
        assert abs(f["x3"]) <= 0.08 and f["x4"] == 0.0
        assert e.seed == 1000 + e.index and e.seconds == 20.0
        if e.disturbance is not None:
            d = e.disturbance
            assert d["kind"] == "pulse" and 3.0 <= d["start"] <= 15.0
            assert 0.05 <= d["duration"] <= 0.2 and 0.005 <= abs(d["magnitude"]) <= 0.04
        if e.params is not None:
            table = BallBeamParams()
            for name, value in e.params.items():
                assert 0.85 <= value / getattr(table, name) <= 1.15


def test_holdout_counts(holdout):
    tags = [set(e.tags) for e in holdout.episodes]
    assert collections.Counter(e.tags[0] for e in holdout.episodes) == dict.fromkeys(
        HOLDOUT_CATEGORIES, 40
    )
    assert sum("mismatch" in t for t in tags) == 60 and sum("rig" in t for t in tags) == 60
    assert all(
        ("mismatch" in t) == (e.params is not None)
        for t, e in zip(tags, holdout.episodes, strict=True)
    )
    assert all(
        ("rig" in t) == (e.rig == {"noise": True})
        for t, e in zip(tags, holdout.episodes, strict=True)
    )
    assert sum(e.disturbance is not None for e in holdout.episodes) == 120


@pytest.mark.parametrize("tag", ["mismatch", "rig"])
def test_holdout_mismatch_and_rig_episodes_are_balanced_across_the_categories(holdout, tag):
    counts = collections.Counter(e.tags[0] for e in holdout.episodes if tag in e.tags)
    assert counts == dict.fromkeys(HOLDOUT_CATEGORIES, 10)


def test_the_noise_losses_script_pairs_each_noisy_episode_with_its_quiet_twin(tmp_path):
    import dataclasses
    import importlib.util
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "noise_losses.py"
    spec = importlib.util.spec_from_file_location("noise_losses", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    suite = get_suite("test")
    on, off = module.quiet_twin(suite)
    assert len(on.episodes) == sum(bool(e.rig and e.rig.get("noise")) for e in suite.episodes) > 0
    for noisy, quiet in zip(on.episodes, off.episodes, strict=True):
        assert noisy.rig["noise"] and not quiet.rig["noise"]
        assert dataclasses.replace(quiet, rig={**quiet.rig, "noise": True}) == noisy
    done = subprocess.run(
        [sys.executable, str(script), "lqr", "--suite", "test", "--seconds", "3"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    row = [c.strip() for c in done.stdout.splitlines()[-1].split("|")[1:-1]]
    quiet_ok, noisy_ok, lost, gained, neither = (
        int(row[1]),
        int(row[2]),
        int(row[3].split()[0]),
        int(row[4]),
        int(row[5]),
    )
    assert row[0] == "lqr" and quiet_ok - lost + gained == noisy_ok
    quiet_mm, noisy_mm = (float(v) for v in row[6].split(" / "))  # the offsets of those held quiet
    assert 0.0 < quiet_mm < 50.0 and 0.0 < noisy_mm < 50.0
    assert noisy_ok > 0  # 3 s episodes: some balance (the counts below are not all zero)
    assert quiet_ok + gained + neither == len(on.episodes)
    # the noisy episodes' outcomes read from a comparison of the same suite version: same table
    compared = subprocess.run(
        [sys.executable, "-m", "ballbeam_gym.lab", "compare", "--suite", "test", "--policy", "lqr",
         "--seconds", "3", "--out", str(tmp_path / "c"), "--no-figures", "--no-timing"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert compared.returncode == 0, compared.stderr
    reused = subprocess.run(
        [sys.executable, str(script), "lqr", "--suite", "test", "--seconds", "3",
         "--noisy-from", str(tmp_path / "c")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert reused.returncode == 0, reused.stderr
    assert reused.stdout.splitlines()[-1] == done.stdout.splitlines()[-1]
    other = subprocess.run(
        [sys.executable, str(script), "lqr", "--suite", "test", "--seconds", "2",
         "--noisy-from", str(tmp_path / "c")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert other.returncode == 1 and "did not run suite 'test' version '2-2s'" in other.stderr
    # and the outcomes are the folder's: every episode failed there, none balanced noisy here
    table = (tmp_path / "c" / "episodes.csv").read_text()
    (tmp_path / "c" / "episodes.csv").write_text(table.replace(",True,", ",False,"))
    failed = subprocess.run(
        [sys.executable, str(script), "lqr", "--suite", "test", "--seconds", "3",
         "--noisy-from", str(tmp_path / "c")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    cells = [c.strip() for c in failed.stdout.splitlines()[-1].split("|")[1:-1]]
    assert cells[1] == row[1] and cells[2] == "0" and int(cells[3].split()[0]) == quiet_ok
