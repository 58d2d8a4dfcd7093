import math

import numpy as np
import pytest
from rliable import library, metrics

from ballbeam_gym.lab.aggregates import (
    TAU,
    Estimate,
    iqm,
    performance_profile_figure,
    performance_profiles,
    probability_of_improvement,
    run_iqms,
)

#: 3 runs (seeds) x 4 episodes, twelve distinct scores.
SCORES = np.array(
    [
        [0.9, 0.1, 0.5, 1.2],
        [0.7, -0.4, 0.6, 1.0],
        [0.8, 0.2, 0.3, 1.1],
    ]
)


def _hand_iqm(x):
    """Sort all runs x episodes, drop the lowest and the highest quarter, average the rest."""
    values = np.sort(x, axis=None)
    cut = len(values) // 4
    return float(np.mean(values[cut : len(values) - cut]))


def test_iqm_equals_a_hand_computation():
    # sorted: -0.4 0.1 0.2 | 0.3 0.5 0.6 0.7 0.8 0.9 | 1.0 1.1 1.2
    assert _hand_iqm(SCORES) == pytest.approx((0.3 + 0.5 + 0.6 + 0.7 + 0.8 + 0.9) / 6)
    got = iqm({"p": SCORES}, reps=200)["p"]
    assert isinstance(got, Estimate)
    assert got.value == pytest.approx(_hand_iqm(SCORES), abs=1e-15)
    assert got.low <= got.value <= got.high


def test_run_iqms_are_each_seeds_own_iqm_by_hand():
    # per run, 4 episodes: drop the lowest and the highest, average the middle two
    # run 0: 0.1 | 0.5 0.9 | 1.2; run 1: -0.4 | 0.6 0.7 | 1.0; run 2: 0.2 | 0.3 0.8 | 1.1
    np.testing.assert_allclose(run_iqms(SCORES), [0.7, 0.65, 0.55], rtol=0, atol=1e-15)
    assert [_hand_iqm(row) for row in SCORES] == pytest.approx(run_iqms(SCORES).tolist())
    np.testing.assert_allclose(run_iqms(SCORES[0]), [0.7], atol=1e-15)  # one run, (episodes,)


def test_iqm_interval_equals_the_stratified_bootstrap_by_hand():
    """rliable's stratified bootstrap with tasks resampled, redone with the same seed."""
    reps, seed = 300, 7
    rng = np.random.RandomState(seed)  # the legacy generator rliable draws from, seeded alike
    runs, episodes = SCORES.shape
    stats = []
    for _ in range(reps):
        run_index = rng.choice(runs, (runs, episodes), replace=True)  # runs within each episode
        episode_index = rng.choice(episodes, (1, episodes), replace=True)  # the episodes
        stats.append(_hand_iqm(SCORES[run_index, episode_index]))
    low, high = np.percentile(stats, [2.5, 97.5])
    got = iqm({"p": SCORES}, reps=reps, seed=seed)["p"]
    assert (got.low, got.high) == pytest.approx((low, high), abs=1e-12)


def test_task_bootstrap_gives_a_single_run_an_interval():
    one_run = SCORES[:1]
    got = iqm({"classical": one_run}, reps=300)["classical"]
    assert got.high - got.low > 0.1
    # without resampling the episodes, one run is resampled into itself: width 0
    _, runs_only = library.get_interval_estimates(
        {"c": one_run}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=50
    )
    assert runs_only["c"][0, 0] == runs_only["c"][1, 0]
    constant = iqm({"flat": np.full((2, 30), 0.75)}, reps=100)["flat"]
    assert constant == (0.75, 0.75, 0.75)
    assert iqm({"1d": SCORES[0]}, reps=100) == iqm({"1d": SCORES[:1]}, reps=100)


def test_bootstraps_are_reproducible_and_leave_the_global_generator_alone():
    # the legacy global generator is the one rliable draws from (ballbeam_gym.lab.aggregates)
    np.random.seed(123)  # noqa: NPY002
    state = np.random.get_state()  # noqa: NPY002
    scores = {"a": SCORES, "b": SCORES[::-1] + 0.1}
    first = iqm(scores, reps=200, seed=5)
    after = np.random.get_state()  # noqa: NPY002
    assert after[0] == state[0] and np.array_equal(after[1], state[1]) and after[2:] == state[2:]
    assert iqm(scores, reps=200, seed=5) == first
    assert iqm(scores, reps=200, seed=6)["a"] != first["a"]
    # each policy is bootstrapped on its own: another policy in the table changes nothing
    assert iqm({"b": scores["b"]}, reps=200, seed=5)["b"] == first["b"]
    assert iqm({"x": SCORES * 2, **scores}, reps=200, seed=5)["a"] == first["a"]


def test_probability_of_improvement_equals_a_hand_computation():
    x = SCORES
    y = np.array([[0.8, 0.0, 0.6, 1.5]])
    # per episode, the share of (x run, y run) pairs with x > y, ties counting a half
    by_hand = np.mean(
        [np.mean((x[:, m, None] > y[None, :, m]) + 0.5 * (x[:, m, None] == y[None, :, m]))
         for m in range(4)]
    )  # fmt: skip
    assert by_hand == pytest.approx(np.mean([(1 + 0.5 + 0) / 3, 2 / 3, 0.5 / 3, 0.0]))
    got = probability_of_improvement(x, y, reps=300)
    assert got.value == pytest.approx(by_hand, abs=1e-15)
    assert got.value == pytest.approx(float(metrics.probability_of_improvement(x, y)), abs=1e-15)
    assert got.low <= got.value <= got.high and 0.0 <= got.low and got.high <= 1.0
    reverse = probability_of_improvement(y, x, reps=300)
    assert got.value + reverse.value == pytest.approx(1.0)
    assert probability_of_improvement(x, x, reps=100) == (0.5, 0.5, 0.5)
    # two single runs on 60 episodes: 45 won, 15 lost; the interval resamples the episodes
    a = np.arange(60.0)
    b = a + np.where(np.arange(60) < 45, -1.0, 1.0)
    single = probability_of_improvement(a, b, reps=500)
    assert single.value == 0.75 and single.low < 0.75 < single.high
    assert single.high - single.low == pytest.approx(
        2 * 1.96 * math.sqrt(0.75 * 0.25 / 60), rel=0.3
    )


def test_performance_profiles_equal_a_hand_computation():
    tau = np.array([-0.5, 0.0, 0.55, 1.0, 1.3])
    (profile, band) = performance_profiles({"p": SCORES}, tau, reps=200)["p"]
    by_hand = [np.mean(SCORES > t) for t in tau]
    np.testing.assert_allclose(profile, by_hand, atol=1e-15)
    assert band.shape == (2, 5) and np.all(band[0] <= profile + 1e-12)
    assert np.all(profile <= band[1] + 1e-12)
    default = performance_profiles({"p": SCORES}, reps=50)["p"][0]
    assert default.shape == TAU.shape and TAU[0] == -1.0 and TAU[-1] == 1.5


def test_performance_profile_figure_is_a_png_with_the_same_bytes_every_time(tmp_path):
    scores = {"floor": np.zeros((1, 30)), "policy": np.linspace(-0.2, 1.1, 60).reshape(2, 30)}
    path = performance_profile_figure(scores, tmp_path / "fig" / "profile.png", reps=100)
    again = performance_profile_figure(scores, tmp_path / "again.png", reps=100)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert data == again.read_bytes()
    with pytest.raises(ValueError, match="at least one policy"):
        performance_profile_figure({}, tmp_path / "none.png")
    assert not (tmp_path / "none.png").exists()


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: iqm({"p": [[0.1, math.nan]]}), "scores of 'p' must be finite"),
        (lambda: iqm({"p": np.zeros((2, 2, 2))}), r"\(episodes,\) or \(runs, episodes\)"),
        (lambda: iqm({"p": []}), r"\(episodes,\) or \(runs, episodes\)"),
        (lambda: iqm({"p": ["a"]}), "must be real numbers"),
        (lambda: iqm({"p": SCORES}, reps=0), "reps must be an integer >= 1"),
        (lambda: run_iqms([[0.1, math.nan]], "p"), "scores of 'p' must be finite"),
        (lambda: iqm({"p": SCORES}, confidence=1.0), r"confidence must be .* in \(0, 1\)"),
        (lambda: iqm({"p": SCORES}, seed=-1), "seed must be an integer"),
        (lambda: probability_of_improvement(SCORES, SCORES[:, :3]), "same episodes"),
        (lambda: performance_profiles({"p": SCORES}, [0.5, 0.2]), "finite increasing"),
        (lambda: performance_profiles({"p": SCORES}, [0.0, math.inf]), "finite increasing"),
    ],
)
def test_aggregates_refuse_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_learning_curves_are_rliables_iqm_per_point_with_the_seeds_counted(tmp_path):
    from ballbeam_gym.lab.aggregates import learning_curve_figure, learning_curves

    rng = np.random.default_rng(3)
    seeds, episodes, points = 5, 12, 4
    J = (
        rng.uniform(0.001, 0.02, (seeds, points, episodes))
        / np.arange(1, points + 1)[None, :, None]
    )
    logs = {
        "fam": [
            [{"training_env_s": 100.0 * (k + 1), "J": J[s, k].tolist()} for k in range(points)]
            for s in range(seeds)
        ]
    }
    (curve,) = learning_curves(logs, reps=300, seed=1).values()
    assert curve.seeds == seeds and curve.env_s.tolist() == [100.0, 200.0, 300.0, 400.0]
    for k in range(points):
        flat = np.sort(J[:, k, :].ravel())
        n = flat.size  # 60: the IQM is the mean of the middle half (rliable: trimmed 25 % a side)
        assert curve.value[k] == pytest.approx(flat[n // 4 : n - n // 4].mean(), rel=1e-12)
        assert curve.low[k] <= curve.value[k] <= curve.high[k]
    assert np.all(np.diff(curve.value) < 0)  # the constructed curve improves
    again = learning_curves(logs, reps=300, seed=1)["fam"]
    assert np.array_equal(again.low, curve.low)  # seeded
    path = learning_curve_figure({"fam": curve}, tmp_path / "curve.png")
    assert path.stat().st_size > 1000
    bad = {"fam": [logs["fam"][0], logs["fam"][1][:-1]]}
    with pytest.raises(ValueError, match="different env-seconds"):
        learning_curves(bad)


def test_the_learning_curve_script_reads_a_training_folder(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    rng = np.random.default_rng(0)
    for seed in range(2):
        (tmp_path / "run" / str(seed)).mkdir(parents=True)
        log = [{"training_env_s": 2000.0 * (k + 1), "J": rng.uniform(0.005, 0.02, 6).tolist()}
               for k in range(3)]  # fmt: skip
        (tmp_path / "run" / str(seed) / "validation.json").write_text(json.dumps(log))
    done = subprocess.run(
        [sys.executable, "scripts/learning_curves.py", f"fam={tmp_path / 'run'}", "--out",
         str(tmp_path / "lc.png")],
        cwd=root, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "## fam (2 seeds)" in done.stdout and (tmp_path / "lc.png").stat().st_size > 1000
    assert done.stdout.count("\n| ") == 3 + 1  # the header row and one row per evaluation
    # a family trained one seed per run: the same name again adds that folder's seeds
    (tmp_path / "one" / "2").mkdir(parents=True)
    (tmp_path / "one" / "2" / "validation.json").write_text(json.dumps(log))
    merged = subprocess.run(
        [sys.executable, "scripts/learning_curves.py", f"fam={tmp_path / 'run'}",
         f"fam={tmp_path / 'one'}", "--out", str(tmp_path / "lc.png")],
        cwd=root, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert merged.returncode == 0, merged.stderr
    assert "## fam (3 seeds)" in merged.stdout
    twice = subprocess.run(
        [sys.executable, "scripts/learning_curves.py", f"fam={tmp_path / 'one'}",
         f"fam={tmp_path / 'one'}", "--out", str(tmp_path / "lc.png")],
        cwd=root, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert twice.returncode == 2 and "seed 2 is in" in twice.stderr


def test_scored_logs_put_each_cost_between_its_episodes_floor_and_oracle():
    from ballbeam_gym.lab.aggregates import scored_logs

    floor = np.array([0.010, 0.020, 0.030, 0.040])
    oracle = np.array([0.002, 0.004, 0.006, 0.008])
    # the trainer runs the episodes sorted by index: J is for episodes 1 and 3, in that order
    runs = [[{"training_env_s": 10.0, "J": [0.004, 0.040]}]]
    (scored,) = scored_logs(runs, [[3, 1]], floor, oracle)
    assert scored[0]["score"] == pytest.approx([(0.020 - 0.004) / 0.016, 0.0])
    assert scored[0]["J"] == [0.004, 0.040] and "score" not in runs[0][0]
    with pytest.raises(ValueError, match=r"holds 2 costs for 3 episodes"):
        scored_logs(runs, [[0, 1, 2]], floor, oracle)
    with pytest.raises(ValueError, match=r"outside the suite's 4 episodes"):
        scored_logs(runs, [[1, 9]], floor, oracle)


def test_the_learning_curve_script_scores_against_the_stored_validation_oracle(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    from ballbeam_gym.lab.oracle import stored_costs
    from ballbeam_gym.lab.suites import get_suite

    root = Path(__file__).resolve().parents[1]
    floor, oracle = stored_costs(get_suite("validation"))
    indices = [0, 10, 3]
    for seed in range(2):
        folder = tmp_path / "run" / str(seed)
        folder.mkdir(parents=True)
        log = [{"training_env_s": 100.0 * (k + 1), "J": [float(floor[i]) for i in sorted(indices)]}
               for k in range(2)]  # fmt: skip
        log[1]["J"] = [float(oracle[i]) for i in sorted(indices)]  # the second: as the oracle
        (folder / "validation.json").write_text(json.dumps(log))
        meta = {"validation_episodes": indices, "evaluations": 2, "validation_env_s": 120.0}
        (folder / "policy.json").write_text(json.dumps(meta))
    command = [sys.executable, "scripts/learning_curves.py", f"fam={tmp_path / 'run'}", "--score",
               "--out", str(tmp_path / "lc.png")]  # fmt: skip
    done = subprocess.run(command, cwd=root, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "| 100 | 0.000 | [0.000, 0.000] |" in done.stdout
    assert "| 200 | 1.000 | [1.000, 1.000] |" in done.stdout
    meta["validation_env_s"] = 3.0  # shortened validation episodes: the oracle does not apply
    (tmp_path / "run" / "1" / "policy.json").write_text(json.dumps(meta))
    done = subprocess.run(command, cwd=root, capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "were shortened" in done.stderr
