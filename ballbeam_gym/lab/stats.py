"""Honest uncertainty for the scorecard: binomial intervals and paired tests on the same episodes.

* :func:`success_interval`: the Wilson score interval with continuity correction of a success rate
  (SciPy's ``binomtest(...).proportion_ci(method="wilsoncc")``; Newcombe, Statist. Med. 17, 1998).
  Plain Wilson covers a true rate of 0.98 only 85 % of the time with 8 episodes (7 of 8 gives an
  interval without 0.98), and good policies live there; with the correction the coverage stays at
  or above the nominal level for the sample sizes of the suites (at least 0.95, 0.97-0.98 on
  average with 8-240 episodes and rates 0.01-0.99: somewhat conservative), where the normal (Wald)
  interval collapses to zero width at 0 or 1 and undercovers. The tests measure the coverage on
  synthetic Bernoulli data.
* :func:`sign_test`: the exact sign test on paired values: of the episodes where the two differ,
  is one above the other more often than a fair coin would give? (the binomial test on the pairs
  that differ, two-sided). :func:`mcnemar`, McNemar's exact test on paired successes, is this
  test on successes (the discordant pairs).
* :func:`wilcoxon_paired`: the Wilcoxon signed-rank test on a paired metric (the cost J, IAE),
  over the pairs where both values are finite; two-sided, SciPy's ``wilcoxon`` with
  ``zero_method="zsplit"``: an episode on which the two did equally well (a zero difference) is
  ranked and its rank split between the two sides, so it counts as evidence of no difference.
  (``"wilcox"``, SciPy's default, drops it, and calls two policies that are identical on 95 % of
  the episodes different from the other 5 %.)
* :func:`holm`: Holm's step-down adjustment of several p-values, so that a table of comparisons
  keeps its family-wise error rate at the level.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["holm", "mcnemar", "sign_test", "success_interval", "wilcoxon_paired"]


def success_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The continuity-corrected Wilson interval of a success rate (see the module docstring).

    Args:
        successes: episodes that succeeded.
        n: episodes, >= 1.
        confidence: the interval's level.

    Returns:
        ``(low, high)`` in [0, 1].

    Raises:
        ValueError: for ``n < 1`` or ``successes`` outside ``[0, n]``.
    """
    from scipy.stats import binomtest

    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    ci = binomtest(int(successes), int(n)).proportion_ci(
        confidence_level=confidence, method="wilsoncc"
    )
    return float(ci.low), float(ci.high)


def sign_test(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    """The exact sign test on paired values (SciPy's two-sided ``binomtest`` on the pairs that differ).

    Of the pairs that differ, is a above b more often than a fair coin would give? On successes
    (0 or 1) it is McNemar's exact test (:func:`mcnemar`); on success fractions (the
    share of a family's seeds that succeeded on each episode) it compares the expected successes.

    Args:
        a: the first policy's value per episode.
        b: the second's, on the same episodes in the same order.

    Returns:
        A dict: ``a_greater`` (pairs with a > b), ``b_greater`` (with b > a), ``equal`` (the
        others) and ``p`` (the two-sided p-value; 1 when no pair differs).

    Raises:
        ValueError: for sequences of different shapes.
    """
    from scipy.stats import binomtest

    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"paired values need the same episodes, got {x.shape} and {y.shape}")
    above, below = int(np.sum(x > y)), int(np.sum(x < y))
    p = 1.0 if above + below == 0 else float(binomtest(above, above + below, 0.5).pvalue)
    return {
        "a_greater": above,
        "b_greater": below,
        "equal": x.size - above - below,
        "p": min(p, 1.0),
    }


def mcnemar(a: Sequence[bool], b: Sequence[bool]) -> dict[str, Any]:
    """McNemar's exact test on paired successes of two policies on the same episodes.

    Args:
        a: successes of the first policy, one per episode.
        b: successes of the second, on the same episodes in the same order.

    Returns:
        ``{"a_only": episodes only a solved, "b_only": only b, "p": two-sided p-value}`` (p = 1
        when the two never differ).

    Raises:
        ValueError: for sequences of different lengths.
    """
    x, y = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if x.shape != y.shape:
        raise ValueError(f"paired successes need the same episodes, got {x.shape} and {y.shape}")
    test = sign_test(x, y)
    return {"a_only": test["a_greater"], "b_only": test["b_greater"], "p": test["p"]}


def wilcoxon_paired(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    """The Wilcoxon signed-rank test on a paired metric (e.g. IAE) of two policies.

    Args:
        a: the metric of the first policy per episode (NaN where it is not comparable).
        b: the same for the second.

    Returns:
        A dict: ``n`` (pairs used), ``median_difference`` (median of a - b), ``statistic``
        (SciPy's: the smaller of the rank sums of the positive and the negative differences,
        zero differences' ranks split between them) and ``p`` (two-sided); with fewer than 2
        pairs or when every difference is zero the test does not run: p is 1 and the statistic
        None.
    """
    from scipy.stats import wilcoxon

    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"paired values need the same episodes, got {x.shape} and {y.shape}")
    keep = np.isfinite(x) & np.isfinite(y)
    d = x[keep] - y[keep]
    n = len(d)
    median = float(np.median(d)) if n else math.nan
    if n < 2 or not np.any(d != 0.0):
        return {"n": n, "median_difference": median, "statistic": None, "p": 1.0}
    result = wilcoxon(x[keep], y[keep], zero_method="zsplit")
    return {
        "n": n,
        "median_difference": median,
        "statistic": float(result.statistic),
        "p": float(result.pvalue),
    }


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given.

    Args:
        p_values: raw p-values.

    Returns:
        The adjusted ones (each in [0, 1]).
    """
    p = np.asarray(p_values, dtype=np.float64)
    m = len(p)
    order = np.argsort(p, kind="stable")
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()
