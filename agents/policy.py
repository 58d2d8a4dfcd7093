"""Learned policies in the controllers' contract: NumPy inference of an exported SB3 actor.

A shipped agent is two small files: ``<name>.npz`` with the actor network's weights (loaded with
``allow_pickle=False``, so loading runs no code) and ``<name>.json`` with what the weights mean
(layers, output squashing, control period, supply) and how they were made (command, training time,
evaluation). :class:`LearnedPolicy` runs the network in NumPy on the features of
:mod:`ballbeam_gym.features` and returns volts, so neither torch nor Stable-Baselines3 is needed to use a
shipped agent.

An agent trained at a control period coarser than the env's holds its action (zero-order hold) for
``round(agent_dt / env_dt)`` calls; the position in the hold and the held voltage are its state.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ballbeam_gym.features import features, volts
from ballbeam_gym.policy import Policy, check_dt

__all__ = [
    "ACTIVATIONS",
    "LearnedPolicy",
    "PolicyFileError",
    "load_weights",
    "policy_files",
    "save_weights",
]

#: The hidden activations a NumPy policy can run, by name.
ACTIVATIONS = {
    "relu": lambda x: np.maximum(x, 0.0),
    "tanh": np.tanh,
    "identity": lambda x: x,
}
_OUTPUTS = ("tanh", "clip")
FORMAT_VERSION = 1


class PolicyFileError(ValueError):
    """A policy file is missing, unreadable or inconsistent."""


def save_weights(
    path: str | Path, weights: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[Path, Path]:
    """Write the layers as ``<path>.npz`` (``W0, b0, W1, b1, ...``, float32).

    Returns:
        The ``.npz`` path and the ``.json`` path beside it (for the caller to write).
    """
    stem = Path(path)
    stem.parent.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for i, (w, b) in enumerate(weights):
        arrays[f"W{i}"] = np.asarray(w).astype(np.float32)
        arrays[f"b{i}"] = np.asarray(b).astype(np.float32)
    npz, meta = stem.with_suffix(".npz"), stem.with_suffix(".json")
    np.savez_compressed(npz, **arrays)
    return npz, meta


def policy_files(path: str | Path, hint: str = "") -> tuple[Path, Path]:
    """The ``.npz`` and ``.json`` of a policy's file stem, both present.

    Raises:
        PolicyFileError: naming the missing file and the hint (how to recreate it).
    """
    stem = Path(path)
    npz, meta = stem.with_suffix(".npz"), stem.with_suffix(".json")
    for f in (npz, meta):
        if not f.is_file():
            raise PolicyFileError(f"policy file {f} is missing. {hint}".strip())
    return npz, meta


def load_weights(npz: Path, layers: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The ``layers`` layers of a ``.npz`` written by :func:`save_weights`; runs no code.

    Raises:
        KeyError, OSError, ValueError: for a missing layer or a corrupt file.
    """
    with np.load(npz, allow_pickle=False) as data:
        return [(np.array(data[f"W{i}"]), np.array(data[f"b{i}"])) for i in range(layers)]


class LearnedPolicy(Policy):
    """A multilayer perceptron mapping features to a normalised voltage.

    Args:
        weights: ``[(W, b), ...]`` per layer, ``W`` of shape ``(out, in)``.
        activation: hidden activation, ``"relu"`` or ``"tanh"``.
        output: ``"tanh"`` (SAC, TD3: squashed) or ``"clip"`` (PPO: clipped to [-1, 1]).
        agent_dt: the control period the agent was trained at (s).
        u_max: the supply limit it was trained with (V).
        dt: the control period of the env it runs on (s); must divide ``agent_dt``.
        metadata: what the agent's JSON file says (training command, evaluation, ...).
    """

    state_fields: ClassVar[tuple[str, ...]] = ("initialised", "hold_count", "held_voltage")

    def __init__(
        self,
        weights: list[tuple[np.ndarray, np.ndarray]],
        activation: str,
        output: str,
        agent_dt: float,
        u_max: float,
        dt: float = 0.001,
        metadata: dict[str, Any] | None = None,
    ) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {activation!r}; valid are {sorted(ACTIVATIONS)}")
        if output not in _OUTPUTS:
            raise ValueError(f"unknown output {output!r}; valid are {list(_OUTPUTS)}")
        self.weights = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in weights]
        width = 5
        for i, (w, b) in enumerate(self.weights):
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
                raise ValueError(f"layer {i}: weights {w.shape} and bias {b.shape} do not chain")
            for name, array in ((f"W{i}", w), (f"b{i}", b)):
                if not np.isfinite(array).all():
                    bad = int(np.size(array) - np.count_nonzero(np.isfinite(array)))
                    raise ValueError(f"layer {i}: {name} has {bad} non-finite entries")
            width = w.shape[0]
        if width != 1:
            raise ValueError(f"the last layer must have 1 output (the voltage), got {width}")
        self.activation = activation
        self.output = output
        self.agent_dt = check_dt(agent_dt, "agent_dt")
        ok = isinstance(u_max, (int, float, np.integer, np.floating)) and not isinstance(
            u_max, (bool, np.bool_)
        )
        if not (ok and math.isfinite(u_max) and u_max > 0.0):
            raise ValueError(f"u_max must be a finite number > 0 V, got {u_max!r}")
        self.u_max = float(u_max)
        self.metadata = dict(metadata or {})
        self._set_dt(dt)

    def _set_dt(self, dt: float) -> None:
        """Run the agent on an env of control period ``dt``: hold each action ``agent_dt / dt`` calls.

        Args:
            dt: the env's control period (s).

        Raises:
            ValueError: naming ``dt`` unless it is a positive number that divides ``agent_dt``.
        """
        dt = check_dt(dt)
        ratio = self.agent_dt / dt
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            ms = self.agent_dt * 1e3  # env periods are whole milliseconds (frame_skip)
            periods = [m / 1e3 for m in range(1, int(ms) + 1) if abs(ms / m - round(ms / m)) < 1e-9]
            raise ValueError(
                f"dt = {dt!r} s (the control period of the env the agent runs on) must divide the "
                f"agent's control period {self.agent_dt} s, so that it can hold its action for a "
                f"whole number of steps: dt = {', '.join(f'{d:g}' for d in periods)}"
            )
        self.dt = dt
        self.hold = round(ratio)

    def network(self, obs: np.ndarray) -> np.ndarray:
        """The network's normalised action for observations ``(n, 5)``, in [-1, 1]."""
        h = features(obs).astype(np.float64)
        act = ACTIVATIONS[self.activation]
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(self.weights):
            h = h @ w.T + b
            if i < last:
                h = act(h)
        return np.tanh(h[:, 0]) if self.output == "tanh" else np.clip(h[:, 0], -1.0, 1.0)

    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fresh = (rows[:, 0] < 0.5) | (rows[:, 1] <= 0.0)
        u = rows[:, 2].copy()
        if fresh.any():
            u[fresh] = volts(self.network(obs[fresh]), self.u_max)
        count = np.where(fresh, self.hold, rows[:, 1]) - 1.0
        return u, np.stack([np.ones(len(u)), count, u], axis=1)

    # --- files ------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``<path>.npz`` (weights) and ``<path>.json`` (meaning and provenance).

        Args:
            path: file stem.

        Returns:
            The two paths.
        """
        npz, meta = save_weights(path, self.weights)
        info = {
            "format": FORMAT_VERSION,
            "layers": len(self.weights),
            "activation": self.activation,
            "output": self.output,
            "agent_dt": self.agent_dt,
            "u_max": self.u_max,
            **{k: v for k, v in self.metadata.items() if k not in ("format", "layers")},
        }
        meta.write_text(json.dumps(info, indent=2) + "\n")
        return npz, meta

    @classmethod
    def from_files(cls, path: str | Path, dt: float = 0.001, hint: str = "") -> LearnedPolicy:
        """Load ``<path>.npz`` and ``<path>.json``.

        Args:
            path: file stem.
            dt: the env's control period (s).
            hint: how to recreate the files, for the error message.

        Returns:
            The policy.

        Raises:
            ValueError: for a bad ``dt`` (naming it): an argument problem, not the files'.
            PolicyFileError: naming the file and the hint when a file is missing or corrupt
                (non-finite weights included).
        """
        dt = check_dt(dt)
        npz, meta = policy_files(path, hint)
        try:
            info = json.loads(meta.read_text())
            if info.get("format") != FORMAT_VERSION:
                raise ValueError(f"format {info.get('format')!r}, expected {FORMAT_VERSION}")
            weights = load_weights(npz, int(info["layers"]))
            agent_dt = float(info["agent_dt"])
            policy = cls(
                weights,
                activation=info["activation"],
                output=info["output"],
                agent_dt=agent_dt,
                u_max=float(info["u_max"]),
                dt=agent_dt,  # the caller's dt is applied below: its errors are not the files'
                metadata=info,
            )
        except Exception as err:
            raise PolicyFileError(
                f"policy files {npz} / {meta} are corrupt ({err}). {hint}".strip()
            ) from err
        policy._set_dt(dt)
        return policy

    def __repr__(self) -> str:
        return (
            f"LearnedPolicy({self.metadata.get('algo', '?')}, agent_dt={self.agent_dt}, dt={self.dt}, "
            f"hidden={[w.shape[0] for w, _ in self.weights[:-1]]})"
        )
