"""Bounded sizes, profiles and disturbances validated in full, solver options by name (issue 19).

Every size that allocates is refused against its documented limit (docs/limits.md) before anything
is allocated; every profile or disturbance whose finite parameters would overflow, underflow or
leave the beam during the episode is refused before the clock advances; a failed reset of any row
leaves every row unchanged on both backends; unknown solver options are refused by name.
"""

import math
import time
import tracemalloc
from dataclasses import dataclass

import numpy as np
import pytest
from ballbeam_gym.agents.policy import AgentSpec
from ballbeam_gym.controllers import DSC, NMPC, SMC
from numpy.testing import assert_allclose, assert_array_equal

from ballbeam_gym import BallBeamEnv, Impulse, Pulse, RandomPulse, Step
from ballbeam_gym.disturbances import MAX_FORCE_N, Disturbance
from ballbeam_gym.env import MAX_FRAME_SKIP
from ballbeam_gym.integrator import MAX_EPISODE_SECONDS
from ballbeam_gym.policy import check_dt
from ballbeam_gym.references import Ramp, Sine, Square
from ballbeam_gym.sb3 import SB3VecEnv
from ballbeam_gym.vector_env import MAX_NUM_ENVS, BallBeamVectorEnv
from ballbeam_gym.wrappers import MAX_DELAY_STEPS, RigVectorWrapper, RigWrapper

needs_casadi = pytest.mark.skipif(
    __import__("importlib").util.find_spec("casadi") is None, reason="casadi not installed"
)
BACKENDS = [
    "python",
    pytest.param(
        "numba",
        marks=pytest.mark.skipif(
            __import__("importlib").util.find_spec("numba") is None, reason="numba not installed"
        ),
    ),
]


# --- sizes ----------------------------------------------------------------------------------------
SIZES = {
    "vector env of 10^7 rows": (
        lambda: BallBeamVectorEnv(10**7), r"num_envs must be an integer in \[1, 262144\], got 10000000 \(MAX_NUM_ENVS"
    ),
    "one row beyond the limit": (lambda: BallBeamVectorEnv(MAX_NUM_ENVS + 1), r"num_envs must be .* got 262145"),
    "SB3 adapter of 10^7 rows": (
        lambda: SB3VecEnv.make(10**7), r"num_envs must be .* got 10000000"
    ),
    "delay of 10^9 samples": (
        lambda: RigWrapper(BallBeamEnv(), delay_steps=10**9), r"delay_steps must be an integer in \[0, 100\] .* got 1000000000"
    ),
    "delay of 10^12 samples": (lambda: RigWrapper(BallBeamEnv(), delay_steps=10**12), r"got 1000000000000 \(MAX_DELAY_STEPS"),
    "delay range to 10^9": (lambda: RigWrapper(BallBeamEnv(), delay_steps=(0, 10**9)), r"got \(0, 1000000000\)"),
    "delay one beyond": (lambda: RigWrapper(BallBeamEnv(), delay_steps=MAX_DELAY_STEPS + 1), r"got 101"),
    "vector delay of 10^9": (
        lambda: RigVectorWrapper(BallBeamVectorEnv(2), delay_steps=10**9), r"delay_steps must be .* got 1000000000"
    ),
    "encoder of 10^400 counts": (
        lambda: RigWrapper(BallBeamEnv(), encoder_cpr=10**400), r"encoder_cpr must be .* got an integer of about 401 digits"
    ),
    "NMPC with 2000 RK4 substeps": (
        lambda: NMPC(rk4_substeps=2000), r"NMPC rk4_substeps must be an integer in \[1, 20\], got 2000"
    ),
    "NMPC horizon of 10^9": (lambda: NMPC(horizon=10**9), r"NMPC horizon must be an integer in \[1, 200\]"),
    "NMPC graph of 2000 steps": (
        lambda: NMPC(horizon=100, rk4_substeps=20), r"horizon \* rk4_substeps = 100 \* 20 = 2000 RK4 steps .* 1000"
    ),
    "NMPC 10^9 iterations": (lambda: NMPC(max_iter=10**9), r"NMPC max_iter must be an integer in \[1, 10000\]"),
    "episode of 10^9 s": (
        lambda: BallBeamEnv(episode_seconds=1e9), r"episode_seconds must be a finite real number in \[0\.001, 3600\] s"
    ),
    "frame_skip of 10^12": (lambda: BallBeamEnv(frame_skip=10**12), r"frame_skip must be an integer in \[1, 1000\]"),
    "vector frame_skip beyond": (lambda: BallBeamVectorEnv(2, frame_skip=MAX_FRAME_SKIP + 1), r"got 1001"),
    "agent_dt of 10^9 s": (
        lambda: AgentSpec(agent_dt=1e9),
        r"^agent_dt must be a finite control period in \(0, 1\] s, got 1000000000\.0",
    ),
    "control period of 10^9 s": (lambda: check_dt(1e9, "agent_dt"), r"agent_dt must be a finite control period"),
    "controller period of 2 s": (lambda: SMC(dt=2.0), r"^dt must be a finite control period in \(0, 1\] s, got 2\.0"),
    "state of 10^12 rows": (lambda: DSC().initial_state(10**12), r"8 columns would take 5\.96e\+04 GiB, beyond the limit of 1 GiB"),
}  # fmt: skip


@pytest.mark.parametrize("attack", SIZES)
def test_sizes_are_refused_against_their_limit_before_anything_is_allocated(attack):
    make, message = SIZES[attack]
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(ValueError, match=message):
            make()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 20 * 2**20, f"{peak / 2**20:.0f} MB allocated before the refusal"
    assert time.perf_counter() - start < 10.0


def test_the_limits_themselves_are_accepted():
    env = BallBeamEnv(
        frame_skip=MAX_FRAME_SKIP, episode_seconds=MAX_EPISODE_SECONDS, backend="python"
    )
    assert env.max_episode_steps == 3600 and env.horizon_s == MAX_EPISODE_SECONDS
    rig = RigWrapper(BallBeamEnv(backend="python"), delay_steps=(MAX_DELAY_STEPS, MAX_DELAY_STEPS))
    rig.reset(seed=0)
    voltages = [rig.step(np.array([2.0]))[4]["voltage"] for _ in range(MAX_DELAY_STEPS + 1)]
    assert voltages[-2] == 0.0 and voltages[-1] == pytest.approx(2.0, abs=0.01)  # 100 samples late
    assert check_dt(1.0) == 1.0 and SMC(dt=1.0).dt == 1.0


# --- setpoint profiles ----------------------------------------------------------------------------
PROFILES = {
    "sine whose frequency overflows": (lambda: Sine(0.2, 0.1, 1e-310), r"the angular frequency 2 pi / period overflows"),
    "sine whose acceleration overflows": (lambda: Sine(0.2, 0.1, 1e-305), r"amplitude w, amplitude w\^2 overflows"),
    "sine at rest whose w^2 overflows": (lambda: Sine(0.2, 0.0, 1e-160), r"amplitude w, amplitude w\^2 overflows"),
    "sine whose rate overflows": (lambda: Sine(0.2, 1e300, 1e-10), r"amplitude w, amplitude w\^2 overflows"),
    "sine whose range overflows": (lambda: Sine(1e308, 1e308, 1.0), r"center \+- amplitude overflows"),
    "square whose half period underflows": (lambda: Square(0.1, 0.3, 5e-324), r"the half period, or t / \(period / 2\)"),
    "square with 10^309 half periods in an hour": (lambda: Square(0.1, 0.3, 1e-306), r"the half period, or t / \(period / 2\)"),
    "ramp whose slope overflows": (lambda: Ramp(0.1, 0.3, 0.0, 5e-324), r"the slope \(end - start\) / \(t_end - t_start\)"),
    "ramp whose rise overflows": (lambda: Ramp(-1e308, 1e308, 0.0, 1.0), r"the slope"),
}  # fmt: skip


@pytest.mark.parametrize("attack", PROFILES)
def test_profiles_that_would_overflow_or_underflow_are_refused_at_construction(attack):
    make, message = PROFILES[attack]
    with pytest.raises(ValueError, match=rf"{message} .*0 <= t <= 3600 s"):
        make()


@pytest.mark.parametrize("kind", ["env", "vector_env"])
def test_such_a_profile_as_a_reset_option_changes_nothing(kind):
    env = BallBeamEnv(backend="python") if kind == "env" else BallBeamVectorEnv(3, backend="python")
    env.reset(seed=0)
    state = env.state.copy()
    option = {"kind": "square", "low": 0.1, "high": 0.3, "period": 5e-324}
    with pytest.raises(ValueError, match="half period"):
        env.reset(options={"target": option})
    assert_array_equal(env.state, state) and np.all(env.t == 0.0)


@pytest.mark.parametrize(
    "profile,seconds",
    [
        (Sine(0.2, 0.25, 400.0), 20.0),  # 0.2 + 0.25 sin(2 pi t / 400) reaches the end after 21 s
        (Ramp(0.1, 0.5, 30.0, 40.0), 30.0),  # leaves the beam during the ramp
        (Square(0.1, 0.45, 60.0), 29.0),  # the upper level comes after half a period, at 30 s
    ],
)
def test_a_profile_must_stay_on_the_beam_over_the_episode_only(profile, seconds):
    BallBeamEnv(target=profile, episode_seconds=seconds).reset(seed=0)  # accepted
    BallBeamVectorEnv(2, target=profile, episode_seconds=seconds).reset(seed=0)
    for make in (BallBeamEnv, lambda **kw: BallBeamVectorEnv(2, **kw)):
        with pytest.raises(ValueError, match=rf"over the episode's \[0, {4 * seconds:g}\] s"):
            make(target=profile, episode_seconds=4 * seconds)
    env = BallBeamEnv(episode_seconds=4 * seconds, backend="python")  # as a reset option too
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"must stay inside \(0, 0\.4\) m"):
        env.reset(options={"target": profile.as_dict()})


def test_the_last_step_counts_even_past_episode_seconds():
    ramp = Ramp(0.3, 0.5, 19.002, 21.002)  # y_d = 0.4 m, the far end, at t = 20.002 s
    env = BallBeamEnv(target=ramp, episode_seconds=20.0)  # the last step at 20.000 s
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\[0, 20\.006\] s"):  # 2858 steps of 7 ms end at 20.006 s
        BallBeamEnv(target=ramp, episode_seconds=20.0, frame_skip=7)


@pytest.mark.parametrize("phase", [0.0, 1.0, -2.5, 4.0, 100.0])
@pytest.mark.parametrize("t_end", [0.0, 0.7, 3.1, 9.0])
def test_sine_bounds_over_a_window_are_its_extremes_there(phase, t_end):
    sine = Sine(0.2, 0.1, 10.0, phase)
    low, high = sine.bounds(t_end)
    values = sine.value(np.linspace(0.0, t_end, 20001))
    assert low <= values.min() and values.max() <= high
    assert values.min() - low < 1e-8 and high - values.max() < 1e-8


def test_profile_bounds_without_a_window_cover_every_time():
    assert Sine(0.2, 0.1, 10.0).bounds() == (0.1, 0.30000000000000004)
    assert Square(0.1, 0.3, 10.0).bounds(4.9) == (0.1, 0.1)
    assert Square(0.1, 0.3, 10.0, start_high=True).bounds(4.9) == (0.3, 0.3)
    assert Square(0.1, 0.3, 10.0).bounds(5.0) == (0.1, 0.3)
    assert (
        Ramp(0.1, 0.3, 2.0, 10.0).bounds(6.0) == (0.1, 0.2)
        and Ramp(0.1, 0.3, 2.0, 10.0).bounds()[1] == 0.3
    )


# --- disturbances ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Ticks(Disturbance):
    """A profile of its own class: whatever ticks it is given."""

    start: int
    end: int
    force: float = 0.01

    def ticks(self):
        return self.start, self.end, self.force


@dataclass(frozen=True)
class Sampler(RandomPulse):
    """A sampler of its own class whose draw is out of range."""

    def sample(self, rng):
        rng.random()
        return Ticks(0, 2**70)


DISTURBANCES = {
    "pulse after 10^17 s": (lambda: Pulse(1e17, 0.1, 0.03), r"Pulse\.start must be a finite real number in \[0, 3600\] s, got 1e\+17"),
    "pulse of 10^17 s": (lambda: Pulse(1.0, 1e17, 0.03), r"Pulse\.duration must be .* \[0\.001, 3600\] s"),
    "pulse of 10^300 N": (lambda: Pulse(1.0, 0.1, 1e300), r"Pulse\.magnitude must be .* \[-100, 100\] N"),
    "step after 10^17 s": (lambda: Step(1e17, 0.01), r"Step\.start must be .* \[0, 3600\] s"),
    "impulse whose force overflows": (lambda: Impulse(1.0, 1e306), r"Impulse\.impulse must be .* \[-0\.1, 0\.1\] N s"),
    "sampler of late pulses": (lambda: RandomPulse(start_range=(0.0, 1e17)), r"RandomPulse\.start_range\[1\] must be"),
    "sampler of huge forces": (lambda: RandomPulse(magnitude_range=(0.0, 1e9)), r"RandomPulse\.magnitude_range\[1\]"),
    "ticks beyond 64 bits": (lambda: BallBeamEnv(disturbance=Ticks(0, 2**70)), r"Ticks\.ticks\(\) end_tick must be an integer in"),
    "ticks that end first": (lambda: BallBeamEnv(disturbance=Ticks(5, 2)), r"Ticks\.ticks\(\) end_tick must be .* \[5, "),
    "ticks of a float": (lambda: BallBeamEnv(disturbance=Ticks(1.0, 2)), r"Ticks\.ticks\(\) start_tick must be an integer"),
    "ticks of an infinite force": (lambda: BallBeamEnv(disturbance=Ticks(0, 2, math.inf)), r"Ticks\.ticks\(\) force_n"),
}  # fmt: skip


@pytest.mark.parametrize("attack", DISTURBANCES)
def test_disturbances_out_of_range_are_refused_by_name(attack):
    make, message = DISTURBANCES[attack]
    with pytest.raises(ValueError, match=message):
        make()


def _rows(env):
    """Everything a reset may change, per row: state, time, episode, generator."""
    return (
        env.state.copy(), env.t.copy(), list(env.scenarios),
        [g.bit_generator.state for g in env._rngs],
    )  # fmt: skip


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "disturbance,message",
    [
        ([None, Pulse(1.0, 0.1, 0.03), Ticks(0, 2**70), None], r"end_tick must be an integer"),
        (
            [None, None, Sampler(), None],
            r"end_tick must be an integer",
        ),  # fails while drawing row 2
    ],
    ids=["refused row", "failed draw"],
)
def test_a_failed_reset_of_one_row_leaves_every_row_unchanged(backend, disturbance, message):
    env, twin = BallBeamVectorEnv(4, backend=backend), BallBeamVectorEnv(4, backend=backend)
    for e in (env, twin):
        e.reset(seed=3)
        e.step(np.full((4, 1), 2.0))
    before = _rows(env)
    with pytest.raises(ValueError, match=message):
        env.reset(options={"disturbance": disturbance})
    after = _rows(env)
    assert_array_equal(after[0], before[0]) and assert_array_equal(after[1], before[1])
    assert after[2] == before[2] and after[3] == before[3]
    for e in (env, twin):  # and the next reset and step are those of an env that never failed
        e.reset()
    assert_array_equal(env.step(np.full((4, 1), 2.0))[0], twin.step(np.full((4, 1), 2.0))[0])


def test_a_failed_draw_leaves_the_single_env_and_its_generator_unchanged():
    env = BallBeamEnv(backend="python")
    env.reset(seed=0)
    state, rng = env.state, env.np_random.bit_generator.state
    with pytest.raises(ValueError, match=r"end_tick must be an integer"):
        env.reset(seed=9, options={"disturbance": Sampler()})
    assert_array_equal(env.state, state) and env.np_random.bit_generator.state == rng


@pytest.mark.parametrize(
    "disturbance",
    [Step(0.0, MAX_FORCE_N), Step(MAX_EPISODE_SECONDS, -MAX_FORCE_N), Ticks(0, 2**62, -1.0), Impulse(0.0, 0.1)],
    ids=repr,
)  # fmt: skip
def test_the_backends_and_the_single_env_agree_on_extreme_disturbances(disturbance):
    kwargs = dict(x0=[0.2, 0.0, 0.0, 0.0], disturbance=disturbance, frame_skip=5)
    rows = {b: BallBeamVectorEnv(2, backend=b, **kwargs) for b in ("python", "numba")}
    single = BallBeamEnv(backend="python", **kwargs)
    single.reset(seed=0)
    for env in rows.values():
        env.reset(seed=0)
    for _ in range(4):
        obs = {b: env.step(np.full((2, 1), 2.0))[0] for b, env in rows.items()}
        one, _, terminated, _, _ = single.step(np.array([2.0], dtype=np.float32))
        assert np.isfinite(obs["python"]).all()
        assert_allclose(obs["numba"], obs["python"], rtol=0, atol=1e-6)
        assert_allclose(obs["python"][0], one, rtol=0, atol=1e-6)
        if terminated:  # the 100 N step throws the ball off at once; the rows then restart
            break


# --- solver options -------------------------------------------------------------------------------

BAD_OPTIONS = [
    ("fatrop", {"tol_x": 1e-6}, r"solver_options\['tol_x'\] = 1e-06 is refused by the fatrop solver: Fatrop option not supported: tol_x"),
    ("fatrop", {"mu_init": "small"}, r"solver_options\['mu_init'\] = 'small' is refused by the fatrop solver: .*type mismatch"),
    ("fatrop", {"print_time": False}, r"solver_options\['print_time'\] = False is refused by the fatrop solver"),
    ("ipopt", {"tol_x": 1e-6}, r"solver_options\['tol_x'\] = 1e-06 is refused by the ipopt solver: No such IPOPT option: tol_x"),
    ("ipopt", {"tol": -1.0}, r"solver_options\['tol'\] = -1\.0 is refused by the ipopt solver: Invalid options"),
    ("ipopt", {"linear_solver": "ma57"}, r"solver_options\['linear_solver'\] .* returned Invalid_Option"),
    ("sqpmethod", {"tol_x": 1e-6}, r"solver_options\['tol_x'\] = 1e-06 is refused by the sqpmethod solver: Unknown option: tol_x"),
    ("sqpmethod", {"qpsol_options": {"tol_x": 1}}, r"solver_options\['qpsol_options'\] .* Unknown option: tol_x"),
    ("sqpmethod", {"tol_du": "small"}, r"solver_options\['tol_du'\] .* Illegal type for tol_du"),
    ("fatrop", {"max_iter": 5}, r"solver_options\['max_iter'\] is the max_iter argument's"),
    ("fatrop", {"qpsol_options": {}}, r"solver_options\['qpsol_options'\] belongs to sqpmethod"),
    ("ipopt", "tol=1e-6", r"solver_options must be a mapping \(a dict\), got 'tol=1e-6'"),
]  # fmt: skip


@needs_casadi
@pytest.mark.parametrize("solver,options,message", BAD_OPTIONS, ids=lambda v: repr(v)[:30])
def test_unknown_solver_options_are_refused_by_name(solver, options, message, capfd):
    with pytest.raises(ValueError, match=rf"^NMPC {message}"):
        NMPC(solver=solver, solver_options=options)
    capfd.readouterr()  # IPOPT prints its reasons; nothing else is checked here


@needs_casadi
@pytest.mark.parametrize(
    "solver,options",
    [("fatrop", {"tol": 1e-4}), ("ipopt", {"tol": 1e-4}), ("sqpmethod", {"qpsol_options": {"max_iter": 500}})],
    ids=["fatrop", "ipopt", "sqpmethod"],
)  # fmt: skip
def test_the_nmpc_settings_hold_on_every_solve(solver, options, capfd):
    ctrl = NMPC(solver=solver, solver_options=options, max_iter=3)
    env = BallBeamEnv(case=2, backend="python")
    obs, _ = env.reset(seed=0)
    state, iterations = None, []
    for k in range(101):  # six solves
        action, state = ctrl.predict(obs, state)
        if k % ctrl.hold == 0:
            iterations.append(int(ctrl.state_dict(state)["iterations"][0]))
        obs, *_ = env.step(action)
    assert len(iterations) == 6 and max(iterations) <= 4  # max_iter (fatrop counts one more)
    assert capfd.readouterr().out == ""  # print_level 0 and the print flags, solve after solve
