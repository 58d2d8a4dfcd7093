"""The examples of docs/model-api.md: an LQG in python-control and an MPC in do-mpc."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import ballbeam_gym  # noqa: F401
from ballbeam_gym.lab.metrics import BAND_M
from ballbeam_gym.lab.resolve import resolve_policy
from ballbeam_gym.params import SMALL_BALL, BallBeamParams

pytest.importorskip("control")
pytest.importorskip("do_mpc")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the examples are run from the repository root, as documented

from examples.lqg_control import LQG  # noqa: E402
from examples.mpc_do_mpc import DoMPC  # noqa: E402

P = BallBeamParams()


def _run(policy, case, frame_skip, seconds, **kwargs):
    env = gym.make("BallBeam-v0", case=case, frame_skip=frame_skip, episode_seconds=seconds)
    obs, _ = env.reset(seed=0)
    states, state, start = [], None, True
    while True:
        action, state = policy.predict(obs, state, np.array([start]))
        start = False
        obs, _, terminated, truncated, _ = env.step(action)
        states.append(env.unwrapped.state)
        if terminated or truncated:
            return np.array(states), state


@pytest.fixture(scope="module")
def mpc():
    return DoMPC(dt=0.02)


def _observations(n, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array([0.05, -0.2, -0.06, -0.5, 0.1])
    hi = np.array([0.35, 0.2, 0.06, 0.5, 0.3])
    return rng.uniform(lo, hi, size=(n, 5)).astype(np.float32)


def _batch_equals_rows(policy, steps):
    obs = _observations(3)
    drift = np.float32([0.001, 0.0, 0.0, 0.0, 0.0])
    actions, state = policy.predict(obs, None)
    for k in range(steps):
        actions, state = policy.predict(obs + k * drift, state)
    for i in range(3):
        single, row = policy.predict(obs[i], None)
        for k in range(steps):
            single, row = policy.predict(obs[i] + k * drift, row)
        assert_allclose(single, actions[i], rtol=0, atol=1e-6)
        assert_allclose(row[0], state[i], rtol=0, atol=1e-9)
    fresh, _ = policy.predict(obs, state, episode_start=np.array([True, False, False]))
    first, _ = policy.predict(obs[0], None)
    assert_array_equal(fresh[0], first)


# --- the LQG -----------------------------------------------------------------------------------
def test_lqg_is_the_python_control_design_on_the_public_linearisation():
    import control as ct

    from ballbeam_gym.model import BallBeamModel

    policy = LQG(dt=0.01)
    lin = BallBeamModel().linearise_discrete(0.2, 0.01)
    k, _, _ = ct.dlqr(lin.A, lin.B, np.diag((100.0, 25.0, 400.0, 1.0)), np.array([[1 / 16]]))
    assert_allclose(policy.K, np.asarray(k).ravel(), rtol=1e-12)
    # the estimator x̂ <- (I - M C)(A x̂ + B du) + M y is stable
    assert np.abs(np.linalg.eigvals(policy._from_estimate)).max() < 1.0


def test_lqg_batch_equals_its_rows_and_episode_start_resets_a_row():
    _batch_equals_rows(LQG(dt=0.001), 30)


def test_lqg_removes_the_small_balls_offset_through_its_disturbance_estimate():
    """Case 3: the design's ball is wrong; the estimate d̂ absorbs the equilibrium voltage's error."""
    policy = LQG(dt=0.01)
    states, state = _run(policy, 3, 10, 10.0)
    error = np.abs(states[-100:, 0] - 0.2).max()  # the last second
    assert error < 5e-5  # the built-in LQR, without integral action, keeps about 1 mm
    nominal, small = P.coefficients(), P.with_ball(SMALL_BALL).coefficients()
    offset = (nominal.F - small.F) * 0.2 / nominal.C  # the voltage the design model overstates
    assert policy.state_dict(state)["d_hat"][0] == pytest.approx(offset, rel=0.02)


# --- the do-mpc MPC ------------------------------------------------------------------------------
def test_mpc_balances_case_2_within_the_stops(mpc):
    states, _ = _run(mpc, 2, 20, 2.5)
    assert np.isfinite(states).all()
    assert np.abs(states[:, 2]).max() <= P.x3_stop
    assert abs(states[-1, 0] - 0.2) < BAND_M


def test_mpc_holds_its_voltage_over_its_period_and_batches_like_rows():
    policy = DoMPC(dt=0.005)
    assert policy.hold == 4
    obs = np.float32([0.3, 0.0, 0.0, 0.0, 0.2])
    voltages, state = [], None
    for _ in range(8):
        action, state = policy.predict(obs, state)
        voltages.append(float(action[0]))
    assert voltages[:4] == [voltages[0]] * 4 and voltages[4:] == [voltages[4]] * 4
    _batch_equals_rows(DoMPC(dt=0.02), 3)
    with pytest.raises(ValueError, match="divide"):
        DoMPC(dt=0.003)


# --- the documented command ----------------------------------------------------------------------
def _compare(tmp_path, policies, seconds):
    out = tmp_path / "mine"
    command = [
        sys.executable, "scripts/compare.py", "--suite", "paper", "--policy", *policies,
        "--out", str(out), "--seconds", str(seconds), "--no-figures", "--no-timing",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": "."}
    subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True, text=True)
    with (out / "scorecard.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("spec", ["lqg=examples.lqg_control:LQG", "mpc=examples.mpc_do_mpc:DoMPC"])
def test_the_examples_resolve_as_the_command_names_them(spec):
    resolved = resolve_policy(spec, dt=0.001)
    assert resolved.kind == "object" and resolved.batched
    assert resolved.label == spec.split("=")[0]


@pytest.mark.slow
def test_the_documented_comparison_runs(tmp_path):
    """docs/model-api.md's command, episodes shortened to 3 s (about two minutes)."""
    policies = ["lqg=examples.lqg_control:LQG", "mpc=examples.mpc_do_mpc:DoMPC", "lqr", "tsfadsc"]
    rows = _compare(tmp_path, policies, 3)
    assert {r["policy"] for r in rows} == {"lqg", "mpc", "lqr", "tsfadsc"}
