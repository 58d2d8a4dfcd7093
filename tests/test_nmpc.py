import math
import sys

import gymnasium as gym
import numpy as np
import pytest
from ballbeam_gym.controllers import CONTROLLERS, LQR, NMPC
from ballbeam_gym.controllers.nmpc import STATUS, _Buffered
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

import ballbeam_gym  # noqa: F401
from ballbeam_gym import BallBeamEnv, BallBeamParams
from ballbeam_gym import _xp as xp
from ballbeam_gym.dynamics import equilibrium_voltage
from ballbeam_gym.integrator import NOMINAL, rk4_step
from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.rollout import rollout, rollout_batch

ca = pytest.importorskip("casadi")

P = BallBeamParams()
OBS = BallBeamEnv().observation_space
SLOW_ENV = 20  # frame_skip: the env steps at the NMPC's 20 ms, the closed loops run 20x faster


@pytest.fixture(scope="module")
def ctrl():
    """The default NMPC at the env's 1 ms."""
    return NMPC()


@pytest.fixture(scope="module")
def ctrl20():
    """The default NMPC on an env stepping at its own 20 ms (hold of 1)."""
    return NMPC(dt=0.02)


def _observations(n, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array([0.05, -0.2, -0.06, -0.5, 0.1])
    hi = np.array([0.35, 0.2, 0.06, 0.5, 0.3])
    return rng.uniform(lo, hi, size=(n, 5)).astype(np.float32)


# --- one physics: the prediction model is the project's RK4 over (7) -----------------------------
def test_xp_dispatches_casadi_symbols_and_keeps_floats_and_arrays():
    x = ca.SX.sym("x")
    for name, value in (("sin", 0.3), ("cos", 0.3), ("sqrt", 0.3), ("asin", 0.3), ("exp", 0.3)):
        f = ca.Function("f", [x], [getattr(xp, name)(x)])
        assert float(f(value)) == pytest.approx(getattr(math, name)(value), rel=1e-15)
    f = ca.Function("f", [x], [xp.clip(x, -1.0, 1.0), xp.where(x > 0, x, 0.0), xp.sign(x)])
    assert [float(v) for v in f(2.0)] == [1.0, 2.0, 1.0]
    assert [float(v) for v in f(-0.5)] == [-0.5, 0.0, -1.0]
    g = ca.Function("g", [x], [xp.minimum(x, 0.5), xp.maximum(0.5, x)])
    assert [float(v) for v in g(0.2)] == [0.2, 0.5]
    assert isinstance(xp.sin(0.3), float) and isinstance(xp.clip(0.3, 0.0, 1.0), float)
    assert isinstance(xp.sin(np.array([0.3])), np.ndarray)


def test_prediction_model_equals_rk4_of_model_7_on_floats(ctrl20):
    rng = np.random.default_rng(0)
    c = P.coefficients()
    h = ctrl20.control_period / ctrl20.rk4_substeps
    for _ in range(20):
        x = (rng.uniform(0, 0.4), rng.uniform(-0.5, 0.5), rng.uniform(-0.09, 0.09), rng.normal())
        u = float(rng.uniform(-12, 12))
        ref = x
        for _ in range(ctrl20.rk4_substeps):
            ref = rk4_step(NOMINAL, *ref, u, 0.0, (0.0,) * 4, c, 0.6, h, P.x3_stop)
        assert_allclose(ctrl20.phi(x, u).full().ravel(), ref, rtol=1e-12, atol=1e-14)


def test_terminal_cost_is_the_riccati_solution_and_near_the_setpoint_nmpc_is_that_lqr(ctrl20):
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    out = ctrl20.phi(x, u)
    lin = ca.Function("lin", [x, u], [ca.jacobian(out, x), ca.jacobian(out, u)])
    u_eq = float(equilibrium_voltage(0.2, 0.0, P.coefficients()))
    a, b = (m.full() for m in lin([0.2, 0, 0, 0], u_eq))
    q, r, p = np.diag(ctrl20.q), ctrl20.r, ctrl20.P
    residual = a.T @ p @ a - p - a.T @ p @ b @ np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a) + q
    assert np.abs(residual).max() < 1e-6 * np.abs(p).max()
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a).ravel()
    dx = np.array([0.0005, 0.0, 0.0, 0.0])
    action, _ = ctrl20.predict(np.r_[0.2 + dx[0], dx[1:], 0.2])
    assert float(action[0]) == pytest.approx(u_eq - k @ dx, abs=2e-3)


def test_plant_parameters_predict_with_the_values_set_and_the_design_values_change_nothing(ctrl20):
    import dataclasses

    from ballbeam_gym.params import COEFFICIENT_FIELDS

    oracle = NMPC(dt=0.02, plant_parameters=COEFFICIENT_FIELDS)
    obs = _observations(4, seed=3)
    a_plain, _ = ctrl20.predict(obs, episode_start=np.ones(4, dtype=bool))
    a_param, _ = oracle.predict(obs, episode_start=np.ones(4, dtype=bool))
    assert_allclose(a_param, a_plain, atol=1e-5)  # the same NLP, its plant fields as parameters
    heavy = dataclasses.replace(P, m_B=2.0 * P.m_B, R_a=1.1 * P.R_a)
    oracle.set_plant(heavy)
    x, u = (0.25, 0.1, 0.02, -0.3), 1.5
    want = NMPC(heavy, dt=0.02).phi(x, u).full().ravel()
    got = oracle._phi_num(x, u, oracle._plant_values).full().ravel()
    assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    assert not np.allclose(got, ctrl20.phi(x, u).full().ravel(), rtol=1e-6)
    a_heavy, _ = oracle.predict(obs, episode_start=np.ones(4, dtype=bool))
    assert np.isfinite(a_heavy).all() and not np.allclose(a_heavy, a_plain, atol=1e-3)


# --- the predict contract ------------------------------------------------------------------------
def test_predict_shapes_single_and_batched(ctrl):
    obs = _observations(3)
    a1, s1 = ctrl.predict(obs[0])
    assert a1.shape == (1,) and a1.dtype == np.float32 and s1.shape == (1, len(ctrl.state_fields))
    ab, sb = ctrl.predict(obs)
    assert ab.shape == (3, 1) and sb.shape == (3, len(ctrl.state_fields))
    assert np.all(np.abs(ab) <= P.u_max)
    a1b, _ = ctrl.predict(obs[:1])
    assert a1b.shape == (1, 1)
    assert "fallbacks" in ctrl.state_fields and ctrl.state_fields[0] == "initialised"


def test_batch_equals_separate_single_calls_row_by_row(ctrl20):
    obs = _observations(4)
    batch_state, single_states = None, [None] * 4
    rng = np.random.default_rng(1)
    for _ in range(8):
        obs = obs + rng.normal(0, [0.002, 0.01, 0.002, 0.02, 0.0], size=obs.shape).astype(
            np.float32
        )
        ab, batch_state = ctrl20.predict(obs, batch_state)
        for i in range(4):
            a, single_states[i] = ctrl20.predict(obs[i], single_states[i])
            assert_allclose(ab[i], a, rtol=1e-6, atol=1e-6)
            assert_allclose(batch_state[i], single_states[i][0], rtol=1e-12, atol=1e-12)
    named = ctrl20.state_dict(batch_state)
    assert np.all(named["has_guess"] == 1.0) and np.all(named["status"] == 1.0)


def test_a_batch_at_1_ms_holds_and_decides_as_single_rows_do_to_the_bit():
    """Rows out of phase (one starts late): some hold while others decide, in the same call."""
    ctrl = NMPC(horizon=3, rk4_substeps=1)
    obs = _observations(3, seed=2)
    batch_state, single_states = None, [None] * 3
    rng = np.random.default_rng(3)
    decided_apart = 0
    for step in range(60):
        obs = obs + rng.normal(0, [0.001, 0.005, 0.001, 0.01, 0.0], size=obs.shape).astype(
            np.float32
        )
        starts = np.array([step == 0, step == 0, step in (0, 7)])
        ab, batch_state = ctrl.predict(obs, batch_state, episode_start=starts)
        for i in range(3):
            a, single_states[i] = ctrl.predict(obs[i], single_states[i], episode_start=starts[i])
            assert_array_equal(ab[i], a[0])
            assert_array_equal(batch_state[i], single_states[i][0])
        hold = ctrl.state_dict(batch_state)["hold_count"]
        decided_apart += int(hold[0] == ctrl.hold - 1) != int(hold[2] == ctrl.hold - 1)
    assert decided_apart >= 4  # the rows did decide at different steps


def test_episode_start_reinitialises_only_its_rows(ctrl20):
    obs = _observations(4)
    _, state = ctrl20.predict(obs)
    for _ in range(3):
        _, state = ctrl20.predict(obs, state)
    fresh_actions, fresh_state = ctrl20.predict(obs)
    starts = np.array([True, False, True, False])
    actions, new_state = ctrl20.predict(obs, state, episode_start=starts)
    cont_actions, cont_state = ctrl20.predict(obs, state)
    assert_array_equal(actions[starts], fresh_actions[starts])
    assert_array_equal(new_state[starts], fresh_state[starts])
    assert_array_equal(actions[~starts], cont_actions[~starts])
    assert_array_equal(new_state[~starts], cont_state[~starts])


def test_evaluate_policy_on_one_env_and_on_a_dummy_vec_env(ctrl):
    kwargs = dict(episode_seconds=0.5)
    single = [
        evaluate_policy(
            ctrl,
            gym.make("BallBeam-v0", case=c, **kwargs),
            n_eval_episodes=1,
            return_episode_rewards=True,
        )[0][0]
        for c in (1, 2)
    ]
    venv = DummyVecEnv([lambda c=c: gym.make("BallBeam-v0", case=c, **kwargs) for c in (1, 2)])
    rewards, lengths = evaluate_policy(ctrl, venv, n_eval_episodes=2, return_episode_rewards=True)
    assert sorted(rewards) == pytest.approx(sorted(single), rel=1e-9)
    assert lengths == [500, 500]


def test_the_voltage_is_held_over_the_control_period_as_on_an_env_at_20_ms(ctrl20):
    ctrl = NMPC(measurement="last")  # on the 20 ms env a solve sees one sample: the last
    fine = rollout(ctrl, case=2, episode_seconds=1.0)
    coarse = rollout(ctrl20, case=2, frame_skip=SLOW_ENV, episode_seconds=1.0)
    held = fine.inputs[:-1].reshape(-1, ctrl.hold)
    assert ctrl.hold == 20 and np.all(held == held[:, :1])
    assert_allclose(held[:, 0], coarse.inputs[:-1], rtol=1e-9, atol=1e-9)
    assert_allclose(fine.states[:: ctrl.hold], coarse.states, rtol=1e-9, atol=1e-12)


def test_a_solve_starts_from_the_mean_of_the_samples_since_the_last(ctrl):
    rng = np.random.default_rng(3)
    obs = np.tile([0.3, 0.0, 0.01, 0.0, 0.2], (2 * ctrl.hold, 1))
    obs[:, [0, 1, 3]] += rng.normal(0.0, [5e-4, 0.1, 0.05], (2 * ctrl.hold, 3))
    f = ctrl.state_fields
    state = None
    for k, o in enumerate(obs):
        _, state = ctrl.predict(o.astype(np.float32), state)
        if k == 0:  # the first solve: its window is the one sample
            assert_allclose(state[0, f.index("x1_prev")], np.float32(o[0]))
    window = obs[1 : ctrl.hold + 1].astype(np.float32).astype(np.float64)
    row = state[0]
    prev = row[f.index("x1_prev") : f.index("x4_prev") + 1]
    assert_allclose(prev[[0, 1, 3]], window[:, [0, 1, 3]].mean(axis=0), rtol=1e-12)
    assert prev[2] == np.float32(obs[ctrl.hold, 2])  # the beam's angle: the last sample
    assert row[f.index("window_n")] == ctrl.hold - 1  # the samples since the second solve


@pytest.mark.slow
def test_under_the_rig_noise_the_mean_balances_and_the_last_sample_does_not():
    from ballbeam_gym.lab.runner import run_episodes
    from ballbeam_gym.lab.suites import get_suite

    episodes = [e for e in get_suite("holdout").episodes if "rig" in e.tags][:3]
    mean = run_episodes(NMPC(), episodes)
    last = run_episodes(NMPC(measurement="last"), episodes)
    assert all(r.metrics["success"] for r in mean)
    assert not any(r.metrics["success"] for r in last)


def test_one_object_serves_any_number_of_rows(ctrl20):
    obs = _observations(1)[0]
    _, s = ctrl20.predict(obs)
    for _ in range(5):
        ctrl20.predict(_observations(3, seed=5))  # other envs using the same object
    assert_array_equal(ctrl20.predict(obs, s)[0], ctrl20.predict(obs, s)[0])


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0, 1, allow_nan=False), min_size=5, max_size=5), st.integers(0, 2))
def test_any_observation_in_the_space_gives_finite_volts(ctrl20, fractions, warm_steps):
    lo, hi = OBS.low.astype(np.float64), OBS.high.astype(np.float64)
    obs = (lo + np.array(fractions) * (hi - lo)).astype(np.float32)
    obs[4] = np.clip(obs[4], 0.001, 0.399)
    action, state = ctrl20.predict(obs)
    for _ in range(warm_steps):
        action, state = ctrl20.predict(obs, state)
    assert np.isfinite(action).all() and np.isfinite(state).all()
    assert abs(float(action[0])) <= P.u_max


def test_bad_arguments_raise_naming_the_value():
    with pytest.raises(ValueError, match=r"dt = 0.003 s must divide control_period = 0.02 s"):
        NMPC(dt=0.003)
    with pytest.raises(ValueError, match="dt must be a finite control period"):
        NMPC(dt=0.0)
    with pytest.raises(ValueError, match=r"NMPC horizon must be an integer in \[1, 200\], got 0"):
        NMPC(horizon=0)
    with pytest.raises(ValueError, match=r"valid solvers are \['fatrop', 'ipopt', 'sqpmethod'\]"):
        NMPC(solver="snopt")
    with pytest.raises(
        ValueError, match=r"valid models are \['nominal', 'simplified', 'consistent'\]"
    ):
        NMPC(model="fuzzy")
    with pytest.raises(ValueError, match=r"plant_parameters must be distinct fields among .*'m_B'"):
        NMPC(plant_parameters=("mass",))
    with pytest.raises(ValueError, match="plant must be a BallBeamParams, got"):
        NMPC().set_plant({"m_B": 0.1})
    with pytest.raises(
        ValueError, match=r"NMPC estimator_gain must be a finite real number in \[0, 1\], got 2"
    ):
        NMPC(estimator_gain=2)
    with pytest.raises(
        ValueError, match=r"unknown measurement 'median'; valid are \['mean', 'last'\]"
    ):
        NMPC(measurement="median")
    with pytest.raises(
        ValueError, match=r"NMPC x3_margin must be a finite real number in \[0, 0\.095\) rad"
    ):
        NMPC(x3_margin=0.1)
    with pytest.raises(ValueError, match=r"NMPC q must be a sequence of 4 real numbers, got 2"):
        NMPC(q=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"shape \(5,\) or \(n_envs, 5\)"):
        NMPC(horizon=2).predict(np.zeros(4))


def test_without_casadi_the_import_works_and_construction_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)
    from ballbeam_gym.controllers import NMPC as Again

    with pytest.raises(ImportError, match=r'pip install "ballbeam-tsfadsc\[mpc\]"'):
        Again()


def test_nmpc_is_a_builtin_controller():
    assert CONTROLLERS["nmpc"] is NMPC


@pytest.mark.parametrize("solver", ["fatrop", "ipopt", "sqpmethod"])
def test_the_solvers_print_nothing_and_agree(capfd, solver, ctrl20):
    other = NMPC(dt=0.02, solver=solver)
    obs, tilted = np.array([0.38, 0.0, 0.0, 0.0, 0.2]), np.array([0.38, 0.0, 0.01, 0.0, 0.2])
    a, s = other.predict(obs)
    a, s = other.predict(tilted, s)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    b, t = ctrl20.predict(obs)
    b, t = ctrl20.predict(tilted, t)
    assert other.state_dict(s)["status"][0] == 1.0
    assert float(a[0]) == pytest.approx(float(b[0]), abs=2e-3)


# --- constraints, warm start, fallback ---------------------------------------------------------
def test_constraints_hold_along_closed_loops(ctrl20):
    """The voltage within the supply, the predicted and the actual beam inside the stops."""
    for case in (1, 2):
        env = BallBeamEnv(case=case, frame_skip=SLOW_ENV, episode_seconds=3.0)
        obs, _ = env.reset(seed=0)
        state, done, soft = None, False, P.x3_stop - ctrl20.x3_margin
        while not done:
            action, state = ctrl20.predict(obs, state)
            assert abs(float(action[0])) <= P.u_max
            x_pred, u_pred = ctrl20.solution(state)
            assert np.abs(x_pred[1:, 2]).max() <= soft + 1e-5  # the margin, up to the penalty
            assert np.abs(u_pred).max() <= P.u_max + 1e-6  # the solver's bound tolerance
            assert np.all((x_pred[:, 0] >= 0.0) & (x_pred[:, 0] <= P.l))
            obs, _, terminated, truncated, info = env.step(action)
            assert abs(env.state[2]) < P.x3_stop and info["beam_on_stop"] == 0
            done = terminated or truncated
        assert not terminated and ctrl20.state_dict(state)["fallbacks"][0] == 0


def test_warm_start_gives_the_cold_start_solution_in_fewer_iterations(ctrl20):
    traj = rollout(ctrl20, case=2, frame_skip=SLOW_ENV, episode_seconds=0.5)
    obs = traj.observations[-1]
    _, warm = ctrl20.predict(obs, _last_state(ctrl20, traj))
    cold_row = _last_state(ctrl20, traj).copy()
    cold_row[0, ctrl20.state_fields.index("has_guess")] = 0.0
    _, cold = ctrl20.predict(obs, cold_row)
    xw, uw = ctrl20.solution(warm)
    xc, uc = ctrl20.solution(cold)
    assert_allclose(uw, uc, atol=1e-3)
    assert_allclose(xw, xc, atol=1e-5)
    named_w, named_c = ctrl20.state_dict(warm), ctrl20.state_dict(cold)
    assert named_w["status"][0] == named_c["status"][0] == 1.0
    assert named_w["iterations"][0] <= named_c["iterations"][0]


def _last_state(ctrl, traj):
    """The controller's state after the trajectory's second-to-last step, from its diagnostics."""
    row = [1.0] + [float(traj.diagnostics[f][-1]) for f in ctrl.state_fields[1:]]
    return np.array([row])


def test_a_forced_solver_failure_takes_the_fallback_and_stays_finite():
    failing = NMPC(dt=0.02, max_iter=1)
    traj = rollout(failing, case=3, frame_skip=SLOW_ENV, episode_seconds=2.0)
    d = traj.diagnostics
    assert np.all(np.isfinite(traj.inputs)) and np.all(np.abs(traj.inputs) <= P.u_max)
    assert_array_equal(d["fallbacks"][:-1], np.arange(1, len(traj.time)))
    assert np.all(d["status"] == 2) and np.all(d["has_guess"] == 0)
    # the fallback is the LQR at 20 ms less the disturbance estimate
    lqr = LQR(dt=0.02)
    x, yd = traj.observations[5, :4], 0.2
    u_eq = float(equilibrium_voltage(yd, 0.0, P.coefficients()))
    expected = u_eq - lqr.K @ (x - [yd, 0, 0, 0]) - d["d_hat"][5]
    assert traj.inputs[5] == pytest.approx(np.clip(expected, -12, 12), abs=1e-6)  # float32
    assert STATUS[2].startswith("fallback")


def test_an_infeasible_start_a_raising_or_a_nan_solver_fall_back(monkeypatch):
    ctrl = NMPC(dt=0.02)
    obs = np.array([0.2, 0.0, 0.094, 3.0, 0.2])  # beam driven past the stop within 20 ms
    a, s = ctrl.predict(obs)
    named = ctrl.state_dict(s)
    assert np.isfinite(a).all() and named["status"][0] in (2.0, 3.0) and named["fallbacks"][0] == 1
    a, s = ctrl.predict(np.array([0.2, 0.0, 0.0, 0.0, 0.2]), s)  # and it recovers, cold
    assert ctrl.state_dict(s)["status"][0] == 1.0 and ctrl.state_dict(s)["fallbacks"][0] == 1

    real = ctrl._solver

    class NaNSolver:
        def __call__(self, **kwargs):
            out = real(**kwargs)
            return {**out, "x": out["x"] * np.nan}

        def stats(self):
            return {"success": True, "iter_count": 3}

    monkeypatch.setattr(ctrl, "_solver", NaNSolver())
    a, s = ctrl.predict(obs * 0 + [0.3, 0, 0, 0, 0.2])
    assert np.isfinite(a).all() and ctrl.state_dict(s)["status"][0] == 4.0

    def raising(**kwargs):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(ctrl, "_solver", raising)
    a, s = ctrl.predict(obs * 0 + [0.3, 0, 0, 0, 0.2], s)
    assert np.isfinite(a).all() and ctrl.state_dict(s)["status"][0] == 4.0
    assert ctrl.state_dict(s)["fallbacks"][0] == 2


def test_the_buffered_solver_and_gamma_give_what_casadis_calls_give():
    """The NMPC calls its solver and Gamma through buffers; a plain CasADi call gives the same."""
    import casadi as ca

    ctrl = NMPC(dt=0.02)
    x = [0.22, -0.05, 0.03, 0.4]
    buffered = ctrl._gamma_buffer(x=x, u=1.5, p=ctrl._plant_values)["gamma"].copy()
    assert_array_equal(buffered, ctrl._gamma(x, 1.5, ctrl._plant_values).full().ravel())
    refs = ctrl.reference_nodes([*x, 0.25, 0.0, 0.0])
    guess = ctrl._guess(np.array(x), 0.25, 0.0, [0.0] * len(ctrl.state_fields))
    p = np.r_[x, 0.0, refs.ravel(), ctrl._plant_values]
    w = ctrl._solver(x0=guess, p=p)["x"].copy()
    iterations = ctrl._solver.stats()["iter_count"]
    plain = ctrl._nlpsol(x0=guess, p=p, lbx=ctrl._lbw, ubx=ctrl._ubw, lbg=ctrl._lbg, ubg=ctrl._ubg)
    assert_array_equal(w, plain["x"].full().ravel())
    assert iterations == ctrl._nlpsol.stats()["iter_count"] > 0
    assert ctrl._solver(x0=0.0 * guess)["x"] is ctrl._solver.outputs["x"]  # p kept from before
    assert ctrl._solver.stats()["iter_count"] > iterations  # a cold start: its own statistics
    with pytest.raises(TypeError):
        ctrl._solver.inputs["x0"] = guess  # the buffer holds the arrays' memory: no replacing
    s = ca.MX.sym("s")
    scaled = _Buffered(ca.Function("h", [s, ca.MX.sym("k")], [s * 3.0]), i1=5.0)
    assert (scaled.inputs["i1"][0], scaled(i0=2.0)["o0"][0]) == (5.0, 6.0)  # a fixed input
    with pytest.raises(ValueError, match=r"h has no input \['k'\]; it has \['i0', 'i1'\]"):
        _Buffered(scaled.function, k=1.0)
    checked = _Buffered(ca.Function("f", [s], [s.attachAssert(s > 0, "s must be positive")]))
    assert checked(i0=2.0)["o0"][0] == 2.0
    with pytest.raises(RuntimeError, match="s must be positive"):
        checked(i0=-1.0)
    with pytest.raises(ValueError, match="not dense"):
        _Buffered(ca.Function("g", [s], [ca.jacobian(ca.vertcat(s, 1), s)]))


def test_one_nmpc_serves_threads_that_call_it_at_once():
    """Each thread has buffers of its own: concurrent rows get what they get one after the other."""
    import copy
    import pickle
    from concurrent.futures import ThreadPoolExecutor

    ctrl = NMPC(dt=0.02)
    rng = np.random.default_rng(4)
    starts = [[rng.uniform(0.1, 0.3), 0.0, rng.uniform(-0.05, 0.05), 0.0, 0.2] for _ in range(4)]

    def episode(obs0):
        obs, state, out = np.array(obs0), None, []
        for _ in range(25):  # every call decides (dt = control period)
            u, state = ctrl.predict(obs, state)
            out.append(float(u[0]))
            obs = obs + np.array([0.001, 0.0, 0.001 * np.sign(out[-1]), 0.0, 0.0])
        return out

    alone = [episode(o) for o in starts]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(episode, starts))
    assert together == alone and len({a[-1] for a in alone}) == 4
    # and it pickles and copies (a process pool's arguments), each copy with buffers of its own
    for copied in (pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)):
        assert copied._solver._local is not ctrl._solver._local
        ctrl = copied
        assert episode(starts[0]) == alone[0]


# --- closed loop ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def case_runs(ctrl20):
    """Cases 1-3 for 6 s and case 4 for 14 s (its pulse comes at 10 s), at 50 Hz."""
    return {
        c: rollout(ctrl20, case=c, frame_skip=SLOW_ENV, episode_seconds=14.0 if c == 4 else 6.0)
        for c in (1, 2, 3, 4)
    }


@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_cases_1_to_4_end_in_the_band_never_on_a_stop_without_fallback(case_runs, case):
    traj = case_runs[case]
    m = metrics(traj)
    assert m["success"] and abs(traj.error[-1]) <= BAND_M, m
    assert m["settling_time_s"] < 2.5 and m["time_on_stop_s"] == 0.0
    assert np.abs(traj.states[:, 2]).max() < P.x3_stop
    assert traj.diagnostics["fallbacks"][-1] == 0
    if case == 4:
        assert m["recovery_time_s"] < 2.0


def test_small_ball_steady_state_error_within_half_a_millimetre_thanks_to_the_estimator(
    case_runs,
):
    offset_free = metrics(case_runs[3])["steady_state_error_m"]
    plain = metrics(
        rollout(NMPC(dt=0.02, estimator_gain=0.0), case=3, frame_skip=SLOW_ENV, episode_seconds=6)
    )["steady_state_error_m"]
    assert offset_free < 0.5e-3 and offset_free < 0.1 * plain
    assert case_runs[3].diagnostics["d_hat"][-1] == pytest.approx(
        (P.F - P.with_ball("small").F) * 0.2 / P.C, rel=0.05
    )


@pytest.mark.slow
def test_balances_beyond_the_paper_cases():
    from test_controllers import BEYOND

    options = {
        key: [s.get(key, default) for s in BEYOND]
        for key, default in (("x0", None), ("target", 0.2), ("ball", "nominal"))
    }
    options["x0"] = np.array(options["x0"])
    runs = rollout_batch(NMPC(dt=0.02), len(BEYOND), options=options, frame_skip=SLOW_ENV)
    failed = [(BEYOND[i], metrics(r)) for i, r in enumerate(runs) if not metrics(r)["success"]]
    assert not failed
    assert all(metrics(r)["time_on_stop_s"] == 0.0 for r in runs)
    assert all(r.diagnostics["fallbacks"][-1] == 0 for r in runs)


def test_solve_time_stats_returns_every_solve():
    from ballbeam_gym.lab.nmpc_timing import solve_time_stats

    ctrl = NMPC(dt=0.02, horizon=5)
    ctrl.solve_log = None
    stats = solve_time_stats(ctrl, cases=(1,), episode_seconds=0.4, pendulum_calls=200)
    assert stats["solves"] == 20 and stats["solve_ms"].shape == (20,)
    assert np.all(stats["solve_ms"] > 0) and stats["p99_ms"] >= stats["median_ms"] > 0
    assert stats["pendulum_step_us"] > 0 and stats["fallbacks"] == 0
    assert ctrl.solve_log is None
