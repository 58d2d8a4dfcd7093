"""Rank policies on the benchmark's suites: the leaderboard, paired tests, figures and the paper's report.

    ballbeam-compare                                  # every built-in policy, the paper suite
    ballbeam-compare --suite paper --policy tsfadsc smc mine=mypkg.ctrl:MyController
    ballbeam-compare --suite holdout --policy lqr sac zoo=logs/ppo/BallBeam-v0_1 z=runs/x/model.zip
    ballbeam-compare --suite tracking --policy tsfadsc lqr
    ballbeam-compare --suite all --out results/leaderboard

Writes into ``--out`` (default: a new folder ``results/compare-<date>-<time>``; an earlier run
of this project's there is replaced only once everything is written, and files the project did not
write are never touched, see ``ballbeam_gym.lab.outputs``):
``scorecard.csv``, ``pairs.csv`` and ``scorecard.md``: the leaderboard
(:mod:`ballbeam_gym.lab.leaderboard`, the protocol of ``docs/protocol.md``): one row per policy
(a family of seeds is one row) and suite with its success and 95 % interval, the cost J, the
IQM of the normalised score with its stratified-bootstrap interval where the suite's floor and
oracle are stored (:mod:`ballbeam_gym.lab.oracle`), ranks with ties from paired tests in the
suite's fixed family, and every pair's tests and probability of improvement;
``figures/profile-<suite>.png`` (performance profiles), ``episodes.csv`` (every episode's
metrics), and with the paper
suite ``metrics.csv``, the paper's figures with every policy overlaid (``figures/``) and the
reproduction report ``report.md``. Wall-clock values (compute time per step, the run's duration,
the machine's Pendulum-v1 step) go to ``run.json`` and ``timing.md`` only, so two runs give
byte-identical CSV files.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from ballbeam_gym.lab import runner
from ballbeam_gym.lab.benchmark import pendulum_step_time
from ballbeam_gym.lab.cli import (
    add_executor_arguments,
    add_output_arguments,
    add_policy_arguments,
    command,
    command_line,
    executor_from_args,
    positive_float,
    resolve_specs,
    results_folder,
)
from ballbeam_gym.lab.experiments import CSV_COLUMNS, paper_rows
from ballbeam_gym.lab.leaderboard import (
    SuiteBoard,
    entries_from_results,
    suite_board,
    write_leaderboard,
    write_profiles,
)
from ballbeam_gym.lab.metrics import METRIC_COLUMNS
from ballbeam_gym.lab.outputs import write_csv
from ballbeam_gym.lab.report import EXPLANATIONS, check_claims, metrics_table, render_report
from ballbeam_gym.lab.resolve import ResolvedPolicy, builtin_names
from ballbeam_gym.lab.suites import Suite, get_suite, suite_names

#: What a comparison writes into its folder.
OUTPUTS = (
    "scorecard.csv", "scorecard.md", "pairs.csv", "episodes.csv", "metrics.csv", "report.md",
    "figures", "timing.md",
)  # fmt: skip


def _boards(
    resolved: list[ResolvedPolicy], results: dict, suites: dict[str, Suite]
) -> dict[str, SuiteBoard]:
    """Each suite's leaderboard; with normalised scores where its floor and oracle are stored."""
    boards = {}
    for name, suite in suites.items():
        per_label = {r.label: results[(r.spec, name)] for r in resolved}
        entries = entries_from_results(resolved, per_label)
        board = suite_board(entries, suite)
        boards[name] = board
    return boards


@command
def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_policy_arguments(parser, default=None)
    parser.add_argument(
        "--suite",
        nargs="+",
        default=["paper"],
        choices=[*suite_names(), "all"],
        help="suites to run (default: paper)",
    )
    add_output_arguments(parser, "compare")
    parser.add_argument(
        "--seconds",
        type=positive_float,
        default=None,
        help="shorten every episode to this many seconds (a quick look; the suite's version is "
        "then marked as not the published one)",
    )
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument(
        "--no-timing", action="store_true", help="skip the compute-time measurement"
    )
    add_executor_arguments(parser)
    args = parser.parse_args(argv)

    names = suite_names() if "all" in args.suite else list(dict.fromkeys(args.suite))
    specs = args.policy or builtin_names()
    folder = results_folder(parser, args, "compare", OUTPUTS)
    resolved = resolve_specs(parser, specs)
    executor = executor_from_args(args, parser)
    suites = {}
    for name in names:
        suite = get_suite(name)
        if args.seconds is not None:
            short = tuple(dataclasses.replace(e, seconds=args.seconds) for e in suite.episodes)
            suite = dataclasses.replace(
                suite, version=f"{suite.version}-{args.seconds:g}s", episodes=short
            )
        suites[name] = suite
    labels = {r.spec: r.label for r in resolved}
    figures = "paper" in suites and not args.no_figures

    start = time.perf_counter()
    print(
        f"{len(resolved)} policies x {', '.join(f'{n} ({len(s.episodes)})' for n, s in suites.items())} "
        f"episodes on {args.executor} ({getattr(executor, 'workers', 1)} workers)",
        file=sys.stderr,
    )
    results = runner.evaluate(
        [r.spec for r in resolved],
        list(suites.values()),
        executor=executor,
        record=lambda name: figures and name == "paper",
        batched={r.spec: r.batched for r in resolved},
        labels={r.spec: r.label for r in resolved},
    )
    simulated = time.perf_counter() - start

    command = command_line(argv, "ballbeam-compare")
    with folder as out:
        boards = _boards(resolved, results, suites)
        rows = [r for b in boards.values() for r in b.rows]
        pairs = [p for b in boards.values() for p in b.pairs]
        header = f"Generated by `{command}`."
        unscored = [n for n, b in boards.items() if not b.scores]
        if unscored:
            header += (
                f" No normalised score on {', '.join(unscored)}: no stored oracle results for "
                "the suite's version (`python -m ballbeam_gym.lab.oracle`; a `--seconds` run "
                "is another version), or rliable missing (the `stats` extra)."
            )
        write_leaderboard(rows, pairs, out, header)
        if not args.no_figures:
            write_profiles(boards, out / "figures")
        episode_rows = [
            {
                "policy": labels[spec],
                "suite": name,
                "suite_version": suites[name].version,
                "episode": r.index,
                "mode": suites[name].episodes[r.index].mode,
                "tags": " ".join(suites[name].episodes[r.index].tags),
                **r.metrics,
            }
            for (spec, name), per_episode in results.items()
            for r in per_episode
        ]
        write_csv(
            episode_rows,
            out / "episodes.csv",
            ("policy", "suite", "suite_version", "episode", "mode", "tags", *METRIC_COLUMNS),
        )
        if "paper" in suites:
            table = paper_rows(results, suites["paper"], labels)
            write_csv(table, out / "metrics.csv", CSV_COLUMNS)
            columns = {
                "simulation": check_claims(table, "sim"),
                "simulated rig": check_claims(table, "rig"),
            }
            report_header = (
                f"Generated by `{command}`: model (7) at 1 ms, 12 V supply, stops at +-0.095 rad, "
                "every controller with its default gains and the nominal Table I parameters as its "
                "design model; 'simulated rig' adds the default sensor and actuator model "
                "(ballbeam_gym.wrappers.RigWrapper). The settling band, 2 % of the cases' initial "
                "error 0.18 m = 3.6 mm, is this project's choice: the paper defines none. The full "
                "report, with the consistent plant and the sensitivity analysis, is "
                "`ballbeam-report`."
            )
            (out / "report.md").write_text(
                render_report(columns, table, EXPLANATIONS, report_header) + "\n"
            )
            print("\n".join(metrics_table(table)))
            for title, verdicts in columns.items():
                for v in verdicts:
                    print(f"  {title:14s} {v.status:15s} {v.claim}")
            if figures:
                from ballbeam_gym.lab.plots import case_figures

                paper = suites["paper"]
                for case in (1, 2, 3, 4):
                    for mode in paper.modes:
                        trajectories = {
                            labels[spec]: r.trajectory
                            for (spec, name), per_episode in results.items()
                            if name == "paper"
                            for r in per_episode
                            if paper.episodes[r.index].case == case
                            and paper.episodes[r.index].mode == mode
                        }
                        case_figures(trajectories, case, mode, out / "figures")
        timing = {}
        if not args.no_timing:
            pendulum_us = pendulum_step_time() * 1e6
            for r in resolved:
                timing[r.label] = runner.policy_timing(r)
            lines = [
                "# Compute time per control step (wall clock, not reproducible)",
                "",
                f"`predict()` on one observation per 1 ms step over case 1 (20 s), this machine; "
                f"Gymnasium's `Pendulum-v1.step()` took {pendulum_us:.1f} us in the same run.",
                "",
                "| policy | mean (us) | median (us) | 99th percentile (us) | max (us) | mean / Pendulum-v1 step |",
                "|---|---|---|---|---|---|",
            ]
            for label, t in timing.items():
                lines.append(
                    f"| {label} | {t['mean_us']:.1f} | {t['median_us']:.1f} | {t['p99_us']:.1f} | "
                    f"{t['max_us']:.0f} | {t['mean_us'] / pendulum_us:.2f} |"
                )
            (out / "timing.md").write_text("\n".join(lines) + "\n")
            timing["pendulum_v1_step_us"] = pendulum_us
        folder.record.update(
            {
                "command": command,
                "arguments": vars(args),
                "policies": [
                    {
                        "label": r.label,
                        "spec": r.spec,
                        "kind": r.kind,
                        "batched": r.batched,
                        "provenance": r.provenance,
                    }
                    for r in resolved
                ],
                "suites": {
                    n: {
                        "version": s.version,
                        "fingerprint": s.fingerprint(),
                        "episodes": len(s.episodes),
                    }
                    for n, s in suites.items()
                },
                "seconds_simulating": round(simulated, 1),
                "seconds_total": round(time.perf_counter() - start, 1),
                "compute_time_per_step": timing,
            }
        )
    print(
        f"\nwrote {args.out}/ (scorecard.md, scorecard.csv, pairs.csv, episodes.csv{', report.md, metrics.csv' if 'paper' in suites else ''}{', figures/' if figures else ''}, run.json) in {time.perf_counter() - start:.0f} s",
        file=sys.stderr,
    )
    return 0
