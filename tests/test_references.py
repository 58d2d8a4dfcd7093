import dataclasses
import math

import numpy as np
import pytest
from ballbeam_gym.controllers import DSC, LQR, SMC, TSFADSC
from ballbeam_gym.controllers.base import next_initialised, reference_derivatives
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from numpy.testing import assert_allclose, assert_array_equal

from ballbeam_gym import BallBeamEnv
from ballbeam_gym.lab import runner
from ballbeam_gym.lab.metrics import TRACKING_FROM_S
from ballbeam_gym.lab.suites import get_suite
from ballbeam_gym.references import Constant, Ramp, Sine, Square, reference_from_dict
from ballbeam_gym.vector_env import INFO_KEYS, BallBeamVectorEnv

BACKENDS = [
    "python",
    pytest.param(
        "numba",
        marks=pytest.mark.skipif(
            __import__("importlib").util.find_spec("numba") is None, reason="numba not installed"
        ),
    ),
]
#: One profile of each kind, fast enough that 0.6 s crosses square steps and both ramp kinks.
PROFILES = [
    Sine(center=0.2, amplitude=0.05, period=0.5, phase=0.3),
    Square(low=0.15, high=0.25, period=0.2, start_high=True),
    Ramp(start=0.12, end=0.28, t_start=0.1, t_end=0.35),
    Constant(0.23),
]
RAMP_OFF_THE_BEAM = {"kind": "ramp", "start": 0.1, "end": 0.5, "t_start": 1.0, "t_end": 2.0}


# --- the profiles --------------------------------------------------------------------------------------
def test_profiles_in_closed_form():
    t = np.linspace(0.0, 20.0, 2001)
    sine = Sine(0.2, 0.05, 8.0, 0.4)
    w = 2 * math.pi / 8.0
    assert_allclose(sine.value(t), 0.2 + 0.05 * np.sin(w * t + 0.4), rtol=0, atol=1e-15)
    assert_allclose(sine.rate(t), 0.05 * w * np.cos(w * t + 0.4), rtol=0, atol=1e-15)
    square = Square(0.15, 0.25, 8.0)
    assert_array_equal(square.value(t), np.where((t // 4.0) % 2 == 0, 0.15, 0.25))
    assert square.value(3.999) == 0.15 and square.value(4.0) == 0.25 and square.value(8.0) == 0.15
    assert_array_equal(square.rate(t), 0.0)
    ramp = Ramp(0.1, 0.3, 2.0, 10.0)
    assert_allclose(ramp.value(t), np.interp(t, [2.0, 10.0], [0.1, 0.3]), rtol=0, atol=1e-15)
    assert_array_equal(ramp.rate(t), np.where((t >= 2.0) & (t < 10.0), (0.3 - 0.1) / 8.0, 0.0))
    assert Constant(0.2).value(3.0) == 0.2 and Constant(0.2).is_constant
    for profile in (sine, square, ramp):
        assert not profile.is_constant
        low, high = profile.bounds()
        values = profile.value(t)
        assert low - 1e-15 <= values.min() and values.max() <= high + 1e-15


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.kind)
def test_a_float_gives_the_value_of_the_array_path_and_dicts_rebuild_the_profile(profile):
    t = np.arange(0, 800) * 1e-3
    as_floats = np.array([profile.value(float(s)) for s in t])
    assert_allclose(as_floats, profile.value(t), rtol=0, atol=1e-15)
    assert all(isinstance(profile.value(float(s)), float) for s in t[:5])
    assert_allclose([profile.rate(float(s)) for s in t], profile.rate(t), rtol=0, atol=1e-15)
    assert reference_from_dict(profile.as_dict()) == profile
    assert profile.as_dict()["kind"] == profile.kind


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Sine(0.2, -0.01, 5.0), r"Sine\.amplitude must be a finite real number >= 0 m"),
        (lambda: Sine(0.2, 0.01, 0.0), r"Sine\.period must be a finite real number > 0 s"),
        (lambda: Sine(0.2, math.nan, 5.0), r"Sine\.amplitude must be a finite real number"),
        (
            lambda: Sine(True, 0.01, 5.0),
            r"Sine\.center must be a finite real number \(m\), got True",
        ),
        (lambda: Square(0.25, 0.15, 5.0), "low <= high"),
        (lambda: Square(0.15, 0.25, 5.0, start_high="yes"), "start_high must be True or False"),
        (lambda: Ramp(0.1, 0.2, 3.0, 3.0), "t_start < t_end"),
        (lambda: Ramp(0.1, 0.2, -1.0, 3.0), "t_start < t_end"),
        (lambda: reference_from_dict({"kind": "chirp"}), "unknown reference kind"),
        (lambda: reference_from_dict({"kind": "sine", "center": 0.2}), "bad fields"),
        (lambda: reference_from_dict({"center": 0.2}), "needs a 'kind'"),
        (lambda: BallBeamEnv(target=Sine(0.2, 0.25, 5.0)), "must stay inside"),
        (lambda: BallBeamEnv(target=dict(RAMP_OFF_THE_BEAM)), "must stay inside"),
    ],
)
def test_bad_profiles_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


# --- the envs follow the profile -------------------------------------------------------------------------
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("given", ["constructor", "reset"])
def test_vector_rows_with_per_row_profiles_equal_single_envs(backend, given):
    n = len(PROFILES)
    kwargs = {"episode_seconds": 0.3, "x0_low": (0.1, 0.0, -0.05, 0.0),
              "x0_high": (0.3, 0.0, 0.05, 0.0)}  # fmt: skip
    if given == "constructor":  # every episode of row i, autoresets included, follows PROFILES[i]
        vec = BallBeamVectorEnv(n, backend=backend, target=list(PROFILES), **kwargs)
        makers = [lambda p=p: BallBeamEnv(backend="python", target=p, **kwargs) for p in PROFILES]
    else:  # the first episode only: an autoreset takes no options, in either env
        vec = BallBeamVectorEnv(n, backend=backend, **kwargs)
        makers = [lambda: BallBeamEnv(backend="python", **kwargs)] * n
    sync = SyncVectorEnv(makers, autoreset_mode=AutoresetMode.NEXT_STEP)
    if given == "constructor":
        obs_v, info_v = vec.reset(seed=5)
        obs_s, _ = sync.reset(seed=5)
    else:
        obs_v, info_v = vec.reset(seed=5, options={"target": list(PROFILES)})
        sync.reset(seed=5)
        obs_s = np.stack(
            [e.reset(seed=5 + i, options={"target": p})[0]
             for i, (e, p) in enumerate(zip(sync.envs, PROFILES, strict=True))]
        )  # fmt: skip
    assert_array_equal(obs_v, obs_s)
    assert_array_equal(info_v["target"], [p.value(0.0) for p in PROFILES])
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(700):  # 0.7 s: square steps, ramp kinks, truncations and autoresets
        actions = rng.uniform(-3.0, 3.0, size=(n, 1)).astype(np.float32)
        ov, rv, tv, cv, iv = vec.step(actions)
        os_, rs, ts, cs, is_ = sync.step(actions)
        assert_array_equal(ov, os_)
        assert_allclose(vec.state, [e.unwrapped.state for e in sync.envs], rtol=0, atol=1e-12)
        assert_allclose(rv, rs, rtol=1e-12, atol=1e-12)
        assert_array_equal(tv, ts)
        assert_array_equal(cv, cs)
        for key in INFO_KEYS:
            assert_allclose(iv[key], is_[key], rtol=0, atol=1e-12, err_msg=key)
        # y_d in the info and in the observation is the row's profile at the row's time.
        profiles = [s.reference for s in vec.scenarios]
        assert profiles == [e.unwrapped.scenario.reference for e in sync.envs]
        if given == "constructor":
            assert profiles == PROFILES
        expected = [p.value(float(t)) for p, t in zip(profiles, iv["t"], strict=True)]
        assert_array_equal(iv["target"], expected)
        assert_array_equal(ov[:, 4], np.float32(expected))
        ends += int(tv.sum() + cv.sum())
    assert ends >= n  # rows ended and restarted


# --- the setpoint's derivatives -----------------------------------------------------------------------------
def _derivatives(samples, dt):
    """Run :func:`reference_derivatives` over a sequence of setpoints (floats or arrays)."""
    prev = rate_prev = initialised = 0.0 * samples[0]
    rates, accels = [], []
    for y in samples:
        rate, accel = reference_derivatives(y, prev, rate_prev, initialised, dt)
        rates.append(rate)
        accels.append(accel)
        prev, rate_prev, initialised = y, rate, next_initialised(initialised)
    return np.array(rates), np.array(accels)


@pytest.mark.parametrize(
    ("dt", "accel_tolerance"),
    # At 20 ms the second backward difference lags a sample: omega dt = 1.3 % of the amplitude.
    [(0.001, 0.01), (0.02, 0.015)],
)
def test_reference_derivatives_of_a_sampled_sine(dt, accel_tolerance):
    amplitude, period = 0.08, 10.0
    w = 2 * math.pi / period
    t = np.arange(0.0, 20.0, dt)
    sine = Sine(0.2, amplitude, period, 0.7)
    rates, accels = _derivatives([sine.value(float(s)) for s in t], dt)
    assert rates[0] == 0.0 and accels[0] == accels[1] == 0.0  # not known yet
    # Within 1 % of the derivatives' amplitudes after the first two samples.
    assert np.abs(rates[2:] - sine.rate(t[2:])).max() <= 0.01 * amplitude * w
    true_accel = -amplitude * w**2 * np.sin(w * t + 0.7)
    assert np.abs(accels[2:] - true_accel[2:]).max() <= accel_tolerance * amplitude * w**2
    # Arrays (a batch of rows) give the floats' numbers.
    batch = [np.array([sine.value(float(s)), 0.2]) for s in t]
    rates_b, accels_b = _derivatives(batch, dt)
    assert_array_equal(rates_b[:, 0], rates) and assert_array_equal(accels_b[:, 0], accels)
    assert_array_equal(rates_b[:, 1], 0.0) and assert_array_equal(accels_b[:, 1], 0.0)


@pytest.mark.parametrize("episode", [12, 13, 14, 15])  # square waves of the tracking suite
def test_a_square_waves_steps_give_zero_derivatives_not_spikes(episode):
    profile = get_suite("tracking").episodes[episode].reference()
    t = np.arange(0.0, 20.0, 0.001)
    samples = [profile.value(float(s)) for s in t]
    assert len(set(samples)) == 2 and max(samples) - min(samples) >= 0.04  # steps of 4 cm or more
    rates, accels = _derivatives(samples, 0.001)
    assert_array_equal(rates, 0.0) and assert_array_equal(accels, 0.0)


def test_a_ramp_gives_its_slope_and_no_acceleration_at_its_kinks():
    ramp = Ramp(0.1, 0.3, 2.0, 10.0)
    t = np.arange(0.0, 12.0, 0.001)
    rates, accels = _derivatives([ramp.value(float(s)) for s in t], 0.001)
    on = (t > 2.0 + 0.0015) & (t < 10.0 - 0.0005)
    assert_allclose(rates[on], 0.025, rtol=1e-9)
    assert_array_equal(rates[t <= 2.0], 0.0) and assert_array_equal(rates[t > 10.0005], 0.0)
    assert np.abs(accels).max() < 1e-6  # the kinks are not accelerations (25 m/s^2 for a sample)


# --- controllers track a slow sine ---------------------------------------------------------------------------


@pytest.mark.parametrize("make", [DSC, TSFADSC, SMC, LQR], ids=lambda c: c.__name__)
def test_controllers_track_the_tracking_suites_slow_sine(make):
    episode = dataclasses.replace(get_suite("tracking").episodes[0], seconds=10.0)
    profile = episode.reference()
    assert isinstance(profile, Sine) and profile.period > 10.0
    (result,) = runner.run_episodes(
        make(), [episode], success_rule="tracking", record=True, batched=False
    )
    traj = result.trajectory
    assert_allclose(traj.target, profile.value(traj.time), rtol=0, atol=1e-15)
    late = traj.time >= TRACKING_FROM_S
    assert result.metrics["rms_error_m"] == pytest.approx(np.sqrt(np.mean(traj.error[late] ** 2)))
    assert result.metrics["success"] and not traj.beam_on_stop.any()
    assert result.metrics["rms_error_m"] < 0.005
