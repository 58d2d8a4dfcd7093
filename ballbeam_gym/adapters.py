"""The public model in the libraries control researchers use: CasADi, python-control, do-mpc.

Each adapter builds the library's own model object from a :class:`~ballbeam_gym.model.BallBeamModel`,
so it runs the env's equations and nothing else:

| Adapter | Returns | Dynamics |
|---------|---------|----------|
| :func:`casadi_functions` | :class:`CasadiModel`: ``casadi.Function`` pair ``f``, ``phi`` | f and the env's step Phi |
| :func:`control_nlsys` | ``control.NonlinearIOSystem`` | f, continuous |
| :func:`control_ss` | ``control.StateSpace`` | a :class:`~ballbeam_gym.model.LinearModel`, continuous or discrete |
| :func:`do_mpc_model` | ``do_mpc.model.Model`` | f (``"continuous"``) or Phi (``"discrete"``) |

The libraries are optional and imported only when an adapter is called:
``pip install "ballbeam-tsfadsc[control]"`` installs all three. States are
``x1, x2, x3, x4`` (m, m/s, rad, rad/s), inputs ``u`` (V) and, where the model has it, ``tau_B``
(N, the external force on the ball). Symbolic parameters (``parameters=("m_B", ...)``) become
CasADi inputs ``p`` or do-mpc's uncertain parameters ``_p``.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from .integrator import DT_INTERNAL
from .model import INPUT_NAMES, STATE_NAMES, BallBeamModel, LinearModel, substeps
from .params import COEFFICIENT_FIELDS

__all__ = ["CasadiModel", "casadi_functions", "control_nlsys", "control_ss", "do_mpc_model"]

_EXTRA = 'pip install "ballbeam-tsfadsc[control]"'


def _import(name: str) -> Any:
    """A library of the ``control`` extra, or an ImportError that names the extra."""
    try:
        with warnings.catch_warnings():
            # do-mpc announces its uninstalled optional features (ONNX, OPC UA) on import
            warnings.simplefilter("ignore", UserWarning)
            module = __import__(name)
    except ImportError as err:
        raise ImportError(f"this adapter needs {name}, an optional dependency: {_EXTRA}") from err
    return module


def _numeric(model: BallBeamModel) -> BallBeamModel:
    if not isinstance(model, BallBeamModel):
        raise ValueError(f"model must be a BallBeamModel, got {type(model).__name__}")
    if model.is_symbolic:
        raise ValueError(
            f"{model!r} already has symbols; pass a numeric model and name the parameters to "
            "leave symbolic with parameters=(...)"
        )
    return model


def _parameter_names(parameters: Sequence[str]) -> tuple[str, ...]:
    names = (parameters,) if isinstance(parameters, str) else tuple(parameters)
    bad = [p for p in names if p not in COEFFICIENT_FIELDS]
    if bad or len(set(names)) != len(names):
        raise ValueError(
            f"parameters must be distinct fields among {list(COEFFICIENT_FIELDS)}, got {names!r}"
        )
    return names


def _symbolic(model: BallBeamModel, symbols: Mapping[str, Any]) -> BallBeamModel:
    """The model with some parameters replaced by symbols (or itself for none)."""
    if not symbols:
        return model
    return BallBeamModel(model.name, model.params, omega=model.omega, symbols=symbols)


class CasadiModel(NamedTuple):
    """The CasADi pair of :func:`casadi_functions`."""

    f: Any  #: ``f(x[4], u, tau_B[, p]) -> x_dot[4]``, the continuous right-hand side.
    #: ``phi(x[4], u[, p]) -> x_next[4]``, the discrete step over dt (without external force:
    #: the design model of an MPC).
    phi: Any
    parameters: tuple[str, ...]  #: the names of the entries of ``p`` (empty: no ``p`` input).
    dt: float  #: the period of ``phi`` (s).


def casadi_functions(
    model: BallBeamModel,
    dt: float = DT_INTERNAL,
    *,
    h: float = DT_INTERNAL,
    stops: bool = True,
    parameters: Sequence[str] = (),
) -> CasadiModel:
    """``casadi.Function`` objects of the model's f and of its step Phi over dt.

    ``phi`` is :meth:`BallBeamModel.phi <ballbeam_gym.model.BallBeamModel.phi>` on symbols: with
    the defaults the env's own 1 ms RK4 with the stops, ``dt / h`` steps of it. An NLP that
    imposes the stops as constraints may prefer ``stops=False`` (smooth) and a coarser ``h``
    (:class:`~ballbeam_gym.controllers.NMPC` uses two steps of 10 ms per 20 ms period).

    Args:
        model: a numeric model.
        dt: the period of ``phi`` (s), a whole number of h.
        h: the RK4 step of ``phi`` (s).
        stops: apply the inelastic stops after each step of ``phi``.
        parameters: fields of :data:`~ballbeam_gym.params.COEFFICIENT_FIELDS` to make the
            entries of an extra input ``p`` (identification, robust design).

    Returns:
        The pair, with inputs named ``x``, ``u``, ``tau_B``, ``p`` and outputs ``x_dot``,
        ``x_next``.

    Raises:
        ValueError: for a symbolic model, unknown parameters or a bad dt, h.
        ImportError: without CasADi.
    """
    ca = _import("casadi")
    model = _numeric(model)
    names = _parameter_names(parameters)
    substeps(dt, h)
    p = ca.SX.sym("p", len(names))
    symbolic = _symbolic(model, {name: p[i] for i, name in enumerate(names)})
    x, u, tau_B = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("tau_B")
    extra, extra_names = ([p], ["p"]) if names else ([], [])
    f = ca.Function(
        "f", [x, u, tau_B, *extra], [symbolic.f(x, u, tau_B)],
        ["x", "u", "tau_B", *extra_names], ["x_dot"],
    )  # fmt: skip
    phi = ca.Function(
        "phi", [x, u, *extra], [symbolic.phi(x, u, dt, h=h, stops=stops)],
        ["x", "u", *extra_names], ["x_next"],
    )  # fmt: skip
    return CasadiModel(f, phi, names, float(dt))


def control_nlsys(model: BallBeamModel, *, name: str = "ballbeam") -> Any:
    """The plant as a python-control ``NonlinearIOSystem`` with the state as its output.

    ``updfcn(t, x, u, params)`` is the model's f with ``u = [u V, tau_B N]``. python-control's
    ``params`` may replace fields of :data:`~ballbeam_gym.params.COEFFICIENT_FIELDS` by numbers
    (``input_output_response(sys, T, U, X0, params={"m_B": 0.03})``), validated as
    :class:`~ballbeam_gym.params.BallBeamParams` validates them. The continuous model knows no
    stops (see :meth:`BallBeamModel.f <ballbeam_gym.model.BallBeamModel.f>`): a simulation is the
    plant only while the beam stays off them.

    Args:
        model: a numeric model.
        name: the system's name.

    Returns:
        The system: states and outputs ``x1..x4``, inputs ``u``, ``tau_B``.

    Raises:
        ValueError: for a symbolic model.
        ImportError: without python-control.
    """
    ct = _import("control")
    model = _numeric(model)
    variants: dict[tuple[tuple[str, Any], ...], BallBeamModel] = {}

    def variant(params: Mapping[str, Any]) -> BallBeamModel:
        key = tuple(sorted(params.items()))
        if key not in variants:
            bad = sorted(set(params) - set(COEFFICIENT_FIELDS))
            if bad:
                raise ValueError(
                    f"unknown parameter(s) {bad}; valid are {list(COEFFICIENT_FIELDS)}"
                )
            replaced = dataclasses.replace(model.params, **params)
            variants[key] = BallBeamModel(model.name, replaced, omega=model.omega)
        return variants[key]

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: Mapping[str, Any]) -> np.ndarray:
        plant = variant(params) if params else model
        return plant.f(x, u[0], u[1])

    return ct.nlsys(
        updfcn, None, states=list(STATE_NAMES), inputs=list(INPUT_NAMES),
        outputs=list(STATE_NAMES), name=name, params={},
    )  # fmt: skip


def control_ss(linear: LinearModel, *, name: str = "ballbeam_linear") -> Any:
    """A linearisation as a python-control ``StateSpace``, in deviation variables.

    ``dx' = A dx + B du + B_tau tau_B`` (or its discrete form, with the linearisation's dt) with
    the state as the output: ``dx = x - x_eq`` and ``du = u - u_eq`` (``linear.x_eq``,
    ``linear.u_eq``), the convention of ``control.linearize``.

    Args:
        linear: from :meth:`~ballbeam_gym.model.BallBeamModel.linearise` or
            :meth:`~ballbeam_gym.model.BallBeamModel.linearise_discrete`.
        name: the system's name.

    Returns:
        The system: states and outputs ``x1..x4``, inputs ``u``, ``tau_B``.

    Raises:
        ValueError: for anything but a LinearModel.
        ImportError: without python-control.
    """
    ct = _import("control")
    if not isinstance(linear, LinearModel):
        raise ValueError(f"linear must be a LinearModel, got {type(linear).__name__}")
    b = np.hstack([linear.B, linear.B_tau])
    return ct.ss(
        linear.A, b, np.eye(4), np.zeros((4, 2)), 0 if linear.dt is None else linear.dt,
        states=list(STATE_NAMES), inputs=list(INPUT_NAMES), outputs=list(STATE_NAMES), name=name,
    )  # fmt: skip


def do_mpc_model(
    model: BallBeamModel,
    dt: float | None = None,
    *,
    h: float = DT_INTERNAL,
    stops: bool = True,
    parameters: Sequence[str] = (),
    setup: bool = True,
) -> Any:
    """The plant as a do-mpc model: states ``x1..x4``, input ``u``.

    ``dt=None`` gives a ``"continuous"`` model with right-hand side f (``tau_B = 0``; do-mpc's
    MPC discretises it by orthogonal collocation); a period gives a ``"discrete"`` model whose
    right-hand side is the env's step Phi over dt (:meth:`BallBeamModel.phi
    <ballbeam_gym.model.BallBeamModel.phi>`, with ``h`` and ``stops``), so that do-mpc's
    simulator reproduces the env and its MPC predicts with it.

    Args:
        model: a numeric model.
        dt: None, or the period of the discrete model (s), a whole number of h.
        h: the RK4 step of Phi (s).
        stops: apply the stops after each step of Phi.
        parameters: fields to make do-mpc's uncertain parameters ``_p`` (for its robust
            multi-stage MPC: ``mpc.set_uncertainty_values(m_B=[...])``).
        setup: call ``model.setup()``; ``False`` leaves it open for variables of your own (a
            time-varying setpoint ``_tvp``, say), and you call it.

    Returns:
        The do-mpc model.

    Raises:
        ValueError: for a symbolic model, unknown parameters or a bad dt, h.
        ImportError: without do-mpc.
    """
    do_mpc = _import("do_mpc")
    model = _numeric(model)
    names = _parameter_names(parameters)
    if dt is not None:
        substeps(dt, h)
    out = do_mpc.model.Model("continuous" if dt is None else "discrete", "SX")
    x = [out.set_variable("_x", name) for name in STATE_NAMES]
    u = out.set_variable("_u", "u")
    symbolic = _symbolic(model, {name: out.set_variable("_p", name) for name in names})
    rhs = symbolic.f(x, u) if dt is None else symbolic.phi(x, u, dt, h=h, stops=stops)
    for i, name in enumerate(STATE_NAMES):
        out.set_rhs(name, rhs[i])
    if setup:
        out.setup()
    return out
