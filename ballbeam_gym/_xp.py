"""Elementwise math that works on Python floats, on NumPy arrays and on CasADi expressions alike.

Every equation of the project (the models in :mod:`ballbeam_gym.dynamics`, the T-S fuzzy model in
:mod:`ballbeam_gym.fuzzy`, the control laws in :mod:`controllers`) is written once, with ordinary
operators and the functions of this module. Called with Python floats (one env, one observation)
they run on :mod:`math` at a few hundred nanoseconds per equation; called with arrays (a batch of
envs or observations) they run on NumPy ufuncs; called with CasADi symbols (``SX``, ``MX``, ``DM``)
they build CasADi expressions, which is how the model-predictive controller
(:mod:`ballbeam_gym.controllers.nmpc`) gets its prediction model from the same source. :mod:`ballbeam_gym._numba`
registers scalar implementations of the same functions with Numba, so the equations also compile
unchanged into the vector environment's optional accelerated kernel.

Dispatch, in this order, so that the hot paths pay nothing for the others:

1. a ``float`` (or a subclass such as ``numpy.float64``): :mod:`math`;
2. a NumPy array: NumPy;
3. a CasADi type (recognised by its module, so this module never imports CasADi; whoever built the
   symbol already has): the CasADi function of the same name (``fmin``, ``fmax``, ``if_else`` for
   ``minimum``, ``maximum``, ``where``);
4. anything else (ints, NumPy scalars that are not floats, lists): NumPy.

``math`` and NumPy give bit-identical ``sin``, ``cos`` and ``sqrt`` on the machines this project is
tested on; the batched and the single paths are compared to 1e-12 in the tests, which does not rely
on it.
"""

from __future__ import annotations

import math
import sys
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

_CASADI_MODULE = "casadi.casadi"
_ndarray = np.ndarray


def _casadi(*operands: Any) -> Any:
    """The ``casadi`` module if any operand is a CasADi ``SX``, ``MX`` or ``DM``, else None."""
    for x in operands:
        if type(x).__module__ == _CASADI_MODULE:
            return sys.modules["casadi"]
    return None


def sin(x: Any) -> Any:
    """Sine, elementwise."""
    if isinstance(x, float):
        return math.sin(x)
    if isinstance(x, _ndarray) or (ca := _casadi(x)) is None:
        return np.sin(x)
    return ca.sin(x)


def cos(x: Any) -> Any:
    """Cosine, elementwise."""
    if isinstance(x, float):
        return math.cos(x)
    if isinstance(x, _ndarray) or (ca := _casadi(x)) is None:
        return np.cos(x)
    return ca.cos(x)


def sqrt(x: Any) -> Any:
    """Square root, elementwise (the caller keeps the argument non-negative)."""
    if isinstance(x, float):
        return math.sqrt(x)
    if isinstance(x, _ndarray) or (ca := _casadi(x)) is None:
        return np.sqrt(x)
    return ca.sqrt(x)


def asin(x: Any) -> Any:
    """Arcsine, elementwise (the caller keeps the argument in [-1, 1])."""
    if isinstance(x, float):
        return math.asin(x)
    if isinstance(x, _ndarray) or (ca := _casadi(x)) is None:
        return np.arcsin(x)
    return ca.asin(x)


def exp(x: Any) -> Any:
    """Exponential, elementwise."""
    if isinstance(x, float):
        return math.exp(x)
    if isinstance(x, _ndarray) or (ca := _casadi(x)) is None:
        return np.exp(x)
    return ca.exp(x)


def minimum(a: Any, b: Any) -> Any:
    """Elementwise minimum of two operands."""
    if isinstance(a, float) and isinstance(b, float):
        return a if a < b else b
    if isinstance(a, _ndarray) or (ca := _casadi(a, b)) is None:
        return np.minimum(a, b)
    return ca.fmin(a, b)


def maximum(a: Any, b: Any) -> Any:
    """Elementwise maximum of two operands."""
    if isinstance(a, float) and isinstance(b, float):
        return a if a > b else b
    if isinstance(a, _ndarray) or (ca := _casadi(a, b)) is None:
        return np.maximum(a, b)
    return ca.fmax(a, b)


def clip(x: Any, lo: Any, hi: Any) -> Any:
    """Clip ``x`` elementwise to ``[lo, hi]``."""
    if isinstance(x, float) and isinstance(lo, float) and isinstance(hi, float):
        return lo if x < lo else (hi if x > hi else x)
    if isinstance(x, _ndarray) or (ca := _casadi(x, lo, hi)) is None:
        return np.minimum(np.maximum(x, lo), hi)
    return ca.fmin(ca.fmax(x, lo), hi)


def sign(x: Any) -> Any:
    """Sign function, ``sign(0) = 0``, elementwise."""
    if isinstance(x, float):
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    if isinstance(x, _ndarray) or (ca := _casadi(x)) is None:
        return np.sign(x)
    return ca.sign(x)


def where(condition: Any, a: Any, b: Any) -> Any:
    """``a`` where ``condition`` holds, else ``b``; both operands are evaluated."""
    if isinstance(condition, (bool, np.bool_)):
        return a if condition else b
    if isinstance(condition, _ndarray) or (ca := _casadi(condition, a, b)) is None:
        return np.where(condition, a, b)
    return ca.if_else(condition, a, b)
