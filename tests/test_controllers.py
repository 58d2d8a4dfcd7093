import math

import gymnasium as gym
import numpy as np
import pytest
from ballbeam_gym.controllers import DSC, LQR, SMC, TSFADSC, InfeasibleArcsineError
from ballbeam_gym.controllers.lqr import linearise
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

import ballbeam_gym  # noqa: F401
from ballbeam_gym import BallBeamEnv, BallBeamParams
from ballbeam_gym.integrator import DT_INTERNAL, NOMINAL, rk4_step
from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.rollout import rollout, rollout_batch
from ballbeam_gym.params import SMALL_BALL

CONTROLLERS = [DSC, TSFADSC, SMC, LQR]
P = BallBeamParams()
OBS = BallBeamEnv().observation_space


def _observations(n, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array([0.0, -0.5, -0.09, -1.0, 0.1])
    hi = np.array([0.4, 0.5, 0.09, 1.0, 0.3])
    return rng.uniform(lo, hi, size=(n, 5)).astype(np.float32)


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_predict_shapes_single_and_batched(cls):
    ctrl = cls()
    obs = _observations(3)
    a1, s1 = ctrl.predict(obs[0])
    assert a1.shape == (1,) and a1.dtype == np.float32 and s1.shape == (1, len(ctrl.state_fields))
    ab, sb = ctrl.predict(obs)
    assert ab.shape == (3, 1) and sb.shape == (3, len(ctrl.state_fields))
    assert np.all(np.abs(ab) <= P.u_max)
    a1b, _ = ctrl.predict(obs[:1])  # a batch of one stays batched
    assert a1b.shape == (1, 1)


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_batch_equals_separate_single_calls_row_by_row(cls):
    ctrl = cls()
    obs = _observations(6)
    batch_state, single_states = None, [None] * 6
    rng = np.random.default_rng(1)
    for _ in range(25):
        obs = obs + rng.normal(0, [0.002, 0.01, 0.002, 0.02, 0.0], size=obs.shape).astype(
            np.float32
        )
        ab, batch_state = ctrl.predict(obs, batch_state)
        for i in range(6):
            a, single_states[i] = ctrl.predict(obs[i], single_states[i])
            assert_allclose(ab[i], a, rtol=1e-6, atol=1e-6)  # float32 actions
            assert_allclose(batch_state[i], single_states[i][0], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_episode_start_reinitialises_only_its_rows(cls):
    ctrl = cls()
    obs = _observations(4)
    _, state = ctrl.predict(obs)
    for _ in range(5):
        _, state = ctrl.predict(obs, state)
    fresh_actions, fresh_state = ctrl.predict(obs)  # state=None: every row afresh
    starts = np.array([True, False, True, False])
    actions, new_state = ctrl.predict(obs, state, episode_start=starts)
    cont_actions, cont_state = ctrl.predict(obs, state)
    assert_array_equal(actions[starts], fresh_actions[starts])
    assert_array_equal(new_state[starts], fresh_state[starts])
    assert_array_equal(actions[~starts], cont_actions[~starts])
    assert_array_equal(new_state[~starts], cont_state[~starts])


def test_the_state_lives_in_the_returned_state_not_on_the_object():
    ctrl = TSFADSC()
    obs = _observations(1)[0]
    a, s = ctrl.predict(obs)
    for _ in range(10):
        ctrl.predict(obs, s)  # other envs using the same object
    assert_array_equal(ctrl.predict(obs, s)[0], ctrl.predict(obs, s)[0])
    assert ctrl.state_dict(s)["rho1"].shape == (1,)


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_evaluate_policy_on_one_env_and_on_a_dummy_vec_env(cls):
    ctrl = cls(dt=0.001)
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


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(0, 1, allow_nan=False), min_size=5, max_size=5),
    st.sampled_from(CONTROLLERS),
    st.integers(0, 3),
)
def test_any_observation_in_the_space_gives_finite_volts(fractions, cls, warm_steps):
    lo, hi = OBS.low.astype(np.float64), OBS.high.astype(np.float64)
    obs = (lo + np.array(fractions) * (hi - lo)).astype(np.float32)
    obs[4] = np.clip(obs[4], 0.001, 0.399)  # the setpoint lies strictly inside the beam
    ctrl = cls()
    action, state = ctrl.predict(obs)
    for _ in range(warm_steps):
        action, state = ctrl.predict(obs, state)
    assert np.isfinite(action).all() and np.isfinite(state).all()
    assert abs(float(action[0])) <= P.u_max


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_bad_input_raises(cls):
    ctrl = cls()
    with pytest.raises(ValueError, match=r"shape \(5,\) or \(n_envs, 5\)"):
        ctrl.predict(np.zeros(4))
    with pytest.raises(ValueError, match="must be finite"):
        ctrl.predict(np.array([0.2, np.nan, 0, 0, 0.2]))
    with pytest.raises(ValueError, match="must be finite"):
        ctrl.predict(np.array([[0.2, 0, 0, 0, 0.2], [0.2, np.inf, 0, 0, 0.2]]))
    with pytest.raises(ValueError, match=r"state must have shape \(2,"):
        ctrl.predict(np.zeros((2, 5)) + 0.2, state=np.zeros((3, len(ctrl.state_fields))))
    with pytest.raises(ValueError, match="episode_start must have 2 entries"):
        ctrl.predict(np.zeros((2, 5)) + 0.2, episode_start=[True])
    with pytest.raises(ValueError, match="dt must be a finite control period"):
        cls(dt=0.0)
    ctrl.predict(np.array([0.2, 0, 0, 0, 0.2]))  # still usable


def test_bad_gains_raise():
    with pytest.raises(ValueError, match=r"TSFADSC k must be a sequence of 4 real numbers, got 3"):
        TSFADSC(k=(0.5, 1.0, 30.0))
    with pytest.raises(ValueError, match=r"valid values are \['saturation', 'sign'\]"):
        TSFADSC(switching="tanh")
    with pytest.raises(
        ValueError,
        match=r"TSFADSC x3_command_limit must be a finite real number in \(0, 0\.095\] rad",
    ):
        TSFADSC(x3_command_limit=0.2)
    with pytest.raises(ValueError, match="on_infeasible must be 'clip' or 'raise'"):
        DSC(on_infeasible="warn")
    with pytest.raises(
        ValueError, match=r"DSC tau\[1\] must be a finite real number > 0 s, got 0\.0"
    ):
        DSC(tau=(0.1, 0.0, 0.1))


# --- closed loop, the paper's cases ---------------------------------------------------------------
@pytest.fixture(scope="module")
def case_runs():
    """Every controller on cases 1-4 (simulation, 1 ms)."""
    return {
        cls.__name__: {c: metrics(rollout(cls(), case=c)) for c in (1, 2, 3, 4)}
        for cls in CONTROLLERS
    }


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_case_1_every_controller_ends_in_the_band(case_runs, cls):
    m = case_runs[cls.__name__][1]
    assert m["success"], m


def test_case_1_tsfadsc_reaches_the_band_sooner_than_dsc(case_runs):
    assert case_runs["TSFADSC"][1]["settling_time_s"] < case_runs["DSC"][1]["settling_time_s"]


def test_case_3_tsfadsc_steady_state_error_below_dsc(case_runs):
    tsf, dsc = case_runs["TSFADSC"][3], case_runs["DSC"][3]
    assert tsf["steady_state_error_m"] < dsc["steady_state_error_m"]
    assert tsf["steady_state_error_m"] < BAND_M < dsc["steady_state_error_m"]


@pytest.mark.parametrize("case", [2, 3, 4])
def test_tsfadsc_and_smc_balance_cases_2_to_4(case_runs, case):
    assert case_runs["TSFADSC"][case]["success"]
    if case != 2:
        assert case_runs["SMC"][case]["success"]


def test_dsc_feasibility_flag_and_raise_option():
    obs = np.array([0.4, 0.0, 0.0, 10.0, 0.2])  # A x1 x4^2 = 28 m/s^2 > A g: |f| > 1
    _, state = DSC().predict(obs)
    named = DSC().state_dict(state)
    assert abs(named["f"][0]) > 1.0 and named["f_infeasible"][0] == 1.0
    _, state = DSC().predict(np.array([0.38, 0.0, 0.0, 0.0, 0.2]))
    assert DSC().state_dict(state)["f_infeasible"][0] == 0.0
    with pytest.raises(InfeasibleArcsineError, match=r"\|f\(t\)\| > 1"):
        DSC(on_infeasible="raise").predict(obs)
    with pytest.raises(InfeasibleArcsineError):
        DSC(on_infeasible="raise").predict(np.stack([obs, obs * 0 + 0.2]))


def test_dsc_f_is_recorded_at_every_step():
    traj = rollout(DSC(), case=1, episode_seconds=1.0)
    assert traj.diagnostics["f"].shape == traj.time.shape
    assert 0.0 < np.abs(traj.diagnostics["f"]).max() < 1.0


# --- the documented departures of TSFADSC from the paper ---------------------------------------------
def test_literal_sign_law_loses_the_ball_where_the_default_balances():
    literal = metrics(rollout(TSFADSC(switching="sign", x3_command_limit=None), case=1))
    default = metrics(rollout(TSFADSC(), case=1))
    assert not literal["success"] and default["success"]


def test_literal_law_commands_angles_beyond_the_stops_and_the_limit_prevents_it():
    unlimited = rollout(
        TSFADSC(switching="sign", x3_command_limit=None), case=1, episode_seconds=3.0
    )
    x3d = unlimited.diagnostics["x3d"]
    assert np.abs(x3d).max() > P.x3_stop
    first = unlimited.time[np.flatnonzero(np.abs(x3d) > P.x3_stop)[0]]
    assert first < 2.5
    limited = rollout(TSFADSC(switching="sign"), case=1, episode_seconds=3.0)
    assert np.abs(limited.diagnostics["x3d"]).max() <= P.x3_stop


def test_boundary_layer_must_not_be_too_thin():
    thin = metrics(rollout(TSFADSC(boundary_layer=(0.01, 0.01, 0.01, 0.1)), case=1))
    assert not thin["success"]


def test_command_limit_is_inactive_in_the_paper_cases():
    for case in (1, 2, 3, 4):
        a = rollout(TSFADSC(), case=case, episode_seconds=12.0)
        b = rollout(TSFADSC(x3_command_limit=None), case=case, episode_seconds=12.0)
        assert_array_equal(a.states, b.states)


# --- beyond the paper's cases ---------------------------------------------------------------------
BEYOND = [
    {"x0": [0.38, 0.05, 0.0, 0.0]},
    {"x0": [0.3, 0.2, 0.0, 0.0]},
    {"x0": [0.02, 0.2, 0.0, 0.0]},
    {"x0": [0.05, -0.1, 0.0, 0.0]},
    {"x0": [0.38, 0.0, 0.09, 0.0]},
    {"x0": [0.02, 0.0, -0.09, 0.0]},
    {"x0": [0.02, 0.0, 0.0, 0.0], "target": 0.3},
    {"x0": [0.38, 0.0, 0.0, 0.0], "target": 0.1},
    {"x0": [0.38, 0.0, 0.0, 0.0], "ball": {"mass": 0.025, "radius": 0.009}},
    {"x0": [0.38, 0.0, 0.0, 0.0], "ball": {"mass": 0.032, "radius": 0.010}},
    {"x0": [0.38, 0.0, 0.0, 0.0], "ball": {"mass": 0.018, "radius": 0.008}},
    {"x0": [0.02, 0.0, 0.09, 0.0], "target": 0.25, "ball": "small"},
]


@pytest.mark.parametrize("cls", [TSFADSC, SMC])
def test_robust_designs_balance_beyond_the_paper_cases(cls):
    options = {
        key: [s.get(key, default) for s in BEYOND]
        for key, default in (("x0", None), ("target", 0.2), ("ball", "nominal"))
    }
    options["x0"] = np.array(options["x0"])
    runs = rollout_batch(cls(), len(BEYOND), options=options)
    failed = [
        (BEYOND[i], metrics(r)["steady_state_error_m"])
        for i, r in enumerate(runs)
        if not metrics(r)["success"]
    ]
    assert not failed


# --- model knowledge is an argument -----------------------------------------------------------------
def test_design_parameters_are_separate_from_the_plant():
    nominal = metrics(rollout(DSC(), case=3))
    matched = metrics(rollout(DSC(params=P.with_ball(SMALL_BALL)), case=3))
    assert nominal["steady_state_error_m"] > 0.005 > 0.001 > matched["steady_state_error_m"]


# --- LQR and SMC design checks -------------------------------------------------------------------------
def test_lqr_jacobian_matches_the_nonlinear_model_near_the_equilibrium():
    c = P.coefficients()
    a, b = linearise(c, 0.2)
    u_eq = (c.E + c.F * 0.2) / c.C
    dx = np.array([0.002, 0.0, 0.001, 0.0])
    du = 0.05
    x = tuple((np.array([0.2, 0, 0, 0]) + dx).tolist())
    z = dx.copy()
    h = DT_INTERNAL
    for _ in range(100):  # 0.1 s
        x = rk4_step(NOMINAL, *x, u_eq + du, 0.0, (0.0, 0.0, 0.0, 0.0), c, 0.6, h, 1.0)
        z = z + h * (a @ z + b[:, 0] * du)
    assert_allclose(np.array(x) - [0.2, 0, 0, 0], z, rtol=0.02, atol=1e-6)
    # The structure of the ball row: x2' = -A g x3 to first order.
    assert a[1, 2] == pytest.approx(-c.A * c.g, rel=1e-6)


def test_lqr_closed_loop_is_stable_and_q_r_are_documented():
    ctrl = LQR()
    from scipy.signal import cont2discrete

    ad, bd, *_ = cont2discrete((ctrl.A_lin, ctrl.B_lin, np.eye(4), np.zeros((4, 1))), ctrl.dt)
    assert np.abs(np.linalg.eigvals(ad - bd @ ctrl.K[None, :])).max() < 1.0
    assert ctrl.q == (100.0, 25.0, 400.0, 1.0) and ctrl.r == pytest.approx(1 / 16)


def test_smc_surface_places_the_sliding_poles():
    ctrl = SMC(pole=3.0)
    g1, g2, g3 = ctrl.gamma
    a = P.A * P.g
    roots = np.roots([1.0, g1, -a * g2, -a * g3])
    assert_allclose(roots, [-3.0, -3.0, -3.0], atol=1e-4)


def test_integral_smc_places_four_sliding_poles_and_clamps_its_integral():
    ctrl = SMC(pole=3.0, integral=True, integral_band=0.02)
    g1, g2, g3 = ctrl.gamma
    a = P.A * P.g
    roots = np.roots([1.0, g1, -a * g2, -a * g3, -a * ctrl.gamma0])
    assert_allclose(roots, [-3.0] * 4, atol=1e-3)
    assert ctrl.z_max * abs(ctrl.gamma0) == pytest.approx(0.02 * abs(g3))  # cancels 20 mm
    # a start 0.2 m from y_d (case 1): z is clamped, so the integral cannot wind up
    traj = rollout(ctrl, case=1)
    z = traj.diagnostics["z"]
    assert np.abs(z).max() == pytest.approx(ctrl.z_max) and metrics(traj)["success"]
    # without it, the design and its state are the paper-comparison SMC's: z stays 0
    plain = rollout(SMC(pole=3.0), case=1)
    assert not plain.diagnostics["z"].any() and SMC(pole=3.0).gamma[0] == 9.0
    for bad, match in ((dict(integral=1), "SMC integral must be True or False, got 1"),
                       (dict(integral_band=0.0), "SMC integral_band must be .* > 0 m, got 0.0")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            SMC(**bad)


def test_integral_smc_keeps_the_band_where_the_noise_leaves_the_tuned_smc_off():
    """The rig's noisy rates rectify into an offset that only the integral surface removes."""
    from ballbeam_gym.lab.resolve import resolve_policy
    from ballbeam_gym.lab.runner import run_episodes
    from ballbeam_gym.lab.suites import get_suite

    suite = get_suite("validation")  # where the question was asked; never `test`
    noisy = [e for e in suite.episodes if e.rig and e.rig.get("noise")][:2]
    # study smc-v2's best, the plain surface tuned on the common distribution (the shipped
    # smc-tuned before it was re-tuned with the integral), and the same gains with the integral
    plain = "smc:pole=7.511192857152402:k=4.398527428170893:eta=4.609519291427694:phi=0.0015094"
    outcomes = {}
    for spec in (plain, f"{plain}:integral=True"):
        results = run_episodes(resolve_policy(spec), noisy, env_kwargs=suite.env_kwargs)
        outcomes[spec] = [
            (r.metrics["success"], r.metrics["steady_state_error_m"]) for r in results
        ]
    assert all(not ok and err > BAND_M for ok, err in outcomes[plain])
    assert all(ok and err < 1e-3 for ok, err in outcomes[f"{plain}:integral=True"])
    assert resolve_policy("smc-tuned").policy.integral  # the shipped design is the integral one


def test_controllers_run_at_the_envs_control_period():
    env = gym.make("BallBeam-v0", case=1, frame_skip=5)
    for cls in (TSFADSC, SMC):
        m = metrics(rollout(cls(dt=env.unwrapped.dt), env=env))
        assert m["success"]


def test_no_nan_near_the_singularity_of_58():
    obs = np.array([0.2, 0.0, 0.0999, 0.0, 0.2])  # an observation past the stops (sensor noise)
    for cls in CONTROLLERS:
        a, _ = cls().predict(obs)
        assert math.isfinite(float(a[0]))
