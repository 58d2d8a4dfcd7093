"""Classical against learned control from a leaderboard's paired tests (lab.verdicts)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from ballbeam_gym.lab.verdicts import policy_kinds, render_verdicts, suite_verdicts

SCORE_COLUMNS = (
    "suite", "suite_version", "track", "rank", "policy", "family", "seeds", "episodes", "successes",
    "success_rate", "iqm_score", "iqm_low", "iqm_high", "mean_j_m",
)  # fmt: skip
PAIR_COLUMNS = (
    "suite", "suite_version", "policy_a", "policy_b", "test", "episodes", "a_better", "b_better",
    "p_holm", "winner", "verdict", "prob_a_better", "prob_a_better_low", "prob_a_better_high",
)  # fmt: skip


def _write(path, rows, columns):
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerows(rows)


def _row(rank, policy, iqm, j, seeds=1):
    return {
        "suite": "test", "suite_version": "2", "track": "causal", "rank": rank, "policy": policy,
        "family": "", "seeds": seeds, "episodes": 10, "successes": 9, "success_rate": 0.9,
        "iqm_score": iqm, "iqm_low": iqm - 0.01, "iqm_high": iqm + 0.01, "mean_j_m": j,
    }  # fmt: skip


def _pair(a, b, test, a_better, b_better, winner, prob):
    verdict = f"{winner} wins: lower J" if winner else "tie: no paired test says they differ"
    return {
        "suite": "test", "suite_version": "2", "policy_a": a, "policy_b": b, "test": test,
        "episodes": 10, "a_better": a_better, "b_better": b_better, "p_holm": 0.002,
        "winner": winner, "verdict": verdict, "prob_a_better": prob,
        "prob_a_better_low": prob - 0.1, "prob_a_better_high": prob + 0.1,
    }  # fmt: skip


def _folder(tmp_path, name="cmp"):
    folder = tmp_path / name
    folder.mkdir()
    rows = [
        _row(1, "mpc", 0.99, 0.010),
        _row(1, "agent-b", 0.95, 0.011, seeds=5),  # tied with mpc, a lower IQM
        _row(1, "agent-a", 0.97, 0.012, seeds=5),  # the best learned: tied rank, higher IQM
        _row(2, "pid-tuned", 0.80, 0.020),
        _row(3, "pid", 0.60, 0.030),
    ]
    _write(folder / "scorecard.csv", rows, SCORE_COLUMNS)
    pairs = [  # agent-a is A in the file: the verdict must be oriented to the classical side
        _pair("agent-a", "mpc", "J", 3, 6, "", 0.3),
        _pair("agent-a", "mpc", "success", 1, 2, "", 0.3),
        _pair("mpc", "pid", "J", 10, 0, "mpc", 1.0),
    ]
    _write(folder / "pairs.csv", pairs, PAIR_COLUMNS)
    policies = [
        {"label": "mpc", "kind": "builtin"},
        {"label": "pid-tuned", "kind": "tuned"},
        {"label": "pid", "kind": "builtin"},
        *({"label": f"agent-a@{s}", "kind": "agent"} for s in range(5)),
        *({"label": f"agent-b@{s}", "kind": "agent-export"} for s in range(5)),
    ]
    (folder / "run.json").write_text(json.dumps({"tool": "compare", "policies": policies}))
    return folder


def test_the_best_of_each_side_is_the_lowest_rank_with_ties_listed_by_iqm(tmp_path):
    (v,) = suite_verdicts(_folder(tmp_path))
    assert [r["policy"] for r in v.classical] == ["mpc"]
    assert [r["policy"] for r in v.learned] == ["agent-a", "agent-b"]
    assert v.winner == "" and v.verdict.startswith("tie")
    j, success = v.tests
    # oriented with the classical controller as A: the counts swap, P(A > B) is the complement
    assert (j["policy_a"], j["a_better"], j["b_better"]) == ("mpc", "6", "3")
    assert float(j["prob_a_better"]) == pytest.approx(0.7)
    assert float(j["prob_a_better_low"]) == pytest.approx(0.6)
    assert float(j["prob_a_better_high"]) == pytest.approx(0.8)
    assert (success["a_better"], success["b_better"]) == ("2", "1")


def test_the_rendered_verdict_states_both_sides_and_the_paired_tests(tmp_path):
    text = render_verdicts([_folder(tmp_path)])
    assert "## test v2 (10 episodes, causal track)" in text
    assert "Best classical: `mpc` (1 seed, rank 1" in text
    assert "Best learned: `agent-a` (5 seeds, rank 1" in text and "tied with it: `agent-b`" in text
    assert "J (all episodes): mpc lower on 6, agent-a lower on 3 of 10 (Holm p = 0.002)" in text
    assert "success on the same episodes: mpc alone 2, agent-a alone 1" in text
    assert "Verdict: **tie: no paired test says they differ**" in text


def test_a_learned_row_of_fewer_than_five_seeds_is_named_beside_the_verdict_not_in_it(tmp_path):
    folder = _folder(tmp_path)
    with (folder / "scorecard.csv").open() as f:
        rows = list(csv.DictReader(f))
    rows.insert(0, _row(1, "lucky", 0.999, 0.009, seeds=1))  # one seed, above every other row
    _write(folder / "scorecard.csv", rows, SCORE_COLUMNS)
    record = json.loads((folder / "run.json").read_text())
    record["policies"].append({"label": "lucky", "kind": "agent"})
    (folder / "run.json").write_text(json.dumps(record))
    (v,) = suite_verdicts(folder)
    assert [r["policy"] for r in v.learned] == ["agent-a", "agent-b"]
    assert [r["policy"] for r in v.unpublished] == ["lucky"]
    text = render_verdicts([folder])
    assert "Best learned: `agent-a`" in text
    assert (
        "fewer than 5 seeds, not published entries, so not in the verdict: `lucky` (1 seed" in text
    )
    # with no learned row of five seeds there is no verdict, and the table says why
    kept = [r for r in rows if not r["policy"].startswith("agent")]
    _write(folder / "scorecard.csv", kept, SCORE_COLUMNS)
    (v,) = suite_verdicts(folder)
    assert v.learned == () and v.verdict == "" and [r["policy"] for r in v.unpublished] == ["lucky"]
    assert "No learned entry of at least 5 seeds was ranked here" in render_verdicts([folder])


def test_kinds_of_a_leaderboard_come_from_its_sources(tmp_path):
    source = _folder(tmp_path, "a")
    board = tmp_path / "board"
    board.mkdir()
    for name in ("scorecard.csv", "pairs.csv"):
        (board / name).write_bytes((source / name).read_bytes())
    (board / "run.json").write_text(json.dumps({"tool": "leaderboard", "sources": [str(source)]}))
    kinds = policy_kinds(board)
    assert kinds["agent-a"] == "agent" and kinds["agent-a@3"] == "agent"
    assert kinds["pid-tuned"] == "tuned"
    assert suite_verdicts(board) == suite_verdicts(source)


def test_a_folder_that_is_no_comparison_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match=r"is not the folder of a comparison .*'pairs.csv'"):
        suite_verdicts(tmp_path)


def test_a_row_of_unknown_kind_is_refused(tmp_path):
    folder = _folder(tmp_path)
    (folder / "run.json").write_text(json.dumps({"tool": "compare", "policies": []}))
    with pytest.raises(ValueError, match=r"no kind recorded for \['agent-a', 'agent-b'"):
        suite_verdicts(folder)


def test_the_report_refuses_a_bad_leaderboard_folder_before_any_work(tmp_path):
    out = tmp_path / "report"
    done = subprocess.run(
        [sys.executable, "-m", "ballbeam_gym.lab", "report", "--leaderboard",
         str(tmp_path / "nowhere"), "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert "is not the folder of a comparison" in done.stderr
    assert not out.exists()


def test_the_learned_entry_meets_every_classical_row_of_the_best_rank(tmp_path):
    folder = _folder(tmp_path)
    rows = [
        _row(1, "mpc", 0.99, 0.010),  # named first (highest IQM): it ties with the learned entry
        _row(1, "pid-tuned", 0.90, 0.009),  # tied with mpc, and it wins over the learned entry
        _row(2, "agent-a", 0.97, 0.012, seeds=5),
        _row(3, "pid", 0.60, 0.030),
    ]
    _write(folder / "scorecard.csv", rows, SCORE_COLUMNS)
    pairs = [
        _pair("agent-a", "mpc", "J", 3, 6, "", 0.3),
        _pair("agent-a", "mpc", "success", 1, 2, "", 0.3),
        _pair("pid-tuned", "agent-a", "J", 9, 1, "pid-tuned", 0.9),
        _pair("pid-tuned", "agent-a", "success", 0, 0, "pid-tuned", 0.5),
        _pair("mpc", "pid-tuned", "J", 5, 5, "", 0.5),
    ]
    _write(folder / "pairs.csv", pairs, PAIR_COLUMNS)
    (v,) = suite_verdicts(folder)
    assert [r["policy"] for r in v.classical] == ["mpc", "pid-tuned"]
    assert v.winner == "" and v.verdict.startswith("tie")
    ((label, tests, verdict, winner),) = v.against_tied
    assert (label, winner, verdict) == ("pid-tuned", "pid-tuned", "pid-tuned wins: lower J")
    assert (tests[0]["policy_a"], tests[0]["a_better"], tests[0]["b_better"]) == (
        "pid-tuned",
        "9",
        "1",
    )
    text = render_verdicts([folder])
    assert "Against `pid-tuned`, tied at the best classical rank: **pid-tuned wins" in text
    assert "So `agent-a` does not beat the best classical control here: `pid-tuned`" in text
    # with the tied row a tie too, the learned entry ties with the best rank, and says so
    pairs[2:4] = [_pair("pid-tuned", "agent-a", t, 5, 5, "", 0.5) for t in ("J", "success")]
    _write(folder / "pairs.csv", pairs, PAIR_COLUMNS)
    assert "So `agent-a` ties with every classical controller of the best rank here." in (
        render_verdicts([folder])
    )
    # a pair missing from pairs.csv is refused by name
    _write(folder / "pairs.csv", pairs[:2], PAIR_COLUMNS)
    with pytest.raises(ValueError, match="no tests of pid-tuned against agent-a"):
        suite_verdicts(folder)
