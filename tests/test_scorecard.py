import csv
import math

import numpy as np
import pytest

from ballbeam_gym.lab.outputs import cell, write_csv
from ballbeam_gym.lab.runner import EpisodeResult
from ballbeam_gym.lab.scorecard import (
    PAIR_COLUMNS,
    SCORECARD_COLUMNS,
    paired_tests,
    scorecard_rows,
    write_scorecard,
)
from ballbeam_gym.lab.stats import holm, success_interval
from ballbeam_gym.lab.suites import Episode, Suite

N = 30


def _suite(name="toy", success="band", n=N):
    """Even episodes in simulation, odd ones on the rig."""
    episodes = tuple(Episode(index=i, rig=None if i % 2 == 0 else {}) for i in range(n))
    return Suite(name, "3", "a toy suite", success, episodes)


def _results(successes, iae, **metrics):
    """EpisodeResults with the given success flags and IAE (and any other metric columns)."""
    out = []
    for i, (ok, v) in enumerate(zip(successes, iae, strict=True)):
        m = {"success": bool(ok), "terminated": not ok, "iae": float(v), "rms_error_m": float(v)}
        m.update({k: values[i] for k, values in metrics.items()})
        out.append(EpisodeResult(i, m))
    return out


def test_scorecard_rows_have_the_documented_columns_and_numbers():
    suite = _suite()
    settling = [float(i + 1) for i in range(N)]
    settling[0] = math.inf  # one episode never settles
    results = {("spec-a", "toy"): _results([i % 3 != 0 for i in range(N)], [0.1] * N,
                                           settling_time_s=settling)}  # fmt: skip
    rows = scorecard_rows(results, {"toy": suite}, {"spec-a": "a"})
    required = {"policy", "suite", "suite_version", "mode", "episodes", "success_rate",
                "success_low", "success_high"}  # fmt: skip
    assert required <= set(SCORECARD_COLUMNS)
    for metric in ("settling_time_s", "rms_error_m", "steady_state_error_m", "max_abs_voltage_v",
                   "voltage_tv_per_s", "voltage_hf_fraction", "time_on_stop_s", "iae"):  # fmt: skip
        assert {f"{metric}_median", f"{metric}_p90"} <= set(SCORECARD_COLUMNS)
    assert [r["mode"] for r in rows] == ["sim", "rig", "all"]
    for row in rows:
        assert set(row) == set(SCORECARD_COLUMNS)
        assert (row["policy"], row["suite"], row["suite_version"]) == ("a", "toy", "3")
        assert row["success_rate"] == row["successes"] / row["episodes"]
        assert (row["success_low"], row["success_high"]) == success_interval(
            row["successes"], row["episodes"]
        )
        assert row["success_low"] <= row["success_rate"] <= row["success_high"]
        assert row["steady_state_error_m_median"] is None  # not measured: no number, not NaN
    everything = rows[-1]
    counts = (everything["episodes"], everything["successes"], everything["terminated"])
    assert counts == (30, 20, 10)
    # Empirical quantiles without interpolation: of 2..30 and inf, the 15th and the 27th value.
    assert everything["settling_time_s_median"] == 16.0
    assert everything["settling_time_s_p90"] == 28.0
    # sim: inf, 3, 5, ..., 29 (p90: the 14th of 15); rig: 2, 4, ..., 30 (median: the 8th)
    assert rows[0]["settling_time_s_p90"] == 29.0 and rows[1]["settling_time_s_median"] == 16.0
    never = {("s", "toy"): _results([False] * N, [1.0] * N, settling_time_s=[math.inf] * N)}
    row = scorecard_rows(never, {"toy": suite}, {"s": "s"})[-1]
    assert row["settling_time_s_median"] == math.inf and row["success_low"] == 0.0


def test_paired_tests_rank_the_better_policy_first_and_flag_a_large_difference():
    suite = _suite()
    rng = np.random.default_rng(0)
    good = _results([True] * N, rng.uniform(0.1, 0.2, N))
    poor = _results([i < 5 for i in range(N)], rng.uniform(0.1, 0.2, N))
    slow = _results([True] * N, rng.uniform(0.3, 0.4, N))  # as successful as good, worse IAE
    results = {("p", "toy"): poor, ("s", "toy"): slow, ("g", "toy"): good}
    labels = {"p": "poor", "s": "slow", "g": "good"}
    pairs = paired_tests(results, {"toy": suite}, labels)
    assert all(set(p) == set(PAIR_COLUMNS) for p in pairs)
    everything = [p for p in pairs if p["mode"] == "all"]
    assert [(p["rank"], p["policy"], p["next_policy"]) for p in everything] == [
        (1, "good", "slow"), (2, "slow", "poor")
    ]  # fmt: skip
    first, second = everything
    assert first["verdict"] == "same success; iae differs" and first["mcnemar_p"] == 1.0
    assert first["paired_episodes"] == N and first["median_difference"] < 0
    assert first["wilcoxon_p_holm"] < 0.05
    assert second["verdict"] == "success differs"
    assert (second["policy_only"], second["next_only"]) == (25, 0)
    assert second["mcnemar_p"] == pytest.approx(2 * 0.5**25)
    assert second["paired_episodes"] == 5  # IAE compared where both succeeded
    assert [first["mcnemar_p_holm"], second["mcnemar_p_holm"]] == holm(
        [first["mcnemar_p"], second["mcnemar_p"]]
    )
    assert {p["mode"] for p in pairs} == {"sim", "rig", "all"}
    # Identical policies: no significant difference, whatever the order given.
    twin = {("a", "toy"): good, ("b", "toy"): good}
    (same,) = [
        p for p in paired_tests(twin, {"toy": suite}, {"a": "a", "b": "b"}) if p["mode"] == "all"
    ]
    assert same["verdict"] == "no significant difference" and same["wilcoxon_p"] == 1.0


def test_tracking_suites_rank_by_rms_error():
    suite = _suite("track", success="tracking", n=12)
    close = _results([True] * 12, np.full(12, 0.002))
    loose = _results([True] * 12, np.full(12, 0.02))
    pairs = paired_tests({("l", "track"): loose, ("c", "track"): close}, {"track": suite},
                         {"l": "loose", "c": "close"})  # fmt: skip
    assert pairs[-1]["policy"] == "close" and pairs[-1]["metric"] == "rms_error_m"


def test_scorecard_files_and_markdown(tmp_path):
    suite = _suite()
    results = {("g", "toy"): _results([True] * N, [0.1] * N),
               ("p", "toy"): _results([i < 5 for i in range(N)], [0.2] * N)}  # fmt: skip
    labels = {"g": "good", "p": "poor"}
    rows = scorecard_rows(results, {"toy": suite}, labels)
    pairs = paired_tests(results, {"toy": suite}, labels)
    paths = write_scorecard(rows, pairs, {"toy": suite}, tmp_path, header="made by a test")
    assert [p.name for p in paths] == ["scorecard.csv", "pairs.csv", "scorecard.md"]
    with (tmp_path / "scorecard.csv").open() as f:
        table = list(csv.DictReader(f))
    assert list(table[0]) == list(SCORECARD_COLUMNS) and len(table) == 6
    text = (tmp_path / "scorecard.md").read_text()
    assert "made by a test" in text and "## toy v3 (30 episodes" in text
    assert text.index("| 1 | good |") < text.index("| 2 | poor |")


@pytest.mark.parametrize(
    ("value", "text"),
    [(None, ""), (True, "True"), (3, "3"), (0.1234567, "0.123457"), (2.0, "2"), (1e-9, "1e-09"),
     (math.inf, "inf"), (-math.inf, "-inf"), (math.nan, "nan"), (np.float64(0.5), "0.5"), ("x", "x")],
)  # fmt: skip
def test_cells_are_formatted_the_same_way_every_time(value, text):
    assert cell(value) == text


def test_write_csv_gives_equal_bytes_for_equal_numbers(tmp_path):
    rows = [{"a": 1.0 / 3.0, "b": None}, {"a": math.inf, "c": "ignored"}]
    write_csv(rows, tmp_path / "x.csv", ("a", "b"))
    write_csv([dict(r) for r in rows], tmp_path / "y.csv", ("a", "b"))
    data = (tmp_path / "x.csv").read_bytes()
    assert data == (tmp_path / "y.csv").read_bytes() == b"a,b\n0.333333,\ninf,\n"
