"""The full reproduction report: the paper's statements, their evidence, sensitivity and ablations.

    ballbeam-report                      # 30-40 minutes on 2 cores -> results/report-<date>-<time>/
    ballbeam-report --out results/report-v2 --sweep-episodes 1000 \
        --leaderboard results/v2-leaderboard-7 results/v2-stress-lb-7 results/v2-tracking-lb-7

Runs, for the report in ``--out``/report.md:

* the paper suite (cases 1-4, simulation and simulated rig) for every built-in policy;
* the cases on the power-consistent plant (``model="consistent"``) with the controllers still
  designed on (7)/(8): model mismatch;
* the sensitivity of each statement to the SMC's sliding poles (2-5 rad/s), the size of case 4's
  pulse (0.5-3x), TSFADSC's boundary layer (0.5-2x) and, where tuned configurations ship, to
  tuning;
* the gain ablation of case 1 (DSC with TSFADSC's effective gains);
* TSFADSC's adaptive-law variants on the holdout suite and the sweep;
* the robustness sweep (``--sweep-episodes`` Monte-Carlo episodes) of the default classical
  controllers and every seed of every registered agent family
  (:func:`ballbeam_gym.lab.registry.families`), with Wilson intervals per band of impulse; the
  NMPC's own smaller sweep (``--nmpc-sweep-episodes``);
* the learned policies on the rig (:func:`ballbeam_gym.lab.rig_study.rig_study`, the policies of
  :func:`~ballbeam_gym.lab.rig_study.default_policies`): the smoothness bars on the paper's cases
  under the rig model, noise off and on and on the consistent plant;
* with ``--leaderboard FOLDER ...`` (comparisons or leaderboards of protocol v2's suites, run
  before): classical against learned control, per suite, from their paired tests
  (:mod:`ballbeam_gym.lab.verdicts`; nothing is simulated for it).

Every table is also written as CSV; run.json has the command and the timings.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time

import numpy as np

from ballbeam_gym.lab import registry
from ballbeam_gym.lab.cli import (
    add_executor_arguments,
    add_output_arguments,
    command,
    command_line,
    executor_from_args,
    positive_int,
    results_folder,
)
from ballbeam_gym.lab.experiments import CSV_COLUMNS, SweepRanges, paper_rows, sweep, sweep_summary
from ballbeam_gym.lab.outputs import write_csv
from ballbeam_gym.lab.report import EXPLANATIONS, check_claims, render_report
from ballbeam_gym.lab.resolve import builtin_names, expand_families, parse_spec
from ballbeam_gym.lab.rig_study import SMOOTHNESS_COLUMNS, default_policies, rig_study
from ballbeam_gym.lab.runner import evaluate
from ballbeam_gym.lab.scorecard import paired_tests, scorecard_rows
from ballbeam_gym.lab.studies import (
    DEFAULT_ROLES,
    gain_ablation,
    gap_share,
    paper_episodes,
    role_rows,
    sensitivity_axes,
)
from ballbeam_gym.lab.suites import get_suite
from ballbeam_gym.lab.verdicts import render_verdicts

ADAPTATIONS = ("paper", "sigma", "dead_zone", "projection")


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


@command
def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sweep-episodes", type=positive_int, default=1000)
    parser.add_argument(
        "--nmpc-sweep-episodes",
        type=positive_int,
        default=200,
        help="the NMPC's own sweep (about 5 s of CPU per episode), with the classical controllers on the same episodes",
    )
    parser.add_argument("--seed", type=int, default=0, help="the sweep's seed")
    parser.add_argument(
        "--leaderboard", nargs="+", default=[], metavar="FOLDER",
        help="folders of ballbeam-compare or ballbeam-leaderboard runs (protocol v2's test, "
        "stress, tracking): the report's verdict, classical against learned control, from their "
        "paired tests",
    )  # fmt: skip
    add_executor_arguments(parser)
    add_output_arguments(parser, "report")
    args = parser.parse_args(argv)
    try:  # read before any work: a bad folder is refused now, not after the sweeps
        verdict_text = render_verdicts(args.leaderboard, level=3) if args.leaderboard else ""
    except (OSError, ValueError) as err:
        parser.error(str(err))
    folder = results_folder(
        parser,
        args,
        "report",
        ("metrics.csv", "consistent.csv", "smoothness.csv", "sensitivity.csv", "report.md"),
    )
    executor = executor_from_args(args, parser)
    start = time.perf_counter()
    command = command_line(argv, "ballbeam-report")

    def say(text: str) -> None:
        print(f"[{time.perf_counter() - start:5.0f} s] {text}", file=sys.stderr)

    say("paper suite, every built-in policy")
    paper = get_suite("paper")
    specs = expand_families(builtin_names())  # a family of trained seeds: every seed
    labels = {s: parse_spec(s).label for s in specs}  # a family's seed: sac-rig@0
    results = evaluate(specs, [paper], executor=executor)
    table = paper_rows(results, paper, labels)

    say("the consistent plant (model mismatch)")
    consistent = role_rows(DEFAULT_ROLES, paper_episodes(model="consistent"), executor)
    columns = {
        "simulation": check_claims(table, "sim"),
        "simulated rig": check_claims(table, "rig"),
        "consistent plant": check_claims(consistent, "sim"),
    }

    say("sensitivity")
    tuned = {role: f"{role}-tuned" for role in DEFAULT_ROLES if f"{role}-tuned" in registry.names()}
    sensitivities = sensitivity_axes(executor, tuned=tuned or None)

    say("gain ablation")
    ablation = gain_ablation()
    share_gain, share_rest = gap_share(ablation)
    k = ablation["effective_gains"]
    ablation_text = (
        f"Inside its boundary layers TSFADSC's switching terms rho_i sat(S_i/phi_i) are linear, so in "
        f"case 1 it acts like DSC with the gains k_i + rho_i/phi_i. At t = {ablation['at_s']:g} s "
        f"those are ({', '.join(f'{v:.2f}' for v in k)}) against the paper's (0.5, 1, 30, 30).\n\n"
        + _table(
            ["case 1", "settling time", "IAE (m s)", "balances"],
            [
                [
                    n,
                    f"{ablation['settling'][n]:.2f} s",
                    f"{ablation['iae'][n]:.3f}",
                    str(ablation["success"][n]),
                ]
                for n in ablation["settling"]
            ],
        )
        + f"\n\nOf the {ablation['settling']['dsc'] - ablation['settling']['tsfadsc']:.2f} s by which "
        f"TSFADSC settles sooner than DSC, DSC with TSFADSC's effective gains recovers "
        f"{100 * share_gain:.0f} %: most of case 1's gap is the gain, not the T-S model or the "
        f"adaptation, which account for the remaining {100 * share_rest:.0f} %."
    )

    say("adaptive-law variants: holdout")
    holdout = get_suite("holdout")
    variants = [f"tsfadsc:adaptation='{a}'" if a != "paper" else "tsfadsc" for a in ADAPTATIONS]
    names = dict(zip(variants, ADAPTATIONS, strict=True))
    adapt = evaluate(variants, [holdout], executor=executor)
    adapt_rows = scorecard_rows(adapt, {"holdout": holdout}, names)
    adapt_pairs = paired_tests(adapt, {"holdout": holdout}, names)
    say("adaptive-law variants: sweep")
    ranges = SweepRanges()
    edges = np.linspace(*ranges.disturbance_impulse, 5)
    adapt_sweep = sweep(variants, args.sweep_episodes, ranges, seed=args.seed, executor=executor)
    rows_a = []
    for spec in variants:
        card = next(r for r in adapt_rows if r["policy"] == names[spec] and r["mode"] == "all")
        s = sweep_summary(adapt_sweep[spec], edges)
        rows_a.append(
            [
                names[spec],
                f"{card['success_rate']:.3f} [{card['success_low']:.3f}, {card['success_high']:.3f}]",
                f"{s['success']:.3f} [{s['low']:.3f}, {s['high']:.3f}]",
                f"{s['bins'][-1][3]:.2f} [{s['bins'][-1][4]:.2f}, {s['bins'][-1][5]:.2f}]",
            ]
        )
    versus = [
        f"{p['policy']} vs {p['next_policy']}: McNemar p = {p['mcnemar_p_holm']:.3g} (Holm)"
        for p in adapt_pairs
        if p["mode"] == "all"
    ]
    adaptation_text = (
        "TSFADSC's adaptive laws rho_i' = beta_i |S_i| only grow. The robust modifications "
        "(ballbeam_gym.controllers.TSFADSC(adaptation=...)), measured on the holdout suite and on the sweep "
        f"({args.sweep_episodes} episodes, seed {args.seed}); 95 % Wilson intervals:\n\n"
        + _table(
            [
                "adaptive law",
                "holdout success",
                "sweep success",
                f"sweep success, impulse > {edges[-2]:.3f} N s",
            ],
            rows_a,
        )
        + "\n\nPaired on the holdout episodes (ranked by success): "
        + "; ".join(versus)
        + "."
    )

    say("robustness sweep")
    # the default classical controllers (the NMPC has its own, smaller sweep) and every family
    swept_names = ("dsc", "tsfadsc", "smc", "lqr", *registry.families())
    sweep_specs = [s for s in expand_families(list(swept_names)) if s in specs]
    swept = sweep(sweep_specs, args.sweep_episodes, ranges, seed=args.seed, executor=executor)
    rows_s = []
    for spec in sweep_specs:
        s = sweep_summary(swept[spec], edges)
        rows_s.append(
            [
                labels[spec],
                f"{s['success']:.3f} [{s['low']:.3f}, {s['high']:.3f}]",
                f"{s['terminated']:.3f}",
            ]
            + [f"{rate:.2f} [{lo:.2f}, {hi:.2f}]" for _, _, _, rate, lo, hi in s["bins"]]
        )
    robust = {labels[spec]: sweep_summary(swept[spec], edges) for spec in sweep_specs}
    robust = {k: v for k, v in robust.items() if v["success"] >= 0.8}
    weakest = min(robust, key=lambda k: robust[k]["bins"][-1][3]) if robust else None
    finding = ""
    if weakest is not None:
        others = ", ".join(f"{k} {v['bins'][-1][3]:.2f}" for k, v in robust.items() if k != weakest)
        finding = (
            f"\n\nOf the designs that succeed in at least 80 % of the episodes, {weakest} succeeds "
            f"least often under impulses above {edges[-2]:.3f} N s: {robust[weakest]['bins'][-1][3]:.2f} "
            f"against {others}."
        )
    sweep_text = (
        f"{args.sweep_episodes} Monte-Carlo episodes (`ballbeam-sweep`'s ranges: balls of "
        "0.018-0.032 kg and 8-10 mm, x1(0) in [0.02, 0.38] m, x2(0) in +-0.1 m/s, x3(0) in +-0.08 rad, "
        "y_d in [0.1, 0.3] m, a 0.1 s force pulse between 5 and 12 s of up to 0.016 N s of either "
        "sign), every policy on the same episodes; success with 95 % Wilson intervals, overall and "
        "per band of |impulse|:\n\n"
        + _table(
            [
                "policy",
                "success",
                "ball left the beam",
                *(f"{a:.3f}-{b:.3f} N s" for a, b in itertools.pairwise(edges)),
            ],
            rows_s,
        )
        + finding
    )

    if "nmpc" in specs:
        say("NMPC sweep")
        nmpc_specs = [s for s in ("nmpc", "tsfadsc", "smc", "lqr", "dsc") if s in specs]
        n_small = args.nmpc_sweep_episodes
        small = sweep(nmpc_specs, n_small, ranges, seed=args.seed, executor=executor)
        rows_n = []
        for spec in nmpc_specs:
            s = sweep_summary(small[spec], edges)
            rows_n.append(
                [labels[spec], f"{s['success']:.3f} [{s['low']:.3f}, {s['high']:.3f}]"]
                + [f"{rate:.2f} [{lo:.2f}, {hi:.2f}]" for _, _, _, rate, lo, hi in s["bins"]]
            )
        sweep_text += (
            f"\n\nThe NMPC costs about 5 s of CPU per 20 s episode, so it gets its own sweep of "
            f"{n_small} episodes (the same ranges and seed), the classical controllers beside it on "
            "the same episodes:\n\n"
            + _table(
                [
                    "policy",
                    "success",
                    *(f"{a:.3f}-{b:.3f} N s" for a, b in itertools.pairwise(edges)),
                ],
                rows_n,
            )
        )

    say("learned policies on the rig")
    rig_specs = [s for s in expand_families(list(default_policies())) if s in specs]
    study = rig_study(rig_specs, labels, executor=executor, level=3, holdout=False)
    classical = [labels[s] for s in rig_specs if "@" not in s]
    rig_text = (
        "The classical controllers and every seed of every shipped agent family (the first agents, "
        "trained on the plain 1 ms model; the rig agents; the families of protocol v2) on the "
        "paper's cases under the rig model, with the noise off and on and on the consistent "
        "plant. The bars: under the default rig the voltage's total variation at most "
        "38 V/s (SMC's in case 1); with the noise on the integral of u^2 at most 1.5 times "
        "TSFADSC's and the beam's rate after settling at most 0.1 rad/s RMS; in the band from "
        "8 s on (18 s in case 4) and never on a stop. Each bar is a policy's own; how the "
        "policies rank against each other is the next section's, from paired tests on protocol "
        "v2's suites.\n\n"
        + study.verdicts([labels[s] for s in rig_specs if labels[s] not in classical], classical)
        + "\n\n"
        + study.smoothness_md
    )
    if verdict_text:
        learned_text = (
            "Per suite of protocol v2 ([the leaderboard](leaderboard.md) has every row): the best "
            "classical controller and the best learned policy (the lowest rank of each side; ranks "
            "allow ties) and their paired tests on the same episodes — Wilcoxon on the cost J over "
            "all episodes, McNemar on success, Holm within the pair.\n\n" + verdict_text
        )
    else:
        learned_text = (
            "Not run here: give `--leaderboard` the folders of `ballbeam-compare` or "
            "`ballbeam-leaderboard` runs on protocol v2's suites."
        )

    header = (
        f"Generated by `{command}`: model (7) at 1 ms, 12 V supply, stops at +-0.095 rad, every "
        "controller designed on the nominal Table I parameters. 'Simulated rig' adds the default "
        "sensor and actuator model (ballbeam_gym.wrappers.RigWrapper); a simulated rig is not an "
        "experiment. 'Consistent plant' is this project's power-consistent model "
        "(model='consistent', rotor inertia J_m = 1.1e-5 kg m^2) with the controllers still "
        "designed on (7)/(8). The settling band, 2 % of the cases' initial error 0.18 m = 3.6 mm, "
        "is this project's choice: the paper defines none."
    )
    sections = [
        ("Case 1: the gain, or the T-S model and the adaptation?", ablation_text),
        ("TSFADSC's adaptive laws", adaptation_text),
        ("Robustness sweep", sweep_text),
        ("Learned policies on the rig", rig_text),
        ("Classical against learned control (protocol v2)", learned_text),
    ]
    with folder as out:
        write_csv(table, out / "metrics.csv", CSV_COLUMNS)
        write_csv(consistent, out / "consistent.csv", CSV_COLUMNS)
        write_csv(study.smoothness, out / "smoothness.csv", SMOOTHNESS_COLUMNS)
        write_csv(
            [
                {
                    "claim": s.claim,
                    "axis": s.axis,
                    "status": s.status,
                    **{
                        f"setting_{i}": f"{lab}={h}"
                        for i, (lab, h) in enumerate(zip(s.settings, s.holds, strict=True))
                    },
                }
                for s in sensitivities
            ],
            out / "sensitivity.csv",
            ("claim", "axis", "status", *(f"setting_{i}" for i in range(4))),
        )
        text = render_report(columns, table, EXPLANATIONS, header, sensitivities, sections)
        (out / "report.md").write_text(text + "\n")
        folder.record.update({"command": command, "seconds": round(time.perf_counter() - start, 1)})
    say(f"wrote {args.out}/report.md")
    return 0
