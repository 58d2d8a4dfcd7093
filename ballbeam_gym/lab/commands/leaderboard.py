"""One leaderboard from several comparison runs: the policies of each, ranked together per suite.

    ballbeam-leaderboard results/v2-test-a results/v2-test-ppo --out results/leaderboard

A comparison (``ballbeam-compare``) ranks the policies it ran. Policies evaluated at different
times (a new agent family, a controller tuned later) join one table here: each folder's
``episodes.csv`` gives every episode's metrics, its ``run.json`` the suites' versions and
fingerprints and the policies' specs and provenance. The folders must have run the same version
of a suite (checked against the registered suite and its fingerprint); a policy label may appear
in one folder only, unless ``--replace-earlier`` is given: then a label's run is taken from the
last folder that has it (a controller re-tuned, or an agent retrained, after the first
comparison), and the table's header says which runs were replaced. ``--exclude LABEL ...``
leaves rows out (a policy's label, or a family's name for all its seeds), named in the header
too. The table is the one ``ballbeam-compare`` writes (:mod:`..leaderboard`): the tests of a
pair depend on the pair's episodes only, so a policy's rank against another does not depend on
which run it came from.

The metrics come from the CSV's six significant digits, so J can differ from the comparison's in
the last digits; the verdicts, at p-values and differences many orders above that, do not.

Writes ``scorecard.csv``, ``pairs.csv``, ``scorecard.md`` and ``figures/profile-<suite>.png``
into ``--out``, with ``run.json`` naming the source folders.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

from ballbeam_gym.lab.cli import add_output_arguments, command, command_line, results_folder
from ballbeam_gym.lab.leaderboard import (
    Entry,
    SuiteBoard,
    design_budget,
    family_of,
    policy_interface,
    suite_board,
    write_leaderboard,
    write_profiles,
)
from ballbeam_gym.lab.metrics import METRIC_COLUMNS
from ballbeam_gym.lab.outputs import RECORD
from ballbeam_gym.lab.runner import EpisodeResult
from ballbeam_gym.lab.suites import get_suite

OUTPUTS = ("scorecard.csv", "scorecard.md", "pairs.csv", "figures")


def _value(text: str) -> Any:
    """A CSV cell back to a value: empty None, True/False, numbers, else the text."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        number = float(text)
    except ValueError:
        return text
    return int(number) if text.lstrip("-").isdigit() else number


def read_run(folder: Path) -> tuple[dict[str, Any], dict[tuple[str, str], list[EpisodeResult]]]:
    """A comparison folder's record and its results ``{(label, suite): [EpisodeResult]}``.

    Raises:
        ValueError: for a folder without ``episodes.csv`` and ``run.json`` of a comparison.
    """
    episodes, record_path = folder / "episodes.csv", folder / RECORD
    if not episodes.is_file() or not record_path.is_file():
        raise ValueError(
            f"{folder} is not a ballbeam-compare results folder (needs episodes.csv and {RECORD})"
        )
    record = json.loads(record_path.read_text())
    if not isinstance(record, dict) or "suites" not in record or "policies" not in record:
        raise ValueError(f"{record_path} is not a ballbeam-compare record")
    results: dict[tuple[str, str], list[EpisodeResult]] = {}
    with episodes.open() as f:
        for row in csv.DictReader(f):
            metrics = {k: _value(row[k]) for k in METRIC_COLUMNS if k in row}
            key = (row["policy"], row["suite"])
            results.setdefault(key, []).append(EpisodeResult(int(row["episode"]), metrics))
    return record, results


def _family(policy: dict[str, Any]) -> str:
    """The family a run record's policy belongs to (``ppo@3``: ``ppo``), or ``""``."""
    return family_of(policy["label"], (policy.get("provenance") or {}).get("family")) or ""


def _entries(
    sources: list[tuple[Path, dict[str, Any], dict[tuple[str, str], list[EpisodeResult]]]],
    suite: str,
) -> list[Entry]:
    """The suite's entries over every folder; a family's seeds (``ppo@3``) are one entry."""
    from ballbeam_gym.lab.resolve import resolve_policy

    groups: dict[str, list[tuple[dict[str, Any], list[EpisodeResult]]]] = {}
    owner: dict[str, Path] = {}
    for folder, record, results in sources:
        for policy in record["policies"]:
            label = policy["label"]
            if (label, suite) not in results:
                continue
            if label in owner:
                raise ValueError(f"policy {label!r} is in both {owner[label]} and {folder}")
            owner[label] = folder
            key = _family(policy) or label
            groups.setdefault(key, []).append((policy, results[(label, suite)]))
    entries = []
    for key, members in groups.items():
        first = members[0][0]
        try:  # the interface from the policy itself (built-ins and files resolve again)
            period, measurement = policy_interface(resolve_policy(first["spec"]).policy)
        except Exception:  # a spec that no longer resolves here: the interface is unknown
            period, measurement = None, None
        budgets = [design_budget(p.get("provenance") or {}) for p, _ in members]
        entries.append(
            Entry(
                policy=key,
                runs=[r for _, r in members],
                family=_family(first),
                budget_env_s=None if None in budgets else float(sum(budgets)),  # type: ignore[arg-type]
                decision_period_ms=period,
                measurement=measurement,
            )
        )
    return entries


@command
def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``ballbeam-leaderboard``)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path, help="ballbeam-compare results folders")
    parser.add_argument("--suite", nargs="+", default=None, help="default: every suite they ran")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument(
        "--replace-earlier",
        action="store_true",
        help="a label in several folders is taken from the last of them (default: refused)",
    )
    parser.add_argument(
        "--exclude", nargs="+", default=[], metavar="LABEL",
        help="leave these rows out (a policy's label or a family's name), named in the header",
    )  # fmt: skip
    add_output_arguments(parser, "leaderboard")
    args = parser.parse_args(argv)
    sources = []
    for folder in args.folders:
        try:
            record, results = read_run(folder)
        except ValueError as err:
            parser.error(str(err))
        sources.append((folder, record, results))
    owner: dict[str, Path] = {}
    replaced: dict[str, list[Path]] = {}
    for folder, record, _ in sources:
        for policy in record["policies"]:
            label = policy["label"]
            if label in owner:
                if not args.replace_earlier:
                    parser.error(
                        f"policy {label!r} is in both {owner[label]} and {folder}: a label names "
                        "one run (--replace-earlier takes it from the last folder)"
                    )
                replaced.setdefault(label, []).append(owner[label])
            owner[label] = folder
    rows_of: dict[str, str] = {}  # label -> the row it joins (its family's, or its own)
    for folder, record, _ in sources:
        for policy in record["policies"]:
            if owner[policy["label"]] == folder:
                rows_of[policy["label"]] = _family(policy) or policy["label"]
    unknown = [x for x in args.exclude if x not in rows_of and x not in rows_of.values()]
    if unknown:
        parser.error(
            f"--exclude {' '.join(unknown)}: no such row; the rows are "
            f"{sorted(set(rows_of.values()))}"
        )
    excluded = set(args.exclude)
    for label, row in rows_of.items():
        if label in excluded or row in excluded:
            del owner[label]  # no folder owns it: its runs are left out
            replaced.pop(label, None)
    if not owner:
        parser.error(f"--exclude {' '.join(args.exclude)} leaves no row")
    sources = [
        (
            folder,
            {
                **record,
                "policies": [p for p in record["policies"] if owner.get(p["label"]) == folder],
            },
            {k: v for k, v in results.items() if owner.get(k[0]) == folder},
        )
        for folder, record, results in sources
    ]
    suites: dict[str, dict[str, Any]] = {}
    for folder, record, _ in sources:
        for name, info in record["suites"].items():
            if name in suites and suites[name]["fingerprint"] != info["fingerprint"]:
                parser.error(
                    f"{folder} ran suite {name!r} version {info['version']!r}, another folder "
                    f"version {suites[name]['version']!r}: one table needs the same episodes"
                )
            suites[name] = info
    names = args.suite or list(suites)
    for name in names:
        if name not in suites:
            parser.error(f"suite {name!r} is in none of the folders; they ran {sorted(suites)}")
    folder_out = results_folder(parser, args, "leaderboard", OUTPUTS)
    checked = {}  # every suite refused or accepted before any board is computed
    for name in names:
        suite = get_suite(name, check=False)
        if suite.fingerprint() != suites[name]["fingerprint"]:
            parser.error(
                f"suite {name!r}: the folders ran version {suites[name]['version']!r}, not the "
                f"registered version {suite.version!r} (a --seconds run cannot be ranked here)"
            )
        entries = _entries(sources, name)
        if not entries:
            parser.error(f"suite {name!r}: no row is left after --exclude {' '.join(args.exclude)}")
        checked[name] = (entries, suite)
    boards: dict[str, SuiteBoard] = {
        name: suite_board(entries, suite) for name, (entries, suite) in checked.items()
    }
    with folder_out as out:
        rows = [r for b in boards.values() for r in b.rows]
        pairs = [p for b in boards.values() for p in b.pairs]
        sources_text = ", ".join(f"`{f}`" for f in args.folders)
        header = f"Generated by `{command_line(argv, 'ballbeam-leaderboard')}` from {sources_text}."
        if replaced:
            header += (
                " Replaced: "
                + "; ".join(
                    f"`{label}` from `{owner[label]}` (not {', '.join(f'`{f}`' for f in earlier)})"
                    for label, earlier in replaced.items()
                )
                + "."
            )
        if excluded:
            header += " Left out: " + ", ".join(f"`{x}`" for x in args.exclude) + "."
        write_leaderboard(rows, pairs, out, header)
        if not args.no_figures:
            write_profiles(boards, out / "figures")
        folder_out.record.update(
            {
                "command": command_line(argv, "ballbeam-leaderboard"),
                "sources": [str(f) for f in args.folders],
                "replaced": {label: str(owner[label]) for label in replaced},
                "excluded": list(args.exclude),
                "suites": {n: suites[n] for n in names},
            }
        )
    print(f"wrote {args.out}/ (scorecard.md, scorecard.csv, pairs.csv)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
