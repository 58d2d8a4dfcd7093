import dataclasses
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from ballbeam_gym.controllers import LQR, NMPC
from ballbeam_gym.controllers.lqr import linearise as lqr_linearise
from numpy.testing import assert_allclose, assert_array_equal

import ballbeam_gym
from ballbeam_gym import dynamics
from ballbeam_gym.adapters import casadi_functions, control_nlsys, control_ss, do_mpc_model
from ballbeam_gym.integrator import MODELS, state_derivative
from ballbeam_gym.model import MODEL_NAMES, BallBeamModel, substeps
from ballbeam_gym.params import COEFFICIENT_FIELDS, SMALL_BALL, BallBeamParams, derive_coefficients

ca = pytest.importorskip("casadi")
ct = pytest.importorskip("control")
do_mpc = pytest.importorskip("do_mpc")

P = BallBeamParams()


def _points(n, seed=0):
    """States off the stops and voltages within the supply."""
    rng = np.random.default_rng(seed)
    x = rng.uniform([0.02, -0.5, -0.09, -1.0], [0.38, 0.5, 0.09, 1.0], size=(n, 4))
    return x, rng.uniform(-12.0, 12.0, size=n)


def _case1_run(frame_skip):
    """Case 1 under the built-in LQR: the env's states and the voltages it applied."""
    env = gym.make("BallBeam-v0", case=1, frame_skip=frame_skip, backend="python").unwrapped
    policy = LQR(dt=env.dt)
    obs, _ = env.reset()
    states, voltages, state = [env.state], [], None
    for _ in range(env.max_episode_steps):
        action, state = policy.predict(obs, state)
        obs, _, terminated, truncated, info = env.step(action)
        states.append(env.state)
        voltages.append(info["voltage"])
        if terminated or truncated:
            break
    return env, np.array(states), np.array(voltages)


@pytest.fixture(scope="module")
def case1_20ms():
    return _case1_run(20)


# --- one source of coefficients ----------------------------------------------------------------
def test_derive_coefficients_is_what_params_compute_and_takes_symbols():
    p = P.with_ball(SMALL_BALL)
    fields = {name: getattr(p, name) for name in COEFFICIENT_FIELDS}
    assert tuple(derive_coefficients(**fields)) == tuple(p.coefficients())
    assert (p.A, p.C, p.D, p.E, p.F, p.G) == tuple(p.coefficients()[i] for i in (0, 3, 4, 5, 6, 7))
    symbols = {name: ca.SX.sym(name) for name in COEFFICIENT_FIELDS}
    c = derive_coefficients(**symbols)
    evaluate = ca.Function("c", list(symbols.values()), list(c))
    assert_allclose([float(v) for v in evaluate(*fields.values())], p.coefficients(), rtol=1e-15)
    with pytest.raises(ValueError, match="m_B"):
        BallBeamParams(m_B=ca.SX.sym("m_B"))


# --- Phi is the env's step ---------------------------------------------------------------------
@pytest.mark.parametrize("model", MODEL_NAMES)
@pytest.mark.parametrize("frame_skip", [1, 20])
def test_phi_is_the_envs_step_bit_for_bit_stops_included(model, frame_skip):
    env = gym.make("BallBeam-v0", model=model, frame_skip=frame_skip, backend="python").unwrapped
    env.reset(seed=3, options={"x0": [0.3, 0.0, 0.08, 0.0]})
    m = BallBeamModel(model)
    rng = np.random.default_rng(1)
    x, on_stop, steps = env.state, 0, 1200 // frame_skip
    for k in range(steps):
        u = np.float32(12.0 if k < steps // 3 else rng.uniform(-12.0, 12.0))
        env.step(np.array([u]))
        x = m.phi(x, float(u), dt=env.dt)
        assert_array_equal(x, env.state)
        on_stop += abs(x[2]) == P.x3_stop
    assert on_stop > 0  # the full voltage drove the beam onto its stop


def test_phi_with_a_force_is_the_env_under_a_constant_force():
    env = gym.make(
        "BallBeam-v0", frame_skip=5, backend="python", disturbance=ballbeam_gym.Step(0.0, 0.02)
    )
    env = env.unwrapped
    env.reset(options={"x0": [0.2, 0.0, 0.0, 0.0]})
    x = env.state
    for _ in range(10):
        env.step(np.array([2.0], dtype=np.float32))
        x = BallBeamModel().phi(x, 2.0, dt=0.005, tau_B=0.02)
    assert_array_equal(x, env.state)


def test_phi_on_a_batch_equals_phi_row_by_row_and_without_stops_inside_them():
    m = BallBeamModel()
    x, u = _points(5)
    batch = m.phi(x.T, u, dt=0.02)
    assert batch.shape == (4, 5)
    for i in range(5):
        assert_allclose(batch[:, i], m.phi(x[i], u[i], dt=0.02), rtol=0, atol=1e-15)
    inside = np.array([0.2, 0.0, 0.0, 0.0])
    assert_array_equal(m.phi(inside, 2.0, 0.02), m.phi(inside, 2.0, 0.02, stops=False))


def test_substeps_must_fit_the_period():
    assert substeps(0.02, 0.001) == 20
    assert substeps(0.02, 0.01) == 2
    for dt, h in ((0.0205, 0.001), (0.0, 0.001), (0.02, -1.0), (0.0005, 0.001), ("1", 0.001)):
        with pytest.raises(ValueError, match=r"dt|h"):
            substeps(dt, h)


# --- f ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODEL_NAMES)
def test_f_is_the_state_derivative_on_numbers_arrays_and_symbols(model):
    m = BallBeamModel(model)
    x, u = _points(6)
    c = P.coefficients()
    ref = np.array(
        [state_derivative(MODELS[model], *xi, ui, 0.01, c) for xi, ui in zip(x, u, strict=True)]
    )
    assert_array_equal(m.f(x[0], u[0], 0.01), ref[0])
    assert_allclose(m.f(x.T, u, 0.01), ref.T, rtol=1e-15, atol=1e-15)
    xs, us, ts = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("t")
    f = ca.Function("f", [xs, us, ts], [m.f(xs, us, ts)])
    assert_allclose(
        np.hstack([f(xi, ui, 0.01).full() for xi, ui in zip(x, u, strict=True)]).T, ref, rtol=1e-13
    )


def test_f_refuses_bad_input_and_the_angles_where_the_model_does_not_exist():
    m = BallBeamModel()
    beyond = [0.2, 0.0, 0.1005, 0.0]
    with pytest.raises(ValueError, match=r"x3 .* 'nominal' exists only for \|x3\| < asin"):
        m.f(beyond, 0.0)
    assert np.isfinite(BallBeamModel("simplified").f(beyond, 0.0)).all()
    between = [0.2, 0.0, 0.098, 0.0]  # past the stop, inside asin(d/l): the equations, no stop
    assert np.isfinite(m.f(between, 0.0)).all()
    for bad, match in (
        ([0.2, 0.0, 0.0], "4 components"),
        ([0.2, np.nan, 0.0, 0.0], "finite"),
        (["a", 0, 0, 0], "real numbers"),
        (np.zeros((3, 2)), "4 components"),
    ):
        with pytest.raises(ValueError, match=match):
            m.f(bad, 0.0)
    with pytest.raises(ValueError, match="u must be finite"):
        m.phi([0.2, 0.0, 0.0, 0.0], np.inf)
    with pytest.raises(ValueError, match="unknown model"):
        BallBeamModel("linear")
    with pytest.raises(ValueError, match="omega"):
        BallBeamModel("fuzzy", omega=0.0)


# --- equilibria, constraints, costs --------------------------------------------------------------
@pytest.mark.parametrize("model", MODEL_NAMES)
def test_equilibrium_voltage_holds_the_model_still(model):
    m = BallBeamModel(model)
    x_eq, u_eq = m.equilibrium(0.2)
    assert u_eq == pytest.approx(2.1437, abs=1e-4)
    assert u_eq == pytest.approx(
        dynamics.equilibrium_voltage(0.2, 0.0, P.coefficients()), rel=1e-14
    )
    assert_allclose(m.f(x_eq, u_eq), 0.0, atol=1e-14)
    for x1, x3 in ((0.05, 0.03), (0.35, -0.08)):
        u = m.equilibrium_voltage(x1, x3)
        assert m.f([x1, 0.0, x3, 0.0], u)[3] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="x1 must be"):
        m.equilibrium(0.5)
    with pytest.raises(ValueError, match="x1 must be finite"):
        m.equilibrium_voltage(np.nan)
    if model != "simplified":
        with pytest.raises(ValueError, match="exists only for"):
            m.equilibrium_voltage(0.2, 0.11)


def test_constraints_are_the_rigs_limits_and_the_stage_cost_vanishes_at_the_setpoint():
    m = BallBeamModel(params=dataclasses.replace(P, u_max=10.0))
    c = m.constraints
    assert (c.u_max, c.x3_stop, c.x1_min, c.x1_max) == (10.0, 0.095, 0.0, 0.4)
    assert c.x3_singular == pytest.approx(0.10017, abs=1e-5)
    lower, upper = c.state_bounds()
    assert_array_equal(lower, [0.0, -np.inf, -0.095, -np.inf])
    assert_array_equal(upper, [0.4, np.inf, 0.095, np.inf])
    assert c.input_bounds() == (-10.0, 10.0)
    x_s, u_s = m.equilibrium(0.25)
    q = (1.0, 2.0, 3.0, 4.0)
    assert m.stage_cost(x_s, u_s, 0.25, q, 0.5) == pytest.approx(0.0, abs=1e-20)
    assert m.stage_cost([0.35, 0.1, 0.0, 0.0], u_s + 1.0, 0.25, q, 0.5) == pytest.approx(
        0.01 + 2 * 0.01 + 0.5
    )
    xs, us, y_d = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("y_d")
    cost = ca.Function("l", [xs, us, y_d], [m.stage_cost(xs, us, y_d, q, 0.5)])
    assert float(cost([0.35, 0.1, 0.0, 0.0], u_s + 1.0, 0.25)) == pytest.approx(0.53)


# --- linearisation -------------------------------------------------------------------------------
def _central(fun, z, step=1e-6):
    z = np.asarray(z, dtype=float)
    columns = []
    for j in range(len(z)):
        e = np.zeros(len(z))
        e[j] = step
        columns.append((fun(z + e) - fun(z - e)) / (2 * step))
    return np.array(columns).T


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_jacobians_are_exact_with_casadi_and_with_the_complex_step(model, monkeypatch):
    m = BallBeamModel(model)
    x, u = _points(4, seed=2)
    points = [(x[i], u[i], 0.01) for i in range(4)] + [(*m.equilibrium(0.2), 0.0)]
    with_casadi = [np.hstack(m.jacobians(*p)) for p in points]
    with_phi = [np.hstack(m.phi_jacobians(xi, ui, 0.02, tau_B=t)) for xi, ui, t in points]
    monkeypatch.setitem(sys.modules, "casadi", None)  # `import casadi` fails: the complex step
    for p, jac, jac_phi in zip(points, with_casadi, with_phi, strict=True):
        assert_allclose(np.hstack(m.jacobians(*p)), jac, rtol=1e-12, atol=1e-12)
        xi, ui, t = p
        assert_allclose(
            np.hstack(m.phi_jacobians(xi, ui, 0.02, tau_B=t)), jac_phi, rtol=1e-12, atol=1e-14
        )
        z = np.r_[xi, ui, t]
        assert_allclose(jac, _central(lambda z: m.f(z[:4], z[4], z[5]), z), rtol=1e-6, atol=1e-6)
        central_phi = _central(lambda z: m.phi(z[:4], z[4], 0.02, tau_B=z[5]), z)
        assert_allclose(jac_phi, central_phi, rtol=1e-6, atol=1e-8)


def test_linearisations_agree_with_the_lqrs_and_with_each_other():
    m = BallBeamModel()
    lin = m.linearise(0.2)
    a, b = lqr_linearise(P.coefficients(), 0.2)
    assert_allclose(lin.A, a, rtol=1e-7, atol=1e-7)
    assert_allclose(lin.B, b, rtol=1e-7, atol=1e-7)
    assert_allclose(lin.B_tau.ravel(), [0.0, 1.0 / P.effective_ball_mass, 0.0, 0.0], rtol=1e-14)
    zoh = m.linearise_discrete(0.2, 0.02)
    exact = m.linearise_discrete(0.2, 0.02, method="phi")
    assert (zoh.dt, zoh.method, exact.method) == (0.02, "zoh", "phi")
    # the env's 1 ms RK4 against the matrix exponential: RK4's error on the back-EMF mode
    assert_allclose(exact.A, zoh.A, atol=1e-6)
    assert_allclose(exact.B, zoh.B, atol=1e-6)
    assert_allclose(exact.B_tau, zoh.B_tau, atol=1e-8)
    with pytest.raises(ValueError, match="unknown method"):
        m.linearise_discrete(0.2, 0.02, method="tustin")


def test_symbolic_parameters_give_expressions_of_them():
    m_B = ca.SX.sym("m_B")
    m = BallBeamModel(symbols={"m_B": m_B})
    assert m.is_symbolic and "m_B" in repr(m)
    x, u = _points(3, seed=4)
    heavy = BallBeamModel(params=dataclasses.replace(P, m_B=0.04))
    rhs = ca.Function("f", [m_B], [m.f(x[0], u[0])])
    assert_allclose(rhs(0.04).full().ravel(), heavy.f(x[0], u[0]), rtol=1e-14)
    a_expr = m.jacobians(*heavy.equilibrium(0.2))[0]
    a = ca.Function("a", [m_B], [a_expr])(0.04).full()
    assert_allclose(a, heavy.linearise(0.2).A, rtol=1e-12)
    u_eq = ca.Function("u", [m_B], [m.equilibrium_voltage(0.2)])
    assert float(u_eq(0.04)) == pytest.approx(heavy.equilibrium(0.2)[1], rel=1e-14)
    with pytest.raises(ValueError, match="returns numbers"):
        m.equilibrium(0.2)
    with pytest.raises(ValueError, match="unknown field"):
        BallBeamModel(symbols={"u_max": ca.SX.sym("u")})
    with pytest.raises(ValueError, match="CasADi symbol"):
        BallBeamModel(symbols={"m_B": 0.03})


# --- adapters --------------------------------------------------------------------------------------
def test_casadi_pair_matches_the_model_and_the_env_over_case_1(case1_20ms):
    env, states, voltages = case1_20ms
    m = BallBeamModel()
    pair = casadi_functions(m, env.dt)
    x, u = _points(3, seed=5)
    for xi, ui in zip(x, u, strict=True):
        assert_allclose(pair.f(xi, ui, 0.01).full().ravel(), m.f(xi, ui, 0.01), rtol=1e-14)
    predicted = [states[0]]
    for v in voltages:
        predicted.append(pair.phi(predicted[-1], v).full().ravel())
    assert_allclose(np.array(predicted), states, rtol=0, atol=1e-9)


def test_casadi_parameters_are_an_input_p():
    m = BallBeamModel()
    pair = casadi_functions(m, 0.02, parameters=("m_b", "J_b"))
    assert pair.parameters == ("m_b", "J_b") and pair.phi.name_in() == ["x", "u", "p"]
    heavy = BallBeamModel(params=dataclasses.replace(P, m_b=0.4, J_b=0.02))
    x, u = _points(2, seed=6)
    out = pair.phi(x[0], u[0], [0.4, 0.02]).full().ravel()
    assert_allclose(out, heavy.phi(x[0], u[0], 0.02), rtol=1e-13, atol=1e-16)
    with pytest.raises(ValueError, match="distinct fields"):
        casadi_functions(m, parameters=("x3_stop",))
    with pytest.raises(ValueError, match="already has symbols"):
        casadi_functions(BallBeamModel(symbols={"m_B": ca.SX.sym("m")}))


def test_do_mpc_discrete_model_simulates_the_env_over_case_1(case1_20ms):
    env, states, voltages = case1_20ms
    model = do_mpc_model(BallBeamModel(), env.dt)
    sim = do_mpc.simulator.Simulator(model)
    sim.set_param(t_step=env.dt)
    sim.setup()
    sim.x0 = states[0]
    simulated = [states[0]] + [sim.make_step(np.array([[v]])).ravel() for v in voltages]
    assert_allclose(np.array(simulated), states, rtol=0, atol=1e-9)


def test_do_mpc_continuous_model_is_f_with_uncertain_parameters():
    model = do_mpc_model(BallBeamModel("consistent"), parameters=("m_B",))
    assert model.model_type == "continuous" and list(model.p.keys())[-1] == "m_B"
    x = ca.vertcat(*(model.x[n] for n in ("x1", "x2", "x3", "x4")))
    rhs = ca.Function("rhs", [x, model.u["u"], model.p["m_B"]], [model._rhs])
    heavy = BallBeamModel("consistent", dataclasses.replace(P, m_B=0.04))
    xs, us = _points(2, seed=7)
    assert_allclose(rhs(xs[0], us[0], 0.04).full().ravel(), heavy.f(xs[0], us[0]), rtol=1e-13)


def test_python_control_closes_the_loop_of_case_1_within_a_tenth_of_a_millimetre(case1_20ms):
    """python-control integrates the plant between the samples, LQR closes the loop at them.

    Over the whole of case 1 (20 s): an open-loop replay of the env's voltages cannot be compared
    that long, since the plant is open-loop unstable (about 0.9 1/s: the integrators' 1e-10
    discrepancy would grow to centimetres); the closed loop keeps both on the same trajectory.
    """
    env, states, _ = case1_20ms
    plant = control_nlsys(BallBeamModel())
    policy = LQR(dt=env.dt)
    x, state, simulated = states[0], None, [states[0]]
    for _ in range(len(states) - 1):
        action, state = policy.predict(np.r_[x, 0.2].astype(np.float32), state)
        u = float(action[0])
        response = ct.input_output_response(
            plant, [0.0, env.dt], [[u, u], [0.0, 0.0]], x,
            solve_ivp_method="RK45", solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12},
        )  # fmt: skip
        x = response.states[:, -1]
        simulated.append(x)
    assert np.abs(np.array(simulated)[:, 0] - states[:, 0]).max() < 1e-4


def test_python_control_open_loop_follows_the_env_while_the_instability_is_small(case1_20ms):
    env, states, voltages = case1_20ms
    horizon = 50  # 1 s
    plant = control_nlsys(BallBeamModel())
    t = np.arange(horizon + 1) * env.dt
    # a zero-order hold for python-control's linear interpolation: each sample twice
    held_t = np.repeat(t, 2)[1:-1]
    held_u = np.repeat(voltages[:horizon], 2)
    response = ct.input_output_response(
        plant, held_t, np.vstack([held_u, 0.0 * held_u]), states[0], evaluation_times=t,
        solve_ivp_method="RK45", solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12},
    )  # fmt: skip
    assert np.abs(response.states[0] - states[: horizon + 1, 0]).max() < 1e-7


def test_python_control_params_replace_fields_and_its_linearisation_is_ours():
    plant = control_nlsys(BallBeamModel())
    heavy = BallBeamModel(params=dataclasses.replace(P, m_b=0.4))
    x, u = _points(1, seed=8)
    assert_allclose(
        plant.dynamics(0.0, x[0], [u[0], 0.0], params={"m_b": 0.4}), heavy.f(x[0], u[0]),
        rtol=1e-15,
    )  # fmt: skip
    with pytest.raises(ValueError, match="unknown parameter"):
        plant.dynamics(0.0, x[0], [u[0], 0.0], params={"x3_stop": 0.09})
    m = BallBeamModel()
    x_eq, u_eq = m.equilibrium(0.2)
    # python-control differentiates forwards: its error is about eps times the second derivative
    # (d2 x4' / d x3^2 = -3.6e3 here), ours is exact
    theirs = ct.linearize(plant, x_eq, [u_eq, 0.0], eps=1e-8, copy_names=True)
    ours = control_ss(m.linearise(0.2))
    assert ours.state_labels == theirs.state_labels and ours.input_labels == theirs.input_labels
    assert_allclose(ours.A, theirs.A, rtol=1e-6, atol=1e-4)
    assert_allclose(ours.B, theirs.B, rtol=1e-6, atol=1e-4)
    discrete = control_ss(m.linearise_discrete(0.2, 0.02))
    assert discrete.dt == 0.02
    assert_allclose(discrete.A, ct.c2d(ours, 0.02).A, rtol=1e-10, atol=1e-12)


# --- the NMPC predicts with the public model ------------------------------------------------------
def test_nmpc_prediction_model_is_the_public_phi():
    ctrl = NMPC(dt=0.02)
    assert isinstance(ctrl.design_model, BallBeamModel) and ctrl.design_model.name == "nominal"
    public = casadi_functions(BallBeamModel(), 0.02, h=0.01, stops=False).phi
    x, u = _points(5, seed=9)
    for xi, ui in zip(x, u, strict=True):
        assert_array_equal(ctrl.phi(xi, ui).full(), public(xi, ui).full())


# --- the core stays light ------------------------------------------------------------------------
def test_the_core_imports_no_adapter_library_and_the_adapters_name_the_extra(monkeypatch):
    code = (
        "import sys, ballbeam_gym, ballbeam_gym.model, ballbeam_gym.adapters\n"
        "from ballbeam_gym.model import BallBeamModel\n"
        "BallBeamModel().phi([0.2, 0, 0, 0], 2.0, 0.02)\n"
        "print(sorted({'casadi', 'control', 'do_mpc'} & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match=r"ballbeam-tsfadsc\[control\]"):
        control_nlsys(BallBeamModel())
