"""Speed of the env, the controllers and the vector env (issue targets in brackets).

    ballbeam-benchmark                     # everything, about 4 minutes on 2 cores
    ballbeam-benchmark --sections env vector --repeats 5
    ballbeam-benchmark --sections nmpc     # NMPC solve times (the mpc extra), about 1 minute
    ballbeam-benchmark --sections suites   # the holdout suite for every built-in policy
    ballbeam-benchmark --sections ray      # 1 against 2 local Ray workers (the ray extra)

Every figure is a median over repeats; the env's step is quoted as a ratio to Gymnasium's
Pendulum-v1 measured in the same run.
"""

from __future__ import annotations

import argparse
import importlib.util
import platform
import sys

import numpy as np
from tqdm import tqdm

from ballbeam_gym.lab import registry
from ballbeam_gym.lab.benchmark import (
    closed_loop_real_time_factor,
    env_step_vs_pendulum,
    pendulum_step_time,
    predict_cost,
    ray_scaling,
    suite_wall_time,
    vector_against_bare_kernel,
    vector_throughput,
)
from ballbeam_gym.lab.cli import command, positive_int


def _bar(items, desc):
    """A progress bar on stderr that leaves the tables on stdout clean."""
    return tqdm(items, desc=desc, leave=False, file=sys.stderr)


SECTIONS = ("env", "controllers", "vector", "nmpc", "suites", "ray")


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


def vector_section(repeats: int) -> None:
    """The vector env's throughput, and against the bare compiled loop."""
    print("## BallBeamVectorEnv env-steps per second (frame_skip 1, random actions, autoreset)")
    print(
        "[target: >= 10 million at 4096 envs; per env-step never slower than the single env from 64 envs]"
    )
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
        return
    print(
        "## BallBeamVectorEnv.step against a bare compiled RK4 loop, 4096 rows at equilibrium "
        "[target: >= 0.8x the bare loop's throughput]"
    )
    print("| run | vector env step (us) | bare RK4 loop (us) | throughput ratio |")
    print("|---|---|---|---|")
    for i in _bar(range(3), "vector vs bare"):
        r = vector_against_bare_kernel(repeats=repeats)
        print(f"| {i + 1} | {r['vector_us']:.0f} | {r['bare_us']:.0f} | {r['ratio']:.2f} |")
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
    """The holdout suite for every registered policy on the process pool."""
    from ballbeam_gym.lab.resolve import builtin_names

    specs = builtin_names()
    fast = [s for s in specs if s != "nmpc"]
    print(
        "## The holdout suite (240 episodes) for every built-in policy, 2 workers [target: 5 min]"
    )
    print(f"(Pendulum-v1 step in this run: {pendulum_step_time() * 1e6:.1f} us)")
    print("| policies | wall time (s) |")
    print("|---|---|")
    print(f"| {' '.join(fast)} | {suite_wall_time(fast, 'holdout'):.0f} |")
    if "nmpc" in specs:
        print(f"| nmpc | {suite_wall_time(['nmpc'], 'holdout'):.0f} |")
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
            "vector": vector_section,
            "nmpc": nmpc_section,
            "suites": suites_section,
            "ray": ray_section,
        }[name](args.repeats)
    return 0
