import runpy
from pathlib import Path

import numpy as np
import pytest
from ballbeam_gym.controllers import CONTROLLERS

from ballbeam_gym.lab.cost import episode_cost
from ballbeam_gym.lab.executors import ProcessExecutor
from ballbeam_gym.lab.suites import get_suite
from ballbeam_gym.lab.tuning import TUNING_SEED, objective, tune, tuning_episodes
from ballbeam_gym.space import build_kwargs, space_bounds

optuna = pytest.importorskip("optuna")
ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "name", sorted(n for n, c in CONTROLLERS.items() if getattr(c, "search_space", None))
)
def test_every_search_space_builds_a_valid_controller_at_its_bounds(name):
    cls = CONTROLLERS[name]
    points = space_bounds(cls.search_space)
    if name == "nmpc":  # each NMPC builds a CasADi solver: its horizon's bounds and one more point
        pytest.importorskip("casadi")
        points = [p for p in points if p["horizon"] in (8, 30)][:2] + points[2:3]
    obs = np.array([0.3, 0.0, 0.01, 0.0, 0.2], dtype=np.float32)
    for point in points:
        ctrl = cls(**build_kwargs(cls, cls.search_space, point))
        u, _ = ctrl.predict(obs)
        assert u.shape == (1,) and np.isfinite(u).all()
    with pytest.raises(ValueError, match="outside"):
        d = cls.search_space[0]
        build_kwargs(cls, cls.search_space, {d.name: d.high * 2 + 1})
    with pytest.raises(ValueError, match="unknown dimension"):
        build_kwargs(cls, cls.search_space, {"nope": 1.0})


def test_the_tuning_episodes_are_the_one_distribution_and_no_benchmark_split_replays_them():
    from ballbeam_gym.lab.distribution import draw_episodes

    episodes = tuning_episodes()
    assert episodes == tuning_episodes() and len(episodes) == 40
    drawn = draw_episodes(40, seed=TUNING_SEED)
    assert [(e.x0, e.ball, e.target, e.disturbance) for e in episodes] == [
        (e.x0, e.ball, e.target, e.disturbance) for e in drawn
    ]
    tuning = {(e.x0, repr(e.target)) for e in episodes}
    for suite in ("validation", "test", "stress", "holdout"):
        assert not tuning & {(e.x0, repr(e.target)) for e in get_suite(suite).episodes}, suite


def test_the_objective_is_the_mean_cost_every_policy_is_scored_by():
    good = {
        "iae": 0.08, "time_on_stop_s": 0.0, "voltage_tv_per_s": 40.0, "terminated": False,
        "duration_s": 20.0,
    }  # fmt: skip
    fails = {**good, "iae": 0.01, "terminated": True, "duration_s": 5.0}  # the ball lost at 5 s
    assert objective([good] * 40) < objective([good] * 39 + [fails])
    assert objective([good, fails]) == pytest.approx(
        (episode_cost(good, 20.0) + episode_cost(fails, 20.0)) / 2
    )
    assert objective([good]) == pytest.approx(episode_cost(good, 20.0))


def _short_study(storage, seed, trials, name="smc"):
    return tune(
        "smc", trials=trials, storage=storage, study_name=name, seed=seed, episodes=4, batches=2,
        seconds=1.0,
    )  # fmt: skip


def test_a_study_in_sqlite_resumes_and_a_seeded_study_repeats_its_trials(tmp_path):
    url = f"sqlite:///{tmp_path / 'tune.db'}"
    study = _short_study(url, seed=3, trials=3)
    first = [t.params for t in study.trials]
    assert len(first) == 3 and all(t.user_attrs["episode_seconds"] > 0 for t in study.trials)
    resumed = _short_study(url, seed=3, trials=2)
    assert len(resumed.trials) == 5 and [t.params for t in resumed.trials[:3]] == first
    assert resumed.trials[3].params != first[0]  # the resumed sampler does not replay its start
    again = _short_study(f"sqlite:///{tmp_path / 'other.db'}", seed=3, trials=3)
    assert [t.params for t in again.trials] == first
    values = [t.value for t in again.trials]
    assert values == [t.value for t in study.trials[:3]]


@pytest.mark.slow  # 33 s; the SQLite storage's test above stays in the default run
def test_a_journal_storage_and_the_budget(tmp_path):
    url = f"journal:{tmp_path / 'tune.log'}"
    study = tune("lqr", trials=50, storage=url, study_name="lqr", seed=0, episodes=2, batches=1,
                 seconds=1.0, budget=6.0)  # fmt: skip
    spent = sum(t.user_attrs["episode_seconds"] for t in study.trials)
    assert 6.0 <= spent < 6.0 + 2.0 and len(study.trials) == 3


def test_the_tune_script_exports_a_configuration_that_loads_by_path(tmp_path):
    from ballbeam_gym.lab.resolve import resolve_policy

    main = runpy.run_path(str(ROOT / "scripts" / "tune.py"), run_name="not_main")["main"]
    out = tmp_path / "smc-quick.json"
    args = ["--policy", "smc", "--trials", "2", "--storage", f"sqlite:///{tmp_path / 't.db'}",
            "--episodes", "2", "--batches", "1", "--seconds", "0.5", "--jobs", "1",
            "--export", str(out)]  # fmt: skip
    assert main(args) == 0
    policy = resolve_policy(str(out))
    assert policy.kind == "tuned-configuration" and policy.provenance["provenance"]["trials"] == 2
    assert policy.provenance["provenance"]["commands"][0].startswith("ballbeam-tune")
    with pytest.raises(SystemExit):
        main(["--policy", "sac", "--trials", "1"])  # not a tunable controller


@pytest.fixture(scope="module")
def ray_executor():
    ray = pytest.importorskip("ray")
    from ballbeam_gym.lab.executors import RayExecutor

    executor = RayExecutor(address=None, num_cpus=2)
    yield executor
    ray.shutdown()


def test_ray_runs_a_sweep_and_a_compare_that_equal_the_process_pools_byte_for_byte(
    tmp_path, ray_executor
):
    from ballbeam_gym.lab.experiments import sweep

    pool = sweep(["tsfadsc", "lqr"], 6, seed=2, executor=ProcessExecutor(2))
    remote = sweep(["tsfadsc", "lqr"], 6, seed=2, executor=ray_executor)
    assert pool == remote
    main = runpy.run_path(str(ROOT / "scripts" / "compare.py"), run_name="not_main")["main"]
    common = ["--suite", "paper", "--policy", "tsfadsc", "lqr", "--seconds", "0.5", "--no-figures",
              "--no-timing"]  # fmt: skip
    assert main([*common, "--out", str(tmp_path / "pool"), "--jobs", "2"]) == 0
    assert main([*common, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    for name in ("scorecard.csv", "pairs.csv", "episodes.csv", "metrics.csv"):
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "ray" / name).read_bytes()


def test_ray_trains_a_family_whose_seeds_equal_each_seed_trained_alone(tmp_path, ray_executor):
    # issue 22: ballbeam-train --seeds 0-1 --executor ray trains the seeds as Ray tasks
    import json

    from ballbeam_gym.agents.train import TIMING_FIELDS, load_config, train, train_seed

    cfg = load_config("ppo")
    cfg.update(n_envs=2, eval_freq=128)
    cfg["algo_kwargs"] = {**cfg["algo_kwargs"], "n_steps": 64, "batch_size": 64, "n_epochs": 1}
    short = {"timesteps": 256, "validation_seconds": 0.5}
    stems = train(cfg, [0, 1], tmp_path / "ray", executor=ray_executor, **short)
    alone = train_seed(cfg, 1, tmp_path / "alone", **short)
    assert stems[1].with_suffix(".npz").read_bytes() == alone.with_suffix(".npz").read_bytes()
    meta = [json.loads(p.with_suffix(".json").read_text()) for p in (stems[1], alone)]
    for m in meta:
        for key in TIMING_FIELDS:
            m.pop(key, None)
    assert meta[0] == meta[1] and meta[0]["seed"] == 1
    assert stems[0].with_suffix(".npz").read_bytes() != alone.with_suffix(".npz").read_bytes()
