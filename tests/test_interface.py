"""One interface (protocol v2): every policy sees the same observation, and what it holds is exact.

The v1 observation appends the reference's exact derivatives ẏ_d, ÿ_d (from the profile, not
from differences) and, on the ``preview`` track, the next values of y_d; the lab gives every
policy the same env on the same episode, whatever its kind.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from numpy.testing import assert_array_equal

import ballbeam_gym  # noqa: F401  (registers the envs)
from ballbeam_gym.env import DT_INTERNAL
from ballbeam_gym.lab.resolve import builtin_names, resolve_policy
from ballbeam_gym.lab.runner import run_episodes
from ballbeam_gym.lab.suites import get_suite
from ballbeam_gym.references import Ramp, Sine, Square
from ballbeam_gym.vector_env import BallBeamVectorEnv

PROFILES = [Sine(0.2, 0.05, 3.0, 0.4), Ramp(0.15, 0.25, 1.0, 3.0), Square(0.15, 0.25, 2.0)]


def _times(env, steps):
    return DT_INTERNAL * env.unwrapped.frame_skip * np.arange(steps + 1)


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: type(p).__name__)
@pytest.mark.parametrize("frame_skip", [1, 20])
def test_the_derivatives_are_the_profiles_analytic_ones_and_the_preview_its_future(
    profile, frame_skip
):
    K, spacing = 8, 0.02
    env = gym.make(
        "BallBeam-v1", target=profile, frame_skip=frame_skip, preview_steps=K, preview_dt=spacing,
        x0=(0.2, 0.0, 0.0, 0.0),
    )  # fmt: skip
    obs, _ = env.reset(seed=0)
    rows = [obs]
    for _ in range(150):
        obs, *_ = env.step(np.array([0.3], dtype=np.float32))
        rows.append(obs)
    rows = np.array(rows)
    t = _times(env, len(rows) - 1)
    f32 = np.float32
    assert_array_equal(rows[:, 4], profile.value(t).astype(f32))
    assert_array_equal(rows[:, 5], profile.rate(t).astype(f32))
    assert_array_equal(rows[:, 6], profile.accel(t).astype(f32))
    future = t[:, None] + spacing * np.arange(1, K + 1)[None, :]
    assert_array_equal(rows[:, 7:], profile.value(future).astype(f32))
    # the vector env's rows observe the same
    venv = BallBeamVectorEnv(
        2, target=profile, frame_skip=frame_skip, observation="v1", preview_steps=K,
        preview_dt=spacing, x0=(0.2, 0.0, 0.0, 0.0),
    )  # fmt: skip
    vobs, _ = venv.reset(seed=0)
    assert_array_equal(vobs[0, 4:], rows[0, 4:])
    for k in range(1, 40):
        vobs, *_ = venv.step(np.full((2, 1), 0.3, dtype=np.float32))
        assert_array_equal(vobs[1, 4:], rows[k, 4:])


def test_a_sine_s_derivatives_are_not_backward_differences():
    profile = Sine(0.2, 0.05, 1.0)
    env = gym.make("BallBeam-v1", target=profile, x0=(0.2, 0.0, 0.0, 0.0))
    obs, _ = env.reset(seed=0)
    # at t = 0 a backward difference has no past: the exact rate is amplitude * w
    assert obs[5] == pytest.approx(0.05 * 2 * np.pi, rel=1e-6)
    assert obs[6] == pytest.approx(0.0, abs=1e-9)


class _Spy:
    """A policy that records every observation it is given, acting as the policy it wraps."""

    def __init__(self, inner):
        self.inner = inner
        self.batched = inner.batched
        self.seen = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.seen.append(np.array(observation, copy=True))
        return self.inner.predict(observation, state, episode_start, deterministic)


@pytest.mark.parametrize("suite_name", ["test", "tracking"])
def test_every_built_in_policy_gets_the_same_observation_on_the_same_episode(suite_name):
    suite = get_suite(suite_name)
    import dataclasses

    episodes = [dataclasses.replace(e, seconds=0.05) for e in suite.episodes[:3]]
    first = {}
    widths = {}
    for name in builtin_names():
        spec = f"{name}@0" if _is_family(name) else name
        try:
            resolved = resolve_policy(spec)
        except Exception as err:  # an optional dependency missing (CasADi): not this test's subject
            pytest.skip(f"{name}: {err}")
        rows, seen_widths = [], set()
        for e in episodes:  # one episode at a time: its first observation is the first call's
            spy = _Spy(resolved)
            run_episodes(spy, [e], env_kwargs=suite.env_kwargs, success_rule=suite.success)
            seen_widths |= {s.shape[-1] for s in spy.seen}
            rows.append(np.atleast_2d(spy.seen[0])[0])
        widths[name], first[name] = seen_widths, np.array(rows)
    assert len(first) >= 10, sorted(first)
    expected_width = 7 + suite.preview_steps
    assert all(w == {expected_width} for w in widths.values()), widths
    reference = next(iter(first.values()))
    for name, obs in first.items():
        assert_array_equal(obs, reference, err_msg=name)


def _is_family(name: str) -> bool:
    from ballbeam_gym.lab import registry

    return registry.family_seeds(name) is not None
