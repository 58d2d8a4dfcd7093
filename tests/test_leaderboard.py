import csv
import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ballbeam_gym.lab import runner
from ballbeam_gym.lab.aggregates import iqm
from ballbeam_gym.lab.leaderboard import (
    LEADERBOARD_COLUMNS,
    PAIR_COLUMNS,
    Entry,
    leaderboard,
    render_leaderboard,
    run_costs,
    write_leaderboard,
)
from ballbeam_gym.lab.ranking import tag_family
from ballbeam_gym.lab.runner import EpisodeResult
from ballbeam_gym.lab.stats import success_interval
from ballbeam_gym.lab.suites import Episode, Suite, get_suite

ROOT = Path(__file__).resolve().parents[1]
N, T = 30, 20.0
SUITE = Suite(
    "toy", "2", "a toy suite", "band",
    tuple(Episode(index=i, tags=("odd" if i % 2 else "even",)) for i in range(N)),
)  # fmt: skip
REPS = 200


def _hand_iqm(x):
    """The mean of the middle half of one run's episodes (30: drop 7 at each end)."""
    values = np.sort(np.asarray(x), axis=None)
    cut = len(values) // 4
    return float(np.mean(values[cut : len(values) - cut]))


def _run(J, lost=(), tv=0.0, stop=0.0):
    """Results with a tracking cost J (m) per episode; the ``lost`` ones dropped the ball half-way
    and cost 0.2 m more (the rest of the episode at the beam's length)."""
    out = []
    for i, j in enumerate(J):
        gone = i in lost
        m = {"success": not gone, "terminated": gone, "duration_s": T / 2 if gone else T,
             "iae": j * T, "voltage_tv_per_s": tv, "time_on_stop_s": stop}  # fmt: skip
        out.append(EpisodeResult(i, m))
    return out[::-1]  # any order: the episodes are matched by index


FLOOR = np.random.default_rng(0).uniform(0.008, 0.012, N)
ORACLE = FLOOR * 0.3
# the stored tables: the floor's and the oracle's J, computed from their runs like anyone's
J_FLOOR = run_costs(_run(FLOOR), SUITE)[0]
J_ORACLE = run_costs(_run(ORACLE), SUITE)[0]


def _entries():
    rng = np.random.default_rng(1)
    good = FLOOR * 0.5
    seeds = [_run(FLOOR * rng.uniform(0.6, 0.9, N), lost=(3,) if s < 2 else ()) for s in range(3)]
    return [
        Entry("lqr", [_run(FLOOR)], decision_period_ms=1.0),
        Entry("good", [_run(good, tv=50.0, stop=0.2)], budget_env_s=12_000.0),
        Entry("sac", seeds, family="sac", budget_env_s=3e5, decision_period_ms=20.0,
              measurement="mean"),
        Entry("oracle", [_run(ORACLE)]),
    ]  # fmt: skip


def _board(entries=None, **kw):
    kw.setdefault("track", "causal")
    return leaderboard(
        entries or _entries(), SUITE, j_floor=J_FLOOR, j_oracle=J_ORACLE, reps=REPS, **kw
    )


@pytest.fixture(scope="module")
def board():
    return _board()


def test_run_costs_are_the_episodes_j_in_suite_order():
    J, success = run_costs(_run(FLOOR, lost=(4,)), SUITE)
    expected = FLOOR.copy()
    expected[4] += 0.5 * 0.4
    np.testing.assert_allclose(J, expected, rtol=1e-12)
    assert success.dtype == bool and success.tolist() == [i != 4 for i in range(N)]
    with pytest.raises(ValueError, match=r"each of suite 'toy''s 30 episodes \(0..29\) once"):
        run_costs(_run(FLOOR)[1:], SUITE)
    with pytest.raises(ValueError, match="once"):
        run_costs([*_run(FLOOR)[1:], EpisodeResult(1, {})], SUITE)
    broken = _run(FLOOR)
    del broken[0].metrics["duration_s"]
    with pytest.raises(
        ValueError, match=r"suite 'toy' episode 29: the metrics lack \['duration_s'\]"
    ):
        run_costs(broken, SUITE)


def test_the_oracle_scores_1_and_the_floor_0_by_construction(board):
    np.testing.assert_array_equal(board.scores["oracle"], np.ones((1, N)))
    np.testing.assert_array_equal(board.scores["lqr"], np.zeros((1, N)))
    rows = {r["policy"]: r for r in board.rows}
    assert (rows["oracle"]["iqm_score"], rows["oracle"]["iqm_low"], rows["oracle"]["iqm_high"]) == (
        1.0, 1.0, 1.0
    )  # fmt: skip
    assert rows["lqr"]["iqm_score"] == 0.0
    np.testing.assert_allclose(board.scores["good"], np.full((1, N), 5 / 7 - 50e-5 / (0.7 * FLOOR)
                               - 0.05 * 0.2 / T / (0.7 * FLOOR)), rtol=1e-9)  # fmt: skip


def test_rows_have_the_documented_columns_and_numbers(board):
    rows = {r["policy"]: r for r in board.rows}
    for r in board.rows:
        assert tuple(r) == LEADERBOARD_COLUMNS
        assert (r["suite"], r["suite_version"], r["track"], r["episodes"]) == (
            "toy",
            "2",
            "causal",
            N,
        )
    assert [r["policy"] for r in board.rows] == ["oracle", "good", "sac", "lqr"]
    assert [r["rank"] for r in board.rows] == [1, 2, 3, 4]
    sac = rows["sac"]
    assert (sac["family"], sac["seeds"], sac["successes"]) == ("sac", 3, 3 * N - 2)
    assert sac["success_rate"] == (3 * N - 2) / (3 * N)
    # a family's interval is that of its episodes with successes / seeds (29.33 of 30)
    assert (sac["success_low"], sac["success_high"]) == (
        success_interval(29, N)[0], success_interval(30, N)[1]
    )  # fmt: skip
    # the family's spread over seeds: each seed's own IQM, the lowest and the highest
    per_seed = [_hand_iqm(run) for run in board.scores["sac"]]
    assert (sac["iqm_seed_min"], sac["iqm_seed_max"]) == pytest.approx(
        (min(per_seed), max(per_seed)), abs=1e-12
    )
    assert sac["iqm_seed_min"] < sac["iqm_score"] < sac["iqm_seed_max"]
    lqr = rows["lqr"]
    assert lqr["iqm_seed_min"] is None and lqr["iqm_seed_max"] is None  # one run: no spread
    assert (lqr["family"], lqr["seeds"], lqr["successes"]) == ("", 1, N)
    assert (lqr["success_low"], lqr["success_high"]) == success_interval(N, N)
    assert (lqr["decision_period_ms"], lqr["measurement"], lqr["budget_env_s"]) == (1.0, None, None)
    assert (sac["decision_period_ms"], sac["measurement"], sac["budget_env_s"]) == (
        20.0,
        "mean",
        3e5,
    )
    good = rows["good"]
    assert good["voltage_tv_median_v_per_s"] == 50.0
    assert good["time_on_stop_mean_s"] == pytest.approx(0.2)
    assert good["mean_j_m"] == pytest.approx(float(np.mean(FLOOR * 0.5 + 50e-5 + 0.05 * 0.2 / T)))
    assert sac["median_j_m"] == pytest.approx(
        float(np.median(np.stack([run_costs(r, SUITE)[0] for r in _entries()[2].runs])))
    )
    expected = iqm(board.scores, reps=REPS)
    for name, r in rows.items():
        assert (r["iqm_score"], r["iqm_low"], r["iqm_high"]) == tuple(expected[name])


def test_pairs_hold_every_test_of_every_pair():
    board = _board(family=tag_family(SUITE, ["odd"]))
    assert len(board.pairs) == 6 * 3  # 4 policies: 6 pairs, 3 tests each
    assert all(tuple(p) == PAIR_COLUMNS for p in board.pairs)
    first = board.pairs[:3]
    assert [(p["policy_a"], p["policy_b"], p["test"]) for p in first] == [
        ("lqr", "good", "J"), ("lqr", "good", "success"), ("lqr", "good", "J odd")
    ]  # fmt: skip
    j = first[0]
    assert (j["episodes"], j["a_better"], j["b_better"], j["ties"]) == (N, 0, N, 0)
    assert j["winner"] == "good" and j["favours"] == "good" and j["median_difference_m"] > 0
    assert j["prob_a_better"] == 0.0 and first[2]["episodes"] == N // 2
    assert first[1]["median_difference_m"] is None and first[1]["statistic"] == 0.0
    # winners agree with the ranks: rank = 1 + the number of policies that win over it
    rank = {r["policy"]: r["rank"] for r in board.rows}
    beaten = {n: 0 for n in rank}
    for p in board.pairs:
        if p["test"] == "J" and p["winner"]:
            beaten[p["policy_b"] if p["winner"] == p["policy_a"] else p["policy_a"]] += 1
    assert rank == {n: 1 + k for n, k in beaten.items()}


def test_an_unrelated_entry_changes_no_other_row_nor_pair(board):
    worse = Entry("worse", [_run(FLOOR * 2.0)])
    bigger = _board([*_entries(), worse])
    rows = {r["policy"]: r for r in bigger.rows}
    assert rows.pop("worse")["rank"] == 5
    assert rows == {r["policy"]: r for r in board.rows}
    old = [p for p in bigger.pairs if "worse" not in (p["policy_a"], p["policy_b"])]
    assert old == board.pairs


def test_files_and_markdown(board, tmp_path):
    header = "made by a test"
    paths = write_leaderboard(board.rows, board.pairs, tmp_path / "a", header)
    assert [p.name for p in paths] == ["scorecard.csv", "pairs.csv", "scorecard.md"]
    again = _board()
    write_leaderboard(again.rows, again.pairs, tmp_path / "b", header)
    for name in ("scorecard.csv", "pairs.csv", "scorecard.md"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    with (tmp_path / "a" / "scorecard.csv").open() as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == LEADERBOARD_COLUMNS and len(table) == 4
    assert table[0]["family"] == "" and table[0]["budget_env_s"] == ""  # None: an empty cell
    text = (tmp_path / "a" / "scorecard.md").read_text()
    assert text == render_leaderboard(board.rows, board.pairs, header) + "\n"
    assert "made by a test" in text and "## toy v2 (30 episodes, causal track)" in text
    assert "A wins over B" in text and "Holm" in text and "(here: `success`)" in text
    assert text.index("| 1 | oracle |") < text.index("| 2 | good |") < text.index("| 4 | lqr |")
    assert "| sac | 3 | 0.978" in text and "20 ms mean" in text
    assert "| lqr | good | 0 / 30 / 0 |" in text


def test_a_leaderboard_of_real_runs():
    """Policies run by the runner on a shortened paper suite, the way ballbeam-compare runs them."""
    paper = get_suite("paper")
    suite = dataclasses.replace(
        paper, version="1-1s",
        episodes=tuple(dataclasses.replace(e, seconds=1.0) for e in paper.episodes),
    )  # fmt: skip
    results = runner.evaluate(["lqr", "tsfadsc"], [suite])
    floor, _ = run_costs(results[("lqr", "paper")], suite)
    oracle = np.minimum(floor, run_costs(results[("tsfadsc", "paper")], suite)[0]) * 0.5
    entries = [Entry(spec, [results[(spec, "paper")]]) for spec in ("lqr", "tsfadsc")]
    board = leaderboard(entries, suite, track="causal", j_floor=floor, j_oracle=oracle, reps=100)
    assert {r["policy"] for r in board.rows} == {"lqr", "tsfadsc"}
    for r in board.rows:
        assert 0.0 < r["mean_j_m"] < 0.4 and r["episodes"] == 8
    assert len(board.pairs) == 2


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"track": "future"}, r"unknown track 'future'; valid are \['causal', 'preview'\]"),
        ({"j_floor": FLOOR[:-1]}, r"j_floor must hold one cost per episode \(30\)"),
        ({"j_oracle": np.zeros((2, N))}, "j_oracle must hold one cost per episode"),
        ({"entries": [Entry("a", [_run(FLOOR)]), Entry("a", [_run(FLOOR)])]}, "unique"),
    ],
)
def test_leaderboard_refuses_bad_input(change, message):
    kw = {"track": "causal", "j_floor": J_FLOOR, "j_oracle": J_ORACLE, "entries": _entries()}
    kw.update(change)
    entries = kw.pop("entries")
    with pytest.raises(ValueError, match=message):
        leaderboard(entries, SUITE, reps=REPS, **kw)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"policy": ""}, "non-empty policy label"),
        ({"runs": []}, "has no runs"),
        ({"runs": [[], []]}, "name its family"),
        ({"family": None}, "family must be a string"),
        ({"budget_env_s": -1.0}, "budget_env_s must be a finite real number >= 0"),
        ({"decision_period_ms": 0.0}, "decision_period_ms must be a finite real number > 0"),
        (
            {"measurement": "median"},
            r"unknown measurement 'median'; valid are \['last', 'mean', 'both'\]",
        ),
    ],
)
def test_entries_are_checked(kw, message):
    args = {"policy": "p", "runs": [[]], **kw}
    with pytest.raises(ValueError, match=message):
        Entry(**args)


@pytest.mark.slow
def test_the_protocol_pages_example_runs(tmp_path):
    """docs/protocol.md's example, as a user runs it (the paper suite, three policies)."""
    text = (ROOT / "docs" / "protocol.md").read_text()
    code = text.split("## Use", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "example.py").write_text(code)
    subprocess.run([sys.executable, "example.py"], cwd=tmp_path, check=True, timeout=900)
    with (tmp_path / "results" / "protocol" / "scorecard.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["policy"] for r in rows) == ["lqr", "smc", "tsfadsc"]
    assert (tmp_path / "results" / "protocol" / "profile.png").stat().st_size > 10_000


def test_without_floor_and_oracle_the_board_ranks_without_scores():
    scored = leaderboard(_entries(), SUITE, track="causal", j_floor=J_FLOOR, j_oracle=J_ORACLE,
                         reps=REPS)  # fmt: skip
    bare = leaderboard(_entries(), SUITE, track="causal", j_floor=None, j_oracle=None, reps=REPS)
    assert not bare.scores
    assert all(r["iqm_score"] is None and r["iqm_low"] is None for r in bare.rows)
    assert all(p["prob_a_better"] is None for p in bare.pairs)
    # the ranks and the tests do not depend on the score
    assert {r["policy"]: r["rank"] for r in bare.rows} == {
        r["policy"]: r["rank"] for r in scored.rows
    }
    assert [p["p_holm"] for p in bare.pairs] == [p["p_holm"] for p in scored.pairs]
    assert "| - |" in render_leaderboard(bare.rows, bare.pairs)
    with pytest.raises(ValueError, match="give both or neither"):
        leaderboard(_entries(), SUITE, track="causal", j_floor=J_FLOOR, j_oracle=None)


def test_entries_from_resolved_policies_group_a_familys_seeds():
    from types import SimpleNamespace

    from ballbeam_gym.lab.leaderboard import entries_from_results, policy_interface
    from ballbeam_gym.lab.resolve import resolve_policy

    lqr, nmpc = resolve_policy("lqr"), resolve_policy("nmpc")
    assert policy_interface(lqr.policy) == (1.0, "last")
    assert policy_interface(nmpc.policy) == (20.0, "mean")
    seeds = [
        SimpleNamespace(
            label=f"ppo@{s}", family="ppo", policy=SimpleNamespace(),
            provenance={"family": "ppo", "provenance": {"budget_env_s": 100.0 + s}},
        )
        for s in range(3)
    ]  # fmt: skip
    results = {r.label: _run(FLOOR) for r in [lqr, *seeds]}
    entries = entries_from_results([lqr, *seeds], results)
    assert [e.policy for e in entries] == ["lqr", "ppo"]
    assert entries[0].family == "" and len(entries[0].runs) == 1
    assert entries[1].family == "ppo" and len(entries[1].runs) == 3
    assert entries[1].budget_env_s == 303.0 and entries[0].budget_env_s is None


def test_a_tuned_configurations_budget_is_its_studys_episode_seconds():
    from ballbeam_gym.lab.leaderboard import entries_from_results
    from ballbeam_gym.lab.resolve import resolve_policy

    tuned = resolve_policy("smc-tuned")
    spent = tuned.provenance["provenance"]["provenance"]["budget_episode_seconds"]
    (entry,) = entries_from_results([tuned], {tuned.label: _run(FLOOR)})
    assert entry.budget_env_s == spent > 0


def test_labels_name_at_seed_are_the_seeds_of_one_family():
    from ballbeam_gym.lab.leaderboard import family_of

    assert family_of("ppo@3", "ppo") == "ppo" and family_of("mine@0") == "mine"
    assert family_of("x@y@12") == "x@y" and family_of("lqr") is None
    assert family_of("a@b") is None and family_of("tuned", "fam") == "fam"


def test_a_design_budget_is_found_in_a_files_metadata_or_nested_provenance():
    from ballbeam_gym.lab.leaderboard import design_budget

    assert design_budget({"loader": "agent-export", "metadata": {"budget_env_s": 52000.0}}) == 52000
    assert design_budget({"provenance": {"provenance": {"budget_episode_seconds": 7.0}}}) == 7.0
    assert design_budget({"name": "lqr"}) is None
    assert design_budget({"metadata": {"budget_env_s": True}}) is None  # a flag is no budget
