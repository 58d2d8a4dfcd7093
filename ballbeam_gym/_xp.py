"""Elementwise math that works on Python floats and on NumPy arrays alike.

Every equation of the project (the models in :mod:`ballbeam_gym.dynamics`, the T-S fuzzy model in
:mod:`ballbeam_gym.fuzzy`, the control laws in :mod:`controllers`) is written once, with ordinary
operators and the functions of this module. Called with Python floats (one env, one observation)
they run on :mod:`math` at a few hundred nanoseconds per equation; called with arrays (a batch of
envs or observations) they run on NumPy ufuncs. :mod:`ballbeam_gym._numba` registers scalar
implementations of the same functions with Numba, so the equations also compile unchanged into the
vector environment's optional accelerated kernel.

A ``float`` subclass such as ``numpy.float64`` takes the scalar path; anything else (arrays, ints)
takes the NumPy path. ``math`` and NumPy give bit-identical ``sin``, ``cos`` and ``sqrt`` on the
machines this project is tested on; the batched and the single paths are compared to 1e-12 in the
tests, which does not rely on it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "asin",
    "clip",
    "cos",
    "exp",
    "maximum",
    "minimum",
    "sign",
    "sin",
    "sqrt",
    "where",
]


def sin(x: Any) -> Any:
    """Sine, elementwise."""
    return math.sin(x) if isinstance(x, float) else np.sin(x)


def cos(x: Any) -> Any:
    """Cosine, elementwise."""
    return math.cos(x) if isinstance(x, float) else np.cos(x)


def sqrt(x: Any) -> Any:
    """Square root, elementwise (the caller keeps the argument non-negative)."""
    return math.sqrt(x) if isinstance(x, float) else np.sqrt(x)


def asin(x: Any) -> Any:
    """Arcsine, elementwise (the caller keeps the argument in [-1, 1])."""
    return math.asin(x) if isinstance(x, float) else np.arcsin(x)


def exp(x: Any) -> Any:
    """Exponential, elementwise."""
    return math.exp(x) if isinstance(x, float) else np.exp(x)


def minimum(a: Any, b: Any) -> Any:
    """Elementwise minimum of two operands."""
    if isinstance(a, float) and isinstance(b, float):
        return a if a < b else b
    return np.minimum(a, b)


def maximum(a: Any, b: Any) -> Any:
    """Elementwise maximum of two operands."""
    if isinstance(a, float) and isinstance(b, float):
        return a if a > b else b
    return np.maximum(a, b)


def clip(x: Any, lo: Any, hi: Any) -> Any:
    """Clip ``x`` elementwise to ``[lo, hi]``."""
    if isinstance(x, float) and isinstance(lo, float) and isinstance(hi, float):
        return lo if x < lo else (hi if x > hi else x)
    return np.minimum(np.maximum(x, lo), hi)


def sign(x: Any) -> Any:
    """Sign function, ``sign(0) = 0``, elementwise."""
    if isinstance(x, float):
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    return np.sign(x)


def where(condition: Any, a: Any, b: Any) -> Any:
    """``a`` where ``condition`` holds, else ``b``; both operands are evaluated."""
    if isinstance(condition, (bool, np.bool_)):
        return a if condition else b
    return np.where(condition, a, b)
