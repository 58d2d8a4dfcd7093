"""The shipped agents: one format, one layout, the same actions as before they were converted."""

import json
from pathlib import Path

import numpy as np
import pytest
from ballbeam_gym.agents.policy import FORMAT_VERSION
from numpy.testing import assert_array_equal

from ballbeam_gym import agents
from ballbeam_gym.lab import registry

DATA = Path(__file__).parent / "data"
#: Recorded with the code of formats 1 and 2, before the conversion (commit "Test fixture: ...").
RECORDED = np.load(DATA / "shipped_agents_actions.npz")
BEFORE = sorted({key.split("/")[0] for key in RECORDED.files})


def test_every_shipped_family_is_in_the_layout_and_the_registry():
    assert set(BEFORE) <= set(agents.available())  # nothing was lost in the move
    for family in agents.available():
        assert registry.family_seeds(family) == agents.seeds(family)
        for seed in agents.seeds(family):
            info = agents.info(f"{family}@{seed}")
            assert info["format"] == FORMAT_VERSION and info["command"]
    assert set(agents.available()) <= set(registry.names())


@pytest.mark.parametrize("name", BEFORE)
def test_converted_agents_give_the_recorded_actions_bit_for_bit(name):
    policy = agents.load(f"{name}@0")
    for k in range(3):
        obs = RECORDED[f"{name}/{k}/obs"]
        state, start, single = None, np.array([True]), []
        for o in obs:
            a, state = policy.predict(o, state=state, episode_start=start, deterministic=True)
            single.append(a.reshape(1))
            start = np.array([False])
        assert_array_equal(np.array(single), RECORDED[f"{name}/{k}/single"])
        batch = np.stack([obs, np.roll(obs, 7, axis=0), np.roll(obs, 13, axis=0)], axis=1)
        state, start, rows = None, np.ones(3, bool), []
        for o in batch:
            a, state = policy.predict(o, state=state, episode_start=start, deterministic=True)
            rows.append(a.reshape(3))
            start = np.zeros(3, bool)
        assert_array_equal(np.array(rows), RECORDED[f"{name}/{k}/batch"])


def test_files_of_an_earlier_format_are_refused_with_the_conversion_command(tmp_path):
    stem = tmp_path / "old"
    for suffix in (".npz", ".json"):
        (stem.with_suffix(suffix)).write_bytes(
            (agents.SHIPPED_DIR / "sac" / f"0{suffix}").read_bytes()
        )
    data = json.loads(stem.with_suffix(".json").read_text())
    stem.with_suffix(".json").write_text(json.dumps({**data, "format": 1}))
    with pytest.raises(agents.PolicyFileError, match=r"earlier format 1.*agents\.convert"):
        agents.load(path=stem)
