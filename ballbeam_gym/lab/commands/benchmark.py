"""Speed of the env, the controllers and the vector env (issue targets in brackets).

    ballbeam-benchmark                     # the default sections: env controllers vector nmpc
    ballbeam-benchmark --sections env vector --repeats 5
    ballbeam-benchmark --sections nmpc     # NMPC solve times (the mpc extra), about 1 minute
    ballbeam-benchmark --sections suites   # the test suite for every built-in policy
    ballbeam-benchmark --sections ray      # 1 against 2 local Ray workers (the ray extra)
    ballbeam-benchmark --sections layers   # Numba's threading layers, idle and loaded

The vector section compares the vector env's step with the reference loop (the fastest plain
compiled RK4 we could write, printed in the output) and a naive NumPy RK4, first idle, then with
one busy process per core that the script starts itself and stops after (also on Ctrl-C).

Every figure is a median over repeats; the env's step is quoted as a ratio to Gymnasium's
Pendulum-v1 measured in the same run.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import sys
import time

import numpy as np
from tqdm import tqdm

from ballbeam_gym.lab import registry
from ballbeam_gym.lab.benchmark import (
    busy_cores,
    closed_loop_real_time_factor,
    decision_cost,
    env_step_vs_pendulum,
    layer_probe_in_subprocess,
    pendulum_step_time,
    predict_cost,
    ray_scaling,
    reference_loop_source,
    suite_wall_time,
    vector_against_references,
    vector_throughput,
)
from ballbeam_gym.lab.cli import command, positive_int
from ballbeam_gym.threads import available_cpus, kernel_threads


def _bar(items, desc):
    """A progress bar on stderr that leaves the tables on stdout clean."""
    return tqdm(items, desc=desc, leave=False, file=sys.stderr)


SECTIONS = ("env", "controllers", "policies", "vector", "layers", "nmpc", "suites", "ray")


#: The classical controllers whose predict and closed loop are timed (by their registered names).
CONTROLLERS = ("dsc", "tsfadsc", "smc", "lqr")


def backends() -> list[str]:
    """The env backends to measure: Python, and Numba when installed."""
    return ["python", "numba"] if importlib.util.find_spec("numba") else ["python"]


def env_section(repeats: int) -> None:
    """The single env's step against Pendulum-v1's."""
    print(
        "## BallBeam-v0 step() against Pendulum-v1 (frame_skip 1, unwrapped) [target: ratio <= 1.0]"
    )
    print("| backend | BallBeam-v0 step (us) | Pendulum-v1 step (us) | ratio |")
    print("|---|---|---|---|")
    for backend in _bar(backends(), "env"):
        r = env_step_vs_pendulum(backend=backend, repeats=repeats)
        print(
            f"| {backend} | {r['ballbeam_s'] * 1e6:.2f} | {r['pendulum_s'] * 1e6:.2f} | {r['ratio']:.2f} |"
        )
    print()


def controllers_section(repeats: int) -> None:
    """Each controller's predict on one observation and on a batch."""
    env_us = env_step_vs_pendulum(backend="auto", repeats=3)["ballbeam_s"] * 1e6
    print(
        "## Controllers: predict() per call [target: single ~ one env step; batch far less per row]"
    )
    print(f"(one env step here: {env_us:.2f} us)")
    print("| controller | single (us) | single / env step | batch 1024 (us) | per row (us) |")
    print("|---|---|---|---|---|")
    for name in _bar(CONTROLLERS, "predict"):
        single = predict_cost(registry.make(name), 0, 5000, repeats) * 1e6
        batch = predict_cost(registry.make(name), 1024, 200, repeats) * 1e6
        print(
            f"| {name} | {single:.2f} | {single / env_us:.2f} | {batch:.0f} | {batch / 1024:.3f} |"
        )
    print()
    print(
        "## Closed loop, 20 s of case 1 at 1 ms [target: single >= 20x real time; 1024 envs >= 2000x]"
    )
    print("| controller | single env (x real time) | 1024 envs batched (x real time, aggregate) |")
    print("|---|---|---|")
    for name in _bar(CONTROLLERS, "closed loop"):
        single = closed_loop_real_time_factor(registry.make(name), 1, repeats=max(1, repeats // 2))
        batched = closed_loop_real_time_factor(registry.make(name), 1024, repeats=1)
        print(f"| {name} | {single:.0f} | {batched:.0f} |")
    print()


def policies_section(repeats: int) -> None:
    """Each learned family's seed 0 and the NMPC: predict per 1 ms call, at decisions and overall."""
    env_us = env_step_vs_pendulum(backend="auto", repeats=3)["ballbeam_s"] * 1e6
    print(
        "## Policies: predict() on one BallBeam-v1 observation, call by call at 1 ms "
        "[issue 23: <= 50 us median per control step]"
    )
    print(
        f"(one env step here: {env_us:.2f} us; Pendulum-v1 step: {pendulum_step_time() * 1e6:.2f} us)"
    )
    print(
        "| policy | decides every | median at a decision (us) | p99 at a decision (us) "
        "| median of all calls (us) | multiply-accumulates per decision |"
    )
    print("|---|---|---|---|---|---|")
    # (row, registered name, options): each family's first seed, and the NMPC interpreted and on
    # compiled code (which compiles once)
    rows = [(n, n, {"seed": s[0]} if (s := registry.family_seeds(n)) else {})
            for n in registry.families()]  # fmt: skip
    if importlib.util.find_spec("casadi") is not None:
        rows += [("nmpc", "nmpc", {}), ("nmpc:jit=True", "nmpc", {"jit": True})]
    for label, name, options in _bar(rows, "policies"):
        policy = registry.make(name, **options)
        period = getattr(policy, "hold", None) or round(
            getattr(policy, "control_period", 0.001) / 0.001
        )
        cost = decision_cost(policy, int(period), repeats=repeats)
        weights = getattr(policy, "weights", None)
        macs = sum(int(w.size) for w, _ in weights) if weights else "NLP solve"
        print(
            f"| {label} | {period} ms | {cost['decision_us']:.1f} | {cost['p99_decision_us']:.1f} "
            f"| {cost['all_us']:.1f} | {macs} |"
        )
    print()


VECTOR_ROWS = (
    ("reference", "reference loop: prange over rows, all threads"),
    ("reference_1_thread", "reference loop, one thread (vectorised by LLVM)"),
    (
        "reference_1_thread_python_errors",
        "reference loop, one thread, Numba's Python error model (not vectorised)",
    ),
    ("rows_major", "reference loop, state (n, 4)"),
    ("fastmath", "reference loop, fastmath (round-off differs)"),
    ("bare", "env's own RK4 over the rows alone"),
    ("kernel", "env's compiled step alone"),
    ("kernel_any_model", "the same, compiled for any model"),
    ("env_step", "env step, gym.make_vec, default threads"),
    ("env_step_1_thread", "env step, threads=1"),
    ("env_step_all_threads", "env step, all threads"),
    ("numpy", "naive NumPy RK4 (integrator.integrate on arrays)"),
)


def _load_average() -> str:
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def vector_comparison(repeats: int, rows: int) -> None:
    """The env's step against the reference loop and NumPy, idle and with every core busy."""
    cores = available_cpus()
    print(
        f"## BallBeamVectorEnv.step against the reference loop and NumPy, {rows} rows of (7) at "
        "1 ms, fixed voltages [targets: idle >= 0.8x the reference and >= 1.0x NumPy; "
        "one busy process per core >= 1.0x NumPy]"
    )
    print(f"(kernel_threads() = {kernel_threads()}, Numba threading layer: {_layer()})")
    print("The reference loop, as timed (ballbeam_gym.lab.benchmark):\n")
    print("```python\n" + reference_loop_source() + "```\n")
    for busy in (0, cores):
        condition = "idle" if busy == 0 else f"{busy} busy processes (one per core), started here"
        load = _load_average()
        with busy_cores(busy):
            pendulum = pendulum_step_time(calls=5000, repeats=3)
            r = vector_against_references(rows, repeats=repeats)
        print(
            f"### {condition}: load average before {load}; Pendulum-v1 step {pendulum * 1e6:.1f} us; "
            f"the env's default chose {r['threads']} thread(s)"
        )
        # On busy cores the reference's one-thread variant can beat its parallel self: the ratio
        # is to the fastest of the variants that compute the same numbers, the fastest plain loop
        # of this run.
        fastest = min(
            r[key]
            for key in (
                "reference", "reference_1_thread", "reference_1_thread_python_errors", "rows_major"
            )
        )  # fmt: skip
        print(
            "| | us per step | M rows/s | fastest reference loop / this (speed) "
            "| this / NumPy (speed) |"
        )
        print("|---|---|---|---|---|")
        for key, label in VECTOR_ROWS:
            t = r[key]
            print(
                f"| {label} | {t * 1e6:.0f} | {rows / t / 1e6:.2f} | "
                f"{fastest / t:.2f} | {r['numpy'] / t:.2f} |"
            )
        print()


def vector_section(repeats: int) -> None:
    """The vector env's throughput, and against the reference loop and NumPy."""
    print("## BallBeamVectorEnv env-steps per second (frame_skip 1, random actions, autoreset)")
    print(
        "[target: >= 10 million at 4096 envs; per env-step never slower than the single env from 64 envs]"
    )
    print(f"(load average {_load_average()})")
    single = env_step_vs_pendulum(backend="auto", repeats=3)["ballbeam_s"]
    print(f"(single env, auto backend: {1 / single:,.0f} env-steps/s)")
    sizes = (1, 64, 1024, 4096, 16384)
    print(
        "| num_envs | "
        + " | ".join(f"{b} (M env-steps/s)" for b in backends())
        + " | best / single env |"
    )
    print("|---|" + "---|" * (len(backends()) + 1))
    for n in _bar(sizes, "vector"):
        rates = [vector_throughput(n, repeats=repeats, backend=b) for b in backends()]
        print(
            f"| {n} | "
            + " | ".join(f"{r / 1e6:.2f}" for r in rates)
            + f" | {max(rates) * single:.1f}x |"
        )
    print()
    if "numba" not in backends():
        print(
            '(the comparison with the reference loop needs Numba: pip install "ballbeam-tsfadsc[fast]")\n'
        )
        return
    vector_comparison(repeats, 4096)


def _layer() -> str:
    import numba

    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return f"not chosen yet (NUMBA_THREADING_LAYER={numba.config.THREADING_LAYER})"


def layers_section(repeats: int) -> None:
    """Numba's threading layers, each in its own process, idle and loaded."""
    if "numba" not in backends():
        print('(skipped: the threading layers need Numba, pip install "ballbeam-tsfadsc[fast]")\n')
        return
    cores = available_cpus()
    print(
        "## Numba's threading layers: the env step at 4096 rows on 1 thread, on all threads, and "
        "by the default choice, idle and with one busy process per core"
    )
    print("(each layer in its own process: a process picks its layer once)")
    print(
        "| layer | condition | load average before | threads=1 (us) | all threads (us) "
        "| default (us) | default chose |"
    )
    print("|---|---|---|---|---|---|---|")
    for layer in ("workqueue", "omp", "tbb"):
        for busy in (0, cores):
            load = _load_average()
            with busy_cores(busy):
                r = layer_probe_in_subprocess(layer, repeats)
            condition = "idle" if busy == 0 else f"{busy} busy"
            if "error" in r:
                print(f"| {layer} | {condition} | {load} | unavailable: {r['error']} | | | |")
                break
            print(
                f"| {r['layer']} | {condition} | {load} | {r['env_step_1_thread'] * 1e6:.0f} | "
                f"{r['env_step_all_threads'] * 1e6:.0f} | {r['env_step'] * 1e6:.0f} | "
                f"{r['threads']} |"
            )
    print()


def nmpc_section(repeats: int) -> None:
    """The NMPC's solve times on the paper's cases and holdout episodes."""
    print(
        "## NMPC solve time at 50 Hz, cases 1-4, 20 s each [target: median <= 5 ms, p99 <= 20 ms]"
    )
    if importlib.util.find_spec("casadi") is None:
        print('(skipped: NMPC needs CasADi, pip install "ballbeam-tsfadsc[mpc]")\n')
        return
    from ballbeam_gym.lab.nmpc_timing import solve_time_stats

    ctrl = registry.make(
        "nmpc", dt=0.02
    )  # the env at the NMPC's 20 ms: the same solves, fewer hold steps
    print(f"({ctrl!r}; perf_counter around each solver call; Pendulum-v1 timed between cases)")
    print(
        "| run | solves | median (ms) | p99 (ms) | max (ms) | fallbacks | Pendulum-v1 step (us) "
        "| median solve / Pendulum step |"
    )
    print("|---|---|---|---|---|---|---|---|")
    runs = [solve_time_stats(ctrl) for _ in _bar(range(max(1, repeats // 3)), "nmpc")]
    for i, r in enumerate(runs):
        print(
            f"| {i + 1} | {r['solves']} | {r['median_ms']:.2f} | {r['p99_ms']:.2f} | "
            f"{r['max_ms']:.1f} | {r['fallbacks']:.0f} | {r['pendulum_step_us']:.2f} | "
            f"{r['median_over_pendulum']:.0f} |"
        )
    print("| case | median (ms) | p99 (ms) |")
    print("|---|---|---|")
    for case in runs[0]["per_case"]:
        times = np.concatenate([r["per_case"][case] for r in runs])
        print(f"| {case} | {np.median(times):.2f} | {np.percentile(times, 99):.2f} |")
    print()
    from ballbeam_gym.lab.nmpc_timing import episode_solve_times
    from ballbeam_gym.lab.suites import get_suite

    holdout = get_suite("holdout").episodes[:24]  # 4 of each category, 6 mismatched, 6 on the rig
    h = episode_solve_times(registry.make("nmpc"), holdout)
    print(
        "| holdout (first 24 episodes) | solves | median (ms) | p99 (ms) | max (ms) | fallbacks "
        "| balanced | Pendulum-v1 step (us) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    print(
        f"| | {h['solves']} | {h['median_ms']:.2f} | {h['p99_ms']:.2f} | {h['max_ms']:.1f} | "
        f"{h['fallbacks']} | {h['successes']} / {len(holdout)} | {h['pendulum_step_us']:.2f} |"
    )
    print()


def suites_section(repeats: int) -> None:
    """The ``test`` suite for every registered policy on the process pool (issue 21's target).

    The NMPCs run on compiled code (``jit=True``: the same voltages to the bit); their compile
    (once per configuration, then loaded from the on-disk cache) is timed apart, before the suite.
    The oracle is not run here: it is computed once per suite version and stored
    (:mod:`ballbeam_gym.lab.oracle`).
    """
    from ballbeam_gym.lab.resolve import builtin_names, expand_families
    from ballbeam_gym.lab.suites import get_suite

    specs = expand_families(builtin_names())
    nmpcs = [s for s in specs if s.startswith("nmpc")]  # the NMPC and its tuned configuration
    fast = [s for s in specs if s not in nmpcs]
    compiled = [f"{s}:jit=True" for s in nmpcs]
    n = len(get_suite("test").episodes)
    print(
        f"## The test suite ({n} episodes) for every built-in policy, 2 workers "
        "[target: 10 min with the NMPC and the oracle]"
    )
    print(f"(Pendulum-v1 step in this run: {pendulum_step_time() * 1e6:.1f} us)")
    print("| policies | wall time (s) |")
    print("|---|---|")
    start = time.perf_counter()
    for spec in compiled:
        registry.make(spec.split(":")[0], jit=True)  # compiles, or loads from the cache
    compile_s = time.perf_counter() - start
    print(f"| compiling {' '.join(nmpcs)} (once, cached) | {compile_s:.0f} |")
    total = suite_wall_time(fast, "test")
    print(f"| {' '.join(fast)} | {total:.0f} |")
    t = suite_wall_time(compiled, "test")
    total += t
    print(f"| {' '.join(compiled)} | {t:.0f} |")
    print(f"| all built-in policies | {total:.0f} |")
    print(f"| all built-in policies, the compile included | {total + compile_s:.0f} |")
    print("| the oracle | stored (ballbeam_gym/lab/oracle_results/test.json) |")
    print()


def ray_section(repeats: int) -> None:
    """Ray with 1 and 2 local workers, and its overhead per task."""
    if importlib.util.find_spec("ray") is None:
        print('(skipped: the Ray executor needs Ray, pip install "ballbeam-tsfadsc[ray]")\n')
        return
    specs = ["tsfadsc", "smc", "lqr", "sac"]
    print(f"## Ray: the holdout suite for {' '.join(specs)} on 1 and on 2 local workers")
    print(f"(Pendulum-v1 step in this run: {pendulum_step_time() * 1e6:.1f} us)")
    print("| 1 worker (s) | 2 workers (s) | speedup | overhead per task of 200 episodes (ms) |")
    print("|---|---|---|---|")
    r = ray_scaling(specs)
    print(
        f"| {r['one_worker_s']:.1f} | {r['two_workers_s']:.1f} | {r['speedup']:.2f} | "
        f"{r['overhead_ms']:.1f} |"
    )
    print()


@command
def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--sections",
        nargs="+",
        choices=SECTIONS,
        default=["env", "controllers", "vector", "nmpc"],
        help="default: env controllers vector nmpc; suites and ray take several minutes more",
    )
    parser.add_argument("--repeats", type=positive_int, default=7)
    args = parser.parse_args(argv)
    print(
        f"# ballbeam benchmark: Python {platform.python_version()}, {platform.machine()}, backends {backends()}\n"
    )
    for name in args.sections:
        {
            "env": env_section,
            "controllers": controllers_section,
            "policies": policies_section,
            "vector": vector_section,
            "layers": layers_section,
            "nmpc": nmpc_section,
            "suites": suites_section,
            "ray": ray_section,
        }[name](args.repeats)
    return 0
