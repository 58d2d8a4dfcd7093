import copy
import math

import numpy as np
import pytest
from ballbeam_gym.controllers import LQR

from ballbeam_gym.lab.cost import (
    EPS,
    FAIL,
    W_STOP,
    W_TV,
    episode_cost,
    normalised_scores,
)
from ballbeam_gym.lab.metrics import metrics
from ballbeam_gym.lab.rollout import rollout
from ballbeam_gym.params import BallBeamParams


def _metrics(**kw):
    m = {"iae": 2.0, "voltage_tv_per_s": 100.0, "time_on_stop_s": 1.0, "terminated": False,
         "duration_s": 20.0, "success": True}  # fmt: skip
    m.update(kw)
    return m


def test_the_weights_mean_what_the_docs_say():
    assert W_TV * 100.0 == pytest.approx(1e-3)  # 100 V/s of chatter = 1 mm of mean error
    assert W_STOP == 0.05  # a whole episode on a stop = 5 cm
    assert FAIL == 1.0 and EPS == 1e-4
    assert BallBeamParams().l == 0.4  # the default beam length the lost ball is charged


def test_cost_of_an_episode_on_the_beam_by_hand():
    # 2 m s of IAE over 20 s, 100 V/s, 1 s on a stop: 0.1 + 0.001 + 0.05 * 1 / 20
    assert episode_cost(_metrics(), 20.0) == pytest.approx(0.1 + 0.001 + 0.0025, rel=1e-15)
    assert episode_cost(_metrics(iae=0.0, voltage_tv_per_s=0.0, time_on_stop_s=0.0), 20.0) == 0.0
    # a run that ends a rounding error after T, or a step later, is not terminated early
    late = _metrics(duration_s=20.0 + 1e-3)
    assert episode_cost(late, 20.0) == episode_cost(_metrics(), 20.0)


def test_a_lost_ball_is_charged_the_beam_length_for_the_rest_of_the_episode():
    lost = _metrics(terminated=True, success=False, duration_s=5.0)
    expected = 2.0 / 20 + 0.001 + 0.05 / 20 + FAIL * 15.0 / 20.0 * 0.4
    assert episode_cost(lost, 20.0) == pytest.approx(expected, rel=1e-15)
    assert episode_cost(lost, 20.0, beam_length=0.8) == pytest.approx(expected + 0.3, rel=1e-14)
    # Earlier is worse; at t = 0 the whole beam length; never cheaper than staying on the beam
    # with the worst tracking error there is (the ball at the far end, IAE = l T).
    costs = [episode_cost(_metrics(terminated=True, duration_s=t, iae=0.0), 20.0)
             for t in (0.0, 1.0, 10.0, 19.0)]  # fmt: skip
    assert costs == sorted(costs, reverse=True)
    assert costs[0] == pytest.approx(0.4 + 0.001 + 0.0025)
    worst_on_beam = episode_cost(_metrics(iae=0.4 * 20.0), 20.0)
    assert costs[0] == pytest.approx(worst_on_beam)


def test_cost_of_real_trajectories():
    """The metrics of rollouts as users get them: a balanced ball and a lost one."""

    class FullVoltage:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.array([12.0], dtype=np.float32), state

    balanced = rollout(LQR(), case=1, episode_seconds=3.0)
    lost = rollout(FullVoltage(), case=1, episode_seconds=3.0)
    mb, ml = metrics(balanced), metrics(lost)
    assert mb["duration_s"] == balanced.time[-1] == pytest.approx(3.0)
    assert ml["terminated"] and ml["duration_s"] == lost.time[-1] < 3.0
    jb, jl = episode_cost(mb, 3.0), episode_cost(ml, 3.0)
    assert math.isfinite(jb) and 0.0 < jb < jl
    charge = FAIL * (3.0 - ml["duration_s"]) / 3.0 * 0.4
    tv = W_TV * ml["voltage_tv_per_s"]
    expected = ml["iae"] / 3.0 + tv + W_STOP * ml["time_on_stop_s"] / 3.0 + charge
    assert jl == pytest.approx(expected, rel=1e-12)
    # subsampled trajectories have no voltage TV: J refuses them rather than guess
    with pytest.raises(ValueError, match="record_every=1"):
        episode_cost(dict(mb, voltage_tv_per_s=None), 3.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"duration_s": None}, r"lack \['duration_s'\]"),
        ({"iae": -1.0}, r"metrics\['iae'\] must be a finite real number >= 0"),
        ({"iae": math.nan}, r"metrics\['iae'\]"),
        ({"voltage_tv_per_s": math.inf}, r"metrics\['voltage_tv_per_s'\]"),
        ({"time_on_stop_s": "1"}, r"metrics\['time_on_stop_s'\]"),
        ({"terminated": 0}, r"metrics\['terminated'\] must be True or False"),
        ({"duration_s": 20.3}, r"metrics\['duration_s'\] must be a finite real number in \[0, 20.2\]"),
        ({"duration_s": 10.0}, "shorter than episode_seconds = 20 s, but the episode was not"),
    ],
)  # fmt: skip
def test_cost_refuses_bad_metrics_and_leaves_them_unchanged(change, message):
    m = _metrics(**change)
    if change == {"duration_s": None}:
        del m["duration_s"]
    before = copy.deepcopy(m)
    with pytest.raises(ValueError, match=message):
        episode_cost(m, 20.0)
    assert m.keys() == before.keys()
    assert all(m[k] == before[k] or (m[k] != m[k] and before[k] != before[k]) for k in m)


@pytest.mark.parametrize(
    ("seconds", "length", "message"),
    [(0.0, 0.4, "episode_seconds must be"), (math.nan, 0.4, "episode_seconds"),
     (20.0, 0.0, "beam_length must be"), (20.0, True, "beam_length")],
)  # fmt: skip
def test_cost_refuses_bad_lengths(seconds, length, message):
    with pytest.raises(ValueError, match=message):
        episode_cost(_metrics(), seconds, beam_length=length)


def test_normalised_scores_between_floor_and_oracle():
    floor = np.array([0.010, 0.020, 0.004, 0.300])
    oracle = np.array([0.002, 0.010, 0.00395, 0.001])
    assert normalised_scores(floor, floor, oracle).tolist() == [0.0] * 4
    # the oracle scores exactly 1 where it beats the floor by EPS or more
    np.testing.assert_array_equal(normalised_scores(oracle, floor, oracle)[[0, 1, 3]], 1.0)
    # where floor and oracle are within EPS, the scale is EPS (0.1 mm): no blow-up
    assert normalised_scores(oracle, floor, oracle)[2] == pytest.approx(0.5)
    halfway = (floor + oracle) / 2
    assert normalised_scores(halfway, floor, oracle)[[0, 1, 3]] == pytest.approx([0.5] * 3)
    worse = normalised_scores(floor + 0.008, floor, oracle)
    assert worse[0] == pytest.approx(-1.0) and (worse < 0).all()  # nothing clipped
    # episode 3: the floor lost the ball; a competent policy scores near 1 there
    assert normalised_scores(np.array([0.01, 0.02, 0.004, 0.005]), floor, oracle)[3] > 0.98
    # seeds x episodes against one floor and oracle per episode
    runs = np.stack([floor, oracle, halfway])
    np.testing.assert_array_equal(
        normalised_scores(runs, floor, oracle),
        np.stack([normalised_scores(r, floor, oracle) for r in runs]),
    )


@pytest.mark.parametrize(
    ("J", "floor", "oracle", "message"),
    [
        ([0.1, 0.2], [0.1, 0.2, 0.3], [0.1, 0.2, 0.3], "same episodes"),
        ([0.1, 0.2], [0.1, 0.2], [0.1], "same episodes"),
        ([0.1, math.nan], [0.1, 0.2], [0.1, 0.2], r"J must be finite costs J >= 0 \(m\), got nan"),
        ([0.1, 0.2], [0.1, -0.2], [0.1, 0.2], "J_floor must be finite costs"),
        ([0.1, 0.2], [[0.1, 0.2]], [[0.1, 0.2]], "one cost per episode"),
        ("ab", [0.1], [0.1], "J must be a non-empty array"),
        ([], [0.1], [0.1], "J must be a non-empty array"),
    ],
)  # fmt: skip
def test_normalised_scores_refuse_bad_costs(J, floor, oracle, message):
    with pytest.raises(ValueError, match=message):
        normalised_scores(J, floor, oracle)
