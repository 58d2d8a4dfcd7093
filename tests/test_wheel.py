"""The built wheel, installed in a fresh environment outside the repository, beside openai-agents.

Its import names are its own (``ballbeam_gym.controllers``, ``ballbeam_gym.agents``), so a package
that installs a top-level ``agents`` (openai-agents) neither breaks it nor is broken by it, and
uninstalling either leaves the other whole; its console scripts rank a policy with nothing but the
wheel and its core dependencies.
"""

import csv
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(args, cwd, timeout=900):
    done = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{args}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with the project's wheel and openai-agents, and its python."""
    tmp = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
          "-w", str(tmp / "dist"), str(ROOT)], cwd=tmp)  # fmt: skip
    (wheel,) = (tmp / "dist").glob("ballbeam_tsfadsc-*.whl")
    env = tmp / "venv"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    _run([python, "-m", "pip", "install", "--quiet", str(wheel), "openai-agents"], cwd=tmp)
    return python, env / "bin", tmp


_CHECK_OURS = (
    "import ballbeam_gym.agents as a, ballbeam_gym.controllers as c; "
    "p = a.load('sac@0'); u, _ = p.predict([0.38, 0, 0, 0, 0.2]); "
    "assert abs(float(u[0])) <= 12 and c.TSFADSC().predict([0.38, 0, 0, 0, 0.2])[0].shape == (1,); "
    "print('ours ok')"
)
_CHECK_THEIRS = "import agents; assert hasattr(agents, 'Agent') and hasattr(agents, 'Runner'); print('theirs ok')"


def test_both_packages_work_side_by_side_and_the_wheel_ranks_a_policy(installed):
    python, bin_dir, tmp = installed
    assert "ours ok" in _run([python, "-c", _CHECK_OURS], cwd=tmp)
    assert "theirs ok" in _run([python, "-c", _CHECK_THEIRS], cwd=tmp)
    out = tmp / "ranked"
    _run([bin_dir / "ballbeam-compare", "--suite", "paper", "--policy", "lqr", "sac-rig",
          "--seconds", "1", "--no-figures", "--no-timing", "--out", str(out)], cwd=tmp)  # fmt: skip
    with (out / "scorecard.csv").open() as f:
        assert {r["policy"] for r in csv.DictReader(f)} == {"lqr", "sac-rig@0"}
    for command in ("ballbeam-sweep", "ballbeam-tune", "ballbeam-report", "ballbeam-benchmark",
                    "ballbeam-train"):  # fmt: skip
        assert "usage:" in _run([bin_dir / command, "--help"], cwd=tmp)
    assert "commands:" in _run([python, "-m", "ballbeam_gym.lab", "--help"], cwd=tmp)


def test_uninstalling_either_leaves_the_other_whole(installed):
    python, _, tmp = installed
    _run([python, "-m", "pip", "uninstall", "--yes", "--quiet", "openai-agents"], cwd=tmp)
    assert "ours ok" in _run([python, "-c", _CHECK_OURS], cwd=tmp)
    _run([python, "-m", "pip", "install", "--quiet", "openai-agents"], cwd=tmp)
    _run([python, "-m", "pip", "uninstall", "--yes", "--quiet", "ballbeam-tsfadsc"], cwd=tmp)
    assert "theirs ok" in _run([python, "-c", _CHECK_THEIRS], cwd=tmp)
