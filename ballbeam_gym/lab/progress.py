"""Progress of long runs on the terminal, through tqdm; silent when stderr is not a terminal.

Every script that runs for more than a few seconds reports how far it is (episodes done of the
total, per policy and suite; trials; training steps) with :func:`progress_bar`. tqdm comes with the
``rl`` and ``plot`` extras; without it, or when stderr is redirected to a file or a pipe (CI logs,
``2> log``), nothing is drawn.
"""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["NullBar", "progress_bar"]


class NullBar:
    """A progress bar that draws nothing (the same methods as tqdm's)."""

    def update(self, n: int = 1) -> None:
        """Nothing."""

    def set_postfix_str(self, text: str) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""

    def __enter__(self) -> NullBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(
    total: int, description: str, unit: str = "episode", force: bool | None = None
) -> Any:
    """A tqdm bar on stderr, or a :class:`NullBar` when stderr is not a terminal or tqdm is missing.

    Args:
        total: units of work.
        description: what is being done (e.g. ``"tsfadsc on holdout"``).
        unit: the unit's name.
        force: draw (True) or not (False) whatever stderr is; None decides by the terminal.

    Returns:
        An object with ``update(n)``, ``set_postfix_str(text)`` and ``close()``, a context manager.
    """
    draw = sys.stderr.isatty() if force is None else force
    if not draw:
        return NullBar()
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return NullBar()
    return tqdm(total=total, desc=description, unit=unit, file=sys.stderr, dynamic_ncols=True)
