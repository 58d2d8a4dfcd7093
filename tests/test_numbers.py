"""One strict number parser (issue 19, item 5): reals are real numbers, never bools or strings.

The parser itself (:mod:`ballbeam_gym.validation`), then every kind of numeric argument, reset option
and file field of the core and the controllers, each attack checking that the message names the
bad field and that nothing changed: env state, generators, files and folders.
"""

import json
import math

import numpy as np
import pytest
from ballbeam_gym.controllers import DSC, LQR, NMPC, SMC, TSFADSC
from ballbeam_gym.controllers.tuned import load_tuned_file, write_tuned
from numpy.testing import assert_array_equal

from ballbeam_gym import (
    Ball,
    BallBeamEnv,
    BallBeamParams,
    Impulse,
    Pulse,
    RandomPulse,
    RewardWeights,
    Step,
)
from ballbeam_gym.params import resolve_ball
from ballbeam_gym.policy import Policy, check_dt
from ballbeam_gym.references import Constant, Ramp, Sine, Square
from ballbeam_gym.space import Dimension, build_kwargs
from ballbeam_gym.validation import check_memory, describe, flag, integer, mapping, real, reals
from ballbeam_gym.vector_env import BallBeamVectorEnv
from ballbeam_gym.wrappers import RigWrapper

NOT_REALS = [True, np.bool_(False), "1", b"1", 1j, None, [1.0], np.array([1.0]), {"a": 1}]


# --- the parser ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "value", [3, 2.5, np.float32(18.91), np.float16(1.5), np.int64(7), np.uint8(3), np.array(0.25)],
    ids=repr,
)  # fmt: skip
def test_real_accepts_python_and_numpy_reals_and_returns_a_float(value):
    x = real(value, "x")
    assert type(x) is float and x == float(np.asarray(value))


@pytest.mark.parametrize("value", NOT_REALS, ids=repr)
def test_real_refuses_everything_else_naming_the_field(value):
    with pytest.raises(ValueError, match=r"^DSC k\[2\] must be a finite real number, got "):
        real(value, "DSC k[2]")


@pytest.mark.parametrize(
    "value,kwargs,message",
    [
        (math.nan, {}, r"x must be a finite real number, got nan"),
        (math.inf, {}, r"x must be a finite real number, got inf"),
        (math.nan, {"finite": False, "low": 0.0}, r"x must be a real number >= 0, got nan"),
        (0.0, {"low": 0.0, "low_open": True, "unit": "s"}, r"x must be a finite real number > 0 s"),
        (1.0, {"low": 0.0, "high": 1.0, "high_open": True}, r"in \[0, 1\), got 1\.0"),
        (-1, {"low": 0.0, "high": 1.0, "why": "a fraction"}, r"in \[0, 1\], got -1 \(a fraction\)"),
        (10**400, {"high": 1.0}, r"<= 1, got an integer of about 401 digits"),
    ],
)
def test_real_checks_bounds_and_says_which(value, kwargs, message):
    with pytest.raises(ValueError, match=message):
        real(value, "x", **kwargs)


def test_real_lets_non_finite_values_through_only_when_asked():
    assert real(math.inf, "x", finite=False) == math.inf
    assert math.isnan(real(math.nan, "x", finite=False))


@pytest.mark.parametrize("value", [2.0, np.float64(2.0), True, "2", None, 2 + 0j], ids=repr)
def test_integer_refuses_floats_bools_and_strings(value):
    with pytest.raises(ValueError, match=r"^n must be an integer >= 1, got "):
        integer(value, "n", low=1)


def test_integer_accepts_numpy_integers_and_names_its_limit():
    assert integer(np.int32(5), "n", low=1) == 5 and type(integer(np.uint64(5), "n")) is int
    assert integer(np.array(3), "n") == 3
    with pytest.raises(
        ValueError, match=r"n must be an integer in \[1, 4294967296\], got 5000000000"
    ):
        integer(5 * 10**9, "n", low=1, high=2**32)


@pytest.mark.parametrize(
    "value,message",
    [
        ("1234", r"k must be a sequence of 4 real numbers, got '1234'"),
        (b"1234", r"k must be a sequence of 4 real numbers, got b'1234'"),
        ({1, 2, 3, 4}, r"k must be a sequence of 4 real numbers, got \{1, 2, 3, 4\}"),
        ({"a": 1}, r"k must be a sequence of 4 real numbers"),
        (3.0, r"k must be a sequence of 4 real numbers, got 3\.0"),
        ((1, 2, 3), r"k must be a sequence of 4 real numbers, got 3: \(1, 2, 3\)"),
        (
            np.zeros((2, 2)),
            r"k must be a sequence of 4 real numbers, got an array of shape \(2, 2\)",
        ),
        ((1, 2, "3", 4), r"k\[2\] must be a finite real number > 0, got '3'"),
        ([1, 2, 3, True], r"k\[3\] must be a finite real number > 0, got True"),
        (
            np.array([1.0, 2.0, -3.0, 4.0]),
            r"k\[2\] must be a finite real number > 0, got np\.float64\(-3\.0\)",
        ),
        (
            np.array([True, True, True, True]),
            r"k\[0\] must be a finite real number > 0, got np\.True_",
        ),
        (
            np.array(["1", "2", "3", "4"]),
            r"k\[0\] must be a finite real number > 0, got np\.str_\('1'\)",
        ),
    ],
)
def test_reals_refuses_containers_and_elements_by_name(value, message):
    with pytest.raises(ValueError, match=message):
        reals(value, "k", size=4, low=0.0, low_open=True)


def test_reals_accepts_lists_tuples_and_arrays():
    assert reals([1, np.float32(0.5)], "k") == (1.0, 0.5)
    assert reals(np.arange(3), "k", size=3) == (0.0, 1.0, 2.0)


@pytest.mark.parametrize("value", [1, 0, "yes", "False", None, np.int64(1)], ids=repr)
def test_flag_takes_only_bools(value):
    with pytest.raises(ValueError, match=r"^noise must be True or False, got "):
        flag(value, "noise")
    assert flag(np.bool_(True), "noise") is True


def test_mapping_wants_string_keys():
    with pytest.raises(ValueError, match=r"options must have string keys, got the key 1"):
        mapping({1: 2}, "options")
    with pytest.raises(ValueError, match=r"options must be a mapping \(a dict\), got \[1\]"):
        mapping([1], "options")


def test_messages_stay_short_whatever_the_value():
    assert describe(10**100000) == "an integer of about 100001 digits"  # repr() would refuse it
    assert len(describe("x" * 10**7)) < 60 and len(describe(list(range(10**6)))) < 60
    assert describe(np.zeros(10**6)) == "an array of shape (1000000,) and dtype float64"
    with pytest.raises(ValueError) as err:
        integer(10**100000, "num_envs", high=10)
    assert len(str(err.value)) < 100


def test_check_memory_names_what_and_the_limit():
    check_memory(2**30, "ok")
    with pytest.raises(ValueError, match=r"a state would take 2 GiB, beyond the limit of 1 GiB"):
        check_memory(2**31, "a state")


# --- every numeric argument goes through it -----------------------------------------------------
ARGUMENTS = {
    # the attacks
    "DSC k string": (lambda: DSC(k="1234"), r"DSC k must be a sequence of 4 real numbers, got '1234'"),
    "LQR q string": (lambda: LQR(q="1234"), r"LQR q must be a sequence of 4 real numbers, got '1234'"),
    "BallBeamParams R_a True": (
        lambda: BallBeamParams(R_a=True), r"BallBeamParams\.R_a must be a finite real number > 0 ohm, got True"
    ),
    "ball of bools": (
        lambda: resolve_ball({"mass": True, "radius": True}), r"Ball\.mass must be a finite real number .* got True"
    ),
    "string x0": (lambda: BallBeamEnv(x0="0123"), r"x0 must be a sequence of 4 real numbers, got '0123'"),
    # more of their kind
    "DSC k element": (lambda: DSC(k=(0.5, 1, "3", 30)), r"DSC k\[2\] must be a finite real number > 0, got '3'"),
    "DSC tau bool": (lambda: DSC(tau=(0.1, True, 0.1)), r"DSC tau\[1\] must be a finite real number > 0 s, got True"),
    "TSFADSC beta bool": (
        lambda: TSFADSC(beta=(True, 0.5, 0.5, 0.5)), r"TSFADSC beta\[0\] must be a finite real number >= 0, got True"
    ),
    "TSFADSC omega string": (lambda: TSFADSC(omega="0.6"), r"TSFADSC omega must be a finite real number > 0 rad/s"),
    "TSFADSC limit string": (
        lambda: TSFADSC(x3_command_limit="0.05"), r"TSFADSC x3_command_limit must be .* got '0\.05' .*'stops'"
    ),
    "LQR r bool": (lambda: LQR(r=True), r"LQR r must be a finite real number > 0, got True"),
    "LQR target off the beam": (lambda: LQR(design_target=0.5), r"LQR design_target must be .* in \(0, 0\.4\) m"),
    "SMC pole string": (lambda: SMC(pole="4"), r"SMC pole must be a finite real number > 0 rad/s, got '4'"),
    "SMC phi complex": (lambda: SMC(phi=0.01j), r"SMC phi must be a finite real number > 0 rad/s, got 0\.01j"),
    "NMPC r string": (lambda: NMPC(r="1"), r"NMPC r must be a finite real number > 0, got '1'"),
    "NMPC horizon float": (lambda: NMPC(horizon=15.0), r"NMPC horizon must be an integer in \[1, 200\], got 15\.0"),
    "NMPC margin bool": (lambda: NMPC(x1_margin=True), r"NMPC x1_margin must be a finite real number in \[0, 0\.2\) m"),
    "controller dt string": (lambda: SMC(dt="0.001"), r"dt must be a finite control period in \(0, 1\] s, got '0\.001'"),
    "agent_dt bool": (lambda: check_dt(True, "agent_dt"), r"agent_dt must be a finite control period .* got True"),
    "BallBeamParams m_b string": (lambda: BallBeamParams(m_b="0.334"), r"BallBeamParams\.m_b must be .* got '0\.334'"),
    "BallBeamParams J_m None": (lambda: BallBeamParams(J_m=None), r"BallBeamParams\.J_m must be .* >= 0 kg m\^2, got None"),
    "Ball radius string": (lambda: Ball(0.03, "0.01", 1e-6), r"Ball\.radius must be a finite real number in .* got '0\.01'"),
    "Ball heavier inertia than m R^2": (lambda: Ball(0.03, 0.01, 1e-5), r"Ball\.inertia must be .* \(0, 3e-06\] kg m\^2"),
    "Ball factor bool": (lambda: Ball.from_mass_radius(0.03, 0.01, True), r"Ball inertia_factor must be .* got True"),
    "Constant string": (lambda: Constant("0.2"), r"Constant\.target must be a finite real number \(m\), got '0\.2'"),
    "Sine period bool": (lambda: Sine(0.2, 0.1, True), r"Sine\.period must be a finite real number > 0 s, got True"),
    "Square start_high 1": (lambda: Square(0.1, 0.3, 2.0, 1), r"Square\.start_high must be True or False, got 1"),
    "Ramp t_end string": (lambda: Ramp(0.1, 0.3, 0.0, "5"), r"Ramp\.t_end must be a finite real number \(s\), got '5'"),
    "Pulse start string": (lambda: Pulse("10", 0.1, 0.03), r"Pulse\.start must be a finite real number in \[0, 3600\] s"),
    "Step magnitude bool": (lambda: Step(1.0, True), r"Step\.magnitude must be a finite real number .* got True"),
    "Impulse impulse string": (lambda: Impulse(1.0, "0.01"), r"Impulse\.impulse must be .* N s, got '0\.01'"),
    "RandomPulse probability bool": (
        lambda: RandomPulse(probability=True), r"RandomPulse\.probability must be .* in \[0, 1\], got True"
    ),
    "RandomPulse range string": (
        lambda: RandomPulse(start_range="2"), r"RandomPulse\.start_range must be a sequence of 2 real numbers"
    ),
    "RewardWeights string": (
        lambda: RewardWeights(stop_penalty="2"), r"RewardWeights\.stop_penalty must be .* got '2'"
    ),
    "reward_weights mapping": (
        lambda: BallBeamEnv(reward_weights={"voltage_weight": True}), r"RewardWeights\.voltage_weight .* got True"
    ),
    "x0 strings": (lambda: BallBeamEnv(x0=["0.2", 0, 0, 0]), r"x0\[0\] must be a real number, got '0\.2'"),
    "randomize_motor bool": (lambda: BallBeamEnv(randomize_motor=True), r"randomize_motor must be .* \[0, 1\), got True"),
    "ball_mass_range strings": (
        lambda: BallBeamEnv(ball_mass_range=("0.02", "0.03")), r"ball_mass_range\[0\] must be .* kg, got '0\.02'"
    ),
    "target_range bool": (lambda: BallBeamEnv(target_range=True), r"target_range must be a sequence of 2 real numbers"),
    "model_mix probability string": (
        lambda: BallBeamEnv(model_mix={"nominal": "1"}), r"model_mix\['nominal'\] must be .* got '1'"
    ),
    "episode_seconds bool": (lambda: BallBeamEnv(episode_seconds=True), r"episode_seconds must be .* got True"),
    "num_envs float": (lambda: BallBeamVectorEnv(4.0), r"num_envs must be an integer in \[1, 262144\], got 4\.0"),
    "num_envs True": (lambda: BallBeamVectorEnv(True), r"num_envs must be an integer .* got True"),
    "RigWrapper noise std string": (
        lambda: RigWrapper(BallBeamEnv(), position_noise_std="5e-4"), r"position_noise_std must be .* got '5e-4'"
    ),
    "Dimension low string": (lambda: Dimension("k", "1", 2.0), r"dimension 'k' low must be a finite real number"),
    "tuned value string": (
        lambda: build_kwargs(SMC, SMC.search_space, {"pole": "4"}),
        r"SMC dimension pole must be a finite real number in \[1\.5, 8\], got '4'",
    ),
    "tuned integer float": (
        lambda: build_kwargs(NMPC, NMPC.search_space, {"horizon": 8.5}),
        r"NMPC dimension horizon must be an integer in \[8, 30\], got 8\.5",
    ),
    "initial_state float": (lambda: DSC().initial_state(2.0), r"n_envs must be an integer >= 0, got 2\.0"),
}  # fmt: skip


@pytest.mark.parametrize("attack", ARGUMENTS)
def test_numeric_arguments_refuse_bools_strings_and_the_like_by_name(attack):
    make, message = ARGUMENTS[attack]
    with pytest.raises(ValueError, match=message):
        make()


def test_numpy_numbers_are_accepted_everywhere_and_stored_as_floats():
    params = BallBeamParams(R_a=np.float32(18.91), m_b=np.float64(0.334), n=np.int64(4))
    assert type(params.R_a) is float and params.R_a == float(np.float32(18.91)) and params.n == 4.0
    assert Ball(np.float32(0.03), np.float64(0.01), np.float32(1e-6)).mass == float(
        np.float32(0.03)
    )
    assert DSC(k=np.array([0.5, 1, 30, 30]), dt=np.float32(0.001)).k == (0.5, 1.0, 30.0, 30.0)
    assert SMC(pole=np.int64(3)).pole == 3.0 and type(SMC(pole=np.int64(3)).pole) is float
    env = BallBeamEnv(
        frame_skip=np.int64(2), episode_seconds=np.float32(1.0), x0=np.array([0.2, 0, 0, 0])
    )
    assert env.frame_skip == 2 and env.episode_seconds == 1.0
    env.reset(seed=np.int64(0))
    assert Sine(np.float32(0.2), 0.1, np.int64(5)).period == 5.0


# --- reset options: refused by name, nothing changes --------------------------------------------
OPTIONS = {
    "params string": ({"params": {"K_t": "0.16"}}, r"params\['K_t'\] must be a finite real number, got '0\.16'"),
    "params bool": ({"params": {"R_a": True}}, r"params\['R_a'\] must be a finite real number, got True"),
    "x0 string": ({"x0": "0123"}, r"x0 must be a sequence of 4 real numbers, got '0123'"),
    "x0 strings": ({"x0": ["0.2", 0, 0, 0]}, r"x0\[0\] must be a real number, got '0\.2'"),
    "ball of bools": ({"ball": {"mass": True, "radius": True}}, r"Ball\.mass must be .* got True"),
    "ball string": ({"ball": {"mass": "0.03", "radius": 0.01}}, r"Ball\.mass must be .* got '0\.03'"),
    "target bool": ({"target": True}, r"target must be a number in \(0, 0\.4\) m, .* got True"),
    "target string": ({"target": "0.2"}, r"target must be a number in \(0, 0\.4\) m, .* got '0\.2'"),
    "case bool": ({"case": True}, r"unknown case True; valid cases are \[1, 2, 3, 4\]"),
    "case float": ({"case": 2.0}, r"unknown case 2\.0; valid cases are"),
    "profile string": (
        {"target": {"kind": "sine", "center": "0.2", "amplitude": 0.1, "period": 5}},
        r"Sine\.center must be a finite real number \(m\), got '0\.2'",
    ),
}  # fmt: skip


def _snapshot(env):
    base = env.unwrapped
    rngs = base._rngs if isinstance(base, BallBeamVectorEnv) else [base.np_random]
    return base.state.copy(), [g.bit_generator.state for g in rngs], list(np.atleast_1d(base.t))


@pytest.mark.parametrize("kind", ["env", "vector_env"])
@pytest.mark.parametrize("attack", OPTIONS)
def test_bad_numbers_in_reset_options_change_nothing(kind, attack):
    options, message = OPTIONS[attack]
    env = BallBeamEnv(backend="python") if kind == "env" else BallBeamVectorEnv(3, backend="python")
    env.reset(seed=0)
    env.step(np.full((3, 1), 2.0) if kind == "vector_env" else np.array([2.0]))
    before = _snapshot(env)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=5, options=options)
    after = _snapshot(env)
    assert_array_equal(after[0], before[0])
    assert after[1] == before[1] and after[2] == before[2]


# --- tuned JSON files ---------------------------------------------------------------------------
TUNED = {
    "string gain": ('{"format": 1, "controller": "smc", "params": {"pole": "4"}}', r"SMC pole must be .* got '4'"),
    "boolean gain": ('{"format": 1, "controller": "smc", "params": {"pole": true}}', r"SMC pole must be .* got True"),
    "NaN gain": ('{"format": 1, "controller": "smc", "params": {"k": NaN}}', r"SMC k must be .* got nan"),
    "overflowing gain": ('{"format": 1, "controller": "lqr", "params": {"r": 1e999}}', r"LQR r must be .* got inf"),
    "string in a list": (
        '{"format": 1, "controller": "dsc", "params": {"k": [0.5, 1, "30", 30]}}',
        r"DSC k\[2\] must be a finite real number > 0, got '30'",
    ),
    "boolean format": ('{"format": true, "controller": "smc", "params": {}}', r"format must be an integer, got True"),
    "float format": ('{"format": 1.0, "controller": "smc", "params": {}}', r"format must be an integer, got 1\.0"),
    "list controller": ('{"format": 1, "controller": ["smc"], "params": {}}', r"unknown controller \['smc'\]"),
    "list params": ('{"format": 1, "controller": "smc", "params": [4]}', r"params must be an object, got \[4\]"),
    "string provenance": (
        '{"format": 1, "controller": "smc", "params": {}, "provenance": "tuned"}', r"provenance must be an object"
    ),
}  # fmt: skip


@pytest.mark.parametrize("attack", TUNED)
def test_a_tuned_file_with_a_bad_number_is_refused_by_name_and_left_as_it_is(tmp_path, attack):
    text, message = TUNED[attack]
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"tuned configuration {path}: .*{message}"):
        load_tuned_file(path)
    assert path.read_text() == text and sorted(tmp_path.iterdir()) == [path]


def test_writing_a_tuned_file_with_a_bad_number_creates_nothing(tmp_path):
    target = tmp_path / "configs" / "smc-bad.json"
    with pytest.raises(
        ValueError, match=r"SMC pole must be a finite real number > 0 rad/s, got '4'"
    ):
        write_tuned(target, "smc", {"pole": "4"}, {"study": "x"})
    assert list(tmp_path.iterdir()) == []
    write_tuned(target, "smc", {"pole": 4}, {"study": "x"})
    assert json.loads(target.read_text())["params"] == {"pole": 4}


def test_policy_initial_state_is_an_allocation_checked_first():
    with pytest.raises(
        ValueError, match=r"a state of 1000000000000 rows of \d+ columns would take"
    ):
        DSC().initial_state(10**12)
    assert Policy.initial_state(DSC(), 0).shape == (0, len(DSC.state_fields))
