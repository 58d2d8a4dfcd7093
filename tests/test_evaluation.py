import csv
import dataclasses
import json
import math
import runpy
from pathlib import Path

import numpy as np
import pytest
from ballbeam_gym.controllers import LQR, TSFADSC
from ballbeam_gym.controllers.tuned import write_tuned

from ballbeam_gym.disturbances import CASE4_DISTURBANCE, NoDisturbance, Pulse
from ballbeam_gym.lab import runner
from ballbeam_gym.lab.executors import ProcessExecutor, SerialExecutor
from ballbeam_gym.lab.experiments import (
    CSV_COLUMNS,
    EPISODE_KEYS,
    sweep,
    sweep_episodes,
    sweep_summary,
)
from ballbeam_gym.lab.leaderboard import LEADERBOARD_COLUMNS
from ballbeam_gym.lab.metrics import (
    BAND_M,
    high_frequency_fraction,
    metrics,
    settling_time,
    total_variation_rate,
)
from ballbeam_gym.lab.outputs import MARKER, RECORD
from ballbeam_gym.lab.resolve import resolve_policy
from ballbeam_gym.lab.rollout import Trajectory, rollout, rollout_batch
from ballbeam_gym.lab.suites import Episode, get_suite

ROOT = Path(__file__).resolve().parents[1]
#: A quick look at the paper suite: two policies, 1 s episodes, no figures, no timing.
COMPARE = ["--suite", "paper", "--policy", "tsfadsc", "lqr", "--seconds", "1", "--no-figures",
           "--no-timing"]  # fmt: skip
TABLES = ("scorecard.csv", "pairs.csv", "episodes.csv", "metrics.csv")


def _trajectory(time, x1, target=0.2, u=None, disturbance=None, terminated=False, f=None, x3=None):
    n = len(time)
    states = np.zeros((n, 4))
    states[:, 0] = x1
    if x3 is not None:
        states[:, 2] = x3
    return Trajectory(
        time=np.asarray(time, dtype=float),
        states=states,
        inputs=np.zeros(n) if u is None else np.asarray(u, dtype=float),
        observations=np.zeros((n, 5)),
        target=np.full(n, target),
        beam_on_stop=np.zeros(n, dtype=bool),
        disturbance=np.zeros(n),
        diagnostics={} if f is None else {"f": np.asarray(f, dtype=float)},
        terminated=terminated,
        truncated=not terminated,
        info={"disturbance": disturbance or NoDisturbance(), "dt": float(time[1] - time[0])},
    )


def test_settling_time_and_overshoot_of_a_second_order_step_response():
    """e(t) = e0 exp(-zeta wn t) [cos(wd t) + zeta/sqrt(1-zeta^2) sin(wd t)]: known overshoot and envelope."""
    zeta, wn, e0 = 0.3, 4.0, 0.18
    t = np.arange(0.0, 20.0, 1e-4)
    wd = wn * math.sqrt(1 - zeta**2)
    e = (
        e0
        * np.exp(-zeta * wn * t)
        * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    )
    m = metrics(_trajectory(t, 0.2 + e))
    # Overshoot of a second-order system: exp(-zeta pi / sqrt(1 - zeta^2)) of the step.
    assert m["overshoot_m"] == pytest.approx(
        e0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-4
    )
    # The 2 % band is left for good at a local extremum of |e| at or just below 2 % of e0: the
    # settling time lies within half a period before the envelope's 2 % time.
    envelope = math.log(1 / (0.02 * math.sqrt(1 - zeta**2))) / (zeta * wn)
    assert envelope - math.pi / wd <= m["settling_time_s"] <= envelope
    assert m["success"]


def test_settling_time_of_a_first_order_decay_is_exact():
    t = np.arange(0.0, 10.0, 1e-4)
    tau = 0.5
    m = metrics(_trajectory(t, 0.2 + 0.18 * np.exp(-t / tau)))
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50.0), abs=2e-4)
    assert m["overshoot_m"] == 0.0


def test_steady_state_error_of_a_constant_offset():
    t = np.arange(0.0, 20.0, 1e-3)
    m = metrics(_trajectory(t, np.full_like(t, 0.2 + 0.007)))
    assert m["steady_state_error_m"] == pytest.approx(0.007, rel=1e-12)
    assert not m["success"] and math.isinf(m["settling_time_s"])


def test_iae_and_ise_of_a_ramp():
    t = np.linspace(0.0, 2.0, 2001)
    m = metrics(_trajectory(t, 0.2 + 0.05 * t))
    assert m["iae"] == pytest.approx(0.05 * 2.0**2 / 2, rel=1e-9)
    assert m["ise"] == pytest.approx(0.05**2 * 2.0**3 / 3, rel=1e-5)


def test_voltage_energy_angle_and_f_metrics():
    t = np.linspace(0.0, 1.0, 1001)
    u = 3.0 * np.sin(2 * np.pi * t)
    f = 1.5 * np.sin(np.pi * t)  # |f| > 1 for 1/6 < t < 5/6 (sin > 2/3)
    m = metrics(_trajectory(t, np.full_like(t, 0.2), u=u, f=f, x3=0.05 * t))
    assert m["max_abs_voltage_v"] == pytest.approx(3.0, rel=1e-6)
    assert m["control_energy"] == pytest.approx(4.5, rel=1e-6)
    assert m["max_abs_beam_angle_rad"] == pytest.approx(0.05)
    assert m["max_abs_f"] == pytest.approx(1.5, rel=1e-6)
    assert m["time_f_infeasible_s"] == pytest.approx(1 - 2 * math.asin(2 / 3) / math.pi, abs=2e-3)


def test_disturbance_peak_and_recovery():
    t = np.arange(0.0, 20.0, 1e-3)
    e = np.where(t < 10.0, 0.0, 0.04 * np.exp(-(t - 10.0) / 0.4) * (t >= 10.0))
    m = metrics(_trajectory(t, 0.2 + e, disturbance=Pulse(10.0, 0.1, 0.03)), band=BAND_M)
    assert m["disturbance_peak_m"] == pytest.approx(0.04, rel=1e-6)
    assert m["recovery_time_s"] == pytest.approx(0.4 * math.log(0.04 / BAND_M), abs=2e-3)
    assert m["settling_time_s"] == 0.0  # it never left the band before the disturbance


def test_settling_time_function():
    t = np.arange(5.0)
    assert settling_time(t, np.array([1.0, 1.0, 0.0, 0.0, 0.0]), 0.5) == 2.0
    assert math.isinf(settling_time(t, np.array([0.0, 0.0, 0.0, 0.0, 1.0]), 0.5))
    assert settling_time(t, np.zeros(5), 0.5) == 0.0


def test_rollout_batch_rows_equal_single_rollouts():
    cases = [1, 2, 3, 4]
    batch = rollout_batch(TSFADSC(), 4, options={"case": cases}, episode_seconds=11.0)
    for case, traj in zip(cases, batch, strict=True):
        single = rollout(TSFADSC(), case=case, episode_seconds=11.0)
        assert traj.time.shape == single.time.shape
        np.testing.assert_allclose(traj.states, single.states, rtol=0, atol=1e-12)
        np.testing.assert_allclose(traj.inputs, single.inputs, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(traj.diagnostics["rho1"], single.diagnostics["rho1"], atol=1e-12)


def test_rollout_records_terminations():
    class FullDown:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.full((1,), -12.0, dtype=np.float32), None

    traj = rollout(FullDown(), x0=[0.3, 0, 0, 0])
    assert traj.terminated and not traj.truncated and traj.states[-1, 0] > 0.4
    assert len(traj.time) == len(traj.inputs) == len(traj.states)


def _shortened(name, seconds):
    suite = get_suite(name)
    short = tuple(dataclasses.replace(e, seconds=seconds) for e in suite.episodes)
    return dataclasses.replace(suite, version=f"{suite.version}-{seconds:g}s", episodes=short)


def _compare_main():
    return runpy.run_path(str(ROOT / "scripts" / "compare.py"), run_name="not_main")["main"]


# --- smoothness of the voltage -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("amplitude", "frequency"), [(3.0, 1.0), (2.0, 50.0), (0.5, 7.0), (12.0, 0.5)]
)
def test_total_variation_rate_of_a_sine_is_4_a_f(amplitude, frequency):
    t = np.arange(4001) * 1e-3  # 4 s at 1 kHz: whole periods
    u = 1.5 + amplitude * np.sin(2 * np.pi * frequency * t)
    assert total_variation_rate(t, u) == pytest.approx(4 * amplitude * frequency, rel=0.01)


def test_high_frequency_fraction_of_closed_form_signals():
    t = np.arange(4000) * 1e-3  # 4 s at 1 kHz, an integer number of periods of every sine below

    def sine(f, a=1.0):
        return a * np.sin(2 * np.pi * f * t)

    assert high_frequency_fraction(3.0 + sine(50.0), 1e-3) == pytest.approx(1.0, abs=1e-9)
    assert high_frequency_fraction(3.0 + sine(1.0), 1e-3) == pytest.approx(0.0, abs=1e-9)
    # power splits as the squared amplitudes: 2^2 / (1^2 + 2^2) above the 10 Hz cut-off
    assert high_frequency_fraction(sine(1.0) + sine(40.0, 2.0), 1e-3) == pytest.approx(
        0.8, abs=1e-9
    )
    for constant in (0.0, 0.1, -7.77, 12.0):
        assert high_frequency_fraction(np.full(len(t), constant), 1e-3) == 0.0
        assert total_variation_rate(t, np.full(len(t), constant)) == 0.0
    assert high_frequency_fraction(sine(1.0)[:3], 1e-3) is None  # too short
    assert (
        high_frequency_fraction(sine(1.0)[::50], 0.05) is None
    )  # 10 Hz Nyquist: blind above 10 Hz
    assert total_variation_rate(t[:1], t[:1]) == 0.0


def test_smoothness_metrics_of_a_trajectory_and_of_a_subsampled_one():
    t = np.arange(4001) * 1e-3
    u = 2.0 * np.sin(2 * np.pi * 50.0 * t)
    m = metrics(_trajectory(t, np.full_like(t, 0.2), u=u))
    assert m["voltage_tv_per_s"] == pytest.approx(400.0, rel=0.01)
    assert m["voltage_hf_fraction"] == pytest.approx(1.0, abs=1e-6)
    assert m["max_abs_voltage_v"] == pytest.approx(2.0, rel=1e-6)
    calm = metrics(_trajectory(t, np.full_like(t, 0.2), u=np.full_like(t, 1.2)))
    assert calm["voltage_tv_per_s"] == 0.0 and calm["voltage_hf_fraction"] == 0.0
    subsampled = _trajectory(t, np.full_like(t, 0.2), u=u)
    subsampled.info["record_every"] = 20
    m = metrics(subsampled)
    assert m["voltage_tv_per_s"] is None and m["voltage_hf_fraction"] is None  # chatter is hidden


# --- the runner ---------------------------------------------------------------------------------------
def test_batched_runs_give_case_episodes_their_own_ball_and_disturbance():
    pulse = {"kind": "pulse", "start": 0.01, "duration": 0.01, "magnitude": 0.01}
    episodes = [
        Episode(0, case=4, seconds=0.1),
        Episode(1, case=1, disturbance=pulse, seconds=0.1),  # the same group as case 4
        Episode(2, case=3, seconds=0.1),
        Episode(3, case=1, ball="small", seconds=0.1),  # the same group as case 3
    ]
    batched = runner.run_episodes(LQR(), episodes, record=True)
    single = runner.run_episodes(LQR(), episodes, record=True, batched=False)
    assert batched[0].trajectory.info["disturbance"] == CASE4_DISTURBANCE
    assert batched[2].trajectory.info["ball"]["mass"] == 0.0217  # the small ball of case 3
    for a, b in zip(batched, single, strict=True):
        assert a.trajectory.info["ball"] == b.trajectory.info["ball"]
        assert a.trajectory.info["disturbance"] == b.trajectory.info["disturbance"]
        np.testing.assert_allclose(a.trajectory.states, b.trajectory.states, rtol=0, atol=1e-12)
        assert a.metrics == b.metrics


def test_evaluate_gives_the_same_results_on_every_executor():
    tracking = _shortened("tracking", 0.5)
    few = dataclasses.replace(
        tracking, episodes=tracking.episodes[10:14] + tracking.episodes[20:23]
    )
    suites = [_shortened("paper", 0.5), few]  # sim and rig; sines, squares and a ramp
    specs = ["tsfadsc", "lqr"]
    batched = {"lqr": False}  # lqr's episodes one per task
    serial = runner.evaluate(specs, suites, executor=SerialExecutor(), batched=batched)
    pooled = runner.evaluate(specs, suites, executor=ProcessExecutor(2), batched=batched)
    assert list(serial) == list(pooled) == [(p, s.name) for p in specs for s in suites]
    for (spec, name), results in serial.items():
        suite = next(s for s in suites if s.name == name)
        assert [r.index for r in results] == [e.index for e in suite.episodes]
        assert [r.metrics for r in results] == [r.metrics for r in pooled[(spec, name)]]


def test_evaluate_runs_what_the_spec_names_now(tmp_path):
    tiny = dataclasses.replace(
        _shortened("paper", 0.3), episodes=(Episode(0, case=1, seconds=0.3),)
    )
    path = tmp_path / "smc-x.json"
    energies = []
    for pole in (3.0, 6.0):
        write_tuned(path, "smc", {"pole": pole}, {})
        (result,) = runner.evaluate([str(path)], [tiny])[(str(path), "paper")]
        energies.append(result.metrics["control_energy"])
    (fresh,) = runner.run_episodes(resolve_policy(str(path)), list(tiny.episodes))
    assert energies[1] == fresh.metrics["control_energy"] != energies[0]


@pytest.mark.slow
def test_evaluate_on_a_local_ray_instance_gives_the_serial_results():
    ray = pytest.importorskip("ray")
    from ballbeam_gym.lab.executors import RayExecutor

    suites, specs = [_shortened("paper", 0.5)], ["tsfadsc", "lqr"]
    serial = runner.evaluate(specs, suites, batched={"lqr": False})
    try:
        executor = RayExecutor(address=None, num_cpus=2)
        remote = runner.evaluate(specs, suites, executor=executor, batched={"lqr": False})
    finally:
        ray.shutdown()
    assert list(remote) == list(serial)
    for key, results in serial.items():
        assert [r.metrics for r in results] == [r.metrics for r in remote[key]]


# --- scripts/compare.py -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """compare.py run twice, on one worker and on two."""
    tmp = tmp_path_factory.mktemp("compare")
    main = _compare_main()
    for jobs in ("1", "2"):
        assert main([*COMPARE, "--out", str(tmp / f"jobs{jobs}"), "--jobs", jobs]) == 0
    return tmp


def test_compare_writes_the_same_bytes_on_one_and_on_two_workers(compared):
    for name in TABLES:
        assert (compared / "jobs1" / name).read_bytes() == (compared / "jobs2" / name).read_bytes()
    short = _shortened("paper", 1.0)
    with (compared / "jobs1" / "scorecard.csv").open() as f:
        scorecard = list(csv.DictReader(f))
    assert list(scorecard[0]) == list(LEADERBOARD_COLUMNS)
    assert sorted(r["policy"] for r in scorecard) == ["lqr", "tsfadsc"]
    assert {r["suite_version"] for r in scorecard} == {"1-1s"}  # not the published version
    # no oracle stored for a shortened suite: ranks and J, no normalised score
    assert {r["iqm_score"] for r in scorecard} == {""}
    assert {r["episodes"] for r in scorecard} == {"8"}
    with (compared / "jobs1" / "metrics.csv").open() as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == CSV_COLUMNS
        assert len(list(reader)) == 2 * 8
    with (compared / "jobs1" / "episodes.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 2 * 8
    assert "# Reproduction report" in (compared / "jobs1" / "report.md").read_text()
    for jobs in ("1", "2"):
        record = json.loads((compared / f"jobs{jobs}" / RECORD).read_text())
        assert record["complete"] is True
        assert record["suites"]["paper"] == {
            "version": "1-1s", "fingerprint": short.fingerprint(), "episodes": 8
        }  # fmt: skip
        assert [(p["label"], p["kind"]) for p in record["policies"]] == [
            ("tsfadsc", "builtin"), ("lqr", "builtin")
        ]  # fmt: skip


def test_a_second_compare_run_replaces_the_first(compared):
    out = compared / "jobs1"
    before = sorted(p.name for p in out.iterdir())
    assert _compare_main()([*COMPARE, "--out", str(out), "--jobs", "1"]) == 0
    assert sorted(p.name for p in out.iterdir()) == before and (out / MARKER).is_file()
    for name in TABLES:
        assert (out / name).read_bytes() == (compared / "jobs2" / name).read_bytes()
    assert sorted(p.name for p in compared.iterdir()) == ["jobs1", "jobs2"]  # no temp folders


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "{file}"], "is an existing file"),
        (["--seconds", "0"], "must be a finite number > 0"),
        (["--seconds", "nan"], "must be a finite number > 0"),
        (["--jobs", "0"], "must be an integer >= 1"),
        (["--policy", "tsfadsc", "no_such_policy"], "is not a built-in name"),
        (["--policy", "missing/model.zip"], "does not exist"),
        (["--policy", "a=lqr", "a=tsfadsc"], "labels must be unique"),
        (["--suite", "nope"], "invalid choice"),
    ],
)
def test_compare_refuses_bad_arguments_before_any_episode(
    args, message, tmp_path, monkeypatch, capsys
):
    def no_episodes(*args, **kwargs):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(runner, "evaluate", no_episodes)
    (tmp_path / "a_file").write_text("x")
    argv = ["--out", str(tmp_path / "out"), "--policy", "lqr", "--seconds", "1", "--no-timing"]
    argv += [a.format(file=tmp_path / "a_file") for a in args]
    with pytest.raises(SystemExit) as exit_:
        _compare_main()(argv)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists() and (tmp_path / "a_file").read_text() == "x"


def test_compare_with_seconds_leaves_later_evaluations_on_the_published_suite(
    tmp_path, monkeypatch
):
    argv = ["--suite", "paper", "--policy", "lqr", "--seconds", "0.2", "--no-figures",
            "--no-timing", "--jobs", "1", "--out", str(tmp_path / "x")]  # fmt: skip
    assert _compare_main()(argv) == 0
    seconds = []

    def measure(policy, episodes, **kwargs):
        seconds.extend(e.seconds for e in episodes)
        return [runner.EpisodeResult(e.index, {}) for e in episodes]

    monkeypatch.setattr(runner, "run_episodes", measure)
    runner.evaluate(["lqr"], ["paper"])
    assert seconds == [20.0] * 8


@pytest.mark.slow
def test_compare_draws_the_papers_figures(tmp_path):
    argv = ["--policy", "tsfadsc", "dsc", "--seconds", "0.5", "--no-timing", "--jobs", "1",
            "--out", str(tmp_path)]  # fmt: skip
    assert _compare_main()(argv) == 0
    for case in (1, 2, 3, 4):
        for mode in ("sim", "rig"):
            for kind in ("ball", "beam", "voltage", "f"):
                path = tmp_path / "figures" / f"case{case}_{mode}_{kind}.png"
                assert path.is_file() and path.stat().st_size > 10_000


# --- the sweep ----------------------------------------------------------------------------------------
def test_sweep_is_reproducible_and_its_intervals_contain_the_rates():
    episodes = sweep_episodes(20, seed=1)
    assert episodes == sweep_episodes(20, seed=1) != sweep_episodes(20, seed=2)
    rows = sweep(["tsfadsc"], 20, seed=1)
    assert sweep(["tsfadsc"], 20, seed=1) == rows
    assert list(rows) == ["tsfadsc"] and len(rows["tsfadsc"]) == 20
    for row, drawn in zip(rows["tsfadsc"], episodes, strict=True):
        assert {k: row[k] for k in EPISODE_KEYS} == drawn
        assert isinstance(row["success"], bool) and isinstance(row["terminated"], bool)
    ok = [r["success"] for r in rows["tsfadsc"]]
    summary = sweep_summary(rows["tsfadsc"], np.linspace(0.0, 0.016, 5))
    assert summary["n"] == 20 and summary["success"] == np.mean(ok)
    assert summary["low"] <= summary["success"] <= summary["high"]
    assert sum(b[2] for b in summary["bins"]) == 20
    for _, _, m, rate, low, high in summary["bins"]:
        if m:
            assert low <= rate <= high


def test_a_policy_run_alone_is_split_so_that_every_worker_gets_a_share():
    """240 episodes in groups of 191 and 49: one or two policies on 2 workers at most 120 per
    task; on 1 worker, or with enough tasks to go round (four policies), up to 200 rows."""

    class Recording(SerialExecutor):
        def __init__(self, workers):
            self.workers, self.sizes = workers, []

        def map(self, fn, tasks, on_result=None):
            self.sizes.append(sorted((len(t[1]) for t in tasks), reverse=True))
            return super().map(fn, tasks, on_result)

    suite = get_suite("test")
    short = dataclasses.replace(
        suite, episodes=tuple(dataclasses.replace(e, seconds=0.05) for e in suite.episodes)
    )
    results = {}
    for workers in (1, 2):
        executor = Recording(workers)
        results[workers] = runner.evaluate(["lqr"], [short], executor=executor)
        assert sum(executor.sizes[0]) == len(suite.episodes)
        if workers == 1:
            assert executor.sizes[0] == [191, 49]
        else:
            assert max(executor.sizes[0]) <= 120 and executor.sizes[0] == [120, 71, 49]
    one, two = results[1][("lqr", "test")], results[2][("lqr", "test")]
    assert [r.metrics for r in one] == [r.metrics for r in two]
    executor = Recording(2)
    both = runner.evaluate(["lqr", "smc"], [short], executor=executor)
    assert executor.sizes[0] == [120, 120, 71, 71, 49, 49]
    executor = Recording(2)
    four = runner.evaluate(["lqr", "smc", "dsc", "tsfadsc"], [short], executor=executor)
    assert executor.sizes[0] == [191] * 4 + [49] * 4
    for run in (both, four):
        assert [r.metrics for r in run[("lqr", "test")]] == [r.metrics for r in one]
