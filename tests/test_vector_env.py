import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from numpy.testing import assert_allclose, assert_array_equal

import ballbeam_gym  # noqa: F401
from ballbeam_gym import BallBeamEnv, Pulse, RandomPulse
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


def _single_envs(n, **kwargs):
    return SyncVectorEnv(
        [lambda: BallBeamEnv(backend="python", **kwargs) for _ in range(n)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )


def _compare(vec, sync, steps, seed, options=None, action_scale=12.0):
    obs_v, info_v = vec.reset(seed=seed, options=options)
    obs_s, _ = sync.reset(seed=seed, options=options)
    assert_array_equal(obs_v, obs_s)
    rng = np.random.default_rng(seed)
    n_done = 0
    for _ in range(steps):
        actions = rng.uniform(-action_scale, action_scale, size=(vec.num_envs, 1)).astype(
            np.float32
        )
        ov, rv, tv, cv, iv = vec.step(actions)
        os_, rs, ts, cs, is_ = sync.step(actions)
        assert_array_equal(ov, os_)
        for key in INFO_KEYS:
            assert_allclose(iv[key], is_[key], rtol=0, atol=1e-12, err_msg=key)
            assert iv[key].dtype.kind == is_[key].dtype.kind, key
        assert_allclose(rv, rs, rtol=1e-12, atol=1e-12)
        assert_array_equal(tv, ts)
        assert_array_equal(cv, cs)
        states = np.array([e.unwrapped.state for e in sync.envs])
        assert_allclose(vec.state, states, rtol=0, atol=1e-12)
        n_done += int(tv.sum() + cv.sum())
    return n_done


@pytest.mark.parametrize("backend", BACKENDS)
def test_rows_equal_single_envs_across_terminations_and_autoresets(backend):
    kwargs = dict(
        randomize_ball=True,
        x0_low=(0.05, -0.2, -0.08, -0.5),
        x0_high=(0.35, 0.2, 0.08, 0.5),
        disturbance=RandomPulse(start_range=(0.0, 0.2), probability=1.0),
        episode_seconds=0.15,
    )
    vec = BallBeamVectorEnv(6, backend=backend, **kwargs)
    sync = _single_envs(6, **kwargs)
    n_done = _compare(vec, sync, steps=400, seed=11)
    assert n_done > 10  # terminations (ball off) and truncations (0.15 s) both happened


@pytest.mark.parametrize("backend", BACKENDS)
def test_rows_equal_single_envs_in_every_model_and_frame_skip(backend):
    kwargs = dict(frame_skip=7, ball="small", disturbance=Pulse(0.1, 0.1, 0.03))
    for model in ("nominal", "simplified", "fuzzy"):
        vec = BallBeamVectorEnv(3, backend=backend, model=model, **kwargs)
        sync = _single_envs(3, model=model, **kwargs)
        _compare(vec, sync, steps=60, seed=3, action_scale=3.0)  # 0.42 s, through the pulse


@pytest.mark.parametrize("backend", BACKENDS)
def test_per_env_options_evolve_as_the_single_env_in_that_case(backend):
    vec = BallBeamVectorEnv(4, backend=backend)
    obs, infos = vec.reset(seed=0, options={"case": [1, 2, 3, 4]})
    assert_array_equal(infos["case"], [1, 2, 3, 4])
    assert_array_equal(infos["ball_mass"], [0.0282, 0.0282, 0.0217, 0.0217])
    singles = [BallBeamEnv(case=c, backend="python") for c in (1, 2, 3, 4)]
    for e in singles:
        e.reset(seed=0)
    u = np.array([[2.2], [4.0], [1.9], [1.9]], dtype=np.float32)
    for _ in range(200):
        ov, *_ = vec.step(u)
        os_ = np.array([e.step(u[i])[0] for i, e in enumerate(singles)])
        assert_array_equal(ov, os_)
    # Per-env constructor arguments, x0 per row, and the episode carried into autoresets.
    vec = BallBeamVectorEnv(
        2,
        backend=backend,
        ball=["nominal", "small"],
        x0=[[0.1, 0, 0, 0], [0.3, 0, 0, 0]],
        target=[0.15, 0.25],
    )
    obs, infos = vec.reset(seed=0)
    assert_array_equal(obs[:, 0], np.float32([0.1, 0.3]))
    assert_array_equal(obs[:, 4], np.float32([0.15, 0.25]))
    assert_array_equal(infos["ball_mass"], [0.0282, 0.0217])


@pytest.mark.parametrize("backend", BACKENDS)
def test_make_vec_and_spaces(backend):
    envs = gym.make_vec(
        "BallBeam-v0",
        num_envs=8,
        vectorization_mode="vector_entry_point",
        frame_skip=1,
        backend=backend,
    )
    assert isinstance(envs.unwrapped, BallBeamVectorEnv)
    single = BallBeamEnv()
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space.shape == (8, 5) and envs.action_space.shape == (8, 1)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, infos = envs.reset(seed=0, options={"case": 3})
    assert envs.observation_space.contains(obs) and obs.dtype == np.float32
    envs.action_space.seed(0)
    for _ in range(50):
        obs, rewards, term, trunc, infos = envs.step(envs.action_space.sample())
        assert envs.observation_space.contains(obs)
        assert rewards.shape == (8,) and rewards.dtype == np.float64
        assert term.dtype == np.bool_ and trunc.dtype == np.bool_
        assert infos["voltage"].shape == (8,) and infos["_voltage"].all()
    envs.close()


def test_seeding_is_reproducible_and_distinct_per_row():
    a = BallBeamVectorEnv(5)
    b = BallBeamVectorEnv(5)
    oa, _ = a.reset(seed=42)
    ob, _ = b.reset(seed=42)
    assert data_equivalence(oa, ob)
    assert len({tuple(row) for row in oa[:, [0, 2]]}) == 5
    # Row i is the single env reset with seed + i.
    for i in range(5):
        assert_array_equal(oa[i], BallBeamEnv().reset(seed=42 + i)[0])
    oc, _ = a.reset(seed=[1, 2, 3, 4, 5])
    assert_array_equal(oc[0], BallBeamEnv().reset(seed=1)[0])


def test_next_step_autoreset_semantics():
    vec = BallBeamVectorEnv(2, x0=[0.39, 0, 0, 0])
    vec.reset(seed=0)
    down = np.array([[-12.0], [0.0]])
    for _ in range(1000):
        obs, rewards, term, trunc, infos = vec.step(down)
        if term[0]:
            break
    assert term[0] and rewards[0] == -100.0
    obs, rewards, term, trunc, infos = vec.step(down)
    assert_array_equal(obs[0, :4], np.float32([0.39, 0, 0, 0]))  # reset, action ignored
    assert rewards[0] == 0.0 and not term[0] and infos["t"][0] == 0.0 and infos["voltage"][0] == 0.0
    assert infos["t"][1] > 0.0 and infos["termination"][0] == 0


def test_same_step_and_disabled_autoreset():
    vec = BallBeamVectorEnv(2, x0=[0.39, 0, 0, 0], autoreset_mode="SameStep")
    vec.reset(seed=0)
    for _ in range(1000):
        obs, rewards, term, trunc, infos = vec.step(np.array([[-12.0], [0.0]]))
        if term[0]:
            break
    assert infos["_final_obs"][0] and infos["final_obs"][0, 0] > 0.4
    assert_array_equal(obs[0, :4], np.float32([0.39, 0, 0, 0]))
    # As SyncVectorEnv: the finished row's last info in final_info, its new episode at the top.
    assert infos["_final_info"][0] and not infos["_final_info"][1]
    assert infos["final_info"]["termination"][0] == 1 and infos["final_info"]["t"][0] > 0.0
    assert infos["termination"][0] == 0 and infos["t"][0] == 0.0 and infos["voltage"][0] == 0.0
    vec = BallBeamVectorEnv(2, x0=[0.39, 0, 0, 0], autoreset_mode=AutoresetMode.DISABLED)
    vec.reset(seed=0)
    for _ in range(1000):
        _, _, term, _, _ = vec.step(np.array([[-12.0], [0.0]]))
        if term[0]:
            break
    with pytest.raises(RuntimeError, match="reset_mask"):
        vec.step(np.zeros((2, 1)))
    obs, _ = vec.reset(options={"reset_mask": np.array([True, False])})
    assert obs[0, 0] == np.float32(0.39)
    vec.step(np.zeros((2, 1)))


@pytest.mark.parametrize(
    "actions,message",
    [
        (np.zeros((3, 1)), r"shape \(4, 1\)"),
        (np.zeros((4, 2)), r"shape \(4, 1\)"),
        (np.array([[0.0], [np.nan], [0.0], [np.inf]]), r"rows \[1, 3\] are not"),
    ],
)
def test_bad_actions_raise_and_leave_the_env_usable(actions, message):
    vec = BallBeamVectorEnv(4, case=1)
    vec.reset(seed=0)
    vec.step(np.full((4, 1), 2.0))
    before = vec.state
    with pytest.raises(ValueError, match=message):
        vec.step(actions)
    assert_array_equal(vec.state, before)
    vec.step(np.full((4, 1), 2.0))


def test_bad_options_and_arguments():
    vec = BallBeamVectorEnv(3)
    with pytest.raises(ValueError, match="valid options are"):
        vec.reset(options={"speed": 1})
    with pytest.raises(ValueError, match=r"one entry per env \(3\)"):
        vec.reset(options={"case": [1, 2]})
    with pytest.raises(ValueError, match="valid cases are"):
        vec.reset(options={"case": [1, 2, 7]})
    with pytest.raises(ValueError, match=r"num_envs must be an integer in \[1, 262144\]"):
        BallBeamVectorEnv(0)
    with pytest.raises(ValueError, match="valid modes are"):
        BallBeamVectorEnv(2, autoreset_mode="sometimes")
    vec.reset(seed=0)


def test_disturbance_per_env():
    vec = BallBeamVectorEnv(2, x0=[0.2, 0, 0, 0], disturbance=[Pulse(0.0, 0.05, 0.02), None])
    vec.reset(seed=0)
    for _ in range(50):
        vec.step(np.full((2, 1), 2.1437))
    x2 = vec.state[:, 1]
    assert x2[0] > 0.02 and abs(x2[1]) < 1e-3


def test_vector_wrappers_compose():
    envs = gym.make_vec(
        "BallBeam-v0",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        episode_seconds=0.05,
        x0=[0.2, 0, 0, 0],
    )
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    envs.reset(seed=0)
    for _ in range(51):
        _, _, _, trunc, infos = envs.step(np.full((3, 1), 2.1437))
        if trunc.any():
            break
    assert trunc.all() and infos["episode"]["l"].tolist() == [50, 50, 50]
