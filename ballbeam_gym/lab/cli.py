"""What the scripts share: argument types that fail early, policy and executor options.

Every argument is checked by ``argparse`` before the first episode runs: numbers by the types
below, policy specs by resolving them (:func:`resolve_specs`), the output folder by
:class:`~ballbeam_gym.lab.outputs.ResultsFolder`.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import Any

__all__ = [
    "add_executor_arguments",
    "add_policy_arguments",
    "command_line",
    "count",
    "executor_from_args",
    "positive_float",
    "positive_int",
    "resolve_specs",
    "results_folder",
]


def _integer(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An ``argparse`` type: an integer >= 1."""
    return _integer(text, 1)


def count(text: str) -> int:
    """An ``argparse`` type: an integer >= 0."""
    return _integer(text, 0)


def positive_float(text: str) -> float:
    """An ``argparse`` type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def add_policy_arguments(parser: argparse.ArgumentParser, default: Sequence[str] | None) -> None:
    """``--policy SPEC ...`` (and its alias ``--controllers``)."""
    parser.add_argument(
        "--policy",
        "--controllers",
        dest="policy",
        nargs="+",
        default=None if default is None else list(default),
        metavar="SPEC",
        help="policy specs, [LABEL=]TARGET[:key=value]...: a built-in name, module:attr, an SB3 "
        ".zip (e.g. z=model.zip:frame_skip=20), an RL Zoo run folder, a ballbeam_gym.agents.train run, a "
        "tuned .json (see ballbeam_gym.agents.resolve); default: every built-in policy",
    )


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--executor``, ``--jobs`` and ``--address``."""
    from .executors import EXECUTORS, default_jobs

    parser.add_argument(
        "--executor", choices=EXECUTORS, default="process", help="where episodes run"
    )
    parser.add_argument(
        "--jobs", type=positive_int, default=min(2, default_jobs()), help="local worker processes"
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster for --executor ray: auto or HOST:PORT (default: a local Ray instance)",
    )


def executor_from_args(args: argparse.Namespace) -> Any:
    """The executor the arguments name."""
    from .executors import make_executor

    return make_executor(args.executor, jobs=args.jobs, address=args.address)


def resolve_specs(parser: argparse.ArgumentParser, specs: Sequence[str]) -> list[Any]:
    """Resolve every spec now, so a bad one stops the script before any episode.

    Returns:
        The :class:`~ballbeam_gym.agents.resolve.ResolvedPolicy` objects, labels unique.
    """
    from ballbeam_gym.agents.resolve import resolve_policy

    resolved = []
    for spec in specs:
        try:
            resolved.append(resolve_policy(spec))
        except (ValueError, ImportError) as err:
            parser.error(str(err))
    labels = [r.label for r in resolved]
    duplicates = sorted({x for x in labels if labels.count(x) > 1})
    if duplicates:
        parser.error(f"policy labels must be unique, got {duplicates} twice; name them LABEL=SPEC")
    return resolved


def results_folder(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Any:
    """The :class:`~ballbeam_gym.lab.outputs.ResultsFolder` of ``--out`` / ``--overwrite``.

    A folder that is neither empty nor an earlier run stops the script with the parser's error,
    before any episode runs.
    """
    from .outputs import ResultsFolder

    try:
        return ResultsFolder(args.out, overwrite=args.overwrite)
    except ValueError as err:
        parser.error(str(err))


def command_line(argv: Sequence[str] | None, script: str) -> str:
    """The command as it was typed (for provenance)."""
    args = list(sys.argv[1:] if argv is None else argv)
    return " ".join(["python", script, *args])
