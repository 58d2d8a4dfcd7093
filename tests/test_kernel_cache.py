"""The vector env's kernels on Numba's on-disk cache (``ballbeam_gym._numba``).

A kernel written to the cache by one process is loaded by the next for the same model code, ticks
and variant only; a kernel for another code is compiled, and every kernel gives the results of
the one compiled without the cache.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parent.parent

#: Builds the env's inputs for 16 rows of model ``code`` and runs ``kernel`` on them; prints the
#: results as JSON lines (the floats as hex, so that equality is bitwise).
_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from ballbeam_gym import _numba
    from ballbeam_gym.integrator import MODELS
    from ballbeam_gym.vector_env import BallBeamVectorEnv

    def run(kernel, code):
        name = next(k for k, v in MODELS.items() if v == code)
        env = BallBeamVectorEnv(16, model=name, threads=1)
        env.reset(seed=3)
        captured = []

        def capture(*args):
            if not captured:
                captured.extend(a.copy() if isinstance(a, np.ndarray) else a for a in args)
            args[-6].fill(0.0)  # obs, then reward, flags, ... (the step goes on with them)
            args[-5].fill(0.0)
            args[-4].fill(False)
            args[-2].fill(0)

        env._kernel = capture
        env.step(np.linspace(-5.0, 5.0, 16, dtype=np.float32)[:, None])
        args = captured
        done = kernel(1, *args)
        arrays = [a for a in args if isinstance(a, np.ndarray)]
        return bool(done), [a.astype(np.float64).ravel().tolist() for a in arrays]

    for line in sys.argv[1:]:
        code, cached = json.loads(line)
        if cached:
            kernel = _numba.kernels(code, 1).step_serial
        else:
            step_rows, _ = _numba._kernel_source(None, 1)
            kernel = _numba.numba.njit(step_rows)
        done, arrays = run(kernel, code)
        stats = kernel.stats
        print(json.dumps({
            "code": code, "cached": cached, "done": done,
            "values": [[float(v).hex() for v in a] for a in arrays],
            "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
        }))
    """
)


def _run(cache: Path, *runs: tuple[int, bool]) -> list[dict]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-W", "error::numba.NumbaWarning", "-c", _SCRIPT]
        + [json.dumps(r) for r in runs],
        capture_output=True, text=True, env=env, check=True, cwd=ROOT,
    )  # fmt: skip
    return [json.loads(line) for line in out.stdout.splitlines()]


def test_cached_kernels_are_per_code_and_equal_the_uncached(tmp_path: Path) -> None:
    """Process 1 writes model 0's kernel; process 2 loads it, compiles model 1's, same results."""
    cache = tmp_path / "numba-cache"
    (first,) = _run(cache, (0, True))
    assert first["done"] and first["misses"] == 1 and first["hits"] == 0
    assert any(cache.rglob("*.nbi")), "the kernel was not written to NUMBA_CACHE_DIR"

    zero, one, ref_zero, ref_one = _run(cache, (0, True), (1, True), (0, False), (1, False))
    assert (zero["hits"], zero["misses"]) == (1, 0)  # model 0's kernel loaded from the cache
    assert (one["hits"], one["misses"]) == (0, 1)  # model 1's compiled: not model 0's loaded
    # A kernel of another model returns False on these rows: these ran the right model.
    assert zero["done"] and one["done"]
    assert zero["values"] == ref_zero["values"] == first["values"]
    assert one["values"] == ref_one["values"]
    assert zero["values"] != one["values"]


def test_cache_keys_differ_by_variant() -> None:
    """The key of each kernel holds its code, ticks, parallelism and the equations' sources."""
    import numba

    from ballbeam_gym import _numba

    step_rows, _ = _numba._kernel_source(0, 1)
    codegen = numba.core.registry.cpu_target.target_context.codegen()
    variants = [("step", 0, 1, False), ("step", 1, 1, False), ("step", 0, None, False)]
    variants += [("step", 0, 1, True), ("integrate", 0, False)]
    keys = {_numba._KernelCache(step_rows, v)._index_key((), codegen) for v in variants}
    assert len(keys) == len(variants)
    assert all(_numba._sources_digest() in key for key in keys)
