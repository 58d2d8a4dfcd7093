"""Where episodes run: in this process, on a local process pool, or on a Ray cluster.

Every executor has one method, ``map(fn, tasks, on_result=None) -> results``, that returns the
results in the order of the tasks, never in the order they finish, so an output never depends on
scheduling; ``on_result(index, result)`` is called as each task finishes (for progress bars).
Tasks and results are plain data (policy specs as strings, episodes as dicts, metrics as numbers
and arrays), so the same run gives the same bytes on any executor.

| Executor | ``make_executor`` | Where |
|----------|-------------------|-------|
| :class:`SerialExecutor` | ``"serial"`` or ``jobs=1`` | this process |
| :class:`ProcessExecutor` | ``"process"`` (default) | ``jobs`` worker processes on this machine |
| :class:`RayExecutor` | ``"ray"`` | a Ray cluster (``address="auto"`` or ``"HOST:PORT"``), or a local Ray instance |

**The process pool is safe whatever this process has imported.** Its workers start from a
*forkserver* (``multiprocessing``'s ``forkserver`` start method, a fresh interpreter that imports
only the project's core and warms up its compiled kernels, :mod:`ballbeam_gym.lab._preload`),
never by forking this process: forking a process that runs library threads (torch's, RL Zoo's,
OpenMP's) can leave a child waiting for a lock that no thread will release. Each worker

* dies with the process that started it: ``PR_SET_PDEATHSIG`` on Linux, and a watchdog thread
  everywhere that exits when that process is gone, so neither ``SIGKILL`` of the main process nor
  a crash leaves a worker running;
* ignores ``SIGINT`` (Ctrl-C reaches the whole process group; the main process handles it and
  stops the workers, which then leave no half-written output behind);
* runs its compiled kernels, BLAS and torch on :data:`WORKER_THREADS` thread (workers that each
  spread a kernel over every core oversubscribe the machine).

As with every ``forkserver`` or ``spawn`` pool (Python's default on macOS and Windows, and on
Linux from Python 3.14), a worker imports the script that started it: a script of yours that
runs a :class:`ProcessExecutor` (the scripts' default) must keep its work under
``if __name__ == "__main__":``.

A task that raises stops the map at once: the pool's workers are stopped and the task's own
exception is raised in the main process (``KeyboardInterrupt`` likewise).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_EXCEPTION, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

__all__ = [
    "EXECUTORS",
    "RAY_CONNECT_TIMEOUT_S",
    "WORKER_THREADS",
    "Executor",
    "ProcessExecutor",
    "RayExecutor",
    "SerialExecutor",
    "default_jobs",
    "limit_compiled_threads",
    "make_executor",
]

#: The executors' names.
EXECUTORS = ("process", "serial", "ray")
#: Threads of the compiled kernels, BLAS and torch in each worker of the process pool and of Ray.
WORKER_THREADS = 1
#: Seconds a Ray address (``HOST:PORT``) has to accept a connection before it is an error.
RAY_CONNECT_TIMEOUT_S = 10.0
#: How often a worker checks that the process that started it is alive (s).
_WATCHDOG_PERIOD_S = 0.5
_THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
)

OnResult = Callable[[int, Any], None]


class Executor(Protocol):
    """Runs ``fn`` on each task and returns the results in the tasks' order."""

    workers: int

    def map(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: OnResult | None = None
    ) -> list[Any]:
        """``[fn(t) for t in tasks]``, wherever the executor runs them.

        Args:
            fn: a module-level function (it is pickled by reference).
            tasks: its arguments, plain data.
            on_result: called with ``(index, result)`` as each task finishes, in the order they
                finish, in the calling process.
        """

    def close(self) -> None:
        """Release the workers (a no-op where there are none)."""


def limit_compiled_threads(threads: int) -> None:
    """Let this process's compiled kernels (Numba) and torch use at most ``threads`` threads.

    A no-op for a library that is not installed (torch only when it is already imported).
    """
    threads = max(1, int(threads))
    try:
        import numba
    except ImportError:  # pragma: no cover - without the fast extra
        pass
    else:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def default_jobs() -> int:
    """The number of CPUs this process may use (its CPU affinity)."""
    return _cores()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a pid reused by another user's process
        return False
    return True


def _die_with(parent_pid: int) -> None:
    """End this process when ``parent_pid`` ends (``PR_SET_PDEATHSIG`` and a watchdog thread)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1

    def watch() -> None:
        while _alive(parent_pid):
            time.sleep(_WATCHDOG_PERIOD_S)
        os._exit(1)

    if not _alive(parent_pid):
        os._exit(1)
    threading.Thread(target=watch, name="ballbeam-watchdog", daemon=True).start()


def _worker_init(parent_pid: int, threads: int) -> None:
    """A pool worker's start: die with the parent, leave Ctrl-C to it, limit its threads."""
    _die_with(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_compiled_threads(threads)


def _limited_call(fn: Callable[[Any], Any], threads: int, task: Any) -> Any:
    """``fn(task)`` after :func:`limit_compiled_threads` (a Ray worker takes one CPU)."""
    limit_compiled_threads(threads)
    return fn(task)


@contextlib.contextmanager
def _thread_environment(threads: int) -> Iterator[None]:
    """The environment a new forkserver inherits: every library's thread count set to ``threads``."""
    saved = {k: os.environ.get(k) for k in _THREAD_VARIABLES}
    try:
        for key in _THREAD_VARIABLES:
            os.environ[key] = str(threads)
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _start_method() -> str:
    methods = multiprocessing.get_all_start_methods()
    return "forkserver" if "forkserver" in methods else "spawn"


class SerialExecutor:
    """Every task in this process, one after the other."""

    workers = 1

    def map(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: OnResult | None = None
    ) -> list[Any]:
        """See :class:`Executor`."""
        out = []
        for i, task in enumerate(tasks):
            out.append(fn(task))
            if on_result is not None:
                on_result(i, out[-1])
        return out

    def close(self) -> None:
        """Nothing to release."""


class ProcessExecutor:
    """A local pool of ``jobs`` worker processes, started from a forkserver (see the module docstring).

    The pool starts at the first :meth:`map` and lives until :meth:`close` (or the end of a
    ``with`` block, or of the process), so the workers' start-up is paid once per run.

    Args:
        jobs: worker processes, >= 1.
        threads: threads per worker for compiled kernels, BLAS and torch.
    """

    def __init__(self, jobs: int, threads: int = WORKER_THREADS) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
        self.workers = jobs
        self.threads = threads
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            method = _start_method()
            context = multiprocessing.get_context(method)
            with _thread_environment(self.threads):
                if method == "forkserver":
                    context.set_forkserver_preload(["ballbeam_gym.lab._preload"])
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers,
                    mp_context=context,
                    initializer=_worker_init,
                    initargs=(os.getpid(), self.threads),
                )
                # The forkserver starts (and inherits the environment above) with the first worker.
                self._pool.submit(int, 0).result()
        return self._pool

    def map(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: OnResult | None = None
    ) -> list[Any]:
        """See :class:`Executor`."""
        if self.workers == 1 or len(tasks) <= 1:
            return SerialExecutor().map(fn, tasks, on_result)
        pool = self._ensure_pool()
        futures: list[Future[Any]] = []
        try:
            futures = [pool.submit(fn, t) for t in tasks]
            index = {id(f): i for i, f in enumerate(futures)}
            results: list[Any] = [None] * len(tasks)
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_EXCEPTION)
                for f in sorted(done, key=lambda f: index[id(f)]):
                    i = index[id(f)]
                    results[i] = f.result()  # a task's exception is raised here
                    if on_result is not None:
                        on_result(i, results[i])
            return results
        except BrokenProcessPool as err:
            self._stop()
            raise RuntimeError(
                "a worker process of the process pool died (killed, or out of memory); "
                "run with --executor serial to see the task fail in this process"
            ) from err
        except BaseException:
            for f in futures:
                f.cancel()
            self._stop()
            raise

    def _stop(self) -> None:
        """Stop every worker now (a failed or interrupted map); the next map starts a new pool."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())
        for p in processes:
            with contextlib.suppress(Exception):
                p.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            with contextlib.suppress(Exception):
                p.join(timeout=5)

    def close(self) -> None:
        """Shut the pool down (its workers finish no further task)."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _check_address(address: str) -> None:
    """Fail fast, naming the address, when ``HOST:PORT`` accepts no connection in time."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"--address must be 'auto' or HOST:PORT, got {address!r}")
    if address.startswith(("ray://", "http://", "https://")):
        return
    try:
        with socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S):
            pass
    except OSError as err:
        raise ConnectionError(
            f"the Ray cluster at {address!r} did not answer within {RAY_CONNECT_TIMEOUT_S:g} s "
            f"({err}); start it with `ray start --head --port={port}` or check the address"
        ) from None


class RayExecutor:
    """Tasks as Ray remote functions, on a cluster or a local Ray instance.

    Args:
        address: ``"auto"`` (the cluster this machine belongs to), ``"HOST:PORT"``, or ``None``:
            the Ray cluster already running on this machine if there is one (``ray start``),
            else a new local instance with ``num_cpus`` CPUs.
        num_cpus: CPUs of a new local instance (``None``: all).
        runtime_env: Ray's ``runtime_env`` (e.g. ``{"working_dir": "."}``) so that workers on
            other machines import the same code; by default the workers share this machine's
            environment.

    Raises:
        ConnectionError: when ``address`` does not answer within :data:`RAY_CONNECT_TIMEOUT_S`.
    """

    def __init__(
        self,
        address: str | None = "auto",
        num_cpus: int | None = None,
        runtime_env: dict[str, Any] | None = None,
    ) -> None:
        try:
            import ray
        except ImportError:
            raise ImportError(
                'the Ray executor needs Ray: pip install "ballbeam-tsfadsc[ray]"'
            ) from None
        self._ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if runtime_env is not None:
                kwargs["runtime_env"] = runtime_env
            if address is None:
                try:  # a cluster started on this machine (`ray start --head`) is joined
                    ray.init(address="auto", **kwargs)
                except ConnectionError:
                    ray.init(num_cpus=num_cpus, **kwargs)
            else:
                if address != "auto":
                    _check_address(address)
                ray.init(address=address, **kwargs)
        self.workers = int(ray.cluster_resources().get("CPU", 1))

    def map(
        self, fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: OnResult | None = None
    ) -> list[Any]:
        """See :class:`Executor`; results come back in the tasks' order."""
        ray = self._ray
        remote = ray.remote(num_cpus=1)(_limited_call)
        refs = [remote.remote(fn, WORKER_THREADS, t) for t in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(tasks)
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    i = index[ref]
                    try:
                        results[i] = ray.get(ref)
                    except ray.exceptions.RayTaskError as err:
                        raise err.as_instanceof_cause() from None
                    if on_result is not None:
                        on_result(i, results[i])
        except BaseException:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise
        return results

    def close(self) -> None:
        """Leave the cluster running (it may serve other clients)."""


def make_executor(name: str = "process", jobs: int = 2, address: str | None = None) -> Executor:
    """An executor by name.

    Args:
        name: ``"process"``, ``"serial"`` or ``"ray"``.
        jobs: worker processes of the process pool (``1`` runs serially), or the CPUs of a new
            local Ray instance.
        address: the Ray cluster (``"auto"``, ``"HOST:PORT"``); ``None`` joins a cluster running on
            this machine or starts a local Ray instance with ``jobs`` CPUs.

    Returns:
        The executor.

    Raises:
        ValueError: for an unknown name or a bad ``jobs``.
        ConnectionError: for a Ray address that does not answer.
    """
    if name not in EXECUTORS:
        raise ValueError(f"unknown executor {name!r}; valid executors are {list(EXECUTORS)}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    if name == "ray":
        return RayExecutor(address=address, num_cpus=jobs)
    if name == "serial" or jobs == 1:
        return SerialExecutor()
    return ProcessExecutor(jobs)
