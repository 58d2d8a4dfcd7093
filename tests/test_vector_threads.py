"""The vector env's results do not depend on its kernel threads, and equal the recorded ones.

``tests/data/vector_golden.json`` holds SHA-256 digests of trajectories recorded from the code
before the kernels were reworked (issue 25). Every scenario below runs on the Numba backend with
``threads`` 1, 2 and the default, and must reproduce those bytes exactly: observations, rewards,
flags, every info and every state, step after step. Re-record only for an intended change of
results: ``python tests/test_vector_threads.py --record``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import multiprocessing
import sys
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ballbeam_gym import Pulse, RandomPulse
from ballbeam_gym.references import Sine
from ballbeam_gym.threads import available_cpus, kernel_threads, set_kernel_threads
from ballbeam_gym.vector_env import BallBeamVectorEnv

GOLDEN = Path(__file__).parent / "data" / "vector_golden.json"
#: Steps hashed into one digest: a mismatch names the first block that differs.
BLOCK = 50


def _scenarios() -> dict[str, tuple[dict[str, Any], dict[str, Any], int, float]]:
    """name -> (constructor kwargs, reset options, steps, action scale (V))."""
    return {
        # Random starts, balls, motors and pulses, short episodes: terminations, truncations and
        # autoresets.
        "random_next_step": (
            dict(
                num_envs=1024, randomize_ball=True, randomize_motor=0.1,
                x0_low=(0.01, -0.5, -0.08, -0.5), x0_high=(0.39, 0.5, 0.08, 0.5),
                episode_seconds=0.15,
                disturbance=RandomPulse(start_range=(0.0, 0.1), probability=1.0),
            ),
            {}, 300, 12.0,
        ),
        # Every model per row, frame_skip 5, the paper's cases, a moving setpoint, SAME_STEP.
        "models_same_step": (
            dict(
                num_envs=600, model=["nominal", "simplified", "fuzzy", "consistent"] * 150,
                frame_skip=5, autoreset_mode="SameStep", episode_seconds=0.4,
                target=Sine(0.2, 0.05, 0.3), disturbance=Pulse(0.05, 0.1, 0.03),
            ),
            {"case": [1, 2, 3, 4] * 150}, 200, 6.0,
        ),
        # One plant for every row, the benchmark's setting: the ball starts at rest at 0.2 m.
        "shared_plant": (
            dict(num_envs=2048, x0=(0.2, 0.0, 0.0, 0.0), episode_seconds=0.3),
            {}, 400, 4.0,
        ),
        # A handful of rows: the serial path.
        "few_rows": (
            dict(num_envs=7, ball="small", episode_seconds=0.2, autoreset_mode="SameStep"),
            {}, 400, 12.0,
        ),
    }  # fmt: skip


def _feed(h: Any, value: Any) -> None:
    if isinstance(value, dict):
        for key in sorted(value):
            h.update(key.encode())
            _feed(h, value[key])
    elif isinstance(value, tuple):
        for item in value:
            _feed(h, item)
    else:
        array = np.ascontiguousarray(value)
        h.update(str(array.dtype).encode())
        h.update(array.tobytes())


def trajectory_digests(name: str, **env_kwargs: Any) -> list[str]:
    """One SHA-256 per block of :data:`BLOCK` steps of scenario ``name`` (seeds fixed)."""
    kwargs, options, steps, scale = _scenarios()[name]
    venv = BallBeamVectorEnv(**kwargs, **env_kwargs)
    rng = np.random.default_rng(7)
    h = hashlib.sha256()
    _feed(h, venv.reset(seed=3, options=options or None))
    digests = []
    for k in range(steps):
        actions = rng.uniform(-scale, scale, size=(venv.num_envs, 1))
        if k % 3 == 0:  # float32 actions too, as policies send them
            actions = actions.astype(np.float32)
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        for value in (obs, rewards, terminated, truncated, infos, venv.state):
            _feed(h, value)
        if (k + 1) % BLOCK == 0:
            digests.append(h.hexdigest())
    return digests


NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(not NUMBA, reason="numba not installed")


def _check_against_golden(name: str, **env_kwargs: Any) -> None:
    golden = json.loads(GOLDEN.read_text())[name]
    digests = trajectory_digests(name, **env_kwargs)
    first = next((k for k, (a, b) in enumerate(zip(digests, golden, strict=True)) if a != b), None)
    assert first is None, f"{name}: steps {first * BLOCK} to {(first + 1) * BLOCK} differ"


@pytest.mark.parametrize("name", list(_scenarios()))
def test_numpy_backend_reproduces_the_recorded_trajectories(name):
    _check_against_golden(name, backend="python")


@needs_numba
@pytest.mark.parametrize("threads", [1, 2, None], ids=["1-thread", "2-threads", "default"])
@pytest.mark.parametrize("name", list(_scenarios()))
def test_numba_kernels_reproduce_the_recorded_trajectories_on_any_threads(name, threads):
    _check_against_golden(name, backend="numba", threads=threads)


@needs_numba
def test_the_default_times_both_thread_counts_and_runs_one_of_them():
    from ballbeam_gym import _numba

    venv = BallBeamVectorEnv(_numba.PARALLEL_MIN_ROWS, x0=(0.2, 0.0, 0.0, 0.0), threads=None)
    venv.reset(seed=0)
    kernel = venv._kernel
    most = kernel.choices[-1]
    used, best = [], []
    for _ in range(2 * _numba._SAMPLES + 3):
        best.append(kernel._best)  # the choice before the step (the timings go on updating it)
        venv.step(np.full((venv.num_envs, 1), 2.1437))
        used.append(venv.threads)
    if most == 1:  # a one-CPU machine: nothing to choose from
        assert set(used) == {1}
        return
    assert kernel.choices == (1, most)
    assert used[: 2 * _numba._SAMPLES].count(1) == _numba._SAMPLES  # every choice timed
    after = slice(2 * _numba._SAMPLES, None)
    assert set(best[after]) <= set(kernel.choices) and used[after] == best[after]


@needs_numba
def test_the_choice_follows_the_timings_and_probes_the_other_count():
    from ballbeam_gym._numba import _PROBE_EVERY, _SAMPLES, StepKernel

    kernel = StepKernel(0, 4096, None)
    kernel.choices = (1, 2)  # as on a 2-core machine, whatever this one has
    kernel._timings = {1: deque(maxlen=_SAMPLES), 2: deque(maxlen=_SAMPLES)}
    kernel._best = None
    for _ in range(_SAMPLES):  # idle: two threads take half the time
        kernel._record(kernel._next(), 1.0)
        kernel._record(kernel._next(), 0.5)
    assert kernel._best == 2
    picks = [kernel._next() for _ in range(_PROBE_EVERY)]
    assert picks.count(1) == 1 and picks[-1] == 1  # one probe of the other count
    kernel._record(1, 1.0)  # it confirms the choice: the next probe comes twice as late
    picks = [kernel._next() for _ in range(2 * _PROBE_EVERY)]
    assert picks.count(1) == 1 and picks[-1] == 1
    for _ in range(
        _SAMPLES // 2 + 1
    ):  # the cores get busy: the parallel step waits for its threads
        kernel._record(2, 3.0)
    assert kernel._best == 1  # left within a few steps
    assert kernel._interval == 2 * _PROBE_EVERY
    kernel._record(2, 3.0)  # the next probe of 2 threads changes nothing, so it comes later still
    assert kernel._best == 1 and kernel._interval == 4 * _PROBE_EVERY


@pytest.mark.parametrize("threads", [0, -1, 2.5, True, "2", 10_000])
def test_bad_threads_raise_naming_the_valid_ones(threads):
    backend = "numba" if NUMBA else "python"
    with pytest.raises(ValueError, match=r"threads must be None .* or an integer in \[1, "):
        BallBeamVectorEnv(4, threads=threads, backend=backend)
    BallBeamVectorEnv(4, threads=1, backend=backend).reset(seed=0)


def test_kernel_threads_follow_the_environment_and_the_process_setting(monkeypatch):
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    default = kernel_threads()
    assert 1 <= default <= available_cpus()
    monkeypatch.setenv("OMP_NUM_THREADS", "1,2")
    assert kernel_threads() == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "not a number")
    assert kernel_threads() == default
    try:
        set_kernel_threads(3)
        assert kernel_threads() == 3
        with pytest.raises(ValueError, match="integer >= 1"):
            set_kernel_threads(0)
        assert kernel_threads() == 3
    finally:
        set_kernel_threads(None)
    assert kernel_threads() == default


def _child_threads(queue: Any) -> None:
    queue.put(kernel_threads())


def test_a_multiprocessing_worker_gets_one_thread():
    context = multiprocessing.get_context("spawn")  # as SB3's SubprocVecEnv (forkserver) and Ray
    queue = context.Queue()
    child = context.Process(target=_child_threads, args=(queue,))
    child.start()
    assert queue.get(timeout=60) == 1
    child.join(timeout=60)


def _reference_run(names: tuple[str, ...]) -> tuple[BallBeamVectorEnv, dict[str, np.ndarray]]:
    """200 steps of 2048 random rows by the env (one thread) and by the reference loops ``names``."""
    from ballbeam_gym.lab.benchmark import reference_loops

    n = 2048
    venv = BallBeamVectorEnv(
        n, x0_low=(0.02, -0.3, -0.09, -1.0), x0_high=(0.38, 0.3, 0.09, 1.0), threads=1
    )
    venv.reset(seed=5)
    rng = np.random.default_rng(5)
    u = rng.uniform(-12.0, 12.0, size=n)
    p, c = venv.params, venv.params.coefficients()
    constants = (c.A, c.g, c.J0, c.m_B, c.C, c.D, c.E, c.F, c.G, c.l_over_d, 1e-3, p.x3_stop)
    loops = reference_loops()
    states = {name: venv.state if name == "rows_major" else venv.state.T.copy() for name in names}
    for _ in range(200):
        venv.step(u[:, None])
        for name, x in states.items():
            loops[name](x, u, *constants)
    return venv, {name: x.T if name == "rows_major" else x for name, x in states.items()}


@needs_numba
def test_the_reference_loop_equals_the_env_kernel():
    from ballbeam_gym.lab.benchmark import reference_loop_source

    venv, states = _reference_run(("reference",))
    p = venv.params
    on_beam = (venv.state[:, 0] >= 0.0) & (venv.state[:, 0] <= p.l) & (venv._tick == 200)
    assert on_beam.sum() > venv.num_envs // 4  # rows that never reset: both ran the same steps
    assert np.abs(venv.state[on_beam, 2]).max() == p.x3_stop  # and some rested on the stops
    np.testing.assert_allclose(
        states["reference"].T[on_beam], venv.state[on_beam], rtol=0, atol=1e-13
    )
    assert "numba.prange" in reference_loop_source()


@needs_numba
@pytest.mark.slow
def test_the_reference_variants_compute_the_same_rows():
    _, states = _reference_run(
        ("reference", "serial", "serial_python_errors", "rows_major", "fastmath")
    )
    np.testing.assert_array_equal(states["serial"], states["reference"])
    np.testing.assert_array_equal(states["serial_python_errors"], states["reference"])
    np.testing.assert_array_equal(states["rows_major"], states["reference"])
    np.testing.assert_allclose(states["fastmath"], states["reference"], rtol=0, atol=1e-9)


def test_busy_cores_stop_on_an_exception():
    from ballbeam_gym.lab.benchmark import busy_cores

    with pytest.raises(RuntimeError, match="boom"), busy_cores(2) as procs:
        assert all(proc.poll() is None for proc in procs)
        raise RuntimeError("boom")
    assert all(proc.poll() is not None for proc in procs)
    with pytest.raises(ValueError, match="integer >= 0"):
        with busy_cores(-1):
            pass


@needs_numba
@pytest.mark.slow
def test_the_benchmark_compares_both_conditions_and_stops_its_busy_processes():
    import subprocess

    script = Path(__file__).parents[1] / "scripts" / "benchmark.py"
    done = subprocess.run(
        [sys.executable, str(script), "--sections", "vector", "--repeats", "1"],
        capture_output=True, text=True, check=True, timeout=1800,
    )  # fmt: skip
    assert "### idle: load average before" in done.stdout
    assert "busy processes (one per core), started here" in done.stdout
    assert "def _reference_rows(" in done.stdout
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True, check=True)
    assert "os.getppid() == parent" not in ps.stdout


def _record() -> None:
    GOLDEN.parent.mkdir(exist_ok=True)
    data = {name: trajectory_digests(name, backend="python") for name in _scenarios()}
    GOLDEN.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        raise SystemExit("usage: python tests/test_vector_threads.py --record")
    _record()
