"""Speed measurements behind ``scripts/benchmark.py``.

Timings on a shared machine are noisy, so every figure is the median of several repeats, and
the env's step is quoted as a ratio to Gymnasium's ``Pendulum-v1`` measured in the same process.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import json
import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - without the fast extra; only the reference loop needs it
    numba = None

from ..env import BallBeamEnv
from ..integrator import DT_INTERNAL
from ..vector_env import BallBeamVectorEnv

__all__ = [
    "busy_cores",
    "closed_loop_real_time_factor",
    "env_step_vs_pendulum",
    "layer_probe",
    "layer_probe_in_subprocess",
    "pendulum_step_time",
    "predict_cost",
    "ray_scaling",
    "reference_loop_source",
    "reference_loops",
    "suite_wall_time",
    "time_per_call",
    "vector_against_references",
    "vector_throughput",
]


def time_per_call(fn: Callable[[], Any], calls: int, repeats: int = 7) -> float:
    """Median over ``repeats`` of the mean wall time of ``fn()`` over ``calls`` calls (s)."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


def _stepper(env: gym.Env, action: np.ndarray, reset: Callable[[], Any]) -> Callable[[], Any]:
    def step() -> None:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            reset()

    return step


def env_step_vs_pendulum(
    backend: str = "auto", calls: int = 20_000, repeats: int = 7
) -> dict[str, float]:
    """Mean wall time of ``BallBeam-v0``'s ``step()`` (frame_skip 1, unwrapped) and Pendulum-v1's.

    The ball rests at its equilibrium (y_d = 0.2 m, the equilibrium voltage), so no episode ends
    inside the timed loop; Pendulum steps with a constant torque.

    Args:
        backend: the env's backend.
        calls: steps per repeat.
        repeats: repeats; the median is reported.

    Returns:
        ``{"ballbeam_s", "pendulum_s", "ratio"}``.
    """
    env = BallBeamEnv(x0=(0.2, 0.0, 0.0, 0.0), backend=backend)
    env.reset(seed=0)
    params = env.params
    u = np.array([(params.E + params.F * 0.2) / params.C])
    env.step(u)  # warm-up: compiles the Numba kernel, if any
    pendulum = gym.make("Pendulum-v1").unwrapped
    pendulum.reset(seed=0)
    torque = np.array([0.5], dtype=np.float32)
    bb, pd = [], []
    for _ in range(repeats):  # interleaved, so that both see the same machine load
        bb.append(time_per_call(_stepper(env, u, lambda: env.reset(seed=0)), calls, 1))
        pd.append(
            time_per_call(_stepper(pendulum, torque, lambda: pendulum.reset(seed=0)), calls, 1)
        )
    ballbeam, pendulum_s = statistics.median(bb), statistics.median(pd)
    return {"ballbeam_s": ballbeam, "pendulum_s": pendulum_s, "ratio": ballbeam / pendulum_s}


def pendulum_step_time(calls: int = 20_000, repeats: int = 5) -> float:
    """Median wall time of Gymnasium's ``Pendulum-v1.step()`` (unwrapped, constant torque) (s).

    The machine's reference speed, quoted beside every timing of this project.
    """
    pendulum = gym.make("Pendulum-v1").unwrapped
    pendulum.reset(seed=0)
    torque = np.array([0.5], dtype=np.float32)
    return time_per_call(_stepper(pendulum, torque, lambda: pendulum.reset(seed=0)), calls, repeats)


def predict_cost(policy: Any, batch: int, calls: int, repeats: int = 7) -> float:
    """Median wall time of one ``predict`` call on ``batch`` observations (``0`` = one ``(5,)``)."""
    obs1 = np.array([0.3, 0.01, 0.01, 0.0, 0.2], dtype=np.float32)
    obs = obs1 if batch == 0 else np.tile(obs1, (batch, 1))
    _, state = policy.predict(obs)
    return time_per_call(lambda: policy.predict(obs, state=state), calls, repeats)


def decision_cost(
    policy: Any, period_steps: int, calls: int = 2000, repeats: int = 5
) -> dict[str, float]:
    """Wall time of a policy's ``predict`` on one ``BallBeam-v1`` observation, call by call.

    A policy that decides every ``period_steps`` env steps and holds in between does its work at
    the decisions: this times every call of a run of ``calls`` consecutive 1 ms calls (state carried)
    and reports the median of the decision calls and of all calls (medians over ``repeats`` runs).

    Returns:
        ``{"decision_us", "all_us", "p99_decision_us"}``.
    """
    obs = np.array([0.3, 0.01, 0.01, 0.0, 0.2, 0.0, 0.0], dtype=np.float32)
    decision, every, p99 = [], [], []
    for _ in range(repeats):
        _, state = policy.predict(obs, episode_start=np.array([True]))
        times = np.empty(calls)
        for k in range(calls):
            start = time.perf_counter()
            _, state = policy.predict(obs, state=state)
            times[k] = time.perf_counter() - start
        # call 0 above was the first decision: decisions are calls period - 1, 2 period - 1, ...
        at = times[period_steps - 1 :: period_steps]
        decision.append(float(np.median(at)))
        p99.append(float(np.percentile(at, 99)))
        every.append(float(np.median(times)))
    return {
        "decision_us": statistics.median(decision) * 1e6,
        "all_us": statistics.median(every) * 1e6,
        "p99_decision_us": statistics.median(p99) * 1e6,
    }


def closed_loop_real_time_factor(
    policy: Any, num_envs: int = 1, case: int = 1, repeats: int = 3, backend: str = "auto"
) -> float:
    """Simulated seconds per wall second of full 20 s closed-loop episodes at 1 ms.

    ``num_envs = 1`` runs the single env with one observation per ``predict``; more runs the vector
    env with one batched ``predict`` per step and counts every env's simulated time.

    Args:
        policy: anything with ``predict``.
        num_envs: envs run at once.
        case: the paper's case.
        repeats: episodes (batches) timed; the median is reported.
        backend: the envs' backend.

    Returns:
        The aggregate real-time factor.
    """
    _warm_up(num_envs, backend)
    samples = []
    for _ in range(repeats):
        if num_envs == 1:
            env = BallBeamEnv(case=case, backend=backend)
            obs, _ = env.reset(seed=0)
            state, done = None, False
            start = time.perf_counter()
            while not done:
                action, state = policy.predict(obs, state=state)
                obs, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
            wall = time.perf_counter() - start
            simulated = env.t
        else:
            venv = BallBeamVectorEnv(
                num_envs, case=case, backend=backend, autoreset_mode="SameStep"
            )
            obs, _ = venv.reset(seed=0)
            state = None
            steps = round(venv.episode_seconds / venv.dt)
            start = time.perf_counter()
            for _ in range(steps):
                action, state = policy.predict(obs, state=state)
                obs, *_ = venv.step(action)
            wall = time.perf_counter() - start
            simulated = num_envs * steps * venv.dt
        samples.append(simulated / wall)
    return statistics.median(samples)


def _warm_up(num_envs: int, backend: str) -> None:
    """Compile the kernels an env of ``num_envs`` rows will use, outside any timing."""
    if num_envs == 1:
        env = BallBeamEnv(backend=backend)
        env.reset(seed=0)
        env.step(np.zeros(1))
    else:
        venv = BallBeamVectorEnv(num_envs, backend=backend)
        venv.reset(seed=0)
        venv.step(np.zeros((num_envs, 1)))


def vector_throughput(
    num_envs: int, steps: int | None = None, repeats: int = 5, backend: str = "auto", seed: int = 0
) -> float:
    """Env-steps per second of :class:`BallBeamVectorEnv` (frame_skip 1) with random actions.

    Random voltages in ``[-12, 12]`` V drop balls off the beam within a second or two, so the timed
    loop includes the NEXT_STEP autoresets.

    Args:
        num_envs: rows.
        steps: vector steps per repeat (default: as many as take about 0.5 s, at least 20).
        repeats: repeats; the median is reported.
        backend: ``"auto"``, ``"python"`` (the NumPy path for arrays) or ``"numba"``.
        seed: seed of the env and of the actions.

    Returns:
        Env-steps (of 1 ms) per wall second.
    """
    venv = BallBeamVectorEnv(num_envs, backend=backend)
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = [rng.uniform(-12.0, 12.0, size=(num_envs, 1)) for _ in range(64)]
    for k in range(20):  # warm-up: compiles the kernels
        venv.step(actions[k % 64])
    counter = iter(range(10**12))

    def step() -> None:
        venv.step(actions[next(counter) % 64])

    if steps is None:  # about half a second per repeat
        steps = max(20, round(0.5 / time_per_call(step, 20, 1)))
    return num_envs / time_per_call(step, steps, repeats)


#: How :func:`reference_loops` compiles :func:`_reference_rows` for each variant (Numba's options).
_REFERENCE_OPTIONS: dict[str, dict[str, Any]] = {
    "reference": {"parallel": True},
    "serial": {"error_model": "numpy"},
    "serial_python_errors": {},
    "fastmath": {"parallel": True, "fastmath": True},
}


def reference_loop_source() -> str:
    """The reference loop's source and how each variant of it is compiled.

    :func:`_rhs_7` and :func:`_reference_rows`, then one comment line per variant of
    :func:`reference_loops` compiled from them (``rows_major`` is the same loop on ``(n, 4)``).
    """
    compiled = "\n".join(
        f"# {name}: numba.njit({', '.join(f'{k}={v!r}' for k, v in options.items())})"
        "(_reference_rows)"
        if options
        else f"# {name}: numba.njit(_reference_rows)"
        for name, options in _REFERENCE_OPTIONS.items()
    )
    source = "\n\n".join(inspect.getsource(f) for f in (_rhs_7, _reference_rows))
    return f"{source}\n\n{compiled}\n"


def _rhs_7(
    x1: float, x2: float, x3: float, x4: float, u: float, A: float, g: float, J0: float,
    m_B: float, C: float, D: float, E: float, F: float, G: float, k: float, x3_stop: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """Model (7) with the angle held inside the stops (the reference's own writing of it)."""
    a = min(max(x3, -x3_stop), x3_stop)
    sin_a, cos_a = math.sin(a), math.cos(a)
    ks = k * sin_a
    cos_theta = math.sqrt(1.0 - ks * ks)
    b = 1.0 / (J0 + m_B * x1 * x1)
    x2_dot = A * (x1 * x4 * x4 - g * sin_a)
    x4_dot = b * cos_a * (C * cos_theta * u - D * x4 * cos_a - E - F * x1) - b * G * (x1 * x2 * x4)
    return x2, x2_dot, x4, x4_dot


def _reference_rows(
    x: np.ndarray, u: np.ndarray, A: float, g: float, J0: float, m_B: float, C: float, D: float,
    E: float, F: float, G: float, k: float, h: float, x3_stop: float,
) -> None:  # fmt: skip
    """One RK4 step of h of model (7) for every column of ``x`` (4, n), voltages ``u`` held.

    The benchmark's reference, the fastest plain compiled RK4 over the rows we could write: one
    ``prange`` over the rows, scalar math, the four stages fused in one body, one plant's constants
    as scalars, the stops applied in place, no disturbance. It writes (7) a second time on purpose,
    as a yardstick; a test checks that it equals the env's kernel.
    """
    half, sixth = 0.5 * h, h / 6.0
    for i in numba.prange(x.shape[1]):
        x1, x2, x3, x4, ui = x[0, i], x[1, i], x[2, i], x[3, i], u[i]
        p = (A, g, J0, m_B, C, D, E, F, G, k, x3_stop)
        a1, a2, a3, a4 = _rhs_7(x1, x2, x3, x4, ui, *p)
        b1, b2, b3, b4 = _rhs_7(
            x1 + half * a1, x2 + half * a2, x3 + half * a3, x4 + half * a4, ui, *p
        )
        c1, c2, c3, c4 = _rhs_7(
            x1 + half * b1, x2 + half * b2, x3 + half * b3, x4 + half * b4, ui, *p
        )
        d1, d2, d3, d4 = _rhs_7(x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4, ui, *p)
        x1 = x1 + sixth * (a1 + 2.0 * (b1 + c1) + d1)
        x2 = x2 + sixth * (a2 + 2.0 * (b2 + c2) + d2)
        x3 = x3 + sixth * (a3 + 2.0 * (b3 + c3) + d3)
        x4 = x4 + sixth * (a4 + 2.0 * (b4 + c4) + d4)
        if x3 > x3_stop:
            x3, x4 = x3_stop, min(x4, 0.0)
        elif x3 < -x3_stop:
            x3, x4 = -x3_stop, max(x4, 0.0)
        x[0, i], x[1, i], x[2, i], x[3, i] = x1, x2, x3, x4


@functools.cache
def reference_loops() -> dict[str, Callable[..., None]]:
    """The reference loop compiled, and the variants it must beat (same arguments, same model).

    ``"reference"`` is :func:`_reference_rows` with ``parallel=True``; ``"serial"`` the same loop on
    one thread with Numba's NumPy error model (a division by zero gives inf instead of raising,
    as in every ``parallel=True`` loop; no division here can be by zero, so the results are the
    same), which lets LLVM vectorise the loop over four rows at a time (the calls to ``sin`` and
    ``cos`` stay scalar); ``"serial_python_errors"`` the same with Numba's default error model,
    whose check before every division keeps LLVM from vectorising (the one-thread reference
    before 2026-12-17 20:00); ``"rows_major"`` the reference on a state ``(n, 4)`` (the caller passes
    ``x.T`` copied to C order: rows contiguous); ``"fastmath"`` the reference with LLVM's fast-math
    flags (not the same results: round-off differs). Numba compiles each on first call.
    """
    from numba.extending import register_jitable

    register_jitable(_rhs_7)

    def rows_major(
        x: np.ndarray, u: np.ndarray, A: float, g: float, J0: float, m_B: float, C: float,
        D: float, E: float, F: float, G: float, k: float, h: float, x3_stop: float,
    ) -> None:  # fmt: skip
        half, sixth = 0.5 * h, h / 6.0
        for i in numba.prange(x.shape[0]):
            x1, x2, x3, x4, ui = x[i, 0], x[i, 1], x[i, 2], x[i, 3], u[i]
            p = (A, g, J0, m_B, C, D, E, F, G, k, x3_stop)
            a1, a2, a3, a4 = _rhs_7(x1, x2, x3, x4, ui, *p)
            b1, b2, b3, b4 = _rhs_7(
                x1 + half * a1, x2 + half * a2, x3 + half * a3, x4 + half * a4, ui, *p
            )
            c1, c2, c3, c4 = _rhs_7(
                x1 + half * b1, x2 + half * b2, x3 + half * b3, x4 + half * b4, ui, *p
            )
            d1, d2, d3, d4 = _rhs_7(x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4, ui, *p)
            x1 = x1 + sixth * (a1 + 2.0 * (b1 + c1) + d1)
            x2 = x2 + sixth * (a2 + 2.0 * (b2 + c2) + d2)
            x3 = x3 + sixth * (a3 + 2.0 * (b3 + c3) + d3)
            x4 = x4 + sixth * (a4 + 2.0 * (b4 + c4) + d4)
            if x3 > x3_stop:
                x3, x4 = x3_stop, min(x4, 0.0)
            elif x3 < -x3_stop:
                x3, x4 = -x3_stop, max(x4, 0.0)
            x[i, 0], x[i, 1], x[i, 2], x[i, 3] = x1, x2, x3, x4

    loops = {
        name: numba.njit(**options)(_reference_rows) for name, options in _REFERENCE_OPTIONS.items()
    }
    loops["rows_major"] = numba.njit(parallel=True)(rows_major)
    return loops


_BUSY_LOOP = """
import os
parent = os.getppid()
while os.getppid() == parent:  # ends by itself if its parent dies without stopping it
    for _ in range(100_000):
        pass
"""


@contextlib.contextmanager
def busy_cores(processes: int) -> Iterator[list[subprocess.Popen]]:
    """``processes`` busy Python processes (a pure-Python spin loop each) while the block runs.

    They are stopped on the way out, by an exception or Ctrl-C too (terminated, then killed after a
    second), and each ends by itself when its parent is gone.

    Args:
        processes: how many, >= 0.

    Yields:
        The processes.
    """
    if isinstance(processes, bool) or not isinstance(processes, int) or processes < 0:
        raise ValueError(f"processes must be an integer >= 0, got {processes!r}")
    procs: list[subprocess.Popen] = []
    try:
        for _ in range(processes):
            procs.append(subprocess.Popen([sys.executable, "-c", _BUSY_LOOP]))
        time.sleep(0.5)  # let the scheduler see them
        yield procs
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _interleaved(fns: dict[str, Callable[[], Any]], calls: int, repeats: int) -> dict[str, float]:
    """Median wall time per call of each function, the functions timed in turn ``repeats`` times."""
    samples: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            samples[name].append(time_per_call(fn, calls, 1))
    return {name: statistics.median(values) for name, values in samples.items()}


def vector_against_references(
    num_envs: int = 4096, calls: int = 100, repeats: int = 7
) -> dict[str, float]:
    """The vector env's step against the reference loop and the naive NumPy RK4, same rows, same run.

    Every row holds the ball at its equilibrium (y_d = 0.2 m, the equilibrium voltage), so no
    episode ends and nothing resets, and every entry advances ``num_envs`` rows of model (7) by one
    1 ms step. Timed in turn, ``repeats`` times each, ``calls`` calls per sample:

    * ``reference``: the reference loop (:func:`reference_loops`, on all the process's threads), and
      its variants ``reference_1_thread``, ``reference_1_thread_python_errors``, ``rows_major``,
      ``fastmath``;
    * ``bare``: the env's own compiled RK4 over the rows and nothing else (no observations, rewards,
      flags), on as many threads as the env's last step used (on one, compiled without
      ``parallel=True``, as the env's one-thread step);
    * ``kernel``: the env's compiled step alone (what ``step`` calls), and ``kernel_any_model``
      the same for rows of any model (the kernel that reads each row's model), on as many threads;
    * ``env_step``: ``step`` of ``gym.make_vec("BallBeam-v0", vectorization_mode="vector_entry_point")``
      with its default threads, and ``env_step_1_thread``, ``env_step_all_threads`` fixed;
    * ``numpy``: :func:`ballbeam_gym.integrator.integrate` on arrays of the rows, one thread.

    Returns:
        Median wall time per call (s) of each, and ``threads``, the env's thread count at the end.
    """
    import gymnasium as gym

    from .. import _numba
    from ..dynamics import equilibrium_voltage
    from ..integrator import NOMINAL, integrate
    from ..threads import kernel_threads

    most = min(kernel_threads(), numba.config.NUMBA_NUM_THREADS)
    x0 = (0.2, 0.0, 0.0, 0.0)

    def make(threads: int | None) -> Any:
        env = gym.make_vec(
            "BallBeam-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", x0=x0,
            backend="numba", threads=threads,
        )  # fmt: skip
        env.reset(seed=0)
        return env

    envs = {
        "env_step": make(None),
        "env_step_1_thread": make(1),
        "env_step_all_threads": make(most),
    }
    venv = envs["env_step"].unwrapped
    p, c = venv.params, venv.params.coefficients()
    u_eq = float(equilibrium_voltage(0.2, 0.0, c))
    actions = np.full((num_envs, 1), u_eq)
    u = actions.reshape(num_envs).copy()
    constants = (c.A, c.g, c.J0, c.m_B, c.C, c.D, c.E, c.F, c.G, c.l_over_d, DT_INTERNAL, p.x3_stop)
    loops = reference_loops()
    x_ref, x_serial, x_fast, x_checked = (np.array(venv._x) for _ in range(4))
    x_rows = np.ascontiguousarray(venv._x.T)
    x_bare, tick_bare = np.array(venv._x), np.zeros(num_envs, dtype=np.int64)
    bare_kernels = _numba.kernels(NOMINAL)
    columns = [np.array(row) for row in venv._x]
    tick_np = np.zeros(num_envs, dtype=np.int64)
    none = (np.zeros(num_envs, dtype=np.int64),) * 2 + (np.zeros(num_envs),)
    kernel_args = _kernel_arguments(venv, u)
    any_model_args = _kernel_arguments(venv, u)
    any_model = _numba.kernels(None, venv._kernel.ticks)

    def numpy_step() -> None:
        columns[:] = integrate(
            NOMINAL, *columns, u, tick_np, 1, none, venv._c, venv.omega, DT_INTERNAL, p.x3_stop
        )[:4]

    fns: dict[str, Callable[[], Any]] = {
        "reference": lambda: loops["reference"](x_ref, u, *constants),
        "reference_1_thread": lambda: loops["serial"](x_serial, u, *constants),
        "reference_1_thread_python_errors": lambda: loops["serial_python_errors"](
            x_checked, u, *constants
        ),
        "rows_major": lambda: loops["rows_major"](x_rows, u, *constants),
        "fastmath": lambda: loops["fastmath"](x_fast, u, *constants),
        "bare": lambda: (
            bare_kernels.integrate_serial if venv.threads == 1 else bare_kernels.integrate_parallel
        )(
            venv.threads,
            venv._models,
            x_bare,
            u,
            tick_bare,
            1,
            venv._dist_start,
            venv._dist_end,
            venv._dist_force,
            venv._c_table,
            venv.omega,
            DT_INTERNAL,
            p.x3_stop,
        ),
        "kernel": lambda: venv._kernel(*kernel_args),
        "kernel_any_model": lambda: (
            any_model.step_serial if venv.threads == 1 else any_model.step_parallel
        )(venv.threads, *any_model_args),
        **{name: functools.partial(env.step, actions) for name, env in envs.items()},
        "numpy": numpy_step,
    }
    for _ in range(2 * _numba._SAMPLES + 10):  # compile, warm up, let the env choose its threads
        for fn in fns.values():
            fn()
    out = _interleaved(fns, calls, repeats)
    out["threads"] = venv.threads
    for env in envs.values():
        env.close()
    return out


def layer_probe(num_envs: int = 4096, calls: int = 100, repeats: int = 7) -> dict[str, Any]:
    """The env's step with ``threads=1``, on all threads and by default, in this process's layer.

    Returns:
        Median wall time per step (s) of ``env_step_1_thread``, ``env_step_all_threads`` and
        ``env_step``, the default's choice ``threads`` and Numba's ``layer``.
    """
    import gymnasium as gym

    from .. import _numba
    from ..threads import kernel_threads

    most = min(kernel_threads(), numba.config.NUMBA_NUM_THREADS)
    envs = {}
    for name, threads in (
        ("env_step", None),
        ("env_step_1_thread", 1),
        ("env_step_all_threads", most),
    ):
        envs[name] = gym.make_vec(
            "BallBeam-v0", num_envs=num_envs, vectorization_mode="vector_entry_point",
            x0=(0.2, 0.0, 0.0, 0.0), backend="numba", threads=threads,
        )  # fmt: skip
        envs[name].reset(seed=0)
    actions = np.full((num_envs, 1), 2.1437)
    fns = {name: functools.partial(env.step, actions) for name, env in envs.items()}
    for _ in range(2 * _numba._SAMPLES + 10):
        for fn in fns.values():
            fn()
    out: dict[str, Any] = dict(_interleaved(fns, calls, repeats))
    out["threads"] = envs["env_step"].unwrapped.threads
    out["layer"] = numba.threading_layer()
    return out


def layer_probe_in_subprocess(layer: str, repeats: int = 7) -> dict[str, Any]:
    """:func:`layer_probe` in a new process on Numba's threading layer ``layer``.

    The ``tbb`` package installs ``libtbb.so.12`` into ``<prefix>/lib``, which the loader does not
    search inside a virtual environment; the probe adds it to ``LD_LIBRARY_PATH``.

    Returns:
        The probe's result, or ``{"error": message}`` when the layer cannot load.
    """
    env = {**os.environ, "NUMBA_THREADING_LAYER": layer}
    lib = os.path.join(sys.prefix, "lib")
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (lib, env.get("LD_LIBRARY_PATH")) if p)
    code = (
        "import json; from ballbeam_gym.lab.benchmark import layer_probe; "
        f"print(json.dumps(layer_probe(repeats={int(repeats)})))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        return {"error": lines[-1] if lines else f"exit code {done.returncode}"}
    return json.loads(done.stdout.splitlines()[-1])


def _kernel_arguments(venv: BallBeamVectorEnv, u: np.ndarray) -> tuple[Any, ...]:
    """The arguments of the env's compiled step on copies of its state (for timing it alone)."""
    n, p = venv.num_envs, venv.params
    return (
        venv._models, np.array(venv._x), u, np.zeros(n, dtype=np.int64), 1, venv._dist_start,
        venv._dist_end, venv._dist_force, venv._c_table, venv.omega, DT_INTERNAL, p.x3_stop,
        venv._target, 10**12, p.l, p.u_max, venv._w, venv._obs_low, venv._obs_high,
        np.empty((n, 5), dtype=np.float32), np.empty(n), np.empty((6, n), dtype=np.bool_),
        np.empty(n), np.empty(n, dtype=np.int64), np.empty(n),
    )  # fmt: skip


def suite_wall_time(specs: list[str], suite: str, jobs: int = 2) -> float:
    """Wall time (s) of running policies on a suite on a local process pool of ``jobs`` workers."""
    from .executors import make_executor
    from .runner import evaluate

    start = time.perf_counter()
    evaluate(specs, [suite], executor=make_executor("process", jobs=jobs))
    return time.perf_counter() - start


def _echo(task: Any) -> int:
    """A task that does nothing with its payload (the executor's overhead alone)."""
    return len(task)


def ray_scaling(specs: list[str], suite: str = "holdout", repeats: int = 20) -> dict[str, float]:
    """Ray on this machine: 1 local worker against 2, and the overhead per task.

    Runs ``specs`` on ``suite`` on a local Ray instance with 1 CPU, then with 2 (``ray.shutdown``
    in between), and times the round trip of a task that carries a chunk of 200 episodes and does
    nothing with it.

    Returns:
        ``{"one_worker_s", "two_workers_s", "speedup", "overhead_ms"}``.
    """
    import ray

    from .executors import RayExecutor
    from .runner import evaluate
    from .suites import get_suite

    walls = {}
    for cpus in (1, 2):
        if ray.is_initialized():
            ray.shutdown()
        executor = RayExecutor(address=None, num_cpus=cpus)
        executor.map(_echo, [[0]] * cpus)  # start the workers
        start = time.perf_counter()
        evaluate(specs, [suite], executor=executor)
        walls[cpus] = time.perf_counter() - start
    chunk = list(get_suite(suite).episodes[:200])
    start = time.perf_counter()
    for _ in range(repeats):
        executor.map(_echo, [chunk])
    overhead = (time.perf_counter() - start) / repeats
    ray.shutdown()
    return {
        "one_worker_s": walls[1],
        "two_workers_s": walls[2],
        "speedup": walls[1] / walls[2],
        "overhead_ms": overhead * 1e3,
    }
