"""Bad input is refused at the boundary, with a message naming what is wrong; a failed call changes nothing.

Both envs (``BallBeam-v0`` and its vector env) and every policy kind (the classical controllers and
a learned agent) go through the same cases.
"""

import itertools
import json
import re
import shutil

import ballbeam_gym.agents
import gymnasium as gym
import numpy as np
import pytest
import yaml
from ballbeam_gym.agents.policy import AgentPolicy, AgentSpec, PolicyFileError
from ballbeam_gym.agents.train import CONFIG_DIR, load_config
from ballbeam_gym.controllers import DSC, LQR, SMC, TSFADSC
from numpy.testing import assert_array_equal

from ballbeam_gym import BallBeamEnv, BallBeamParams
from ballbeam_gym.features import FeatureWrapper
from ballbeam_gym.policy import Policy, observation_limits
from ballbeam_gym.scenarios import X2_MAX, X4_MAX
from ballbeam_gym.vector_env import BallBeamVectorEnv

P = BallBeamParams()
OBS = np.array([0.3, 0.01, 0.02, -0.1, 0.2], dtype=np.float32)
NAN = float("nan")


def _nan_uncertainty(t, x, u):
    return 0.0, NAN, 0.0, 0.0


# --- the two envs, built the same way -----------------------------------------------------------
def _single(**kwargs):  # the Python backend: a few steps need no Numba compile
    return gym.make("BallBeam-v0", backend="python", **kwargs)


def _vector(**kwargs):
    return gym.make_vec(
        "BallBeam-v0",
        num_envs=4,
        vectorization_mode="vector_entry_point",
        backend="python",
        **kwargs,
    )


ENVS = {"env": _single, "vector_env": _vector}
CLASSES = {"env": BallBeamEnv, "vector_env": lambda **kwargs: BallBeamVectorEnv(3, **kwargs)}


def _actions(env, value):
    """One action per row of the env, each ``value`` (any dtype)."""
    if isinstance(env.unwrapped, BallBeamVectorEnv):
        return np.array([value] * env.num_envs).reshape(env.num_envs, -1)
    return value


# --- non-finite states (item 7) ----------------------------------------------------------------
@pytest.mark.parametrize("kind", ENVS)
def test_a_nan_from_the_uncertainty_terminates_with_code_2_and_finite_outputs(kind):
    env = ENVS[kind](uncertainty=_nan_uncertainty, x0=[0.2, 0.0, 0.01, 0.0])
    obs0, _ = env.reset(seed=0)
    state0 = env.unwrapped.state
    obs, reward, terminated, truncated, info = env.step(_actions(env, [2.0]))
    assert np.all(terminated) and not np.any(truncated)
    assert np.all(info["termination"] == 2)
    assert np.isfinite(obs).all() and np.isfinite(reward).all()
    assert_array_equal(env.unwrapped.state, state0)  # kept at the last finite state
    assert_array_equal(obs, obs0)


def test_a_nan_in_one_row_of_the_vector_env_ends_only_that_row():
    def uncertainty(t, x, u):  # NaN for the balls beyond 0.3 m only
        return 0.0, np.where(x[0] > 0.3, NAN, 0.0), 0.0, 0.0

    x0 = np.array([[0.2, 0, 0, 0], [0.35, 0, 0, 0], [0.1, 0, 0, 0]])
    env = BallBeamVectorEnv(3, uncertainty=uncertainty, x0=x0)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.full((3, 1), 2.0))
    assert_array_equal(terminated, [False, True, False])
    assert_array_equal(info["termination"], [0, 2, 0])
    assert np.isfinite(obs).all() and np.isfinite(reward).all()
    assert_array_equal(env.state[1], x0[1])


@pytest.mark.parametrize("kind", ENVS)
@pytest.mark.parametrize("r_a", [1e-300, 0.5])
def test_a_plant_rk4_cannot_integrate_is_refused(kind, r_a):
    # R_a = 0.5 ohm makes the back-EMF mode 4400 1/s: h lambda = 4.4 > 2.785 at 1 ms.
    with pytest.raises(ValueError, match=r"RK4 at 1 ms diverges.*Check R_a"):
        ENVS[kind](params=BallBeamParams(R_a=r_a))


@pytest.mark.parametrize("kind", ENVS)
def test_a_reset_option_with_such_a_plant_raises_and_leaves_the_env_usable(kind):
    env = ENVS[kind]()
    env.reset(seed=0)
    env.step(_actions(env, [2.0]))
    before = env.unwrapped.state
    with pytest.raises(ValueError, match=r"h lambda = 4\.4.*cannot be simulated"):
        env.reset(options={"params": {"R_a": 0.5}})
    assert_array_equal(env.unwrapped.state, before)
    env.step(_actions(env, [2.0]))
    env.reset(options={"params": {"R_a": 20.0}})


# --- a failed reset changes nothing (item 10) ---------------------------------------------------
def test_a_failed_reset_leaves_the_generator_and_the_next_episode_unchanged():
    env, twin = _single(), _single()
    env.reset(seed=0)
    twin.reset(seed=0)
    generator = env.unwrapped.np_random.bit_generator.state
    with pytest.raises(ValueError, match=r"target must be a number in \(0, 0\.4\) m"):
        env.reset(seed=99, options={"target": 0.9})
    assert env.unwrapped.np_random.bit_generator.state == generator
    obs, info = env.reset()
    obs_twin, info_twin = twin.reset()
    assert_array_equal(obs, obs_twin) and info == info_twin


def test_a_failed_vector_reset_advances_no_row_generator():
    env, twin = _vector(), _vector()
    env.reset(seed=0)
    twin.reset(seed=0)
    generators = [rng.bit_generator.state for rng in env.unwrapped._rngs]
    with pytest.raises(ValueError, match="target must be a number"):  # row 2 is bad
        env.reset(seed=99, options={"target": [0.2, 0.25, 0.9, 0.2]})
    assert [rng.bit_generator.state for rng in env.unwrapped._rngs] == generators
    obs, _ = env.reset()
    obs_twin, _ = twin.reset()
    assert_array_equal(obs, obs_twin)


# --- types (item 11) ---------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ENVS)
@pytest.mark.parametrize(
    "action", [[1 + 1j], np.array([1 + 0j]), True, np.array([True]), ["1"]], ids=repr
)
def test_non_real_actions_are_refused_and_change_nothing(kind, action):
    env = ENVS[kind](x0=[0.2, 0, 0, 0])
    env.reset(seed=0)
    before = env.unwrapped.state
    with pytest.raises(ValueError, match=r"real voltage"):
        env.step(_actions(env, action))
    assert_array_equal(env.unwrapped.state, before)
    env.step(_actions(env, [2.0]))


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"randomize_ball": "no"}, r"randomize_ball must be True or False, got 'no'"),
        ({"randomize_ball": 1}, r"randomize_ball must be True or False"),
        ({"frame_skip": 2.0}, r"frame_skip must be an integer in \[1, 1000\], got 2\.0"),
        ({"frame_skip": True}, r"frame_skip must be an integer in \[1, 1000\], got True"),
        (
            {"episode_seconds": "20"},
            r"episode_seconds must be a finite real number in \[0\.001, 3600\] s, got '20'",
        ),
        ({"omega": 1j}, r"omega must be a finite real number > 0 rad/s, got 1j"),
    ],
)
def test_constructor_arguments_of_the_wrong_type_are_refused_by_name(kind, kwargs, message):
    with pytest.raises(ValueError, match=message):
        CLASSES[kind](**kwargs)


def test_the_feature_wrapper_refuses_non_real_actions():
    env = FeatureWrapper(_single(frame_skip=20))
    env.reset(seed=0)
    for action in ([0.5 + 0.5j], np.array([True]), "0.5"):
        with pytest.raises(ValueError, match=r"action must be a real number in \[-1, 1\]"):
            env.step(action)


POLICIES = {
    "dsc": DSC,
    "tsfadsc": TSFADSC,
    "smc": SMC,
    "lqr": LQR,
    "sac": lambda: ballbeam_gym.agents.load("sac@0"),
}


@pytest.fixture(scope="module", params=sorted(POLICIES))
def policy(request):
    return POLICIES[request.param]()


@pytest.mark.parametrize("batch", [False, True], ids=["one", "batch"])
@pytest.mark.parametrize("start", ["no", "False", ["yes"], 0.5, 2, 1j], ids=repr)
def test_episode_start_must_be_booleans_or_0_1(policy, batch, start):
    obs = OBS[None] if batch else OBS
    with pytest.raises(
        ValueError, match=r"episode_start must be booleans \(or the numbers 0 and 1\)"
    ):
        policy.predict(obs, episode_start=[start] if batch else start)


def test_episode_start_accepts_booleans_and_0_1(policy):
    _, state = policy.predict(OBS)
    fresh = policy.predict(OBS)
    for start in (True, 1, 1.0, np.array([True]), [1], np.True_):
        assert_array_equal(policy.predict(OBS, state, start)[0], fresh[0])
    for start in (False, 0, np.array([False]), [0]):
        policy.predict(OBS, state, start)
    batch = np.stack([OBS, OBS])
    u, _ = policy.predict(batch, episode_start=np.array([1, 0]))
    assert u.shape == (2, 1)


def test_observations_must_be_real_numbers(policy):
    for obs in (["0.3", "0", "0", "0", "0.2"], np.array([True] * 5), OBS + 0j):
        with pytest.raises(ValueError, match="observation must hold real numbers"):
            policy.predict(obs)


# --- messages that name the real fault (item 12) -----------------------------------------------
LIMITS = observation_limits(P)


COMPONENTS = [
    (0, "x1", "m"),
    (1, "x2", "m/s"),
    (2, "x3", "rad"),
    (3, "x4", "rad/s"),
    (4, "y_d", "m"),
]


@pytest.mark.parametrize("batch", [False, True], ids=["one", "batch"])
@pytest.mark.parametrize("component,name,unit", COMPONENTS, ids=[c[1] for c in COMPONENTS])
def test_absurd_observations_are_refused_naming_the_component(policy, batch, component, name, unit):
    limit = LIMITS[component]
    for value, what in (
        (1e200, "is out of range"),
        (-11 * limit, "is out of range"),
        (NAN, "is not finite"),
    ):
        obs = OBS.astype(np.float64)
        obs[component] = value
        where = " (row 1)" if batch else ""
        message = f"observation{where} {name} = {value!r} {unit} {what}; it must be finite and within [-{limit:g}, {limit:g}] {unit}"
        with pytest.raises(ValueError, match=re.escape(message)):
            policy.predict(np.stack([OBS, obs]) if batch else obs)
    obs = OBS.astype(np.float64)
    obs[component] = 0.99 * limit  # far outside the space, still accepted
    u, _ = policy.predict(obs)
    assert np.isfinite(u).all()


def test_the_issue_example_names_x4():
    with pytest.raises(
        ValueError,
        match=r"x4 = 1e\+200 rad/s is out of range; it must be finite and within \[-200, 200\] rad/s",
    ):
        DSC().predict([0.2, 0, 0, 1e200, 0.2])


@pytest.mark.parametrize("batch", [False, True], ids=["one", "batch"])
def test_a_non_finite_state_is_refused_naming_the_column(policy, batch):
    _, state = policy.predict(np.stack([OBS, OBS]) if batch else OBS)
    column = len(policy.state_fields) - 1
    state[-1, column] = NAN
    name = policy.state_fields[column]
    where = r" \(row 1\)" if batch else ""
    with pytest.raises(
        ValueError, match=rf"state{where} column {name!r} is nan; a state must be finite"
    ):
        policy.predict(np.stack([OBS, OBS]) if batch else OBS, state)


def test_a_non_finite_output_of_valid_input_is_a_bug_report():
    class Broken(Policy):
        u_max = 12.0

        def _act(self, obs, rows):
            return np.full(len(obs), NAN), rows

    for obs in (OBS, OBS[None]):
        with pytest.raises(FloatingPointError, match="this is a bug, please report it"):
            Broken().predict(obs)


@pytest.mark.parametrize("dt", [0.003, 0.007])
def test_a_period_the_agent_cannot_hold_blames_dt_not_the_files(dt):
    with pytest.raises(
        ValueError, match=rf"dt = {dt} s .* must divide the agent's control period 0\.02 s"
    ) as err:
        ballbeam_gym.agents.load("sac@0", dt=dt)
    assert not isinstance(err.value, PolicyFileError)
    assert "0.001, 0.002, 0.004, 0.005, 0.01, 0.02" in str(err.value)


@pytest.mark.parametrize("dt", ["0.02", -0.001, NAN, True, None])
def test_a_dt_that_is_no_period_is_refused_by_name(dt):
    with pytest.raises(
        ValueError, match=r"^dt must be a finite control period in \(0, 1\] s"
    ) as err:
        ballbeam_gym.agents.load("sac@0", dt=dt)
    assert not isinstance(err.value, PolicyFileError)


def test_non_finite_weights_are_a_file_error_at_load(tmp_path):
    stem = tmp_path / "sac"
    for suffix in (".npz", ".json"):
        shutil.copyfile(
            (ballbeam_gym.agents.SHIPPED_DIR / "sac" / "0").with_suffix(suffix),
            stem.with_suffix(suffix),
        )
    with np.load(stem.with_suffix(".npz")) as data:
        arrays = {k: np.array(v) for k, v in data.items()}
    arrays["W1"][3, 7] = NAN
    np.savez(stem.with_suffix(".npz"), **arrays)
    with pytest.raises(
        PolicyFileError, match=r"sac\.npz .* corrupt \(ValueError: layer 1 has non-finite weights\)"
    ):
        ballbeam_gym.agents.load(path=stem)
    assert json.loads(stem.with_suffix(".json").read_text())["layers"] == 3


def test_the_constructor_refuses_non_finite_weights_and_names_agent_dt():
    spec = AgentSpec(observation="last", previous_output=False)
    layer = (np.zeros((1, 5)), np.array([NAN]))
    with pytest.raises(ValueError, match="layer 0 has non-finite weights"):
        AgentPolicy([layer], "relu", spec)
    with pytest.raises(ValueError, match=r"^agent_dt must be"):
        AgentSpec(agent_dt="0.02")


# --- training configs: only the trainer's keys (item 1) -----------------------------------------
def _config(tmp_path, **extra):
    data = {**yaml.safe_load((CONFIG_DIR / "sac.yml").read_text()), **extra}
    path = tmp_path / "sac.yml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "extra,message",
    [
        ({"normalize": True}, r"unknown keys \['normalize'\]"),
        (
            {"algo": "a2c"},
            r"algo must be one of \['ppo', 'sac', 'td3', 'tqc', 'dagger'\], got 'a2c'",
        ),
        ({"quality": "great"}, r"quality must be one of \['plain', 'rig'\]"),
        ({"n_envs": True}, r"n_envs must be an integer >= 1, got True"),
        ({"env_kwargs": {"frame_skip": 20}}, "frame_skip is not a setting"),
        ({"agent": {"history": 10**8}}, r"agent: history must be an integer in \[0, 100\]"),
    ],
    ids=["unknown-key", "algo", "bar", "n_envs", "frame_skip", "history"],
)
def test_the_trainer_refuses_what_it_cannot_honour(tmp_path, extra, message):
    with pytest.raises(ValueError, match=message):
        load_config(_config(tmp_path, **extra))


# --- observation bounds (item 13) ---------------------------------------------------------------
MODELS = ["nominal", "simplified", "fuzzy", "consistent"]


@pytest.fixture(scope="module")
def extreme_runs():
    """Every corner of x0's valid box, +-u_max held or switched every 50 ms, in every model.

    Returns, per model, the largest |state| seen with the ball on the beam, whether an observation
    differed from its state there (clipped), and whether the clipping flag was raised there.
    """
    corners = itertools.product(
        (0.0, P.l), (-X2_MAX, X2_MAX), (-P.x3_stop, P.x3_stop), (-X4_MAX, X4_MAX)
    )
    rows = list(itertools.product(corners, MODELS, (1.0, -1.0), (False, True)))
    n = len(rows)
    env = BallBeamVectorEnv(
        n, model=[r[1] for r in rows], x0=np.array([r[0] for r in rows]), episode_seconds=3.0,
        backend="python",
    )  # fmt: skip
    obs, info = env.reset(seed=0)
    clipped = (obs[:, :4] != env.state.astype(np.float32)).any(axis=1)
    sign = np.array([r[2] for r in rows])
    switching = np.array([r[3] for r in rows])
    model = np.array([r[1] for r in rows])
    on_beam = np.ones(n, dtype=bool)
    largest = np.zeros((n, 4))
    flagged = info["observation_clipped"].copy()
    step = 0
    while on_beam.any():
        flip = np.where(switching & ((step // 50) % 2 == 1), -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step((sign * flip * P.u_max)[:, None])
        step += 1
        on_beam &= ~terminated
        state = env.state
        largest[on_beam] = np.maximum(largest[on_beam], np.abs(state[on_beam]))
        clipped |= on_beam & (obs[:, :4] != state.astype(np.float32)).any(axis=1)
        flagged |= on_beam & info["observation_clipped"]
        on_beam &= ~truncated
    return {
        m: (largest[model == m].max(axis=0), clipped[model == m].any(), flagged[model == m].any())
        for m in MODELS
    }


@pytest.mark.parametrize("model", MODELS)
def test_no_observation_is_clipped_while_the_ball_is_on_the_beam(extreme_runs, model):
    largest, clipped, _ = extreme_runs[model]
    assert not clipped, f"largest |x1|, |x2|, |x3|, |x4| on the beam: {largest}"


def test_the_clipping_flag_is_never_raised_while_the_ball_is_on_the_beam(extreme_runs):
    assert not any(extreme_runs[m][2] for m in MODELS if not extreme_runs[m][1])
