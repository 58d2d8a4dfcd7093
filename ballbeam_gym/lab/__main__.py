"""``python -m ballbeam_gym.lab COMMAND [ARGS]``: the benchmark's commands (see :mod:`.commands`)."""

from __future__ import annotations

import importlib
import sys

from .commands import COMMANDS


def main(argv: list[str] | None = None) -> int:
    """Dispatch to a command's ``main``; without one, list the commands."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help") or args[0] not in COMMANDS:
        known = ", ".join(COMMANDS)
        print(
            "usage: python -m ballbeam_gym.lab COMMAND [ARGS]\n\n"
            f"commands: {known}\n(each also installed as ballbeam-COMMAND; "
            "python -m ballbeam_gym.lab COMMAND --help for its arguments)"
        )
        return 0 if not args or args[0] in ("-h", "--help") else 2
    module = importlib.import_module(COMMANDS[args[0]])
    sys.argv = [f"ballbeam-{args[0]}", *args[1:]]
    return module.main(args[1:])


if __name__ == "__main__":
    raise SystemExit(main())
