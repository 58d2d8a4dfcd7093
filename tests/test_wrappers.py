import math

import gymnasium as gym
import numpy as np
import pytest
from ballbeam_gym.controllers import DSC, TSFADSC
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from numpy.testing import assert_allclose, assert_array_equal

import ballbeam_gym  # noqa: F401
from ballbeam_gym import BallBeamEnv, BallBeamParams
from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.rollout import rollout
from ballbeam_gym.vector_env import BallBeamVectorEnv
from ballbeam_gym.wrappers import (
    RigActuator,
    RigSensors,
    RigVectorWrapper,
    RigWrapper,
    adc_reading,
    delay_line,
    encoder_angle,
    pwm_voltage,
    velocity_estimate,
)

P = BallBeamParams()


class HoldBeam:
    """Feed-forward that holds the beam level under the rolling ball (uses the true state)."""

    def __init__(self, env):
        self.env = env

    def __call__(self):
        x1 = self.env.unwrapped.state[0]
        return np.array([(P.E + P.F * x1) / P.C])


def test_positions_on_the_adc_grid_angles_on_the_encoder_grid_voltages_on_the_pwm_grid():
    env = RigWrapper(gym.make("BallBeam-v0", case=2), adc_bits=10, pwm_bits=8, encoder_cpr=1000)
    obs, _ = env.reset(seed=0)
    lsb = P.l / (2**10 - 1)
    count = 2 * math.pi / (1000 * P.n)
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, _, term, _, info = env.step(rng.uniform(-15, 15, size=1))
        code = obs[0] / lsb
        assert abs(code - round(code)) < 1e-3
        counts = math.asin(P.l / P.d * math.sin(float(obs[2]))) / count
        assert abs(counts - round(counts)) < 1e-2
        u = info["voltage"] / (P.u_max / (2**8 - 1))
        assert abs(u - round(u)) < 1e-9 and abs(info["voltage"]) <= P.u_max
        assert_array_equal(
            info["true_observation"][[0, 2]], env.unwrapped.state[[0, 2]].astype(np.float32)
        )
        if term:
            break


def test_ball_velocity_estimate_converges_for_a_ball_rolling_at_constant_speed():
    env = RigWrapper(gym.make("BallBeam-v0", x0=[0.1, 0.05, 0.0, 0.0]))
    env.reset(seed=0)
    hold = HoldBeam(env)
    estimates, truth = [], []
    for _ in range(2000):
        obs, *_ = env.step(hold())
        estimates.append(obs[1])
        truth.append(env.unwrapped.state[1])
    assert np.ptp(truth[-500:]) < 1e-3 and truth[-1] == pytest.approx(0.05, rel=0.01)  # ~5 cm/s
    assert np.mean(estimates[-500:]) == pytest.approx(np.mean(truth[-500:]), rel=0.01)
    assert estimates[0] < 0.01  # the estimator starts at 0 and has to converge


def test_beam_velocity_estimate_converges_for_a_beam_turning_at_constant_rate():
    sensors = RigSensors(gym.make("BallBeam-v0"))
    sensors.reset(seed=0)
    rate = 0.3  # rad/s
    estimates = []
    for k in range(600):
        x3 = -0.09 + rate * k * 1e-3
        estimates.append(sensors.observation(np.array([0.2, 0.0, x3, rate, 0.2]))[3])
    assert np.mean(estimates[-100:]) == pytest.approx(rate, rel=0.01)


def test_same_seed_same_noisy_trajectory():
    def run(seed):
        env = RigWrapper(gym.make("BallBeam-v0", case=1), noise=True)
        obs, _ = env.reset(seed=seed)
        out, state = [obs], None
        ctrl = TSFADSC()
        for _ in range(500):
            a, state = ctrl.predict(obs, state)
            obs, *_ = env.step(a)
            out.append(obs)
        return np.array(out)

    a, b, c = run(3), run(3), run(4)
    assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    truth = RigWrapper(gym.make("BallBeam-v0", case=1), noise=False)
    truth.reset(seed=3)
    assert np.std(a[:50, 0] - 0.38) > 1e-4  # the noise is there


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_delay_delays_by_exactly_the_configured_samples(delay):
    env = RigWrapper(gym.make("BallBeam-v0", case=1), delay_steps=delay)
    env.reset(seed=0)
    commands = [1.0 + 0.1 * k for k in range(10)]
    applied = [env.step(np.array([u]))[4]["voltage"] for u in commands]
    quantised = [env.actuator.quantise(u) for u in commands]
    assert applied[:delay] == [0.0] * delay
    assert applied[delay:] == pytest.approx(quantised[: len(commands) - delay])
    env.reset(seed=0)  # the delay line is emptied
    assert env.step(np.array([5.0]))[4]["voltage"] == (0.0 if delay else env.actuator.quantise(5.0))


def test_dead_zone_and_saturation():
    act = RigActuator(gym.make("BallBeam-v0"), dead_zone=0.5, pwm_bits=12)
    assert act.quantise(0.3) == 0.0 and act.quantise(-0.49) == 0.0
    assert act.quantise(20.0) == P.u_max and act.quantise(-20.0) == -P.u_max
    assert act.quantise(2.0) == pytest.approx(2.0, abs=act.voltage_lsb / 2)


def test_reset_clears_the_velocity_estimators():
    env = RigWrapper(gym.make("BallBeam-v0", x0=[0.2, 0.3, 0.0, 0.0]))
    env.reset(seed=0)
    for _ in range(100):
        obs, *_ = env.step(np.array([2.0]))
    assert abs(obs[1]) > 0.1
    obs, _ = env.reset(seed=0)
    assert obs[1] == 0.0 and obs[3] == 0.0


@pytest.mark.parametrize("cls", [TSFADSC, DSC])
def test_default_rig_still_balances_case_1(cls):
    traj = rollout(cls(), env=RigWrapper(gym.make("BallBeam-v0", case=1)), mode="rig")
    assert not traj.terminated and abs(traj.error[-1]) <= BAND_M
    assert metrics(traj)["success"]


def test_rig_wrapper_passes_the_env_checker():
    check_env(RigWrapper(gym.make("BallBeam-v0", case=1).unwrapped), skip_render_check=True)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"adc_bits": 0}, r"adc_bits must be an integer in \[1, 24\]"),
        ({"pwm_bits": -3}, r"pwm_bits must be an integer in \[1, 24\]"),
        ({"encoder_cpr": 0}, r"encoder_cpr must be an integer in \[1, 4294967296\]"),
        ({"delay_steps": -1}, r"delay_steps must be an integer in \[0, 100\]"),
        ({"position_range": (0.3, 0.3)}, "position_range must be .* low < high"),
        ({"position_range": (0.3, 0.1)}, "position_range must be .* low < high"),
        ({"dead_zone": 12.0}, r"dead_zone must be a finite real number in \[0, 12\) V"),
        (
            {"velocity_cutoff_hz": (0.0, 50.0)},
            r"velocity_cutoff_hz\[0\] must be a finite real number > 0 Hz",
        ),
        (
            {"position_noise_std": -1.0},
            r"position_noise_std must be a finite real number in \[0, 0\.4\] m",
        ),
        ({"bits": 3}, r"unknown RigWrapper argument\(s\) \['bits'\]"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RigWrapper(gym.make("BallBeam-v0"), **kwargs)


# --- the vector rig ---------------------------------------------------------------------------------
RIGS = [
    pytest.param({}, id="default"),
    pytest.param({"noise": True}, id="noise"),
    pytest.param({"noise": True, "delay_steps": 2}, id="noise-delay2"),
    pytest.param({"noise": True, "delay_steps": (0, 3)}, id="noise-delay0to3"),
    pytest.param(
        {"delay_steps": (1, 4), "dead_zone": 0.3, "pwm_bits": 6, "velocity_estimation": False},
        id="delay1to4-deadzone-truevelocities",
    ),
]
# Starts near the pivot, some rolling off: 0.1 s episodes end by termination and by truncation.
SHORT_EPISODES = dict(
    x0_low=(0.005, -0.5, -0.09, -1.0),
    x0_high=(0.03, 0.2, 0.09, 1.0),
    episode_seconds=0.1,
    randomize_ball=True,
    target="random",
)


def _single_rigs(n, mode, rig, **kwargs):
    return SyncVectorEnv(
        [lambda: RigWrapper(BallBeamEnv(backend="python", **kwargs), **rig) for _ in range(n)],
        autoreset_mode=mode,
    )


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("rig", RIGS)
def test_vector_rig_rows_equal_single_rigs_across_autoresets(mode, rig):
    n, seed = 6, 5
    vec = RigVectorWrapper(BallBeamVectorEnv(n, autoreset_mode=mode, **SHORT_EPISODES), **rig)
    sync = _single_rigs(n, mode, rig, **SHORT_EPISODES)
    ov, iv = vec.reset(seed=seed)
    os_, is_ = sync.reset(seed=seed)
    assert_array_equal(ov, os_)
    assert_array_equal(iv["true_observation"], is_["true_observation"])
    rng = np.random.default_rng(seed)
    terminations = truncations = 0
    delays = set()
    for _ in range(400):
        # Random volts plus feedback of the measured position, so the measurements steer the plant.
        actions = rng.uniform(-12, 12, (n, 1)) + 20 * (ov[:, [0]] - ov[:, [4]])
        ov, rv, tv, cv, iv = vec.step(actions.astype(np.float32))
        os_, rs, ts, cs, is_ = sync.step(actions.astype(np.float32))
        assert_array_equal(ov, os_)
        assert_array_equal(tv, ts)
        assert_array_equal(cv, cs)
        assert_allclose(rv, rs, rtol=0, atol=1e-12)
        states = np.array([e.unwrapped.state for e in sync.envs])
        assert_allclose(vec.unwrapped.state, states, rtol=0, atol=1e-12)
        assert_array_equal(iv["true_observation"], is_["true_observation"])
        assert iv["_true_observation"].all() and iv["true_observation"].shape == (n, 5)
        done = tv | cv
        # SAME_STEP: a finished row's infos are the env's final step, the single env's its reset.
        live = ~done if mode == AutoresetMode.SAME_STEP else slice(None)
        assert_allclose(iv["voltage"][live], is_["voltage"][live], rtol=0, atol=1e-12)
        if mode == AutoresetMode.SAME_STEP and done.any():
            for i in np.flatnonzero(done):
                assert_array_equal(iv["final_obs"][i], is_["final_obs"][i])  # measured
        terminations += int(tv.sum())
        truncations += int(cv.sum())
        delays.update(np.atleast_1d(vec.delay).tolist())
    assert terminations >= 5 and truncations >= 5
    if isinstance(rig.get("delay_steps"), tuple):
        assert delays == set(range(rig["delay_steps"][0], rig["delay_steps"][1] + 1))
        assert [e.actuator.delay for e in sync.envs] == vec.delay.tolist()


def test_vector_rig_final_obs_is_measured_with_the_filters_before_the_reset():
    vec = RigVectorWrapper(
        BallBeamVectorEnv(2, x0=[0.39, 0, 0, 0], autoreset_mode="SameStep"), adc_bits=6
    )
    vec.reset(seed=0)
    for _ in range(1000):
        obs, _, term, _, infos = vec.step(np.array([[-12.0], [2.2]]))
        if term[0]:
            break
    single = RigWrapper(BallBeamEnv(x0=[0.39, 0, 0, 0]), adc_bits=6)
    single.reset(seed=0)
    while True:
        final, _, t, _, info = single.step(np.array([-12.0]))
        if t:
            break
    assert infos["_final_obs"][0] and not infos["_final_obs"][1]
    assert_array_equal(infos["final_obs"][0], final)
    assert final[0] == np.float32(P.l) and info["true_observation"][0] > P.l  # the ADC saturates
    assert final[1] > 0.0  # the velocity estimate of the episode, not a fresh filter's 0
    assert obs[0, 1] == 0.0 and obs[0, 0] == pytest.approx(0.39, abs=P.l / 63)  # the new episode


def test_vector_rig_disabled_mode_resets_only_the_masked_rows():
    vec = RigVectorWrapper(
        BallBeamVectorEnv(3, x0=[0.39, 0, 0, 0], autoreset_mode="Disabled"), noise=True
    )
    vec.reset(seed=0)
    actions = np.array([[-12.0], [2.2], [2.2]])
    for _ in range(1000):
        obs, _, term, _, _ = vec.step(actions)
        if term[0]:
            break
    again, infos = vec.reset(options={"reset_mask": np.array([True, False, False])})
    assert_array_equal(again[1:], obs[1:])  # the others keep their last measurement
    single = RigWrapper(BallBeamEnv(x0=[0.39, 0, 0, 0]), noise=True)
    single.reset(seed=0)
    for _ in range(1000):
        _, _, t, _, _ = single.step(actions[0])
        if t:
            break
    assert_array_equal(again[0], single.reset()[0])
    assert_array_equal(vec.step(actions)[0][0], single.step(actions[0])[0])


def test_reset_draws_scenario_then_delay_then_noise():
    rig = RigWrapper(BallBeamEnv(), noise=True, delay_steps=(0, 5))
    env = BallBeamEnv()
    for seed in range(6):
        obs, info = rig.reset(seed=seed)
        true_obs, _ = env.reset(seed=seed)
        assert_array_equal(info["true_observation"], true_obs)
        delay = int(env.np_random.integers(0, 5, endpoint=True))
        x1 = float(true_obs[0]) + 5e-4 * float(env.np_random.standard_normal())
        assert rig.actuator.delay == delay
        assert obs[0] == np.float32(adc_reading(x1, 0.0, P.l, P.l / 4095))


def test_delay_range_draws_per_episode_and_delays_by_it():
    env = RigWrapper(gym.make("BallBeam-v0", case=1), delay_steps=(0, 3))
    seen = set()
    for seed in range(12):
        env.reset(seed=seed)
        delay = env.actuator.delay
        seen.add(delay)
        applied = [env.step(np.array([1.0 + 0.5 * k]))[4]["voltage"] for k in range(6)]
        quantised = [env.actuator.quantise(1.0 + 0.5 * k) for k in range(6)]
        assert applied == [0.0] * delay + quantised[: 6 - delay]
    assert seen == {0, 1, 2, 3}
    fixed = RigWrapper(gym.make("BallBeam-v0", case=1), delay_steps=(2, 2))
    fixed.reset(seed=0)
    assert fixed.actuator.delay == 2


def test_without_noise_nothing_is_drawn():
    vec = RigVectorWrapper(BallBeamVectorEnv(3, episode_seconds=0.01), delay_steps=1)
    vec.reset(seed=0)
    before = [g.bit_generator.state for g in vec.unwrapped._rngs]
    vec.step(np.full((3, 1), 2.0))
    assert [g.bit_generator.state for g in vec.unwrapped._rngs] == before
    env = RigWrapper(BallBeamEnv(), position_noise_std=0.0, noise=True)
    env.reset(seed=0)
    state = env.unwrapped.np_random.bit_generator.state
    env.step(np.array([2.0]))
    assert env.unwrapped.np_random.bit_generator.state == state


def test_element_functions_agree_on_floats_and_arrays():
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.05, 0.45, 500)
    u = np.concatenate([rng.uniform(-15, 15, 497), [0.0, 0.2, -0.2]])
    x3 = rng.uniform(-0.1, 0.1, 500)
    lsb, count = P.l / 4095, 2 * math.pi / (2000 * P.n)
    assert_array_equal(
        adc_reading(x, 0.0, P.l, lsb, 1e-3 * x),
        [adc_reading(float(v), 0.0, P.l, lsb, 1e-3 * float(v)) for v in x],
    )
    volts = pwm_voltage(u, P.u_max, 0.3, P.u_max / 1023)
    assert_array_equal(volts, [pwm_voltage(float(v), P.u_max, 0.3, P.u_max / 1023) for v in u])
    estimates = [velocity_estimate(*map(float, v), 0.2, 1e-3) for v in zip(u, x, x3, strict=True)]
    assert_array_equal(velocity_estimate(u, x, x3, 0.2, 1e-3), estimates)
    angles = [encoder_angle(float(v), P.l / P.d, P.d / P.l, count) for v in x3]
    # NumPy's array arcsine may differ from libm's in the last bit; the vector wrapper's compiled
    # rows (with Numba) use libm's.
    assert_allclose(encoder_angle(x3, P.l / P.d, P.d / P.l, count), angles, rtol=0, atol=1e-15)
    vec = RigVectorWrapper(BallBeamVectorEnv(500))
    if vec._encoder is not None:
        assert_array_equal(vec._angles(x3), angles)
    line_f, line_a = (0.0, 0.0, 0.0), (np.zeros(3),) * 3
    delays = np.array([0, 1, 3])
    for k in range(6):
        out_a, line_a = delay_line(np.full(3, k + 1.0), line_a, delays)
        for i, d in enumerate(delays):
            assert out_a[i] == (k + 1.0 - d if k >= d else 0.0)
        out_f, line_f = delay_line(k + 1.0, line_f, 3)
        assert out_f == out_a[2]


def test_vector_rig_without_numba_equals_the_single_rig_to_the_last_bit_of_asin():
    vec = RigVectorWrapper(BallBeamVectorEnv(4, case=2), noise=True)
    vec._encoder = None  # NumPy's arcsine, as without Numba
    sync = _single_rigs(4, AutoresetMode.NEXT_STEP, {"noise": True}, case=2)
    ov, _ = vec.reset(seed=3)
    os_, _ = sync.reset(seed=3)
    for _ in range(200):
        ov, *_ = vec.step(np.full((4, 1), 3.0))
        os_, *_ = sync.step(np.full((4, 1), 3.0))
        assert_allclose(ov, os_, rtol=1e-6, atol=1e-9)


def test_vector_rig_composes_with_vector_wrappers_and_checks_its_env():
    envs = gym.make_vec(
        "BallBeam-v0", num_envs=3, vectorization_mode="vector_entry_point", episode_seconds=0.05
    )
    envs = RigVectorWrapper(gym.wrappers.vector.RecordEpisodeStatistics(envs), noise=True)
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (3, 5) and infos["true_observation"].shape == (3, 5)
    for _ in range(50):
        obs, _, _, trunc, infos = envs.step(np.full((3, 1), 2.1437))
    assert trunc.all() and infos["episode"]["l"].tolist() == [50, 50, 50]
    with pytest.raises(ValueError, match="needs a BallBeamVectorEnv"):
        RigVectorWrapper(SyncVectorEnv([lambda: BallBeamEnv()]))
    with pytest.raises(RuntimeError, match="reset"):
        RigVectorWrapper(BallBeamVectorEnv(2)).step(np.zeros((2, 1)))


# --- strict types -------------------------------------------------------------------------------------
@pytest.mark.parametrize("wrap", [RigWrapper, RigVectorWrapper], ids=["single", "vector"])
@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"noise": "no"}, "noise must be True or False, got 'no'"),
        ({"noise": 1}, "noise must be True or False"),
        ({"velocity_estimation": None}, "velocity_estimation must be True or False"),
        ({"adc_bits": 12.0}, r"adc_bits must be an integer in \[1, 24\]"),
        ({"adc_bits": True}, r"adc_bits must be an integer in \[1, 24\]"),
        (
            {"encoder_cpr": "2000"},
            r"encoder_cpr must be an integer in \[1, 4294967296\], got '2000'",
        ),
        (
            {"dead_zone": "0.5"},
            r"dead_zone must be a finite real number in \[0, 12\) V, got '0\.5'",
        ),
        ({"dead_zone": True}, r"dead_zone must be a finite real number in \[0, 12\) V, got True"),
        ({"dead_zone": 0.5 + 0j}, r"dead_zone must be a finite real number in \[0, 12\) V"),
        ({"position_noise_std": "1e-3"}, "position_noise_std must be a finite real number in"),
        (
            {"position_range": ("0", "0.4")},
            r"position_range\[0\] must be a finite real number in \[-0\.1, 0\.5\] m, got '0'",
        ),
        ({"position_range": 0.4}, "position_range must be None or .* real numbers"),
        ({"velocity_cutoff_hz": 25.0}, r"velocity_cutoff_hz must be \(ball Hz, beam Hz\)"),
        (
            {"velocity_cutoff_hz": (True, 50.0)},
            r"velocity_cutoff_hz\[0\] must be a finite real number",
        ),
        (
            {"delay_steps": True},
            r"delay_steps must be an integer in \[0, 100\] or a pair \(low, high\)",
        ),
        ({"delay_steps": 1.0}, r"delay_steps must be an integer in \[0, 100\] or a pair"),
        ({"delay_steps": (3, 1)}, "delay_steps must be .* 0 <= low <= high"),
        ({"delay_steps": (0.0, 2)}, "delay_steps must be .* of integers"),
        ({"delay_steps": (-1, 2)}, "delay_steps must be .* 0 <= low <= high"),
        ({"bits": 3}, r"unknown Rig(Vector)?Wrapper argument\(s\) \['bits'\]; valid are"),
    ],
)
def test_arguments_must_have_real_types(wrap, kwargs, message):
    env = BallBeamEnv() if wrap is RigWrapper else BallBeamVectorEnv(2)
    with pytest.raises(ValueError, match=message):
        wrap(env, **kwargs)


def test_numpy_numbers_and_arrays_are_accepted():
    env = RigWrapper(
        BallBeamEnv(), adc_bits=np.int64(10), noise=np.bool_(True), dead_zone=np.float32(0.25),
        position_range=np.array([0.0, 0.4]), delay_steps=(np.int32(0), 2),
    )  # fmt: skip
    assert env.sensors.noise is True and env.actuator.delay_steps == (0, 2)
    env.reset(seed=0)
    env.step(np.array([2.0], dtype=np.float32))
    env.step(2)  # a Python number is one voltage


@pytest.mark.parametrize(
    "action", [np.array([1 + 1j]), [1 + 1j], True, np.array([True]), ["2.0"], np.zeros(2), [np.nan]]
)
def test_actuator_refuses_non_real_or_non_finite_actions(action):
    env = RigWrapper(BallBeamEnv(case=1))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be one finite real voltage"):
        env.step(action)


@pytest.mark.parametrize(
    "actions,message",
    [
        (np.full((2, 1), 1 + 1j), "real voltages"),
        (np.ones((2, 1), dtype=bool), "real voltages"),
        (np.zeros((3, 1)), r"shape \(2, 1\)"),
        (np.array([[0.0], [np.inf]]), r"rows \[1\] are not"),
    ],
)
def test_vector_rig_refuses_bad_actions_and_changes_nothing(actions, message):
    vec = RigVectorWrapper(BallBeamVectorEnv(2, case=1), noise=True, delay_steps=1)
    vec.reset(seed=0)
    vec.step(np.full((2, 1), 2.0))
    state = vec.unwrapped.state
    rngs = [g.bit_generator.state for g in vec.unwrapped._rngs]
    line = vec._line
    with pytest.raises(ValueError, match=message):
        vec.step(actions)
    assert_array_equal(vec.unwrapped.state, state)
    assert [g.bit_generator.state for g in vec.unwrapped._rngs] == rngs and vec._line is line


# --- the reset option "rig": an episode's noise switch and delay fixed instead of drawn -------------
def _rig_run(env, seed, options, steps=60):
    obs, _ = env.reset(seed=seed, options=options)
    out = [obs]
    for k in range(steps):
        obs, *_ = env.step(np.array([1.5 * np.sin(0.1 * k)], dtype=np.float32))
        out.append(obs)
    return np.array(out)


@pytest.mark.parametrize("noise", [True, False])
@pytest.mark.parametrize("delay", [0, 2, 4])
def test_the_rig_option_equals_a_wrapper_built_with_that_setting(noise, delay):
    drawn = RigWrapper(BallBeamEnv(case=1), noise=True, noise_probability=0.5, delay_steps=(0, 4))
    fixed = RigWrapper(BallBeamEnv(case=1), noise=noise, delay_steps=delay)
    options = {"rig": {"noise": noise, "delay_steps": delay}}
    for seed in (0, 1, 2):
        assert_array_equal(_rig_run(drawn, seed, options), _rig_run(fixed, seed, None))
        assert drawn.actuator.delay == delay and drawn.sensors._episode_noisy is noise


def test_the_rig_option_per_row_in_the_vector_rig_equals_single_rigs():
    n = 4
    noise, delay = [True, False, True, False], [0, 1, 3, 4]
    vec = RigVectorWrapper(
        BallBeamVectorEnv(n, case=1), noise=True, noise_probability=0.5, delay_steps=(0, 4)
    )
    obs, _ = vec.reset(seed=3, options={"rig": {"noise": noise, "delay_steps": delay}})
    assert vec.delay.tolist() == delay
    singles = [
        RigWrapper(BallBeamEnv(case=1), noise=noise[i], delay_steps=delay[i]) for i in range(n)
    ]
    rows = [s.reset(seed=3 + i)[0] for i, s in enumerate(singles)]
    assert_array_equal(obs, np.array(rows))
    for k in range(60):
        u = np.full((n, 1), 1.5 * np.sin(0.1 * k), dtype=np.float32)
        obs, *_ = vec.step(u)
        rows = [s.step(u[i])[0] for i, s in enumerate(singles)]
        assert_array_equal(obs, np.array(rows))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"rig": {"gain": 1}}, r"unknown key\(s\) \['gain'\]"),
        ({"rig": 3}, r"options\['rig'\] must be a mapping"),
        ({"rig": {"delay_steps": 9}}, r"delay_steps"),
        ({"rig": {"delay_steps": -1}}, r"delay_steps"),
        ({"rig": {"delay_steps": 1.5}}, r"delay_steps"),
        ({"rig": {"noise": "yes"}}, r"noise"),
    ],
)
def test_bad_rig_options_raise_and_leave_the_rig_usable(options, message):
    env = RigWrapper(BallBeamEnv(case=1), noise=True, delay_steps=(0, 4))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=1, options=options)
    env.reset(seed=0)
    env.step(np.array([1.0], dtype=np.float32))
    vec = RigVectorWrapper(BallBeamVectorEnv(2, case=1), noise=True, delay_steps=(0, 4))
    with pytest.raises(ValueError, match=message):
        vec.reset(seed=0, options=options)
    vec.reset(seed=0)
    vec.step(np.zeros((2, 1)))


def test_noise_on_needs_a_noisy_rig_and_rows_need_one_value_each():
    with pytest.raises(ValueError, match=r"noise=True"):
        RigWrapper(BallBeamEnv(case=1)).reset(options={"rig": {"noise": True}})
    vec = RigVectorWrapper(BallBeamVectorEnv(3, case=1), noise=True)
    with pytest.raises(ValueError, match=r"one value per row \(3\), got 2"):
        vec.reset(options={"rig": {"noise": [True, False]}})
