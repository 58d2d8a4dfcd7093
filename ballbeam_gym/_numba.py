"""Optional Numba compilation of the project's own equations (``pip install numba``, extra ``fast``).

Nothing here is a second copy of the physics: the scalar implementations of the elementwise helpers
of :mod:`ballbeam_gym._xp` are registered with Numba, the equation modules' functions are
registered as jit-able as they are, and :func:`ballbeam_gym.integrator.integrate` is compiled
unchanged. The results equal the pure-Python ones (the tests compare them); only the speed differs.
Compilation takes a few seconds once per process, on first use.

The vector env's kernels (:func:`kernels`, 5-15 s each to compile) are kept in Numba's on-disk
cache, so that a fresh process loads them in well under a second: by default in ``__pycache__``
next to this file, or, where that is not writable (a read-only install), in Numba's user cache
directory (``~/.cache/numba`` on Linux); the environment variable ``NUMBA_CACHE_DIR`` puts them
elsewhere. The key of an entry holds the model code, the ticks, serial or parallel, the CPU, the
Numba and NumPy versions, ``NUMBA_NUM_THREADS`` and a hash of the sources of the equation modules
(:class:`_KernelCache`), so an edited equation or another model never loads a stale kernel. To
clear it, delete the ``_numba._kernel_source.locals.*.nbi`` and ``*.nbc`` files there. Without a
writable directory the kernels are compiled once per process, as before.

The vector env's kernels (:func:`kernels`) are compiled for the env's model, so that LLVM keeps
only that model's branches, and :class:`StepKernel` runs them on the thread count that is fastest
on the machine at the time (see docs/performance.md).
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import math
import sys
import time
from collections import deque
from typing import Any, NamedTuple

import numba
import numpy as np
from llvmlite import ir as llvmir
from numba.core import cgutils
from numba.core.caching import FunctionCache
from numba.extending import intrinsic, overload, register_jitable
from numba.np.ufunc.parallel import snt_check

from . import _xp, dynamics, fuzzy, integrator, params, transition
from .params import Coefficients
from .threads import kernel_threads

__all__ = ["PARALLEL_MIN_ROWS", "Kernels", "StepKernel", "integrate_scalar", "kernels"]


#: Functions inlined by Numba into their callers (the rest LLVM inlines or not, as it judges). LLVM
#: leaves a function as large as an RK4 step out of line, and the call per row (some 30 arguments,
#: the state returned through memory, the error flag checked) then cost the vector env's step about
#: a fifth of its time (docs/performance.md). Inlining moves no floating-point operation.
_INLINED = (integrator.rk4_step, integrator.integrate)


def _register() -> None:
    scalar_impls: dict[str, Any] = {
        "sin": lambda x: lambda x: math.sin(x),
        "cos": lambda x: lambda x: math.cos(x),
        "sqrt": lambda x: lambda x: math.sqrt(x),
        "asin": lambda x: lambda x: math.asin(x),
        "exp": lambda x: lambda x: math.exp(x),
        "minimum": lambda a, b: lambda a, b: min(a, b),
        "maximum": lambda a, b: lambda a, b: max(a, b),
        "clip": lambda x, lo, hi: lambda x, lo, hi: min(max(x, lo), hi),
        "where": lambda c, a, b: lambda c, a, b: a if c else b,
    }
    for name, impl in scalar_impls.items():
        overload(getattr(_xp, name))(impl)

    def sign_impl(x: Any) -> Any:
        def impl(x: Any) -> Any:
            return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)

        return impl

    overload(_xp.sign)(sign_impl)
    for module in (dynamics, fuzzy, integrator, transition):
        for _, func in inspect.getmembers(module, inspect.isfunction):
            if func.__module__ != module.__name__:
                continue
            if next(iter(inspect.signature(func).parameters), None) == "model":
                _register_preferring_literals(func, "always" if func in _INLINED else "never")
            else:
                register_jitable(func)


def _register_preferring_literals(func: Any, inline: str = "never") -> None:
    """Register ``func`` as jit-able, typed with literal arguments where the caller has them.

    The integrator's functions take the model code first; called with a constant code they are
    compiled for that model alone (see :func:`_kernel_source`). ``inline`` is Numba's: ``"always"``
    puts the function's code into its callers', ``"never"`` compiles it as a function of its own.
    """

    def typer(*args: Any, **kwargs: Any) -> Any:
        return func

    overload(func, prefer_literal=True, strict=False, inline=inline)(typer)


_register()

#: :func:`ballbeam_gym.integrator.integrate` compiled for one plant (floats).
integrate_scalar = numba.njit(integrator.integrate)


@register_jitable(inline="always")
def _row_coefficients(c: np.ndarray, i: int) -> Coefficients:  # pragma: no cover - compiled
    """Row i of the coefficients held as a table ``(13, n)``, one column per row."""
    return Coefficients(
        c[0, i], c[1, i], c[2, i], c[3, i], c[4, i], c[5, i], c[6, i], c[7, i], c[8, i], c[9, i],
        c[10, i], c[11, i], c[12, i],
    )  # fmt: skip


@intrinsic
def _get_threads_symbol(typingctx: Any) -> Any:  # pragma: no cover - compiled
    """The threading layer's ``get_num_threads``, called by its symbol name."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fn = cgutils.get_or_insert_function(
            builder.module, llvmir.FunctionType(llvmir.IntType(32), []), "get_num_threads"
        )  # int get_num_threads(void)
        return builder.sext(builder.call(fn, []), cgutils.intp_t)

    return numba.types.intp(), codegen


@intrinsic
def _set_threads_symbol(typingctx: Any, n: Any) -> Any:  # pragma: no cover - compiled
    """The threading layer's ``set_num_threads(n)``, called by its symbol name."""
    if not isinstance(n, numba.types.Integer):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fn = cgutils.get_or_insert_function(
            builder.module,
            llvmir.FunctionType(llvmir.VoidType(), [llvmir.IntType(32)]),
            "set_num_threads",
        )  # void set_num_threads(int count)
        n = context.cast(builder, args[0], signature.args[0], numba.types.intp)
        builder.call(fn, [builder.trunc(n, llvmir.IntType(32))])
        return context.get_dummy_value()

    return numba.types.none(n), codegen


def _get_threads() -> int:
    """``numba.get_num_threads()``, in a kernel that can be cached on disk.

    Numba's own jit-ed ``get_num_threads`` and ``set_num_threads`` call the threading layer through
    ctypes pointers that it bakes into the code, which makes a function that calls them impossible
    to cache ("uses dynamic globals"). Compiled, these call the same C functions by their symbol
    names, which Numba registers when it launches its threads (:func:`kernels` launches them
    first); in Python (``NUMBA_DISABLE_JIT``) they are Numba's functions.
    """
    return numba.get_num_threads()


def _set_threads(n: int) -> None:
    """``numba.set_num_threads(n)``, in a kernel that can be cached on disk (see :func:`_get_threads`)."""
    numba.set_num_threads(n)


@overload(_get_threads)
def _get_threads_compiled() -> Any:  # pragma: no cover - compiled
    def impl() -> Any:
        return _get_threads_symbol()

    return impl


@overload(_set_threads)
def _set_threads_compiled(n: Any) -> Any:  # pragma: no cover - compiled
    # (the implementation's signature must equal this one's, annotations included)
    def impl(n: Any) -> Any:
        snt_check(n)
        _set_threads_symbol(n)

    return impl


def _kernel_source(code: int | None, ticks: int | None = None) -> tuple[Any, Any]:
    """The vector env's kernels (Python functions for Numba), for model ``code`` or for any model.

    With a ``code``, every row is integrated by :func:`~ballbeam_gym.integrator.integrate` called
    with that constant: Numba types it as a literal, the model functions are registered to prefer
    literals (see :func:`_register`), and LLVM then drops the other models' branches from every RK4
    stage and inlines the model's equations. Its step first checks that every row has that model
    and returns False, having changed nothing, when one has not (its integration alone leaves that
    check to its caller). With ``None``, each row's model is read at run time. Both compute the same
    operations in the same order, so the results are identical; only the speed differs.

    With ``ticks`` (the env's ``frame_skip``), the step integrates that many internal steps whatever
    its ``n_ticks`` argument says (the caller passes the same number): with 1, LLVM drops
    :func:`~ballbeam_gym.integrator.integrate`'s loop over the ticks. The integration alone always
    reads ``n_ticks``.
    """
    if code is None:

        @register_jitable(inline="always")
        def integrate_row(
            model: int,
            x1: float,
            x2: float,
            x3: float,
            x4: float,
            u: float,
            tick: int,
            n_ticks: int,
            disturbance: Any,
            c: Coefficients,
            omega: float,
            h: float,
            x3_stop: float,
        ) -> tuple[float, float, float, float, int]:  # pragma: no cover - compiled
            return integrator.integrate(
                model, x1, x2, x3, x4, u, tick, n_ticks, disturbance, c, omega, h, x3_stop, None
            )  # fmt: skip

    else:

        @register_jitable(inline="always")
        def integrate_row(
            model: int,
            x1: float,
            x2: float,
            x3: float,
            x4: float,
            u: float,
            tick: int,
            n_ticks: int,
            disturbance: Any,
            c: Coefficients,
            omega: float,
            h: float,
            x3_stop: float,
        ) -> tuple[float, float, float, float, int]:  # pragma: no cover - compiled
            return integrator.integrate(
                code, x1, x2, x3, x4, u, tick, n_ticks, disturbance, c, omega, h, x3_stop, None
            )  # fmt: skip

    if ticks is None:

        @register_jitable(inline="always")
        def period(n_ticks: int) -> int:  # pragma: no cover - compiled
            """The internal steps of the period: the argument."""
            return n_ticks

    else:

        @register_jitable(inline="always")
        def period(n_ticks: int) -> int:  # pragma: no cover - compiled
            """The internal steps of the period: the constant the kernel is compiled for."""
            return ticks

    def step_rows(
        threads: int,
        model: np.ndarray,
        x: np.ndarray,
        u: np.ndarray,
        tick: np.ndarray,
        n_ticks: int,
        start: np.ndarray,
        end: np.ndarray,
        force: np.ndarray,
        c: np.ndarray,
        omega: float,
        h: float,
        x3_stop: float,
        target: np.ndarray,
        horizon_ticks: int,
        l: float,  # noqa: E741
        u_max: float,
        w: tuple[float, ...],
        low: np.ndarray,
        high: np.ndarray,
        obs: np.ndarray,
        rewards: np.ndarray,
        flags: np.ndarray,
        applied: np.ndarray,
        reason: np.ndarray,
        t: np.ndarray,
    ) -> bool:  # pragma: no cover - compiled
        if code is not None:
            for i in range(x.shape[1]):
                if model[i] != code:
                    return False  # nothing changed: the caller runs the kernels for any model
        # Each row reads its inputs first and writes its outputs last: a store to one array
        # would otherwise make LLVM read the others again (it cannot tell that they do not
        # overlap). The bounds are read once for all rows.
        lo = (low[0], low[1], low[2], low[3])
        hi = (high[0], high[1], high[2], high[3])
        previous = _get_threads()
        _set_threads(threads)
        for i in numba.prange(x.shape[1]):  # a plain range where compiled without parallel=True
            ui = min(max(u[i], -u_max), u_max)
            x1_0, x2_0, x3_0, x4_0 = x[0, i], x[1, i], x[2, i], x[3, i]
            tick_0, y_d = tick[i], target[i]
            disturbance = (start[i], end[i], force[i])
            x1, x2, x3, x4, stop_ticks = integrate_row(
                model[i], x1_0, x2_0, x3_0, x4_0, ui, tick_0, period(n_ticks), disturbance,
                _row_coefficients(c, i), omega, h, x3_stop,
            )  # fmt: skip
            tick_1 = tick_0 + period(n_ticks)
            if math.isfinite(x1) and math.isfinite(x2) and math.isfinite(x3) and math.isfinite(x4):
                r, terminated, truncated, on_stop = transition.step_outcome(
                    x1, stop_ticks / period(n_ticks), y_d, ui, tick_1, horizon_ticks, l, u_max, w
                )
                non_finite, code_i = False, 1 if terminated else 0
            else:  # the row keeps its last finite state and terminates
                x1, x2, x3, x4 = x1_0, x2_0, x3_0, x4_0
                r, terminated, truncated, on_stop = -w[5], True, False, stop_ticks > 0
                non_finite, code_i = True, 2
            clipped = not (
                lo[0] <= x1 <= hi[0] and lo[1] <= x2 <= hi[1] and lo[2] <= x3 <= hi[2]
                and lo[3] <= x4 <= hi[3]
            )  # fmt: skip
            o = transition.observation(x1, x2, x3, x4, y_d, lo, hi)
            applied[i] = ui
            x[0, i], x[1, i], x[2, i], x[3, i] = x1, x2, x3, x4
            tick[i] = tick_1
            t[i] = tick_1 * h
            rewards[i] = r
            flags[0, i] = terminated
            flags[1, i] = truncated
            flags[2, i] = on_stop
            flags[3, i] = non_finite
            flags[4, i] = clipped
            flags[5, i] = terminated or truncated
            reason[i] = code_i
            for k in range(5):
                obs[i, k] = o[k]
        _set_threads(previous)
        return True

    def integrate_rows(
        threads: int,
        model: np.ndarray,
        x: np.ndarray,
        u: np.ndarray,
        tick: np.ndarray,
        n_ticks: int,
        start: np.ndarray,
        end: np.ndarray,
        force: np.ndarray,
        c: np.ndarray,
        omega: float,
        h: float,
        x3_stop: float,
    ) -> None:  # pragma: no cover - compiled
        previous = _get_threads()
        _set_threads(threads)
        for i in numba.prange(x.shape[1]):
            x1, x2, x3, x4, _ = integrate_row(
                model[i], x[0, i], x[1, i], x[2, i], x[3, i], u[i], tick[i], n_ticks,
                (start[i], end[i], force[i]), _row_coefficients(c, i), omega, h, x3_stop,
            )  # fmt: skip
            x[0, i] = x1
            x[1, i] = x2
            x[2, i] = x3
            x[3, i] = x4
            tick[i] += n_ticks
        _set_threads(previous)

    return step_rows, integrate_rows


class Kernels(NamedTuple):
    """The compiled kernels of one model (see :func:`kernels`).

    ``step_serial`` and ``step_parallel`` take ``(threads, model, x, u, tick, n_ticks, start, end,
    force, c, omega, h, x3_stop, target, horizon_ticks, l, u_max, w, low, high, obs, rewards,
    flags, applied, reason, t)`` (``threads`` 1 for the serial one): row i clips its voltage
    ``u[i]`` to the supply (the applied voltage goes to ``applied[i]``), runs
    :func:`~ballbeam_gym.integrator.integrate` of model ``model[i]`` on ``x[:, i]`` (shape
    ``(4, n)``) with ``tick[i]``, the disturbance ``(start[i], end[i], force[i])`` and column i of
    the coefficient table ``c`` (``(13, n)``, the fields of
    :class:`~ballbeam_gym.params.Coefficients` in order), advances ``tick[i]`` (its time to
    ``t[i]``), then writes the row's observation, reward, flags (``terminated, truncated, on_stop,
    non_finite, clipped, done``) and termination code (``reason[i]``: 0, 1 ball off the beam, 2
    non-finite) by :func:`~ballbeam_gym.transition.step_outcome` and
    :func:`~ballbeam_gym.transition.observation`. A row whose state turns non-finite keeps its last
    finite state and terminates, as in the env. ``integrate_parallel(threads, model, x, u, tick,
    n_ticks, start, end, force, c, omega, h, x3_stop)`` is the integration alone, the benchmark's
    bare compiled loop, and ``integrate_serial`` the same compiled without ``parallel=True``.
    """

    step_serial: Any
    step_parallel: Any
    integrate_parallel: Any
    integrate_serial: Any


#: The modules whose functions are compiled into the kernels (with this one, through
#: :func:`_register`), whose sources key the on-disk cache (see :class:`_KernelCache`).
_SOURCES = (_xp, dynamics, fuzzy, integrator, transition, params, sys.modules[__name__])


@functools.cache
def _sources_digest() -> str:
    """A hash of the sources of :data:`_SOURCES` and of NumPy's version, part of every cache key."""
    digest = hashlib.sha256(np.__version__.encode())
    for module in _SOURCES:
        with open(module.__file__, "rb") as f:
            digest.update(f.read())
    return digest.hexdigest()


class _KernelCache(FunctionCache):
    """Numba's on-disk cache of a function, keyed also by the kernel's variant and the sources.

    Numba keys a cached function by its signature, the CPU, its bytecode and (pickled) its closure
    variables, and invalidates the cache file when the function's own source file changes. That
    leaves two gaps for the kernels: the serial and the parallel kernel are the same function (same
    file name, same key: the one compiled first would be loaded for both), and a change to the
    equations in another module (``dynamics.py``, ``integrator.py``, ...) would not be seen. The key
    here adds the variant (kernel, model code, ticks, parallel) and :func:`_sources_digest`.
    """

    def __init__(self, py_func: Any, variant: tuple[Any, ...]) -> None:
        self._variant = variant
        super().__init__(py_func)

    def _index_key(self, sig: Any, codegen: Any) -> tuple[Any, ...]:
        return (*super()._index_key(sig, codegen), self._variant, _sources_digest())


def _compile(func: Any, variant: tuple[Any, ...], parallel: bool) -> Any:
    """``numba.njit(func)`` (with ``parallel``), cached on disk under ``variant`` where it can be.

    Without a writable cache directory (see the module's docstring) it compiles once per process,
    as without the cache.
    """
    dispatcher = numba.njit(parallel=parallel)(func)
    if not hasattr(dispatcher, "py_func"):  # NUMBA_DISABLE_JIT: the Python function itself
        return dispatcher
    try:
        # snt_check's bound, NUMBA_NUM_THREADS, is compiled into the kernel
        key = (*variant, parallel, numba.config.NUMBA_NUM_THREADS)
        dispatcher._cache = _KernelCache(dispatcher.py_func, key)
    except RuntimeError:  # Numba found no writable directory for the cache
        pass
    return dispatcher


@functools.cache
def kernels(code: int | None, ticks: int | None = None) -> Kernels:
    """The compiled kernels for rows that all have model ``code``, or (``None``) any models.

    ``ticks``: the control period in internal steps the steps are compiled for, or ``None`` for
    any (see :func:`_kernel_source`). Built once per process, code and ticks; Numba compiles each
    kernel on its first call (several seconds) or loads it from its on-disk cache (see the
    module's docstring).
    The serial and the parallel step are the same function, compiled without and with
    ``parallel=True``.
    """
    numba.get_num_threads()  # launches the threads: the kernels call their C functions by name
    step_rows, integrate_rows = _kernel_source(code, ticks)
    return Kernels(
        _compile(step_rows, ("step", code, ticks), parallel=False),
        _compile(step_rows, ("step", code, ticks), parallel=True),
        _compile(integrate_rows, ("integrate", code), parallel=True),
        _compile(integrate_rows, ("integrate", code), parallel=False),
    )


#: Batches of fewer rows always run on one thread: waking threads costs more than they save.
PARALLEL_MIN_ROWS = 512
#: Timings kept per thread count; the choice compares their medians.
_SAMPLES = 5
#: The steps between two timings of the thread count not in use, at first and after every change of
#: choice; each probe that confirms the choice doubles the interval, up to :data:`_PROBE_MAX`. The
#: choice follows the machine's load, and a count that loses by far (OpenMP's spinning threads on
#: busy cores) costs little.
_PROBE_EVERY = 128
_PROBE_MAX = 8192


class StepKernel:
    """The vector env's step on Numba, on the thread count that is fastest on this machine now.

    A step whose rows all have the env's model runs the kernels compiled for that model; a step
    with rows of other models (per-row models, ``model_mix``, a ``model`` reset option) runs the
    kernels that read each row's model. Each is compiled on first use.

    With ``threads=None``, batches of at least :data:`PARALLEL_MIN_ROWS` rows time both one
    thread and :func:`~ballbeam_gym.threads.kernel_threads` threads: the first steps alternate
    between them until each has :data:`_SAMPLES` timings, then the count whose last
    :data:`_SAMPLES` timings have the lower median runs (so a count that slows down is left within
    a few steps), and every :data:`_PROBE_EVERY` steps (more rarely while it keeps losing) the
    other one runs once. On
    an idle machine all the cores win; when other processes hold the cores (a learner's threads, a
    second experiment, vector-env workers), one thread wins, because a parallel step waits at its
    end for a thread the scheduler has put aside. The timing is a ``perf_counter`` around the call;
    the results are the same on any thread count.

    Args:
        model: the env's model code.
        rows: the env's rows.
        threads: ``None`` to choose as above, or a fixed count (1: the serial kernel).
        frame_skip: the env's internal steps per control period (every call's ``n_ticks``).

    Attributes:
        choices: the thread counts it chooses from.
        threads: the thread count of the last step.
        ticks: the period the kernels are compiled for (1), or ``None`` (any; see :func:`kernels`).
    """

    def __init__(self, model: int, rows: int, threads: int | None, frame_skip: int = 1) -> None:
        self._model = model
        # Compiled for the period only at 1 internal step (the loop over ticks then goes); a longer
        # period spreads the loop's cost over its steps, and would be unrolled into long code.
        self.ticks = 1 if frame_skip == 1 else None
        most = min(kernel_threads(), numba.config.NUMBA_NUM_THREADS)
        if threads is not None:
            self.choices: tuple[int, ...] = (threads,)
        elif rows < PARALLEL_MIN_ROWS or most == 1:
            self.choices = (1,)
        else:
            self.choices = (1, most)
        self._timings: dict[int, deque[float]] = {k: deque(maxlen=_SAMPLES) for k in self.choices}
        self._calls = 0
        self._interval = _PROBE_EVERY
        self._best: int | None = None if len(self.choices) > 1 else self.choices[0]
        self.threads = self.choices[0]

    def _next(self) -> int:
        """The thread count of the next step."""
        if len(self.choices) == 1:
            return self.choices[0]
        if self._best is None:  # still timing every choice
            return min(self.choices, key=lambda k: len(self._timings[k]))
        self._calls += 1
        if self._calls >= self._interval:
            self._calls = 0
            return next(k for k in self.choices if k != self._best)
        return self._best

    def _record(self, threads: int, seconds: float) -> None:
        """Keep a timing and choose again (medians of the last few timings of each count)."""
        timings = self._timings
        timings[threads].append(seconds)
        if all(len(timings[k]) == _SAMPLES for k in self.choices):
            best = min(self.choices, key=lambda k: sorted(timings[k])[_SAMPLES // 2])
            if self._best is not None and threads != self._best:  # a probe
                self._interval = (
                    min(2 * self._interval, _PROBE_MAX) if best == self._best else _PROBE_EVERY
                )
            self._best = best

    def __call__(self, *args: Any) -> None:
        """One step of every row in place (the arguments of :class:`Kernels`' steps after ``threads``)."""
        threads = self.threads = self._next()
        start = time.perf_counter()
        if not self._run(kernels(self._model, self.ticks), threads, args):
            self._run(kernels(None, self.ticks), threads, args)
        if len(self.choices) > 1:
            self._record(threads, time.perf_counter() - start)

    @staticmethod
    def _run(compiled: Kernels, threads: int, args: tuple[Any, ...]) -> bool:
        kernel = compiled.step_serial if threads == 1 else compiled.step_parallel
        return kernel(threads, *args)
