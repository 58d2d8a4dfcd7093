"""The oracle: the stored floor and oracle costs of the ranked suites, and what they promise."""

import dataclasses
import json

import numpy as np
import pytest

from ballbeam_gym.lab import oracle
from ballbeam_gym.lab.cost import EPS, episode_cost, normalised_scores
from ballbeam_gym.lab.suites import Suite, get_suite

pytest.importorskip("casadi")

STORED = oracle.stored_suites()


def test_the_oracle_knows_the_plant_the_reference_and_measures_exactly():
    options = oracle.oracle_options("consistent")
    assert options["plant_parameters"] == oracle.COEFFICIENT_FIELDS
    assert options["reference"] == "preview" and options["measurement"] == "last"
    assert options["horizon"] * options["control_period"] == pytest.approx(0.5)
    nmpc = oracle._controller("nominal")
    suite = get_suite("test")
    e = next(e for e in suite.episodes if e.params)  # a mismatched motor
    env = __import__("gymnasium").make("BallBeam-v1", **oracle._env_kwargs())
    env.reset(seed=e.seed, options=e.reset_options())
    truth = env.unwrapped.scenario
    nmpc.set_plant(truth.params.with_ball(truth.ball))
    for field in ("K_t", "K_b", "R_a", "m_B", "R"):
        assert getattr(nmpc.estimator_model.params, field) == pytest.approx(
            getattr(truth.params.with_ball(truth.ball), field)
        )


@pytest.mark.parametrize("name", STORED)
def test_stored_results_match_the_suite_and_score_the_oracle_1(name):
    suite = get_suite(name)
    floor, J = oracle.stored_costs(suite)
    assert floor.shape == J.shape == (len(suite.episodes),)
    clear = floor - J >= EPS  # elsewhere the oracle scores (J_floor - J) / EPS, below 1
    assert np.all(normalised_scores(J, floor, J)[clear] == 1.0)
    assert clear.mean() > 0.5, "the oracle should beat the floor clearly on most episodes"
    assert np.all(normalised_scores(floor, floor, J) == 0.0)
    stored = oracle.read_oracle(suite)
    again = [
        episode_cost(m, e.seconds) for m, e in zip(stored.metrics, suite.episodes, strict=True)
    ]
    np.testing.assert_allclose(again, J, rtol=0, atol=0)


@pytest.mark.parametrize(
    "name",  # test's in the default run; the other suites' (34 s) with -m slow
    [n if n == "test" else pytest.param(n, marks=pytest.mark.slow) for n in STORED],
)
def test_the_stored_floor_is_the_default_lqr_of_today(name):
    suite = get_suite(name)
    sample = dataclasses.replace(suite, episodes=suite.episodes[:4])
    floor, _ = oracle.stored_costs(suite)
    np.testing.assert_allclose(oracle.run_floor(sample), floor[:4], rtol=1e-9, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", STORED)
def test_the_stored_oracle_is_reproduced(name):
    suite = get_suite(name)
    _, J = oracle.stored_costs(suite)
    for e in suite.episodes[:2]:
        m = oracle.oracle_episode(e, suite.success)
        assert episode_cost(m, e.seconds) == pytest.approx(J[e.index], rel=1e-6)


def test_stale_or_missing_results_are_refused(tmp_path):
    suite = get_suite("test")
    with pytest.raises(ValueError, match=r"no oracle results for suite 'test'"):
        oracle.stored_costs(suite, tmp_path)
    results = oracle.OracleResults(
        "test", suite.version, suite.fingerprint(), ({},) * len(suite.episodes),
        (0.01,) * len(suite.episodes), None,
    )  # fmt: skip
    oracle.write_oracle(results, tmp_path)
    with pytest.raises(ValueError, match="have no floor"):
        oracle.stored_costs(suite, tmp_path)
    other = dataclasses.replace(suite, episodes=suite.episodes[:-1])
    with pytest.raises(ValueError, match="not version"):
        oracle.stored_costs(dataclasses.replace(other, version="9"), tmp_path)
    data = json.loads((tmp_path / "test.json").read_text())
    data["J"][3] = None
    (tmp_path / "test.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="not one finite cost per episode"):
        oracle.stored_costs(suite, tmp_path)


def test_the_shipped_files_are_plain_json():
    for path in oracle.ORACLE_DIR.glob("*.json"):
        data = json.loads(path.read_text())
        assert data["format"] == oracle.FORMAT and data["oracle"]["policy"] == "nmpc"
    assert isinstance(get_suite("test"), Suite)


#: A sample of test episodes: the oracle's closest calls in results of every built-in policy
#: (ballbeam-compare --suite test, this commit's run): 62 (a rolling ball; the NMPC came within
#: 0.11 mm of J below it), 117, 147, 203 (where the tuned TSFADSC, sac-rig and LQR came closest)
#: and 31 (a ball lost by every policy and by the oracle); 110 and 117 are also where the
#: controllers re-tuned under protocol v2 beat the oracle (below).
SAMPLE = (31, 62, 110, 117, 147, 203)
#: Episodes where a built-in policy does beat the oracle, as docs/leaderboard.md reports ("The
#: re-tuned controllers expose the oracle's limits"): (spec, episode) -> J below the oracle's (m).
#: The NMPC re-tuned under protocol v2 beats it on 133 of the 240 (the oracle keeps the default
#: NMPC's weights, which the tuning showed are not the best for J): on this sample 110, 117, 203.
BEATS_THE_ORACLE = {
    ("dsc-tuned", 117): 0.187e-3,
    ("tsfadsc-tuned", 110): 0.158e-3,
    ("nmpc-tuned", 110): 0.291e-3,
    ("nmpc-tuned", 117): 0.230e-3,
    ("nmpc-tuned", 203): 0.132e-3,
}


@pytest.mark.skipif("test" not in STORED, reason="no stored oracle results for the test suite")
@pytest.mark.parametrize(
    "spec", ["tsfadsc-tuned", "dsc-tuned", "smc-tuned", "sac-rig@0", "lqr", "nmpc-tuned"]
)
def test_no_built_in_policy_beats_the_oracle_beyond_noise_on_a_sample(spec):
    from ballbeam_gym.lab.resolve import resolve_policy
    from ballbeam_gym.lab.runner import run_episodes

    suite = get_suite("test")
    stored = oracle.read_oracle(suite)
    episodes = [suite.episodes[i] for i in SAMPLE]
    results = run_episodes(
        resolve_policy(spec), episodes, success_rule=suite.success, env_kwargs=suite.env_kwargs
    )
    for r, e in zip(results, episodes, strict=True):
        J, J_oracle = episode_cost(r.metrics, e.seconds), stored.J[e.index]
        if (spec, e.index) in BEATS_THE_ORACLE:  # the documented exceptions, as documented
            assert r.metrics["success"]
            assert J_oracle - J == pytest.approx(BEATS_THE_ORACLE[spec, e.index], abs=0.005e-3)
        elif r.metrics["success"]:
            # balanced: at least as costly as the oracle, up to 1 % (or 0.1 mm) of noise
            assert J >= J_oracle - max(0.01 * J_oracle, EPS), (spec, e.index, J, J_oracle)
        # nothing balances an episode the oracle loses (on this sample; on all of test, see docs)
        assert stored.metrics[e.index]["success"] or not r.metrics["success"], (spec, e.index)
