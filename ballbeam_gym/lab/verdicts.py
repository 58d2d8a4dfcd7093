"""Classical against learned control, stated from a leaderboard's paired tests.

The benchmark's question — can a learned controller beat the best tuned classical one? — is
answered per suite from what ``ballbeam-compare`` or ``ballbeam-leaderboard`` wrote
(``scorecard.csv``, ``pairs.csv``, ``run.json``), never from intervals that overlap:

* every row is **classical** (a registered controller or a tuned configuration: the kinds
  ``builtin`` and ``tuned`` of the comparison's ``run.json``) or **learned** (an agent: shipped,
  exported, an SB3 zip or an RL Zoo folder);
* the **best** of each side are the rows of the lowest rank (ranks allow ties; among tied rows the
  one of the highest IQM score, else the lowest mean J, is named first); a learned row counts
  only as a published entry, a family of at least :data:`MIN_SEEDS` training seeds (the
  protocol's rule; docs/protocol.md): a learned row of fewer seeds that ranks above it is named
  beside the verdict, not in it;
* the verdict between them is their pair's row in ``pairs.csv``: the Wilcoxon test on J over all
  the suite's episodes and McNemar's on success, Holm within the pair (the family fixed by the
  suite, not by who else is in the table); the best learned row is set against every other
  classical row of the best rank as well (``SuiteVerdict.against_tied``), and it beats the best
  classical control only if it wins over each of them.

``ballbeam-report --leaderboard FOLDER ...`` renders :func:`render_verdicts` as the report's
section on the question; the README's verdicts quote the same numbers.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "CLASSICAL_KINDS",
    "MIN_SEEDS",
    "SuiteVerdict",
    "oriented",
    "policy_kinds",
    "render_verdicts",
    "suite_verdicts",
]

#: The resolver's kinds of a classical controller; every other kind is a learned policy.
CLASSICAL_KINDS = ("builtin", "tuned")
_FILES = ("scorecard.csv", "pairs.csv", "run.json")
#: The fewest training seeds of a learned entry that a verdict may name (protocol v2).
MIN_SEEDS = 5


@dataclass(frozen=True)
class SuiteVerdict:
    """The best classical and the best learned row of one suite, and their paired tests.

    Attributes:
        suite: the suite's name and version (``"test v2"``).
        track: ``"causal"`` or ``"preview"``.
        episodes: the suite's episodes.
        classical: the best classical row(s) of the scorecard (tied rows all listed).
        learned: the best learned row(s) of at least :data:`MIN_SEEDS` seeds.
        unpublished: the learned rows of fewer seeds ranked above ``learned`` (or all of them
            when no learned row has enough seeds).
        tests: the pair's rows of ``pairs.csv`` between the first of each (``test`` ``J``,
            ``success`` and any per-tag ``J <tag>``), oriented with the classical row as A.
        verdict: the pair's verdict in words, from ``pairs.csv``.
        winner: the winning label, or ``""`` for a tie.
        against_tied: the first learned row against each *other* classical row of the best rank
            (``classical[1:]``), each as ``(classical label, oriented tests, verdict, winner)``:
            a learned entry beats the best classical control only if it wins against every one.
    """

    suite: str
    track: str
    episodes: int
    classical: tuple[Mapping[str, str], ...]
    learned: tuple[Mapping[str, str], ...]
    tests: tuple[Mapping[str, str], ...]
    verdict: str
    winner: str
    unpublished: tuple[Mapping[str, str], ...] = ()
    against_tied: tuple[tuple[str, tuple[Mapping[str, str], ...], str, str], ...] = ()


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _check(folder: Path) -> None:
    missing = [name for name in _FILES if not (folder / name).is_file()]
    if missing:
        raise ValueError(
            f"{folder} is not the folder of a comparison or leaderboard: it has no {missing} "
            "(ballbeam-compare or ballbeam-leaderboard writes them)"
        )


def policy_kinds(folder: str | Path) -> dict[str, str]:
    """Each policy label's resolver kind (``builtin``, ``tuned``, ``agent``, ...) in ``folder``.

    A leaderboard folder's kinds are its sources' (the comparisons it ranked). A family's seeds
    (``dagger@0``) also give the family's label (``dagger``).

    Raises:
        ValueError: when ``folder`` (or a source) is not a comparison or a leaderboard.
    """
    folder = Path(folder)
    _check(folder)
    record = json.loads((folder / "run.json").read_text())
    kinds: dict[str, str] = {}
    if record.get("tool") == "leaderboard":
        for source in record.get("sources", []):
            path = Path(source)
            if not path.is_absolute() and not path.exists():
                path = folder.parent / path.name
            kinds.update(policy_kinds(path))
        return kinds
    for policy in record.get("policies", []):
        label, kind = str(policy["label"]), str(policy["kind"])
        kinds[label] = kind
        kinds.setdefault(label.split("@")[0], kind)
    return kinds


def _order(row: Mapping[str, str]) -> tuple[float, float, float]:
    def number(key: str, default: float) -> float:
        try:
            return float(row[key])
        except (KeyError, ValueError):
            return default

    return (number("rank", 1e9), -number("iqm_score", -1e9), number("mean_j_m", 1e9))


def _best(rows: Sequence[Mapping[str, str]]) -> tuple[Mapping[str, str], ...]:
    if not rows:
        return ()
    rows = sorted(rows, key=_order)
    return tuple(r for r in rows if r["rank"] == rows[0]["rank"])


def suite_verdicts(folder: str | Path) -> list[SuiteVerdict]:
    """Per suite of ``folder``: the best classical and learned rows and their paired verdict.

    Raises:
        ValueError: for a folder that is not a comparison or leaderboard, or a label whose kind
            its ``run.json`` does not record.
    """
    folder = Path(folder)
    kinds = policy_kinds(folder)
    scorecard = _read_csv(folder / "scorecard.csv")
    pairs = _read_csv(folder / "pairs.csv")
    out = []
    for suite in dict.fromkeys(r["suite"] for r in scorecard):
        rows = [r for r in scorecard if r["suite"] == suite]
        unknown = sorted(r["policy"] for r in rows if r["policy"] not in kinds)
        if unknown:
            raise ValueError(f"{folder}: no kind recorded for {unknown}; known: {sorted(kinds)}")
        classical = _best([r for r in rows if kinds[r["policy"]] in CLASSICAL_KINDS])
        agents = [r for r in rows if kinds[r["policy"]] not in CLASSICAL_KINDS]
        learned = _best([r for r in agents if _seeds(r) >= MIN_SEEDS])
        unpublished = tuple(
            r for r in sorted(agents, key=_order)
            if _seeds(r) < MIN_SEEDS and (not learned or _order(r) < _order(learned[0]))
        )  # fmt: skip
        tests: tuple[dict[str, str], ...] = ()
        verdict, winner = "", ""
        tied: list[tuple[str, tuple[Mapping[str, str], ...], str, str]] = []
        if classical and learned:
            b = learned[0]["policy"]
            for row in classical:
                tied.append((row["policy"], *_pair_tests(folder, pairs, suite, row["policy"], b)))
            _, tests, verdict, winner = tied.pop(0)
        first = rows[0]
        out.append(
            SuiteVerdict(
                f"{suite} v{first['suite_version']}",
                first.get("track", ""),
                int(first["episodes"]),
                classical,
                learned,
                tests,
                verdict,
                winner,
                unpublished,
                tuple(tied),
            )
        )
    return out


def _pair_tests(
    folder: Path, pairs: Sequence[Mapping[str, str]], suite: str, a: str, b: str
) -> tuple[tuple[dict[str, str], ...], str, str]:
    """The pair's rows of ``pairs.csv`` on ``suite``, oriented with ``a`` as A; verdict, winner."""
    rows = [
        r for r in pairs if r["suite"] == suite and {r["policy_a"], r["policy_b"]} == {a, b}
    ]  # fmt: skip
    if not rows:
        raise ValueError(f"{folder}: pairs.csv has no tests of {a} against {b} on {suite}")
    return tuple(oriented(r, a) for r in rows), rows[0]["verdict"], rows[0]["winner"]


def _seeds(row: Mapping[str, str]) -> int:
    return int(row.get("seeds") or 1)


def oriented(row: Mapping[str, str], a: str) -> dict[str, str]:
    """A pair's row with ``a`` as policy A (swapping the counts and P(A > B) when it was B).

    rliable's probability of improvement counts a tie as a half, so P(B > A) = 1 - P(A > B) and
    its interval is the mirror of A's.
    """
    out = dict(row)
    if row["policy_a"] != a:
        out["policy_a"], out["policy_b"] = row["policy_b"], row["policy_a"]
        out["a_better"], out["b_better"] = row["b_better"], row["a_better"]
        out["prob_a_better"] = _complement(row.get("prob_a_better", ""))
        out["prob_a_better_low"] = _complement(row.get("prob_a_better_high", ""))
        out["prob_a_better_high"] = _complement(row.get("prob_a_better_low", ""))
    return out


def _complement(value: str) -> str:
    try:
        return f"{1.0 - float(value):.6g}"
    except ValueError:
        return value


def _row_text(row: Mapping[str, str]) -> str:
    seeds = _seeds(row)
    iqm = row.get("iqm_score", "")
    score = (
        f", IQM score {float(iqm):.3f} [{float(row['iqm_low']):.3f}, {float(row['iqm_high']):.3f}]"
        if iqm not in ("", None)
        else ""
    )
    if row.get("iqm_seed_min") not in ("", None):  # scorecards before the column have none
        score += (
            f", one seed's IQM {float(row['iqm_seed_min']):.3f}–{float(row['iqm_seed_max']):.3f}"
        )
    return (
        f"`{row['policy']}` ({seeds} seed{'s' if seeds != 1 else ''}, rank {row['rank']}, success "
        f"{float(row['success_rate']):.3f}{score}, mean J {1e3 * float(row['mean_j_m']):.2f} mm)"
    )


def _test_text(row: Mapping[str, str]) -> str:
    a, b = row["policy_a"], row["policy_b"]
    if row["test"] == "success":
        what = f"success on the same episodes: {a} alone {row['a_better']}, {b} alone {row['b_better']}"
    else:
        tag = row["test"][2:] if row["test"].startswith("J ") else "all episodes"
        what = (
            f"J ({tag}): {a} lower on {row['a_better']}, {b} lower on {row['b_better']} of "
            f"{row['episodes']}"
        )
    return f"{what} (Holm p = {float(row['p_holm']):.3g})"


def _summary(v: SuiteVerdict) -> str:
    """What the pairs of the learned entry with every classical row of the best rank say."""
    learned = v.learned[0]["policy"]
    winners = {v.classical[0]["policy"]: v.winner, **{t[0]: t[3] for t in v.against_tied}}
    lost = [c for c, w in winners.items() if w and w != learned]
    won = [c for c, w in winners.items() if w == learned]
    if lost:
        names = " and ".join(f"`{c}`" for c in lost)
        return (
            f"So `{learned}` does not beat the best classical control here: {names}, of the best "
            f"classical rank, win{'s' if len(lost) == 1 else ''} over it."
        )
    if len(won) == len(winners):
        return f"So `{learned}` beats every classical controller of the best rank here."
    if won:
        return (
            f"So `{learned}` beats " + ", ".join(f"`{c}`" for c in won)
            + " and ties with the other classical controllers of the best rank."
        )  # fmt: skip
    return f"So `{learned}` ties with every classical controller of the best rank here."


def render_verdicts(folders: Sequence[str | Path], level: int = 2) -> str:
    """Markdown: per suite of each folder, the best classical against the best learned policy.

    Raises:
        ValueError: as :func:`suite_verdicts`.
    """
    hashes = "#" * level
    parts: list[str] = []
    for folder in folders:
        for v in suite_verdicts(folder):
            lines = [f"{hashes} {v.suite} ({v.episodes} episodes, {v.track} track)", ""]
            few = (
                f"Learned rows of fewer than {MIN_SEEDS} seeds, not published entries, so not in "
                "the verdict: " + ", ".join(_row_text(r) for r in v.unpublished) + "."
            )
            if not v.classical or not v.learned:
                if v.classical and v.unpublished:
                    lines.append(f"No learned entry of at least {MIN_SEEDS} seeds was ranked here "
                                 f"(`{folder}`): no verdict. {few}")  # fmt: skip
                else:
                    lines.append(
                        f"Only {'classical' if v.classical else 'learned'} policies were ranked "
                        f"here (`{folder}`): no verdict."
                    )
                parts.append("\n".join(lines))
                continue
            for side, rows in (("classical", v.classical), ("learned", v.learned)):
                tied = (
                    "; tied with it: " + ", ".join(_row_text(r) for r in rows[1:])
                    if rows[1:]
                    else ""
                )
                lines.append(f"* Best {side}: {_row_text(rows[0])}{tied}.")
            lines.append("* Paired: " + "; ".join(_test_text(t) for t in v.tests) + ".")
            lines.append(f"* Verdict: **{v.verdict}** (from `{Path(folder)}`).")
            for label, tests, verdict, _ in v.against_tied:
                lines.append(
                    f"* Against `{label}`, tied at the best classical rank: **{verdict}** ("
                    + "; ".join(_test_text(t) for t in tests)
                    + ")."
                )
            if v.against_tied:
                lines.append(f"* {_summary(v)}")
            if v.unpublished:
                lines.append(f"* {few}")
            parts.append("\n".join(lines))
    return "\n\n".join(parts)
