"""Ranks that allow ties: paired tests on the same episodes, in a family fixed by the suite.

**The tests of a pair** (:func:`pairwise_tests`). For each pair (A, B) of policies run on the same
episodes of a suite, the comparison consists of the tests of a **family** that the suite fixes
(:data:`DEFAULT_FAMILY` unless the suite adds some, e.g. :func:`tag_family`'s J per category):

* ``J``: the Wilcoxon signed-rank test on the cost J (:mod:`ballbeam_gym.lab.cost`) over **all**
  the episodes: a lost ball is a large J, so failures count, with the weight of their rank
  (:func:`~ballbeam_gym.lab.stats.wilcoxon_paired`: two-sided, SciPy's ``zero_method="zsplit"``,
  so an episode on which the two did exactly equally well counts as evidence of no difference).
* ``success``: McNemar's exact test on success (:func:`~ballbeam_gym.lab.stats.sign_test`).

Holm's correction runs over the pair's family only, so no p-value of a pair depends on which other
policies are in the table (the old rule's family, the adjacent pairs of a ranking, did: a verdict
changed with the table).

**Who wins.** A **wins over** B when the Holm-adjusted p of the J test over all episodes is below
:data:`ALPHA` = 0.05, A's J is lower (the median of the paired differences ``J_A - J_B`` is < 0),
and no test of the family is significantly (Holm-adjusted p < 0.05) in B's favour. The last
condition is this module's addition: the signed-rank test weighs a lost ball by its rank only,
so a policy a hair better on most episodes that loses the ball on a tenth of them can come out
"lower J" while McNemar's test says it fails significantly more often; such a pair is a tie with
the verdict ``conflicting``, not a win for either. Otherwise (no significant J difference, or a
median difference of exactly 0) the pair is a tie.

**Rank** (:func:`ranks`) = 1 + the number of policies that win over it. Policies that no one
beats share rank 1; adding a policy worse than everyone changes no other policy's rank, and adding
one better than everyone moves each of the others down by one.

**Families of seeds.** A learned entry is several runs (training seeds) of one design. Its J per
episode for the tests is the mean over its seeds on that episode, and its success per episode the
fraction of its seeds that succeeded: the tests compare the expected performance of the design on
each episode, not one lucky or unlucky seed. The success test is then the exact sign test on those
fractions (on the episodes where they differ, which policy's is higher); for two single runs the
fractions are 0 or 1 and it is McNemar's exact test exactly. (A majority vote over seeds would
count a design that loses the ball on 2 of 5 seeds as a success there, and leaves an even number of
seeds without a rule.)
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .stats import holm, sign_test, wilcoxon_paired
from .suites import Suite

__all__ = [
    "ALPHA",
    "DEFAULT_FAMILY",
    "J_TEST",
    "METRICS",
    "SUCCESS_TEST",
    "PairComparison",
    "PairTest",
    "PairTestResult",
    "pairwise_tests",
    "per_episode",
    "ranks",
    "tag_family",
]

#: The level of every test, after Holm's correction within the pair's family.
ALPHA = 0.05
#: What a test of a family compares: the cost J or the success.
METRICS = ("J", "success")


@dataclass(frozen=True)
class PairTest:
    """One test of the family a pair's comparison consists of.

    Attributes:
        name: its name in the tables (unique within a family).
        metric: ``"J"`` (Wilcoxon signed-rank on J) or ``"success"`` (McNemar / sign test).
        episodes: the positions (in the suite's episode order) the test runs on; None: all.
    """

    name: str
    metric: str
    episodes: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a PairTest needs a non-empty name, got {self.name!r}")
        if self.metric not in METRICS:
            raise ValueError(f"unknown metric {self.metric!r}; valid are {list(METRICS)}")
        if self.episodes is not None:
            positions = tuple(self.episodes)
            if not positions or any(
                isinstance(i, bool) or not isinstance(i, (int, np.integer)) or i < 0
                for i in positions
            ):
                raise ValueError(
                    f"PairTest {self.name!r}: episodes must be episode positions (integers >= 0), "
                    f"got {self.episodes!r}"
                )
            if len(set(positions)) != len(positions):
                raise ValueError(f"PairTest {self.name!r}: episodes repeat a position")
            object.__setattr__(self, "episodes", tuple(int(i) for i in positions))


#: The J test over all episodes: the one that decides who wins.
J_TEST = PairTest("J", "J")
#: McNemar's exact test on success over all episodes.
SUCCESS_TEST = PairTest("success", "success")
#: The family of every suite that adds nothing.
DEFAULT_FAMILY = (J_TEST, SUCCESS_TEST)


def tag_family(
    suite: Suite, tags: Sequence[str], base: Sequence[PairTest] = DEFAULT_FAMILY
) -> tuple[PairTest, ...]:
    """A suite's family with a J test on the episodes of each tag (e.g. the holdout categories).

    Args:
        suite: the suite.
        tags: episode tags (``"end"``, ``"rolling"``, ...); test ``"J <tag>"`` runs on the
            episodes that carry it.
        base: the tests every pair gets anyway.

    Returns:
        ``(*base, J <tag> for each tag)``.

    Raises:
        ValueError: for a tag no episode of the suite carries (naming the suite's tags).
    """
    known = sorted({t for e in suite.episodes for t in e.tags})
    out = list(base)
    for tag in tags:
        positions = tuple(i for i, e in enumerate(suite.episodes) if tag in e.tags)
        if not positions:
            raise ValueError(f"no episode of suite {suite.name!r} has tag {tag!r}; tags: {known}")
        out.append(PairTest(f"J {tag}", "J", positions))
    return tuple(out)


@dataclass(frozen=True)
class PairTestResult:
    """One test of a pair (A, B) on the same episodes.

    Attributes:
        test: the test.
        episodes: the episodes it ran on.
        a_better: episodes where A did better (J: lower mean J; success: higher success fraction).
        b_better: episodes where B did better.
        ties: episodes where they did equally well.
        statistic: Wilcoxon's statistic (the smaller rank sum, zero ranks split) for J; for
            success, ``a_better`` (the binomial count); None when the test did not run.
        median_difference: J: the median of the paired differences ``J_A - J_B`` (m); success:
            None.
        p: the two-sided p-value.
        p_holm: ``p`` after Holm's correction over the pair's family.
        favours: the policy this test is significantly (``p_holm`` < ALPHA) in favour of, or None.
    """

    test: PairTest
    episodes: int
    a_better: int
    b_better: int
    ties: int
    statistic: float | None
    median_difference: float | None
    p: float
    p_holm: float
    favours: str | None


@dataclass(frozen=True)
class PairComparison:
    """The comparison of two policies on the same episodes.

    Attributes:
        a: the first policy.
        b: the second.
        tests: the family's tests, in the family's order.
        winner: the policy that wins over the other (see the module docstring), or None: a tie.
        verdict: the rule's reading, in words.
    """

    a: str
    b: str
    tests: tuple[PairTestResult, ...]
    winner: str | None
    verdict: str


def per_episode(J: ArrayLike, success: ArrayLike, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A policy's J and success per episode for the tests: the means over its runs (seeds).

    Args:
        J: costs (m), ``(episodes,)`` for one run or ``(runs, episodes)``.
        success: successes (bool or 0/1), shaped like ``J``.
        name: the policy, for messages.

    Returns:
        ``(mean J per episode, success fraction per episode)``, each ``(episodes,)``.

    Raises:
        ValueError: for shapes that differ or are not 1-D or 2-D, J not finite and >= 0, or
            successes that are not booleans.
    """
    j = np.asarray(J)
    s = np.asarray(success)
    if j.ndim not in (1, 2) or j.size == 0 or j.shape != s.shape:
        raise ValueError(
            f"policy {name!r}: J and success must have the same shape, (episodes,) or "
            f"(runs, episodes), got {j.shape} and {s.shape}"
        )
    if j.dtype.kind not in "fiu" or not np.all(np.isfinite(j)) or np.any(j < 0):
        raise ValueError(f"policy {name!r}: J must be finite costs >= 0 (m)")
    if s.dtype != bool and not (s.dtype.kind in "iu" and np.isin(s, (0, 1)).all()):
        raise ValueError(f"policy {name!r}: success must be booleans (or 0/1), got {s.dtype}")
    j2, s2 = j.reshape(-1, j.shape[-1]).astype(np.float64), s.reshape(-1, s.shape[-1])
    return j2.mean(axis=0), s2.astype(np.float64).mean(axis=0)


def _check_family(family: Sequence[PairTest], episodes: int) -> tuple[PairTest, ...]:
    tests = tuple(family)
    if not all(isinstance(t, PairTest) for t in tests):
        raise ValueError(f"a family is a sequence of PairTest, got {family!r}")
    names = [t.name for t in tests]
    if len(set(names)) != len(names):
        raise ValueError(f"the family's test names must be unique, got {names}")
    whole = [t.name for t in tests if t.metric == "J" and t.episodes is None]
    if whole != [J_TEST.name]:
        raise ValueError(
            f"the family must hold J_TEST (the J test over all episodes, named {J_TEST.name!r}: "
            f"it decides who wins) and no other J test over all episodes, got {names}"
        )
    for t in tests:
        if t.episodes is not None and max(t.episodes) >= episodes:
            raise ValueError(
                f"test {t.name!r} names episode position {max(t.episodes)}, but the policies "
                f"ran {episodes} episodes"
            )
    return tests


def _run(
    test: PairTest, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]
) -> dict[str, Any]:
    sel = slice(None) if test.episodes is None else list(test.episodes)
    if test.metric == "J":
        ja, jb = a[0][sel], b[0][sel]
        w = wilcoxon_paired(ja, jb)
        return {
            "episodes": int(ja.size), "a_better": int(np.sum(ja < jb)),
            "b_better": int(np.sum(ja > jb)), "ties": int(np.sum(ja == jb)),
            "statistic": w["statistic"], "median_difference": w["median_difference"],
            "p": w["p"],
        }  # fmt: skip
    sa, sb = a[1][sel], b[1][sel]
    s = sign_test(sa, sb)
    return {
        "episodes": int(sa.size), "a_better": s["a_greater"], "b_better": s["b_greater"],
        "ties": s["equal"], "statistic": float(s["a_greater"]), "median_difference": None,
        "p": s["p"],
    }  # fmt: skip


def _direction(test: PairTest, raw: Mapping[str, Any], a: str, b: str) -> str | None:
    if test.metric == "J":
        md = raw["median_difference"]
        return a if md < 0.0 else b if md > 0.0 else None
    more_a, more_b = raw["a_better"], raw["b_better"]
    return a if more_a > more_b else b if more_b > more_a else None


def _compare(
    a: str,
    b: str,
    data_a: tuple[np.ndarray, np.ndarray],
    data_b: tuple[np.ndarray, np.ndarray],
    family: tuple[PairTest, ...],
    alpha: float,
) -> PairComparison:
    raw = [_run(t, data_a, data_b) for t in family]
    adjusted = holm([r["p"] for r in raw])
    results = []
    for t, r, ph in zip(family, raw, adjusted, strict=True):
        side = _direction(t, r, a, b)
        results.append(PairTestResult(test=t, p_holm=ph, favours=side if ph < alpha else None, **r))
    decisive = next(r for r in results if r.test == J_TEST)
    if decisive.p_holm >= alpha:
        others = [f"{r.test.name} favours {r.favours}" for r in results if r.favours]
        note = f" ({'; '.join(others)})" if others else ""
        return PairComparison(
            a, b, tuple(results), None,
            f"tie: J does not differ significantly (Holm p = {decisive.p_holm:.3g}){note}",
        )  # fmt: skip
    if decisive.favours is None:
        return PairComparison(
            a, b, tuple(results), None, "tie: J differs but the median difference is 0"
        )
    winner = decisive.favours
    against = [r.test.name for r in results if r.favours not in (None, winner)]
    if against:
        return PairComparison(
            a, b, tuple(results), None,
            f"tie, conflicting: J favours {winner}, {', '.join(against)} the other",
        )  # fmt: skip
    return PairComparison(
        a, b, tuple(results), winner,
        f"{winner} wins: lower J on the same episodes (Holm p = {decisive.p_holm:.3g})",
    )  # fmt: skip


def pairwise_tests(
    J: Mapping[str, ArrayLike],
    success: Mapping[str, ArrayLike],
    family: Sequence[PairTest] = DEFAULT_FAMILY,
    alpha: float = ALPHA,
) -> list[PairComparison]:
    """Every pair's tests on the same episodes (see the module docstring).

    Args:
        J: each policy's cost (m) per episode, ``(episodes,)`` or ``(seeds, episodes)``, the
            episodes in the suite's order.
        success: each policy's successes, shaped like its J.
        family: the tests of each pair (fixed by the suite).
        alpha: the level after Holm's correction.

    Returns:
        One :class:`PairComparison` per pair, ``(names[i], names[j])`` for i < j in the order of
        ``J``.

    Raises:
        ValueError: for policies in one mapping and not the other, arrays that are not costs
            and successes of the same episodes, or an invalid family.
    """
    names = list(J)
    if set(names) != set(success):
        raise ValueError(
            f"J and success must name the same policies, got {sorted(J)} and {sorted(success)}"
        )
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha!r}")
    data = {n: per_episode(J[n], success[n], n) for n in names}
    sizes = {n: d[0].size for n, d in data.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"the policies must have run the same episodes, got counts {sizes}")
    tests = _check_family(family, next(iter(sizes.values()), 0))
    return [
        _compare(a, b, data[a], data[b], tests, alpha) for a, b in itertools.combinations(names, 2)
    ]


def ranks(pairs: Sequence[PairComparison], names: Sequence[str]) -> dict[str, int]:
    """Each policy's rank: 1 + the number of policies that win over it.

    Args:
        pairs: from :func:`pairwise_tests`; pairs with a policy not in ``names`` are ignored.
        names: the policies to rank; every pair of them must be among ``pairs``.

    Returns:
        ``{name: rank}`` in the order of ``names`` (equal ranks are ties).

    Raises:
        ValueError: for a repeated name, or a pair of ``names`` without a comparison (or with
            two).
    """
    order = list(names)
    if len(set(order)) != len(order):
        raise ValueError(f"names repeat a policy: {order}")
    wanted = set(order)
    found: dict[frozenset[str], PairComparison] = {}
    for p in pairs:
        key = frozenset((p.a, p.b))
        if key <= wanted:
            if key in found:
                raise ValueError(f"two comparisons of {p.a!r} and {p.b!r}")
            found[key] = p
    for a, b in itertools.combinations(order, 2):
        if frozenset((a, b)) not in found:
            raise ValueError(f"no comparison of {a!r} and {b!r} among the pairs")
    beaten = dict.fromkeys(order, 0)
    for p in found.values():
        if p.winner is not None:
            beaten[p.b if p.winner == p.a else p.a] += 1
    return {n: 1 + beaten[n] for n in order}
