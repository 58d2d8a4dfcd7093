import inspect
import math
import re

import gymnasium as gym
import numpy as np
import pytest
from ballbeam_gym.controllers import DSC
from gymnasium.utils.env_checker import check_env as gym_check_env
from numpy.testing import assert_array_equal

import ballbeam_gym
from ballbeam_gym import BallBeamEnv, BallBeamParams, Pulse, RandomPulse, RewardWeights
from ballbeam_gym.dynamics import equilibrium_voltage
from ballbeam_gym.params import NOMINAL_BALL, SMALL_BALL
from ballbeam_gym.scenarios import CASES

P = BallBeamParams()


def make(**kwargs):
    return gym.make("BallBeam-v0", **kwargs)


def test_registered_and_importable_by_module_prefix():
    env = gym.make("ballbeam_gym:BallBeam-v0", model="simplified", frame_skip=20)
    assert env.unwrapped.model == "simplified" and env.unwrapped.dt == pytest.approx(0.02)
    spec = gym.spec("BallBeam-v0")
    assert spec.vector_entry_point == "ballbeam_gym.vector_env:BallBeamVectorEnv"


def test_the_issue_snippet():
    env = gym.make("BallBeam-v0")
    obs, info = env.reset(seed=0, options={"case": 2})
    assert_array_equal(obs, np.array([0.38, 0, -0.0873, 0, 0.2], dtype=np.float32))
    obs, info = env.reset(options={"x0": [0.38, 0.0, 0.0, 0.0], "ball": "small", "target": 0.25})
    assert obs[4] == np.float32(0.25) and info["ball_mass"] == 0.0217
    obs, reward, terminated, truncated, info = env.step([2.1])
    e = env.unwrapped
    assert e.state.dtype == np.float64 and e.state.shape == (4,)
    assert e.t == pytest.approx(0.001) and e.dt == pytest.approx(0.001)


@pytest.mark.parametrize("model", ["nominal", "simplified", "fuzzy"])
def test_gymnasium_check_env(model):
    gym_check_env(BallBeamEnv(model=model), skip_render_check=True)


def test_stable_baselines3_check_env():
    from stable_baselines3.common.env_checker import check_env

    with pytest.warns(UserWarning, match="symmetric and normalized"):
        check_env(BallBeamEnv(frame_skip=20), warn=True)


def _rollout(env, seed, steps=300, options=None):
    obs, info = env.reset(seed=seed, options=options)
    rng = np.random.default_rng(123)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-4, 8, size=1).astype(np.float32))
        out.append(np.append(obs, r))
        if term or trunc:
            break
    return out, info


def test_seeded_runs_are_identical():
    kwargs = dict(
        randomize_ball=True, disturbance=RandomPulse(start_range=(0.0, 0.1), probability=1.0)
    )
    a, info_a = _rollout(make(**kwargs), seed=7)
    b, info_b = _rollout(make(**kwargs), seed=7)
    c, info_c = _rollout(make(**kwargs), seed=8)
    assert info_a == info_b
    for x, y in zip(a, b, strict=True):
        assert_array_equal(x, y)
    assert info_a["ball_mass"] != info_c["ball_mass"]


def test_python_and_numba_backends_give_identical_trajectories():
    pytest.importorskip("numba")
    for model in ("nominal", "fuzzy"):
        a, _ = _rollout(make(backend="python", model=model, case=4), seed=0, steps=500)
        b, _ = _rollout(make(backend="numba", model=model, case=4), seed=0, steps=500)
        for x, y in zip(a, b, strict=True):
            assert_array_equal(x, y)


@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_case_initial_state_and_ball(case):
    env = make(case=case)
    obs, info = env.reset(seed=0)
    x0 = {1: [0.38, 0, 0, 0], 2: [0.38, 0, -0.0873, 0], 3: [0.38, 0, 0, 0], 4: [0.38, 0, 0, 0]}[
        case
    ]
    assert_array_equal(env.unwrapped.state, x0)
    ball = NOMINAL_BALL if case in (1, 2) else SMALL_BALL
    assert (info["ball_mass"], info["ball_radius"]) == (ball.mass, ball.radius)
    assert info["case"] == case and info["target"] == 0.2
    assert env.unwrapped.scenario.ball == ball
    assert (env.unwrapped.scenario.disturbance.ticks()[2] != 0.0) == (case == 4)
    # As a reset option too, and the case wins over the constructor's randomisation.
    env = make(randomize_ball=True)
    _, info = env.reset(seed=0, options={"case": case})
    assert_array_equal(env.unwrapped.state, x0) and info["ball_mass"] == ball.mass


def _closed_loop(env, controller, seconds):
    obs, _ = env.reset(seed=0)
    state, states = None, []
    for _ in range(round(seconds / env.unwrapped.dt)):
        action, state = controller.predict(obs, state)
        obs, _, term, trunc, _ = env.step(action)
        states.append(env.unwrapped.state)
        assert not term
    return np.array(states)


def test_case_4_matches_case_3_before_the_disturbance_and_departs_after():
    s3 = _closed_loop(make(case=3), DSC(), 11.0)
    s4 = _closed_loop(make(case=4), DSC(), 11.0)
    before = slice(0, 10_000)  # states after steps 1..10000, i.e. up to t = 10 s
    assert_array_equal(s3[before], s4[before])
    assert np.abs(s3[10_000:, 0] - s4[10_000:, 0]).max() > 0.01


@pytest.mark.parametrize("frame_skip", [1, 20])
def test_time_limit_is_20_s_whatever_the_frame_skip(frame_skip):
    env = make(frame_skip=frame_skip, x0=[0.2, 0, 0, 0])
    env.reset(seed=0)
    u = np.array([equilibrium_voltage(0.2, 0.0, P.coefficients())])
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(u)
        steps += 1
        assert not term
        if trunc:
            break
    assert steps == 20_000 // frame_skip
    assert info["t"] == pytest.approx(20.0) and env.unwrapped.t == pytest.approx(20.0)


def test_ball_driven_off_the_beam_terminates():
    env = make(x0=[0.3, 0, 0, 0])
    env.reset(seed=0)
    for _ in range(5000):
        obs, reward, term, trunc, info = env.step(np.array([-12.0], dtype=np.float32))
        if term:
            break
    assert term and not trunc and info["termination"] == 1
    assert env.unwrapped.state[0] > P.l and reward == -100.0
    assert env.observation_space.contains(obs)


def test_beam_driven_into_its_stop_stays_finite():
    env = make(x0=[0.2, 0, 0, 0])
    env.reset(seed=0)
    hit = False
    for _ in range(300):
        obs, reward, term, _, info = env.step(np.array([12.0], dtype=np.float32))
        hit |= info["beam_on_stop"]
        assert np.isfinite(obs).all() and np.isfinite(env.unwrapped.state).all()
    assert hit and env.unwrapped.state[2] == P.x3_stop and env.unwrapped.state[3] == 0.0
    x1 = env.unwrapped.state[0]
    tracking = 0.5 * math.exp(-abs(x1 - 0.2) / 0.05) + 0.5 * math.exp(-abs(x1 - 0.2) / 0.005)
    assert reward == pytest.approx(tracking - 0.01 - 2.0)  # a whole step on the stop
    # ... and the motor can drive it off the stop again (the supply beats the weights there).
    for _ in range(100):
        env.step(np.array([0.0], dtype=np.float32))
    assert env.unwrapped.state[2] < P.x3_stop


def test_motor_lifts_the_heaviest_ball_off_the_lower_stop():
    heavy = {"mass": 0.032, "radius": 0.01}
    env = make(x0=[0.4, 0, -P.x3_stop, 0], ball=heavy)
    env.reset(seed=0)
    env.step(np.array([12.0], dtype=np.float32))
    x = env.unwrapped.state
    assert x[3] > 0.0 and x[2] > -P.x3_stop


def test_actions_are_clipped_to_the_supply():
    env = make()
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([100.0], dtype=np.float32))
    assert info["voltage"] == P.u_max


@pytest.mark.parametrize("bad", [[math.nan], [math.inf], [-math.inf]])
def test_non_finite_action_raises_and_leaves_the_state(bad):
    env = make(case=1)
    env.reset(seed=0)
    env.step([2.0])
    before, t = env.unwrapped.state, env.unwrapped.t
    with pytest.raises(ValueError, match=r"finite voltage in \[-12.0, 12.0\] V"):
        env.unwrapped.step(np.array(bad))
    assert_array_equal(env.unwrapped.state, before) and env.unwrapped.t == t
    env.step([2.0])  # still usable


def test_wrong_action_shape_raises():
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(1,\)"):
        env.unwrapped.step(np.array([1.0, 2.0]))


@pytest.mark.parametrize(
    "options,message",
    [
        ({"case": 5}, r"valid cases are \[1, 2, 3, 4\]"),
        ({"case": "one"}, r"valid cases are \[1, 2, 3, 4\]"),
        (
            {"speed": 1},
            r"valid options are \['case', 'x0', 'ball', 'target', 'disturbance', 'params', 'model'\]",
        ),
        ({"x0": [0.5, 0, 0, 0]}, r"x1 = 0.5 is outside \[0.0, 0.4\] m"),
        ({"x0": [-0.01, 0, 0, 0]}, r"x1 = -0.01 is outside"),
        ({"x0": [0.2, 0, 0.099, 0]}, r"x3 = 0.099 is outside \[-0.095, 0.095\] rad"),
        ({"x0": [0.2, 0, 0]}, r"4 components"),
        ({"x0": [0.2, math.nan, 0, 0]}, r"x2 = nan is outside"),
        ({"ball": {"mass": 0.0, "radius": 0.01}}, r"Ball\.mass must be a finite real number in"),
        ({"ball": {"mass": -1.0, "radius": 0.01}}, r"Ball\.mass must be a finite real number in"),
        ({"ball": "huge"}, r"valid names are \['nominal', 'small'\]"),
        ({"target": 0.5}, r"target must be a number in \(0, 0.4\) m"),
        ({"disturbance": "gust"}, r"a disturbance is None, 'none', 'random'"),
    ],
)
def test_bad_reset_options_raise_and_leave_the_env_usable(options, message):
    env = make(case=1)
    env.reset(seed=0)
    env.step([2.0])
    before = env.unwrapped.state
    with pytest.raises(ValueError, match=message):
        env.reset(options=options)
    assert_array_equal(env.unwrapped.state, before)
    env.step([2.0])
    env.reset(seed=1)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"case": 0}, "valid cases are"),
        (
            {"model": "linear"},
            r"valid models are \['nominal', 'simplified', 'fuzzy', 'consistent'\]",
        ),
        ({"frame_skip": 0}, r"frame_skip must be an integer in \[1, 1000\]"),
        ({"ball": {"mass": 0.0, "radius": 0.01}}, "Ball.mass must be a finite real number in"),
        ({"x0": [0.2, 0, 0.2, 0]}, "x3 = 0.2 is outside"),
        ({"backend": "cuda"}, r"valid backends are \['auto', 'python', 'numba'\]"),
        ({"render_mode": "ascii"}, r"valid modes are \['human', 'rgb_array'\]"),
        ({"ball_mass_range": (0.03, 0.02)}, "low <= high"),
        ({"episode_seconds": 0.0}, "episode_seconds must be"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BallBeamEnv(**kwargs)


def test_random_starts_lie_in_the_documented_ranges():
    env = make()
    for seed in range(50):
        obs, info = env.reset(seed=seed)
        x1, x2, x3, x4 = env.unwrapped.state
        assert 0.05 <= x1 <= 0.35 and -0.08 <= x3 <= 0.08 and x2 == 0.0 and x4 == 0.0
        assert info["ball_mass"] == NOMINAL_BALL.mass and info["case"] == 0


def test_ball_randomisation_covers_both_paper_balls():
    env = make(randomize_ball=True)
    masses, radii = zip(
        *((i["ball_mass"], i["ball_radius"]) for i in (env.reset(seed=s)[1] for s in range(300))),
        strict=True,
    )
    assert min(masses) < SMALL_BALL.mass and max(masses) > NOMINAL_BALL.mass
    assert min(radii) < SMALL_BALL.radius and max(radii) > NOMINAL_BALL.radius


def test_disturbance_pushes_the_ball_by_the_expected_impulse():
    env = make(x0=[0.2, 0, 0, 0], disturbance=Pulse(start=0.0, duration=0.05, magnitude=0.02))
    env.reset(seed=0)
    u = np.array([equilibrium_voltage(0.2, 0.0, P.coefficients())])
    for _ in range(50):
        env.step(u)
    # 0.02 N for 0.05 s on m_B + J_B/R^2, while the beam barely moves.
    assert env.unwrapped.state[1] == pytest.approx(0.02 * 0.05 / P.effective_ball_mass, rel=0.02)


def test_reward_is_bounded_and_peaks_on_the_setpoint():
    env = make(x0=[0.2, 0, 0, 0])
    env.reset(seed=0)
    _, r, *_ = env.step(np.array([equilibrium_voltage(0.2, 0.0, P.coefficients())]))
    assert 0.99 < r <= 1.0
    env = make(x0=[0.39, 0, 0, 0], target=0.05)
    env.reset(seed=0)
    _, r, *_ = env.step(np.array([-12.0], dtype=np.float32))
    assert -2.01 <= r < 0.1


def test_fuzzy_model_with_injected_uncertainty():
    calls = []

    def uncertainty(t, x, u):
        calls.append(t)
        return 0.0, 0.5, 0.0, 0.0  # a constant push on the ball row, m/s^2

    env = make(model="fuzzy", x0=[0.2, 0, 0, 0], uncertainty=uncertainty, frame_skip=10)
    env.reset(seed=0)
    env.step(np.array([equilibrium_voltage(0.2, 0.0, P.coefficients())]))
    assert len(calls) == 10 and calls[1] == pytest.approx(0.001)
    assert env.unwrapped.state[1] == pytest.approx(0.5 * 0.01, rel=1e-3)


def test_render_rgb_array():
    pytest.importorskip("pygame")
    env = make(render_mode="rgb_array", case=2)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    assert (frame != 255).any()  # something was drawn
    for _ in range(300):
        env.step([5.0])
    assert not np.array_equal(frame, env.render())  # the ball and beam moved
    env.close()


def test_documented_arguments_match_the_signature():
    """Every argument of the docstring's Arguments table exists, and every parameter is documented."""
    doc = BallBeamEnv.__doc__
    table = doc.split("## Arguments")[1].split("##")[0]
    documented = re.findall(r"^\s*\| ``(\w+)``", table, flags=re.M)
    parameters = [p for p in inspect.signature(BallBeamEnv.__init__).parameters if p != "self"]
    assert documented == parameters


def test_env_builds_with_every_documented_argument():
    env = BallBeamEnv(
        model="fuzzy",
        frame_skip=5,
        case=None,
        x0=None,
        ball="small",
        target="random",
        disturbance="random",
        randomize_ball=True,
        ball_mass_range=(0.02, 0.03),
        ball_radius_range=(0.008, 0.01),
        x0_low=(0.1, -0.1, -0.05, -0.1),
        x0_high=(0.3, 0.1, 0.05, 0.1),
        target_range=(0.15, 0.25),
        randomize_motor=0.1,
        model_mix={"fuzzy": 0.5, "nominal": 0.5},
        params=BallBeamParams(u_max=10.0),
        omega=0.8,
        uncertainty=lambda t, x, u: (0.0, 0.0, 0.0, 0.0),
        episode_seconds=0.1,
        reward_weights=RewardWeights(position_scale=0.1),
        backend="python",
        render_mode="rgb_array",
    )
    obs, info = env.reset(seed=3)
    assert 0.15 <= obs[4] <= 0.25 and info["ball_mass"] == 0.0217
    assert env.action_space.high[0] == 10.0
    steps = 0
    while True:
        *_, term, trunc, _ = env.step(np.array([3.0], dtype=np.float32))
        steps += 1
        if term or trunc:
            break
    assert trunc and steps == 20


def test_observation_table_matches_the_space():
    low, high = BallBeamEnv().observation_space.low, BallBeamEnv().observation_space.high
    assert_array_equal(low, np.array([-0.1, -5, -0.095, -20, 0], dtype=np.float32))
    assert_array_equal(high, np.array([0.5, 5, 0.095, 20, 0.4], dtype=np.float32))


def test_cases_table():
    assert sorted(CASES) == [1, 2, 3, 4]
    assert ballbeam_gym.CASES[4].disturbance == Pulse(start=10.0, duration=0.1, magnitude=0.03)


def test_a_touch_of_a_stop_within_a_coarse_period_is_charged():
    env = make(frame_skip=20, x0=[0.2, 0.0, 0.093, 1.0])
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.array([-12.0], dtype=np.float32))
    x1, _, x3, _ = env.unwrapped.state
    assert x3 < P.x3_stop and info["beam_on_stop"]  # it touched the stop and came off it
    tracking = 0.5 * math.exp(-abs(x1 - 0.2) / 0.05) + 0.5 * math.exp(-abs(x1 - 0.2) / 0.005)
    penalty = tracking - 0.01 - r
    assert 0.0 < penalty < 2.0 and penalty == pytest.approx(2.0 * round(penalty / 2.0 * 20) / 20)


def test_reward_weights_from_a_mapping():
    env = make(reward_weights={"stop_penalty": 10.0}, x0=[0.2, 0, P.x3_stop, 0])
    assert env.unwrapped.reward_weights == RewardWeights(stop_penalty=10.0)
    env.reset(seed=0)
    _, r, *_ = env.step(np.array([12.0], dtype=np.float32))
    assert r < -8.0
    with pytest.raises(ValueError, match=r"unknown reward weight\(s\) \['stop'\]; valid are"):
        make(reward_weights={"stop": 1.0})


def test_render_human_runs_headless():
    pytest.importorskip("pygame")
    env = make(
        render_mode="human", case=1, episode_seconds=0.1
    )  # SDL's dummy video driver (conftest)
    env.reset(seed=0)
    for _ in range(100):
        env.step([2.1])
    assert env.render() is None
    env.close()
