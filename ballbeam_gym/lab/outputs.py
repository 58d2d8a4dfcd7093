"""Results folders that never mix runs nor touch a user's files, and CSVs that compare byte for byte.

A script writes its run into a :class:`ResultsFolder`. The rules, in the order they are checked
(all of them before the first episode, trial or training step):

* **Ownership.** A folder belongs to this project only if it holds the marker :data:`MARKER`, a
  JSON file with ``"project": "ballbeam-tsfadsc"``, the marker's format version and the list of
  files the project wrote there. A ``run.json`` alone proves nothing (other tools write one).
* **What is refused.** ``--out`` that is a file; a folder holding anything the project did not
  write (a folder of someone else's files, or one of the project's runs to which files were
  added), unless ``overwrite``; a folder that is an earlier run of a tool that must not replace
  its runs (training: ``replace_earlier=False``), unless ``overwrite``; a path that cannot be
  written (checked by creating the run's temporary folder right away).
* **What ``overwrite`` does.** Only files the project wrote are ever replaced or deleted: the
  files the marker lists (an earlier run's) go, the new run's files come in, and every other file
  stays exactly as it was. A file of the user's with the name of one of the run's outputs is
  refused, overwrite or not.
* **Atomic.** The run is written into a temporary folder (``.<name>.tmp-<pid>`` beside the
  final folder, or inside it when the folder must stay where it is: ``.`` or a folder holding
  the user's files) and moved into place only once everything is written, with ``run.json``
  (the command, its arguments, versions, timings: every wall-clock value of the run lives there,
  never in a CSV) and the marker last. A failed or interrupted run leaves the previous results as
  they were; a temporary folder left by a killed run (its process is gone) is removed by the next
  run into the same place, and an earlier run caught half-way through its replacement is put back.
* **Paths.** Symbolic links and ``.`` are resolved first: the run goes where the link points.

:func:`write_csv` writes a table with a fixed number format (6 significant digits, ``inf``, and
``None`` as an empty cell), so equal numbers give equal bytes.
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import fnmatch
import io
import json
import math
import os
import platform
import shutil
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

__all__ = [
    "MARKER",
    "MARKER_FORMAT",
    "PROJECT",
    "RECORD",
    "ResultsFolder",
    "cell",
    "default_out",
    "read_marker",
    "write_csv",
]

#: The project's name, as the marker records it.
PROJECT = "ballbeam-tsfadsc"
#: The file that marks a folder as the project's (see the module docstring).
MARKER = ".ballbeam-tsfadsc.json"
#: The marker's format version.
MARKER_FORMAT = 1
#: The run's record: command, arguments, versions, timings.
RECORD = "run.json"
_TMP_SENTINEL = ".ballbeam-tsfadsc.tmp"


def cell(value: Any) -> str:
    """A table cell: ``None`` empty, floats to 6 significant digits, ``inf``, the rest as str."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else f"{value:.6g}"
    return str(value)


def write_csv(rows: Iterable[Mapping[str, Any]], path: str | Path, columns: Sequence[str]) -> Path:
    """Write rows as CSV with :func:`cell` formatting (Unix line ends on every platform).

    Args:
        rows: mappings; missing columns are empty.
        path: the file.
        columns: the header and column order.

    Returns:
        The path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([cell(row.get(c)) for c in columns])
    path.write_text(buffer.getvalue())
    return path


def default_out(tool: str, root: str | Path = "results") -> Path:
    """A new folder of its own for a run: ``results/<tool>-<YYYYmmdd-HHMMSS>`` (``-2``, ... if taken)."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{tool}-{stamp}"
    out, k = base, 1
    while out.exists() or out.is_symlink():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def read_marker(folder: Path) -> dict[str, Any] | None:
    """The folder's marker if it is the project's (see the module docstring), else None."""
    path = folder / MARKER
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not (
        isinstance(data, dict)
        and data.get("project") == PROJECT
        and data.get("format") == MARKER_FORMAT
        and isinstance(data.get("files"), list)
        and all(isinstance(f, str) for f in data["files"])
    ):
        return None
    return data


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _pid_of(name: str, prefix: str) -> int | None:
    tail = name[len(prefix) :]
    return int(tail) if name.startswith(prefix) and tail.isdigit() else None


def _files(folder: Path) -> list[str]:
    """Every file below ``folder``, relative, sorted (folders are implied)."""
    return sorted(
        str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() or p.is_symlink()
    )


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


class ResultsFolder:
    """A results folder written atomically, never touching files the project did not write.

    Args:
        out: the final folder (symbolic links and ``.`` are resolved).
        tool: the tool writing it (``"compare"``, ``"train"``, ...), recorded in the marker.
        outputs: the top-level names the run may write (files or folders, or ``fnmatch``
            patterns such as ``"sweep_*.png"``); checked against the user's files before any work,
            and the temporary folder may hold nothing else.
        overwrite: write into a folder that holds other files too (only the project's files are
            replaced; see the module docstring), or replace an earlier run when
            ``replace_earlier`` is False.
        replace_earlier: whether an earlier run of the project's in ``out`` is replaced without
            ``overwrite`` (the scorecards: yes; a training run: no).

    Raises:
        ValueError: at construction, for every refusal of the module docstring, naming the path.

    Example:
        >>> folder = ResultsFolder("results/mine", tool="compare", outputs=["a.csv"])  # doctest: +SKIP
        >>> with folder as tmp:  # doctest: +SKIP
        ...     (tmp / "a.csv").write_text("...")
        ...     folder.record["command"] = "..."
    """

    def __init__(
        self,
        out: str | Path,
        *,
        tool: str,
        outputs: Sequence[str],
        overwrite: bool = False,
        replace_earlier: bool = True,
    ) -> None:
        given = Path(out).expanduser()
        self.out = Path(os.path.realpath(given))
        self.tool = tool
        self.outputs = {*outputs, RECORD}
        self.overwrite = overwrite
        self.record: dict[str, Any] = {}
        self.replaces = False
        self._owned: list[str] = []
        self._tmp: Path | None = None
        self._in_place = False
        if self.out.parent == self.out:
            raise ValueError(f"--out {given} is the filesystem's root; give a folder of its own")
        self._recover()
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {given} is an existing file, not a folder; give a folder")
        foreign: list[str] = []
        if self.out.is_dir():
            marker = read_marker(self.out)
            self._owned = [] if marker is None else list(marker["files"])
            owned_tops = {Path(f).parts[0] for f in self._owned}
            entries = sorted(p.name for p in self.out.iterdir() if p.name != MARKER)
            entries = [e for e in entries if not e.startswith(_TMP_SENTINEL)]
            foreign = [e for e in entries if e not in owned_tops]
            if marker is not None:  # files added to one of the project's folders are foreign too
                owned = set(self._owned)
                foreign += sorted(
                    f for f in _files(self.out) if Path(f).parts[0] in owned_tops and f not in owned
                )
            if foreign and not overwrite:
                shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
                what = (
                    "files this project did not write"
                    if marker is not None
                    else f"no {MARKER} marker, so it is not a folder of this project's"
                )
                raise ValueError(
                    f"--out {given} holds {what} ({shown}); choose another folder, or pass "
                    "--overwrite to write beside them (they are never touched)"
                )
            if marker is not None and not replace_earlier and not overwrite:
                raise ValueError(
                    f"--out {given} holds an earlier {marker.get('tool', 'run')} run; choose another "
                    "folder, or pass --overwrite to delete that run's files first"
                )
            taken = [f for f in foreign if self._declared(f) and not (self.out / f).is_dir()]
            if taken:
                raise ValueError(
                    f"--out {given} holds {taken}, which this run writes but this project did not "
                    "write there; move them or choose another folder (--overwrite never replaces "
                    "a file the project did not write)"
                )
            self.replaces = bool(self._owned)
        cwd = Path.cwd().resolve()
        self._in_place = self.out.is_dir() and (
            bool(foreign) or cwd == self.out or self.out in cwd.parents
        )
        self._given = given
        self._entered = False
        self._make_tmp(probe=True)

    def _declared(self, name: str) -> bool:
        return any(fnmatch.fnmatchcase(name, pattern) for pattern in self.outputs)

    # --- the temporary folder ------------------------------------------------------------------
    def _tmp_parent(self) -> Path:
        return self.out if self._in_place else self.out.parent

    def _tmp_prefix(self) -> str:
        return f"{_TMP_SENTINEL}-" if self._in_place else f".{self.out.name}.tmp-"

    def _make_tmp(self, probe: bool = False) -> Path:
        """Create the temporary folder (and the folders above it that do not exist yet).

        With ``probe`` (at construction: an unwritable ``--out`` is refused before the work),
        everything created is removed again at once, so that a run stopped before it is
        entered (a signal during its work, an error) leaves nothing behind.
        """
        parent = self._tmp_parent()
        missing = [p for p in (parent, *parent.parents) if not p.exists()]
        tmp = parent / f"{self._tmp_prefix()}{os.getpid()}"
        try:
            parent.mkdir(parents=True, exist_ok=True)
            _remove(tmp)
            tmp.mkdir()
            (tmp / _TMP_SENTINEL).write_text(
                f"{PROJECT} temporary results of process {os.getpid()}\n"
            )
        except OSError as err:
            raise ValueError(f"--out {self._given} cannot be written: {err}") from None
        finally:
            if probe:
                shutil.rmtree(tmp, ignore_errors=True)
                for p in missing:  # innermost first
                    with contextlib.suppress(OSError):
                        p.rmdir()
        return tmp

    def _recover(self) -> None:
        """Remove what killed runs left here; put back an earlier run caught half-replaced."""
        parent = self.out.parent
        if not parent.is_dir():
            return
        old_prefix = f".{self.out.name}.old-"
        for prefix in (f".{self.out.name}.tmp-", old_prefix):
            for p in parent.glob(f"{prefix}*"):
                pid = _pid_of(p.name, prefix)
                if pid is None or _alive(pid) or not p.is_dir():
                    continue
                if prefix == old_prefix:
                    if read_marker(p) is None:
                        continue
                    if not self.out.exists():
                        p.rename(self.out)  # the killed run had moved it aside: put it back
                        continue
                elif not (p / _TMP_SENTINEL).is_file():
                    continue
                shutil.rmtree(p, ignore_errors=True)
        if self.out.is_dir():
            for p in self.out.glob(f"{_TMP_SENTINEL}-*"):
                pid = _pid_of(p.name, f"{_TMP_SENTINEL}-")
                if pid is not None and not _alive(pid) and (p / _TMP_SENTINEL).is_file():
                    shutil.rmtree(p, ignore_errors=True)

    # --- the run -------------------------------------------------------------------------------
    def __enter__(self) -> Path:
        assert not self._entered, "a ResultsFolder is entered once"
        self._entered = True
        self._tmp = self._make_tmp()
        return self._tmp

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        tmp, self._tmp = self._tmp, None
        assert tmp is not None
        if exc_type is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            return
        (tmp / _TMP_SENTINEL).unlink()
        unexpected = sorted(p.name for p in tmp.iterdir() if not self._declared(p.name))
        if unexpected:
            shutil.rmtree(tmp, ignore_errors=True)
            raise RuntimeError(f"the run wrote {unexpected}, which its tool did not declare")
        record = {
            "tool": self.tool,
            "complete": True,
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "machine": platform.machine(),
            **self.record,
        }
        (tmp / RECORD).write_text(json.dumps(record, indent=2, default=str) + "\n")
        files = _files(tmp)
        marker = {"project": PROJECT, "format": MARKER_FORMAT, "tool": self.tool, "files": files}
        (tmp / MARKER).write_text(json.dumps(marker, indent=2) + "\n")
        if self._in_place:
            self._move_in(tmp, files)
        elif self.out.exists():
            old = self.out.parent / f".{self.out.name}.old-{os.getpid()}"
            self.out.rename(old)
            tmp.rename(self.out)
            shutil.rmtree(old)
        else:
            tmp.rename(self.out)
        if self.replaces:
            print(f"replaced the earlier results in {self.out}", file=sys.stderr)

    def _move_in(self, tmp: Path, files: list[str]) -> None:
        """Into a folder that stays: the old run's files out, the new ones in, the marker last."""
        owned = set(self._owned)
        clash = sorted(
            f for f in files if f != MARKER and (self.out / f).exists() and f not in owned
        )
        if clash:
            shutil.rmtree(tmp, ignore_errors=True)
            raise RuntimeError(
                f"{self.out} gained {clash} during the run, files this project did not write; "
                "nothing was replaced"
            )
        (self.out / MARKER).unlink(missing_ok=True)
        for name in self._owned:
            path = self.out / name
            if path.is_file() or path.is_symlink():
                path.unlink()
        for top in sorted({Path(f).parts[0] for f in self._owned}):
            path = self.out / top
            if path.is_dir() and not any(path.rglob("*")):
                shutil.rmtree(path)
        for f in files:
            if f != MARKER:
                (self.out / f).parent.mkdir(parents=True, exist_ok=True)
                (tmp / f).rename(self.out / f)
        (tmp / MARKER).rename(self.out / MARKER)
        shutil.rmtree(tmp, ignore_errors=True)
