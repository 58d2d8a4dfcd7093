"""Interruption: real signals to the documented commands, run as a user runs them.

CasADi swallows an exception a Python signal handler raises during a solve (it prints
``KeyboardInterrupt`` and finishes the solve), so a command driving the NMPC in its own process
ran on after SIGTERM or Ctrl-C until this was fixed (``controllers/nmpc.py``,
``_signals_after_solve``). Each test starts a command, waits until it is solving, sends the
signal and checks that the command stops within seconds, with the exit status of the signal, and
leaves nothing behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("casadi")

ROOT = Path(__file__).resolve().parents[1]
#: Seconds a command may take to stop after the signal (one NMPC solve takes milliseconds).
STOP_WITHIN = 15.0


def _as_in_a_terminal() -> None:
    """The child's Ctrl-C as in a terminal's foreground: SIGINT not ignored.

    A shell starts a background job (``cmd &``, ``nohup``) with SIGINT ignored, and a process that
    starts with SIGINT ignored keeps it ignored (Python then installs no KeyboardInterrupt): a
    test run from such a job would send Ctrl-C to a command that cannot receive it.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.Popen(
        [sys.executable, "-m", "ballbeam_gym.lab", *args], cwd=cwd, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
        preexec_fn=_as_in_a_terminal,
    )  # fmt: skip


def _wait_for(process: subprocess.Popen[str], marker: str, timeout: float = 120.0) -> list[str]:
    """Read the command's output until a line contains ``marker`` (its work has started)."""
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    assert process.stdout is not None
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if marker in line:
            return lines
    process.kill()
    raise AssertionError(f"{marker!r} never appeared:\n{''.join(lines)[-3000:]}")


def _interrupt(
    process: subprocess.Popen[str], signum: int, solving_for: float
) -> tuple[int, str, float]:
    """Let the command solve for ``solving_for`` s, send ``signum``; (status, output, seconds to stop)."""
    time.sleep(solving_for)
    assert process.poll() is None, "the command ended before the signal"
    sent = time.monotonic()
    process.send_signal(signum)
    try:
        output, _ = process.communicate(timeout=STOP_WITHIN)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        output, _ = process.communicate()
        raise AssertionError(
            f"still running {STOP_WITHIN} s after the signal:\n{output[-3000:]}"
        ) from None
    return process.returncode, output, time.monotonic() - sent


@pytest.mark.parametrize(
    ("executor", "signum", "status"),
    [
        ("serial", signal.SIGTERM, 128 + signal.SIGTERM),
        ("serial", signal.SIGINT, 130),
        (None, signal.SIGTERM, 128 + signal.SIGTERM),  # the default executor: the process pool
    ],
    ids=["serial-sigterm", "serial-ctrl-c", "default-sigterm"],
)
def test_compare_with_the_nmpc_stops_on_a_signal_and_writes_nothing(
    tmp_path, executor, signum, status
):
    out = tmp_path / "results"
    args = ["compare", "--suite", "validation", "--policy", "nmpc", "--out", str(out), "--no-figures",
            "--no-timing", "--jobs", "1"]  # fmt: skip
    if executor is not None:
        args += ["--executor", executor]
    process = _start(args, tmp_path)
    _wait_for(process, "episodes on")
    code, output, seconds = _interrupt(process, signum, solving_for=4.0)
    assert code == status, output[-3000:]
    assert not out.exists(), sorted(p.name for p in out.rglob("*"))
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "a temporary folder was left behind"
    assert seconds < STOP_WITHIN


def test_tuning_the_nmpc_stops_on_sigterm(tmp_path):
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    process = _start(
        ["tune", "--policy", "nmpc", "--trials", "5", "--episodes", "4", "--batches", "1",
         "--seconds", "20", "--storage", storage, "--study", "s", "--executor", "serial"],
        tmp_path,
    )  # fmt: skip
    code, output, _ = _interrupt(process, signal.SIGTERM, solving_for=8.0)
    assert code == 128 + signal.SIGTERM, output[-3000:]
    assert "trial 0" not in output  # stopped inside its first trial (four 20 s episodes)
