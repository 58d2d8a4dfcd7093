"""The policy registry: built-in names by entry points, and a third-party package joining by one line."""

import csv
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ballbeam_gym.lab import registry

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

PLUGIN_PYPROJECT = """
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "ballbeam-plugin-example"
version = "0.0.1"

[project.entry-points."ballbeam_gym.policies"]
mine = "bbplugin:MyController"

[tool.setuptools]
py-modules = ["bbplugin"]
"""

PLUGIN_MODULE = '''
"""A third party's controller: a proportional-derivative law on the ball, nothing else."""

import numpy as np


class MyController:
    def __init__(self, dt=0.001, gain=1.0):
        self.gain = gain

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float64))
        e = obs[:, 0] - obs[:, 4]
        u = 2.14 + self.gain * (20.0 * e + 8.0 * obs[:, 1] - 60.0 * obs[:, 2] - 2.0 * obs[:, 3])
        u = np.clip(u, -12.0, 12.0).astype(np.float32)
        return (u.reshape(1) if np.ndim(observation) == 1 else u.reshape(-1, 1)), state
'''


def test_the_built_in_names_are_registered():
    names = registry.names()
    assert {"dsc", "tsfadsc", "smc", "lqr", "nmpc", "smc-tuned", "sac", "sac-rig"} <= set(names)
    assert registry.policies()["tsfadsc"].distribution == "ballbeam-tsfadsc"
    assert registry.family_seeds("sac-rig") == (0,) and registry.family_seeds("tsfadsc") is None


def test_families_are_the_registered_names_with_seeds_and_feed_the_report():
    from ballbeam_gym.lab.rig_study import CLASSICAL_POLICIES, default_policies

    families = registry.families()
    assert families == [n for n in registry.names() if registry.family_seeds(n) is not None]
    assert {"sac-rig", "sac-rig-v2", "dagger"} <= set(families)
    assert not {"tsfadsc", "nmpc", "smc-tuned"} & set(families)
    # the report's rig study sets every shipped family beside the classical defaults
    assert default_policies() == CLASSICAL_POLICIES + tuple(families)


def test_make_knows_families_and_options():
    assert registry.make("smc", pole=4.0).pole == 4.0
    assert registry.make("sac-rig", seed=0).spec.history == 2
    with pytest.raises(
        ValueError, match=r"'sac-rig' is a family of 1 seeds \(0,\); make one with sac-rig@SEED"
    ):
        registry.make("sac-rig")
    with pytest.raises(
        ValueError, match="'tsfadsc' is not a family of seeds; tsfadsc@3 names nothing"
    ):
        registry.make("tsfadsc", seed=3)
    with pytest.raises(ValueError, match="no policy is registered as 'pid'; registered are"):
        registry.make("pid")


def test_a_name_declared_twice_is_an_error_naming_both(monkeypatch):
    from importlib.metadata import EntryPoint

    class Dist:
        def __init__(self, name):
            self.metadata = {"Name": name}

    def entry(value, dist):
        ep = EntryPoint("tsfadsc", value, registry.GROUP)
        object.__setattr__(ep, "dist", Dist(dist))
        return ep

    twice = [entry("ballbeam_gym.controllers:TSFADSC", "ballbeam-tsfadsc"), entry("x:Y", "other")]
    monkeypatch.setattr(registry.importlib.metadata, "entry_points", lambda group: twice)
    with pytest.raises(
        ValueError, match=r"declared by several packages: ballbeam-tsfadsc .*other \(x:Y\)"
    ):
        registry.policies()


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """The example package, installed by pip into a folder of the test's own (its PYTHONPATH)."""
    source = tmp_path_factory.mktemp("plugin-src")
    (source / "pyproject.toml").write_text(PLUGIN_PYPROJECT)
    (source / "bbplugin.py").write_text(textwrap.dedent(PLUGIN_MODULE))
    target = tmp_path_factory.mktemp("plugin-site")
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(source)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return {**os.environ, "PYTHONPATH": str(target)}


def test_a_third_party_package_appears_in_the_list_and_in_a_comparison(plugin, tmp_path):
    listing = subprocess.run(
        [BIN / "ballbeam-compare", "--list-policies"], env=plugin, capture_output=True, text=True,
        timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert listing.returncode == 0, listing.stderr
    assert "mine" in listing.stdout and "ballbeam-plugin-example" in listing.stdout
    out = tmp_path / "ranked"
    done = subprocess.run(
        [BIN / "ballbeam-compare", "--suite", "paper", "--policy", "mine", "mine:gain=1.2", "lqr",
         "--seconds", "1", "--no-figures", "--no-timing", "--out", str(out)],
        env=plugin, capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 2, "two specs with the label 'mine' are refused"
    assert "policy labels must be unique" in done.stderr
    done = subprocess.run(
        [BIN / "ballbeam-compare", "--suite", "paper", "--policy", "mine", "strong=mine:gain=1.2",
         "lqr", "--seconds", "1", "--no-figures", "--no-timing", "--out", str(out)],
        env=plugin, capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    with (out / "scorecard.csv").open() as f:
        assert {r["policy"] for r in csv.DictReader(f)} == {"mine", "strong", "lqr"}
    without = subprocess.run(
        [BIN / "ballbeam-compare", "--list-policies"], capture_output=True, text=True, timeout=120,
        cwd=tmp_path,
    )  # fmt: skip
    assert "mine" not in without.stdout.split()  # the package, not this project, brought the name
