"""How many threads the vector env's compiled kernels may use in this process.

:class:`~ballbeam_gym.vector_env.BallBeamVectorEnv` on the Numba backend spreads its rows over at
most :func:`kernel_threads` threads. By default that is what the process may use:

* the CPUs of its affinity mask (``os.sched_getaffinity``; ``taskset``, cgroups' cpusets, Slurm);
* no more than ``NUMBA_NUM_THREADS`` or ``OMP_NUM_THREADS`` when either is set (Ray sets
  ``OMP_NUM_THREADS`` to a worker's CPUs), nor than ``numba.get_num_threads()`` when Numba is
  imported (``numba.set_num_threads`` lowers it);
* one in a worker process started by :mod:`multiprocessing` (Gymnasium's ``AsyncVectorEnv``,
  Stable-Baselines3's ``SubprocVecEnv``, a process pool): the workers already share the cores.

:func:`set_kernel_threads` overrides all of it for the rest of the process, and the vector env's
``threads=`` argument for one env. Results never depend on the thread count: every row is computed
by the same code on one thread, whichever thread that is.
"""

from __future__ import annotations

import multiprocessing
import os
import sys

__all__ = ["available_cpus", "kernel_threads", "set_kernel_threads"]

_process_threads: int | None = None


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask; the CPU count where there is none)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _env_threads(name: str) -> int | None:
    """A positive thread count from an environment variable (``OMP_NUM_THREADS=4,2``: 4), else None."""
    value = os.environ.get(name, "").split(",")[0].strip()
    return int(value) if value.isdigit() and int(value) >= 1 else None


def kernel_threads() -> int:
    """The most threads a compiled kernel of this process uses (see the module docstring).

    Returns:
        The count set by :func:`set_kernel_threads`, else the default: the affinity mask's CPUs,
        capped by ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS`` and ``numba.get_num_threads()``; 1 in
        a :mod:`multiprocessing` worker.
    """
    if _process_threads is not None:
        return _process_threads
    if multiprocessing.parent_process() is not None:
        return 1
    threads = available_cpus()
    for name in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS"):
        limit = _env_threads(name)
        if limit is not None:
            threads = min(threads, limit)
    numba = sys.modules.get("numba")
    if numba is not None:
        threads = min(threads, numba.config.NUMBA_NUM_THREADS, numba.get_num_threads())
    return max(1, threads)


def set_kernel_threads(threads: int | None) -> None:
    """Set the most threads of every vector env built afterwards in this process.

    A process pool's or a cluster's worker calls ``set_kernel_threads(1)`` (or its share of the
    cores) before it builds its envs.

    Args:
        threads: an integer >= 1, or ``None`` to restore the default of :func:`kernel_threads`.

    Raises:
        ValueError: for anything else; the setting is unchanged then.
    """
    global _process_threads
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
    ):
        raise ValueError(f"threads must be None or an integer >= 1, got {threads!r}")
    _process_threads = threads
