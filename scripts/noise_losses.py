"""Episodes lost to sensor noise: each noisy episode of a suite run as it is and with the noise off.

    python scripts/noise_losses.py lqr lqr-tuned tsfadsc-tuned --suite test --jobs 2

Issue 22's target: no tuned classical controller loses more than 5 % of the ``test`` suite's rig
episodes to sensor noise. An episode is **lost to the noise** when the policy balances it with
the rig's position noise off and fails it with the noise on — the same episode otherwise (ball,
start, reference, plant, delay, seed), so the count is paired and says what the noise alone
costs. Episodes the policy fails either way are counted apart. The share is of the suite's
noisy episodes (the ones the noise can cost anything). The last column is the median
steady-state error (mean |y - y_d| over the episode's last quarter, ``steady_state_error_m``) of
the episodes it balances quiet, with the noise off and on: a ball kept but off the band shows
there as an offset.

Settings are specs like any other (``smc-tuned:phi=0.1``), so a gain's share in the loss is a
run on ``validation``, where design questions are asked::

    python scripts/noise_losses.py smc-tuned smc-tuned:phi=0.1 smc-tuned:pole=5 --suite validation

``--noisy-from FOLDER`` takes the noisy episodes' outcomes from a ``ballbeam-compare`` folder
that ran the same suite version (its ``run.json`` fingerprint is checked, so a ``--seconds``
run matches a ``ballbeam-compare --seconds`` one; the policy's label there must be its spec
here) and runs only the noise-off twins: half the work, for the NMPC an
hour of CPU less.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from ballbeam_gym.lab.commands.leaderboard import read_run
from ballbeam_gym.lab.executors import ProcessExecutor, SerialExecutor
from ballbeam_gym.lab.runner import evaluate
from ballbeam_gym.lab.suites import Suite, get_suite


def quiet_twin(suite: Suite) -> tuple[Suite, Suite]:
    """The suite's noisy episodes as they are, and the same episodes with the noise off."""
    noisy = [e for e in suite.episodes if e.rig and e.rig.get("noise")]
    on = dataclasses.replace(suite, name=f"{suite.name}-noisy", version=f"{suite.version}-noisy",
                             episodes=tuple(noisy))  # fmt: skip
    off = dataclasses.replace(
        suite, name=f"{suite.name}-noise-off", version=f"{suite.version}-noise-off",
        episodes=tuple(dataclasses.replace(e, rig={**e.rig, "noise": False}) for e in noisy),  # type: ignore[dict-item]
    )  # fmt: skip
    return on, off


def recorded_outcomes(
    folder: Path, suite: Suite, specs: list[str]
) -> dict[str, dict[int, tuple[bool, float]]]:
    """Per spec, the success and steady-state error (m) of each episode of ``suite`` in a folder.

    Raises:
        SystemExit: for a folder that is not a comparison, did not run this suite version or
            lacks a spec's episodes.
    """
    try:
        record, results = read_run(folder)
    except ValueError as err:
        raise SystemExit(str(err)) from None
    if record["suites"].get(suite.name, {}).get("fingerprint") != suite.fingerprint():
        raise SystemExit(f"{folder} did not run suite {suite.name!r} version {suite.version!r}")
    out = {
        spec: {r.index: _outcome(r.metrics) for r in results.get((spec, suite.name), [])}
        for spec in specs
    }
    missing = [spec for spec, done in out.items() if len(done) != len(suite.episodes)]
    if missing:
        raise SystemExit(f"{folder} has not every {suite.name} episode of {missing}")
    return out


def _outcome(m: dict[str, object]) -> tuple[bool, float]:
    return bool(m["success"]), float(m["steady_state_error_m"])  # type: ignore[arg-type]


def _median_mm(errors: list[float]) -> str:
    return f"{1e3 * float(np.median(errors)):.2f}" if errors else "-"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy", nargs="+", help="policy specs")
    parser.add_argument("--suite", default="test")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (1: this process)")
    parser.add_argument(
        "--seconds", type=float, default=None, help="cut every episode (a quick look)"
    )
    parser.add_argument(
        "--noisy-from", type=Path, default=None, metavar="FOLDER",
        help="the noisy episodes' outcomes from this ballbeam-compare folder (run only the twins)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    suite = get_suite(args.suite)
    if args.seconds is not None:
        short = tuple(dataclasses.replace(e, seconds=args.seconds) for e in suite.episodes)
        suite = dataclasses.replace(
            suite, version=f"{suite.version}-{args.seconds:g}s", episodes=short
        )
    recorded = recorded_outcomes(args.noisy_from, suite, args.policy) if args.noisy_from else None
    on, off = quiet_twin(suite)
    executor = SerialExecutor() if args.jobs == 1 else ProcessExecutor(args.jobs)
    try:
        results = evaluate(args.policy, [off] if recorded else [on, off], executor=executor)
    finally:
        executor.close()
    n = len(on.episodes)
    print(f"| {args.suite}: {n} noisy episodes | balanced, noise off | balanced, noise on | lost to "
          "the noise (share of the noisy episodes) | gained with the noise | failed either way | "
          "steady-state error of those balanced quiet, noise off / on (median, mm) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for spec in args.policy:
        quiet = [_outcome(r.metrics) for r in results[(spec, off.name)]]
        noisy = (
            [recorded[spec][r.index] for r in results[(spec, off.name)]]
            if recorded
            else [_outcome(r.metrics) for r in results[(spec, on.name)]]
        )
        pairs = list(zip(quiet, noisy, strict=True))
        lost = sum(q and not z for (q, _), (z, _) in pairs)
        gained = sum(z and not q for (q, _), (z, _) in pairs)
        neither = sum(not q and not z for (q, _), (z, _) in pairs)
        held = [(qe, ze) for (q, qe), (_, ze) in pairs if q]
        offsets = f"{_median_mm([qe for qe, _ in held])} / {_median_mm([ze for _, ze in held])}"
        print(f"| {spec} | {sum(q for q, _ in quiet)} | {sum(z for z, _ in noisy)} | {lost} "
              f"({lost / n:.1%}) | {gained} | {neither} | {offsets} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
