"""What the scripts share: argument types that fail early, policy and executor options.

Every argument is checked by ``argparse`` before the first episode runs: numbers by the types
below, policy specs by resolving them (:func:`resolve_specs`), the output folder by
:class:`~ballbeam_gym.lab.outputs.ResultsFolder`.
"""

from __future__ import annotations

import argparse
import functools
import math
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

__all__ = [
    "add_executor_arguments",
    "add_output_arguments",
    "add_policy_arguments",
    "command",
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
        help="policy specs, [LABEL=]TARGET[:key=value]...: a registered name (a family such as "
        "sac-rig is all its seeds, sac-rig@3 one), module:attr, an SB3 .zip (e.g. "
        "z=model.zip:frame_skip=20), an RL Zoo run folder, a training run's export, a tuned .json "
        "(see ballbeam_gym.lab.resolve); default: every registered policy",
    )
    parser.add_argument(
        "--list-policies",
        action=_ListPolicies,
        help="print every registered policy name (the built-in ones and installed packages') and exit",
    )


class _ListPolicies(argparse.Action):
    """``--list-policies``: print the registry's names, with who declares them, and exit."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> None:
        from . import registry

        for name, entry in registry.policies().items():
            print(f"{name:24s} {entry.value}  ({entry.distribution})")
        parser.exit()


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


_EXECUTORS: list[Any] = []


def executor_from_args(
    args: argparse.Namespace, parser: argparse.ArgumentParser | None = None
) -> Any:
    """The executor the arguments name (closed by :func:`command` when the script ends).

    A Ray address that does not answer stops the script with the parser's error when ``parser``
    is given.
    """
    from .executors import make_executor

    try:
        executor = make_executor(args.executor, jobs=args.jobs, address=args.address)
    except (ConnectionError, ValueError) as err:
        if parser is None:
            raise
        parser.error(str(err))
    _EXECUTORS.append(executor)
    return executor


def resolve_specs(parser: argparse.ArgumentParser, specs: Sequence[str]) -> list[Any]:
    """Resolve every spec now, so a bad one stops the script before any episode.

    A registered family named whole (``sac-rig``) becomes all its seeds (``sac-rig@0``, ...).

    Returns:
        The :class:`~ballbeam_gym.lab.resolve.ResolvedPolicy` objects, labels unique.
    """
    from .resolve import expand_families, resolve_policy

    resolved = []
    for spec in expand_families(list(specs)):
        try:
            resolved.append(resolve_policy(spec))
        except (ValueError, ImportError) as err:
            parser.error(str(err))
    labels = [r.label for r in resolved]
    duplicates = sorted({x for x in labels if labels.count(x) > 1})
    if duplicates:
        parser.error(f"policy labels must be unique, got {duplicates} twice; name them LABEL=SPEC")
    return resolved


OVERWRITE_HELP = (
    "write into a folder that holds files this project did not write (they are never touched: "
    "only the files an earlier run of this project wrote there are replaced), or replace an "
    "earlier run that would otherwise be refused"
)


def add_output_arguments(parser: argparse.ArgumentParser, tool: str) -> None:
    """``--out`` (default: a new folder ``results/<tool>-<date>-<time>``) and ``--overwrite``."""
    parser.add_argument(
        "--out",
        default=None,
        help=f"results folder (default: a new folder results/{tool}-<date>-<time> of its own)",
    )
    parser.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)


def results_folder(
    parser: argparse.ArgumentParser,
    args: argparse.Namespace,
    tool: str,
    outputs: Sequence[str],
    replace_earlier: bool = True,
) -> Any:
    """The :class:`~ballbeam_gym.lab.outputs.ResultsFolder` of ``--out`` / ``--overwrite``.

    Every refusal (see :mod:`ballbeam_gym.lab.outputs`) stops the script with the parser's error,
    before any episode runs. ``args.out`` is set to the folder's path.
    """
    from .outputs import ResultsFolder, default_out

    if args.out is None:
        args.out = str(default_out(tool))
    try:
        return ResultsFolder(
            args.out, tool=tool, outputs=outputs, overwrite=args.overwrite,
            replace_earlier=replace_earlier,
        )  # fmt: skip
    except ValueError as err:
        parser.error(str(err))


def _terminate(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def command(main: Callable[..., int]) -> Callable[..., int]:
    """A script's ``main`` that unwinds cleanly on SIGTERM and Ctrl-C, and closes its executors.

    On SIGTERM (or SIGINT) the script raises, its results folder discards the unfinished run and
    the executor stops its workers; the previous results stay as they were. Console scripts and
    ``scripts/*.py`` call the decorated ``main``; tests call it with an argument list.
    """

    @functools.wraps(main)
    def wrapped(*args: Any, **kwargs: Any) -> int:
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _terminate)
        try:
            return main(*args, **kwargs)
        except KeyboardInterrupt:
            print("interrupted; the previous results are unchanged", file=sys.stderr)
            return 130
        finally:
            while _EXECUTORS:
                _EXECUTORS.pop().close()
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    return wrapped


def command_line(argv: Sequence[str] | None, command: str) -> str:
    """The command as it was typed (for provenance): ``ballbeam-compare ...``, or ``python -m ...``.

    Args:
        argv: the arguments (None: ``sys.argv[1:]``).
        command: the console script (``"ballbeam-compare"``) or ``"-m module"``.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    head = ["python", command] if command.startswith("-m ") else [command]
    return " ".join([*head, *args])
