import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

from ballbeam_gym.lab.stats import holm, mcnemar, sign_test, success_interval, wilcoxon_paired

#: True success rates, dense near 0 and 1: where good (and hopeless) policies are.
RATES = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99)


@pytest.mark.parametrize("n", [8, 30, 240])
def test_success_interval_covers_the_true_rate_on_synthetic_bernoulli_data(n):
    rng = np.random.default_rng(n)
    low, high = np.array([success_interval(k, n) for k in range(n + 1)]).T
    coverage = []
    for p in RATES:
        k = rng.binomial(n, p, size=20_000)  # 20 000 suites of n episodes each
        coverage.append(np.mean((low[k] <= p) & (p <= high[k])))
    assert min(coverage) >= 0.93, dict(zip(RATES, np.round(coverage, 3), strict=True))
    assert 0.95 <= np.mean(coverage) <= 0.99  # at or above nominal on average, not uselessly wide


def test_success_interval_at_the_edges():
    # 7 of 8 from a policy that succeeds 98 % of the time: the plain Wilson interval excludes
    # 0.98, the continuity-corrected one does not, and it is SciPy's.
    plain = binomtest(7, 8).proportion_ci(method="wilson")
    assert plain.high < 0.98 <= success_interval(7, 8)[1]
    for k in range(9):
        ci = binomtest(k, 8).proportion_ci(method="wilsoncc")
        assert success_interval(k, 8) == pytest.approx((ci.low, ci.high), abs=1e-15)
    assert success_interval(0, 30)[0] == 0.0 and success_interval(30, 30)[1] == 1.0


@pytest.mark.parametrize("n", [1, 2, 3, 4, 8, 30, 51, 240])
def test_success_interval_is_an_interval_around_the_rate(n):
    bounds = np.array([success_interval(k, n) for k in range(n + 1)])
    rate = np.arange(n + 1) / n
    assert (bounds[:, 0] >= 0.0).all() and (bounds[:, 1] <= 1.0).all()
    assert (bounds[:, 0] <= rate).all() and (rate <= bounds[:, 1]).all()
    assert (np.diff(bounds, axis=0) >= 0.0).all()  # both ends grow with the successes
    # k successes and k failures give mirrored intervals
    np.testing.assert_allclose(bounds[:, 0], 1.0 - bounds[::-1, 1], atol=1e-12)
    lo90, hi90 = success_interval(n // 2, n, confidence=0.9)
    lo95, hi95 = success_interval(n // 2, n)
    assert lo95 <= lo90 and hi90 <= hi95


@pytest.mark.parametrize(("k", "n"), [(0, 0), (-1, 5), (6, 5)])
def test_success_interval_refuses_impossible_counts(k, n):
    with pytest.raises(ValueError, match="0 <= successes <= n"):
        success_interval(k, n)


def test_mcnemar_on_pairs_with_a_known_answer():
    one_way = mcnemar([True] * 10, [False] * 10)
    assert one_way == {"a_only": 10, "b_only": 0, "p": 2 / 1024}
    assert mcnemar([False] * 10, [True] * 10)["p"] == 2 / 1024
    # Concordant pairs (both succeed, both fail) do not count.
    padded = mcnemar(
        [True] * 10 + [True] * 5 + [False] * 5, [False] * 10 + [True] * 5 + [False] * 5
    )
    assert padded == one_way
    same = [True, False, True, True, False]
    assert mcnemar(same, same) == {"a_only": 0, "b_only": 0, "p": 1.0}
    balanced = mcnemar([True, False] * 5, [False, True] * 5)
    assert balanced["a_only"] == balanced["b_only"] == 5 and balanced["p"] == 1.0
    # 9 to 1: p = 2 * (1 + 10) / 1024
    assert mcnemar([True] * 9 + [False], [False] * 9 + [True])["p"] == pytest.approx(22 / 1024)
    with pytest.raises(ValueError, match="same episodes"):
        mcnemar([True, False], [True])


def test_wilcoxon_on_pairs_with_a_known_answer():
    rng = np.random.default_rng(0)
    b = rng.uniform(0.1, 0.5, 20)
    shifted = wilcoxon_paired(b + 0.05, b)
    assert shifted["n"] == 20 and shifted["p"] < 0.01
    assert shifted["median_difference"] == pytest.approx(0.05)
    assert wilcoxon_paired(b, b + 0.05)["p"] == pytest.approx(shifted["p"])
    # Differences symmetric around 0: no evidence of a difference.
    noise = np.concatenate([np.arange(1, 11), -np.arange(1, 11)]) * 0.01
    symmetric = wilcoxon_paired(b + noise, b)
    assert symmetric["p"] > 0.5 and symmetric["median_difference"] == pytest.approx(0.0, abs=1e-12)
    random_noise = wilcoxon_paired(b + rng.normal(0.0, 0.01, 20), b)
    assert random_noise["p"] > 0.05


def test_wilcoxon_statistic_is_the_smaller_rank_sum_with_zeros_split():
    # differences 1..10 with the 4th negative: the rank sums are 51 and 4
    d = np.array([1.0, 2, 3, -4, 5, 6, 7, 8, 9, 10])
    assert wilcoxon_paired(d, np.zeros(10))["statistic"] == 4.0
    # two zero differences take ranks 1 and 2, split between the sides: 6 + 1.5
    with_zeros = wilcoxon_paired(np.r_[d, 0.0, 0.0], np.zeros(12))
    assert with_zeros["statistic"] == 7.5 and with_zeros["n"] == 12
    # a large share of zeros (episodes where the two did equally well) is no evidence of a
    # difference, however one-sided the rest
    mostly_equal = wilcoxon_paired(np.r_[np.full(10, -1.0), np.zeros(230)], np.zeros(240))
    assert mostly_equal["p"] > 0.2


def test_sign_test_on_fractions_is_mcnemar_on_successes():
    rng = np.random.default_rng(4)
    a, b = rng.random(40) < 0.7, rng.random(40) < 0.5
    exact = sign_test(a, b)
    assert (exact["a_greater"], exact["b_greater"], exact["p"]) == tuple(mcnemar(a, b).values())
    assert exact["equal"] == 40 - exact["a_greater"] - exact["b_greater"]
    fractions = sign_test([0.6, 0.6, 1.0, 0.2], [1.0, 1.0, 1.0, 0.0])
    assert fractions == {"a_greater": 1, "b_greater": 2, "equal": 1, "p": 1.0}
    assert sign_test([1.0] * 10, [0.8] * 10)["p"] == 2 / 1024
    assert sign_test([], [])["p"] == 1.0
    with pytest.raises(ValueError, match="same episodes"):
        sign_test([1.0, 0.0], [1.0])


def test_wilcoxon_uses_only_the_comparable_pairs():
    a = [0.3, 0.2, math.nan, 0.5, 0.6, math.inf, 0.7]
    b = [0.1, 0.1, 0.1, math.nan, 0.2, 0.1, 0.3]
    out = wilcoxon_paired(a, b)
    assert out["n"] == 4 and out["median_difference"] == pytest.approx(0.3)
    assert wilcoxon_paired([1.0], [0.0]) == {
        "n": 1, "median_difference": 1.0, "statistic": None, "p": 1.0
    }  # fmt: skip
    assert wilcoxon_paired([0.2, 0.3], [0.2, 0.3])["p"] == 1.0
    assert wilcoxon_paired([], [])["p"] == 1.0 and math.isnan(
        wilcoxon_paired([], [])["median_difference"]
    )
    with pytest.raises(ValueError, match="same episodes"):
        wilcoxon_paired([1.0, 2.0], [1.0])


@pytest.mark.parametrize(
    ("raw", "adjusted"),
    [
        ([0.01, 0.04, 0.03, 0.005], [0.03, 0.06, 0.06, 0.02]),
        ([0.5, 0.6], [1.0, 1.0]),
        ([0.02], [0.02]),
        ([], []),
        ([0.01, 0.01, 0.2], [0.03, 0.03, 0.2]),
        ([0.04, 0.001, 0.03], [0.06, 0.003, 0.06]),
    ],
)
def test_holm_on_known_values(raw, adjusted):
    assert holm(raw) == pytest.approx(adjusted, abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), max_size=12))
def test_holm_keeps_the_order_and_never_lowers_a_p_value(raw):
    adjusted = holm(raw)
    assert len(adjusted) == len(raw)
    for p, q in zip(raw, adjusted, strict=True):
        assert p <= q <= 1.0 and q <= min(1.0, len(raw) * p) + 1e-15
    for i in range(len(raw)):
        for j in range(len(raw)):
            if raw[i] < raw[j]:
                assert adjusted[i] <= adjusted[j]
