"""The shipped agents: families of training seeds, ``agents/shipped/<family>/<seed>.npz|json``.

A **family** is one design (a trainer config) trained with several seeds; each seed is one
:class:`~ballbeam_gym.agents.policy.AgentPolicy` in two small files. The registry
(:mod:`ballbeam_gym.lab.registry`) names each family by an entry point of this module
(``sac-rig = "ballbeam_gym.agents.families:sac_rig"``): the attribute is an :class:`AgentFamily`,
which knows its seeds and makes one, so ``sac-rig@3`` is seed 3 of ``sac-rig`` and ``sac-rig``
alone is the whole family.

Loading reads only the package's own files (or, with a path, the export of a run the user
trained); the weights are plain arrays read with ``allow_pickle=False``, so loading never runs
code. Using a shipped agent needs only NumPy.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from .policy import AgentPolicy, PolicyFileError, policy_files

__all__ = [
    "AGENT_FILES",
    "SHIPPED_DIR",
    "AgentFamily",
    "AgentFiles",
    "available",
    "family_of",
    "info",
    "load",
    "seeds",
]

SHIPPED_DIR = Path(__file__).parent / "shipped"
_NAME = re.compile(r"^[a-z0-9][a-z0-9-]*$")
_MEMBER = re.compile(r"^([a-z0-9][a-z0-9-]*)@(\d+)$")


def _folder(family: str) -> Path:
    return SHIPPED_DIR / family


def seeds(family: str) -> tuple[int, ...]:
    """The seeds shipped for ``family`` (files ``<seed>.npz`` and ``<seed>.json``), sorted."""
    folder = _folder(family)
    if not (_NAME.match(family) and folder.is_dir()):
        return ()
    return tuple(
        sorted(
            int(p.stem)
            for p in folder.glob("*.json")
            if p.stem.isdigit() and p.with_suffix(".npz").is_file()
        )
    )


def available() -> list[str]:
    """The shipped families' names."""
    if not SHIPPED_DIR.is_dir():
        return []
    return sorted(p.name for p in SHIPPED_DIR.iterdir() if p.is_dir() and seeds(p.name))


def _retrain_hint(family: str, seed: int) -> str:
    return (
        f"Retrain it with `python -m ballbeam_gym.agents.train --config {family} --seeds {seed} "
        f"--ship {family}` (see docs/agents.md)."
    )


def family_of(name: str) -> tuple[str, int | None]:
    """``("sac-rig", 3)`` for ``"sac-rig@3"``, ``("sac-rig", None)`` for ``"sac-rig"``."""
    match = _MEMBER.match(name)
    return (match.group(1), int(match.group(2))) if match else (name, None)


def load(
    name: str | None = None,
    *,
    seed: int | None = None,
    path: str | Path | None = None,
    dt: float = 0.001,
) -> AgentPolicy:
    """One shipped agent (a family's seed), or a policy the user exported by training.

    Args:
        name: ``"family@seed"`` (``"sac-rig@0"``), or a family with ``seed``.
        seed: the family's member, when ``name`` does not say.
        path: instead of a name, the stem of a trained run's export (``runs/sac/0/policy``).
        dt: the control period of the env it will run on (s), 1 ms by default; the agent holds
            its action over its own, coarser period.

    Returns:
        The policy, with ``predict`` like the controllers'.

    Raises:
        ValueError: for an unknown family or seed, neither or both of ``name`` and ``path``, or a
            ``dt`` that does not divide the agent's period.
        PolicyFileError: for a missing or corrupt file, naming it and how to retrain it.
    """
    if (name is None) == (path is None):
        raise ValueError("give either the name of a shipped agent or the path of a trained policy")
    if path is not None:
        return AgentPolicy.from_files(path, dt=dt, hint="Re-run its training command.")
    assert name is not None
    family, member = family_of(name)
    if member is not None and seed is not None and member != seed:
        raise ValueError(f"{name!r} names seed {member}, but seed={seed} was given")
    seed = member if member is not None else seed
    families = available()
    if family not in families:
        raise ValueError(f"unknown agent family {family!r}; shipped families are {families}")
    shipped = seeds(family)
    if seed is None:
        raise ValueError(
            f"{family!r} is a family of {len(shipped)} seed(s) {shipped}; load one as "
            f"'{family}@{shipped[0]}'"
        )
    if isinstance(seed, bool) or not isinstance(seed, int) or seed not in shipped:
        raise ValueError(f"{family!r} has no seed {seed!r}; its seeds are {shipped}")
    return AgentPolicy.from_files(
        _folder(family) / str(seed), dt=dt, hint=_retrain_hint(family, seed)
    )


def info(name: str) -> dict[str, Any]:
    """What a shipped agent's JSON file says (spec, training command, time, evaluation)."""
    family, seed = family_of(name)
    if family not in available() or seed not in seeds(family):
        raise ValueError(
            f"unknown agent {name!r}; shipped are "
            f"{[f'{f}@{s}' for f in available() for s in seeds(f)]}"
        )
    return json.loads((_folder(family) / f"{seed}.json").read_text())


class AgentFamily:
    """A shipped family as the registry sees it: its seeds, and one seed made on request.

    Args:
        name: the family's folder name under ``agents/shipped``.
    """

    def __init__(self, name: str) -> None:
        self.name = name

    @property
    def seeds(self) -> tuple[int, ...]:
        """The shipped seeds."""
        return seeds(self.name)

    def __call__(self, dt: float = 0.001, seed: int | None = None, **options: Any) -> AgentPolicy:
        """Seed ``seed`` of the family (a shipped agent takes no options).

        Raises:
            ValueError: for options, or a seed the family does not have.
        """
        if options:
            raise ValueError(f"a shipped agent takes no options, got {sorted(options)}")
        return load(self.name, seed=seed, dt=dt)

    def provenance(self, seed: int) -> dict[str, Any]:
        """The seed's JSON (its training command, config, time, evaluation)."""
        return info(f"{self.name}@{seed}")

    def __repr__(self) -> str:
        return f"AgentFamily({self.name!r}, seeds={self.seeds})"


def __getattr__(attribute: str) -> AgentFamily:
    """``sac_rig`` is the family ``sac-rig`` (what the registry's entry points name)."""
    family = attribute.replace("_", "-")
    if not attribute.startswith("_") and seeds(family):
        return AgentFamily(family)
    raise AttributeError(f"module {__name__!r} has no attribute {attribute!r}")


class AgentFiles:
    """The loader of exported agent files for the resolver (:data:`~ballbeam_gym.lab.registry.FILE_GROUP`).

    It accepts a run folder holding ``policy.npz`` and ``policy.json``, or a stem (or either
    file) of an ``.npz`` / ``.json`` pair whose JSON is an agent's (any format: earlier ones are
    refused with the command that converts them).
    """

    @staticmethod
    def _stem(path: Path) -> Path | None:
        if path.is_dir():
            stem = path / "policy"
        else:
            stem = path.with_suffix("") if path.suffix in (".npz", ".json") else path
        meta = stem.with_suffix(".json")
        if not (stem.with_suffix(".npz").is_file() and meta.is_file()):
            return None
        try:
            data = json.loads(meta.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return stem  # ours by its pair of files; from_files names what is wrong
        return stem if isinstance(data, dict) and "layers" in data else None

    def accepts(self, path: str | Path) -> bool:
        """Whether ``path`` is an agent's export."""
        return self._stem(Path(path)) is not None

    def load(
        self, path: str | Path, dt: float = 0.001, **options: Any
    ) -> tuple[AgentPolicy, dict[str, Any]]:
        """The policy of an export and its provenance.

        Raises:
            ValueError: for options (an export takes none).
            PolicyFileError: for corrupt files, naming them.
        """
        if options:
            raise ValueError(f"an exported policy takes no options, got {sorted(options)}")
        stem = self._stem(Path(path))
        if stem is None:
            raise PolicyFileError(f"{path} is not an agent's export (.npz and .json)")
        policy_files(stem)
        policy = AgentPolicy.from_files(stem, dt=dt, hint="Re-run its training command.")
        return policy, {"files": str(stem), "metadata": policy.metadata}


#: The instance the ``ballbeam_gym.policy_files`` entry point names.
AGENT_FILES = AgentFiles()
