import math

import numpy as np
import pytest

from ballbeam_gym.lab.ranking import (
    DEFAULT_FAMILY,
    J_TEST,
    SUCCESS_TEST,
    PairTest,
    pairwise_tests,
    per_episode,
    ranks,
    tag_family,
)
from ballbeam_gym.lab.stats import holm, mcnemar, wilcoxon_paired
from ballbeam_gym.lab.suites import get_suite

N = 40


def _table(seed=0):
    """A dominates (half the cost everywhere); B and C are the same design up to noise."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.005, 0.02, N)
    J = {
        "A": base * 0.5,
        "B": base * (1 + rng.normal(0, 0.05, N)),
        "C": base * (1 + rng.normal(0, 0.05, N)),
    }
    return J, {k: np.ones(N, dtype=bool) for k in J}


def _by_pair(pairs):
    return {(p.a, p.b): p for p in pairs}


def test_a_dominating_policy_ranks_first_and_noise_is_a_tie():
    J, success = _table()
    pairs = pairwise_tests(J, success)
    assert [(p.a, p.b) for p in pairs] == [("A", "B"), ("A", "C"), ("B", "C")]
    got = _by_pair(pairs)
    assert got["A", "B"].winner == got["A", "C"].winner == "A"
    j = got["A", "B"].tests[0]
    assert j.test == J_TEST and (j.a_better, j.b_better, j.ties) == (N, 0, 0)
    assert j.median_difference < 0 and j.favours == "A"
    assert got["B", "C"].winner is None and got["B", "C"].tests[0].p_holm >= 0.05
    assert got["B", "C"].verdict.startswith("tie: J does not differ significantly")
    assert ranks(pairs, ["A", "B", "C"]) == {"A": 1, "B": 2, "C": 2}
    # identical policies: every difference is zero, a tie with p = 1
    twin = pairwise_tests({"x": J["B"], "y": J["B"]}, {"x": success["B"], "y": success["B"]})
    assert twin[0].tests[0].p == 1.0 and twin[0].tests[0].ties == N
    assert ranks(twin, ["x", "y"]) == {"x": 1, "y": 1}


def test_ranks_do_not_change_when_an_unrelated_policy_is_added():
    J, success = _table()
    before = pairwise_tests(J, success)
    worse = dict(J, D=J["B"] * 3.0)
    with_worse = pairwise_tests(worse, dict(success, D=np.ones(N, dtype=bool)))
    # every pair's tests and verdict, Holm included, are those of the smaller table
    assert {k: v for k, v in _by_pair(with_worse).items() if "D" not in k} == _by_pair(before)
    assert ranks(with_worse, ["A", "B", "C", "D"]) == {"A": 1, "B": 2, "C": 2, "D": 4}
    # ranking the original three from the larger table's pairs gives their old ranks
    assert ranks(with_worse, ["A", "B", "C"]) == ranks(before, ["A", "B", "C"])
    # a better one moves everyone down by one
    better = dict(J, E=J["A"] * 0.2)
    with_better = pairwise_tests(better, dict(success, E=np.ones(N, dtype=bool)))
    assert ranks(with_better, ["A", "B", "C", "E"]) == {"A": 2, "B": 3, "C": 3, "E": 1}


def test_a_policy_that_wins_only_on_its_own_successes_does_not_rank_first():
    """The issue's constructed case: equal success rates, B wins every shared episode."""
    n_shared, k = 50, 5
    b = 0.002 + 0.0002 * np.arange(n_shared)
    lost = 0.2  # J of a lost ball: far above any tracking error
    J = {
        "A": np.concatenate([b + 0.0002, np.full(k, 0.001), np.full(k, lost)]),
        "B": np.concatenate([b, np.full(k, lost), np.full(k, 0.02)]),
    }
    success = {
        "A": np.concatenate([np.ones(n_shared + k, bool), np.zeros(k, bool)]),
        "B": np.concatenate([np.ones(n_shared, bool), np.zeros(k, bool), np.ones(k, bool)]),
    }

    def old_key(name):  # success rate, then median cost over the policy's own successes
        return (-success[name].mean(), float(np.median(J[name][success[name]])))

    assert success["A"].mean() == success["B"].mean()
    assert sorted(J, key=old_key) == ["A", "B"]  # the old rule put A first
    (pair,) = pairwise_tests(J, success)
    j, s = pair.tests
    assert (j.a_better, j.b_better) == (k, n_shared + k)
    assert (s.a_better, s.b_better, s.p) == (k, k, 1.0)
    assert pair.winner == "B" and j.p_holm < 1e-3
    assert ranks([pair], ["A", "B"]) == {"B": 1, "A": 2}


def test_a_significant_success_difference_against_the_j_winner_is_a_tie():
    """A hair better on 90 episodes, the ball lost on 10: the signed-rank test alone says A."""
    rng = np.random.default_rng(3)
    b = rng.uniform(0.005, 0.02, 100)
    a = b - 1e-4
    a[90:] = 0.3
    ok_b = np.ones(100, dtype=bool)
    ok_a = np.arange(100) < 90
    (pair,) = pairwise_tests({"A": a, "B": b}, {"A": ok_a, "B": ok_b})
    j, s = pair.tests
    assert j.favours == "A" and j.p_holm < 1e-3  # signed ranks: lower J on 90 of 100
    assert s.favours == "B" and s.p == pytest.approx(2 / 1024)
    assert pair.winner is None and pair.verdict.startswith("tie, conflicting")
    assert ranks([pair], ["A", "B"]) == {"A": 1, "B": 1}


def test_holm_runs_over_the_pairs_own_family():
    J, success = _table()
    success["C"][:6] = False
    for p in pairwise_tests(J, success):
        raw = [t.p for t in p.tests]
        assert [t.p_holm for t in p.tests] == holm(raw)
        assert [t.test for t in p.tests] == list(DEFAULT_FAMILY)
    # the tests are the stats module's: Wilcoxon (zsplit) on J, McNemar on success
    (pair,) = pairwise_tests({"B": J["B"], "C": J["C"]}, {"B": success["B"], "C": success["C"]})
    w, m = wilcoxon_paired(J["B"], J["C"]), mcnemar(success["B"], success["C"])
    assert (pair.tests[0].p, pair.tests[0].statistic) == (w["p"], w["statistic"])
    assert (pair.tests[1].a_better, pair.tests[1].b_better, pair.tests[1].p) == (6, 0, m["p"])


def test_families_compare_the_mean_over_seeds():
    rng = np.random.default_rng(1)
    base = rng.uniform(0.005, 0.02, 20)
    seeds = base * (1 + rng.normal(0, 0.3, (5, 20)))
    ok = np.ones((5, 20), dtype=bool)
    ok[:2, :10] = False  # 3 of 5 seeds succeed on the first 10 episodes
    mean_j, fraction = per_episode(seeds, ok, "fam")
    np.testing.assert_array_equal(mean_j, seeds.mean(axis=0))
    assert fraction.tolist() == [0.6] * 10 + [1.0] * 10
    (pair,) = pairwise_tests({"fam": seeds, "one": base}, {"fam": ok, "one": np.ones(20, bool)})
    assert pair.tests[0].median_difference == pytest.approx(np.median(mean_j - base))
    # a majority vote would call the 3-of-5 episodes successes; the sign test counts them
    s = pair.tests[1]
    assert (s.a_better, s.b_better, s.ties) == (0, 10, 10) and s.p == pytest.approx(2 / 1024)
    # for single runs the sign test on fractions is McNemar's test
    (single,) = pairwise_tests({"x": base, "y": base}, {"x": ok[0], "y": ok[4]})
    assert single.tests[1].p == mcnemar(ok[0], ok[4])["p"]


def test_a_family_by_tag_adds_a_j_test_per_category():
    holdout = get_suite("holdout")
    categories = ("end", "rolling", "light", "heavy", "radius", "setpoint")
    family = tag_family(holdout, categories)
    assert family[:2] == DEFAULT_FAMILY and [t.name for t in family[2:]] == [
        f"J {c}" for c in categories
    ]
    assert all(len(t.episodes) == 40 for t in family[2:])
    assert family[2].episodes == tuple(range(0, 240, 6))  # episode i has category i mod 6
    with pytest.raises(ValueError, match=r"no episode of suite 'holdout' has tag 'nope'; tags:"):
        tag_family(holdout, ["nope"])
    rng = np.random.default_rng(2)
    b = rng.uniform(0.005, 0.02, 240)
    a = b * 0.5
    a[::6] = b[::6] * 2.0  # A is far worse on the 'end' episodes only
    ok = np.ones(240, dtype=bool)
    (pair,) = pairwise_tests({"A": a, "B": b}, {"A": ok, "B": ok}, family)
    by_name = {t.test.name: t for t in pair.tests}
    assert by_name["J"].favours == "A" and by_name["J end"].favours == "B"
    assert by_name["J end"].episodes == 40 and by_name["J end"].b_better == 40
    assert pair.winner is None and "J end" in pair.verdict
    (plain,) = pairwise_tests({"A": a, "B": b}, {"A": ok, "B": ok})
    assert plain.winner == "A"


@pytest.mark.parametrize(
    ("J", "success", "message"),
    [
        ({"a": [0.1, 0.2]}, {"b": [True, True]}, "must name the same policies"),
        ({"a": [0.1, 0.2]}, {"a": [True]}, "must have the same shape"),
        ({"a": [0.1, math.nan]}, {"a": [True, True]}, "J must be finite costs"),
        ({"a": [0.1, -0.2]}, {"a": [True, True]}, "J must be finite costs"),
        ({"a": [0.1, 0.2]}, {"a": [0.5, 1.0]}, "success must be booleans"),
        ({"a": [0.1, 0.2], "b": [0.1, 0.2, 0.3]}, {"a": [True] * 2, "b": [True] * 3},
         "same episodes"),
        ({"a": [[[0.1]]]}, {"a": [[[True]]]}, r"\(episodes,\) or \(runs, episodes\)"),
    ],
)  # fmt: skip
def test_pairwise_tests_refuse_tables_that_are_not_paired(J, success, message):
    with pytest.raises(ValueError, match=message):
        pairwise_tests(J, success)


@pytest.mark.parametrize(
    ("family", "message"),
    [
        ((SUCCESS_TEST,), "must hold J_TEST"),
        ((J_TEST, PairTest("J2", "J")), "no other J test over all episodes"),
        ((J_TEST, J_TEST), "names must be unique"),
        ((J_TEST, PairTest("late", "J", (1, 7))), "names episode position 7"),
        (("J",), "sequence of PairTest"),
    ],
)
def test_families_are_checked(family, message):
    J = {"a": [0.1, 0.2, 0.3], "b": [0.2, 0.3, 0.4]}
    with pytest.raises(ValueError, match=message):
        pairwise_tests(J, {k: [True] * 3 for k in J}, family)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("", "J"), "non-empty name"),
        (("x", "IAE"), r"unknown metric 'IAE'; valid are \['J', 'success'\]"),
        (("x", "J", ()), "episode positions"),
        (("x", "J", (1, -1)), "episode positions"),
        (("x", "J", (1, True)), "episode positions"),
        (("x", "J", (1, 1)), "repeat a position"),
    ],
)
def test_pair_tests_are_checked(args, message):
    with pytest.raises(ValueError, match=message):
        PairTest(*args)


def test_ranks_need_every_pair_once():
    J, success = _table()
    pairs = pairwise_tests(J, success)
    with pytest.raises(ValueError, match="no comparison of 'A' and 'Z'"):
        ranks(pairs, ["A", "Z"])
    with pytest.raises(ValueError, match="repeat a policy"):
        ranks(pairs, ["A", "A"])
    with pytest.raises(ValueError, match="two comparisons of 'A' and 'B'"):
        ranks([*pairs, pairs[0]], ["A", "B"])
    assert ranks([], ["solo"]) == {"solo": 1}
