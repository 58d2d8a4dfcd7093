"""The policy registry: built-in and third-party policies by name, found through entry points.

As Gymnasium finds an env by its ``entry_point``, the evaluation layer finds a policy by a name
that a package declares in its ``pyproject.toml``, and imports the package only when the policy
is made; it never imports ``ballbeam_gym.controllers``, ``ballbeam_gym.agents`` or anyone's
package itself:

```toml
[project.entry-points."ballbeam_gym.policies"]
mine = "mypkg.control:MyController"        # a class or factory called with dt= and the options
```

What an entry point names:

* a **class or factory**, called ``obj(dt=..., **options)`` for a policy with Stable-Baselines3's
  ``predict`` (the classical controllers, tuned configurations);
* a **family** of trained policies (an object with ``seeds``, a tuple of ints, and the same call
  with ``seed=``), made one seed at a time: ``sac-rig@3`` is seed 3; ``sac-rig`` alone is the
  whole family (:func:`family_seeds`);
* an object that already has ``predict`` (used as it is).

A second group, :data:`FILE_GROUP`, names the loaders of policy *files* (a tuned configuration's
JSON, an exported agent's ``.npz``/``.json``): objects with ``accepts(path) -> bool`` and
``load(path, dt=..., **options) -> (policy, provenance)``; the resolver asks each in turn
(:mod:`ballbeam_gym.lab.resolve`).

Entry points are read from the installed distributions' metadata (``importlib.metadata``), so a
package joins by being installed (``pip install -e .`` refreshes the project's own list).
"""

from __future__ import annotations

import functools
import importlib.metadata
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "FILE_GROUP",
    "GROUP",
    "RegisteredPolicy",
    "families",
    "family_seeds",
    "file_loaders",
    "load",
    "make",
    "names",
    "policies",
]

#: The entry-point group of policies.
GROUP = "ballbeam_gym.policies"
#: The entry-point group of policy-file loaders.
FILE_GROUP = "ballbeam_gym.policy_files"


@dataclass(frozen=True)
class RegisteredPolicy:
    """One name in the registry.

    Attributes:
        name: the policy's name (``"tsfadsc"``, ``"sac-rig"``).
        value: what the entry point names, ``module:attr``.
        distribution: the installed distribution that declares it.
    """

    name: str
    value: str
    distribution: str


def _entries(group: str) -> dict[str, list[RegisteredPolicy]]:
    found: dict[str, list[RegisteredPolicy]] = {}
    for ep in importlib.metadata.entry_points(group=group):
        dist = getattr(ep, "dist", None)
        name = dist.metadata["Name"] if dist is not None else "?"
        found.setdefault(ep.name, []).append(RegisteredPolicy(ep.name, ep.value, name))
    return found


def policies() -> dict[str, RegisteredPolicy]:
    """Every registered policy by name, sorted.

    Raises:
        ValueError: when two distributions declare the same name (naming both).
    """
    out = {}
    for name, found in sorted(_entries(GROUP).items()):
        values = {(e.value, e.distribution) for e in found}
        if len(values) > 1:
            raise ValueError(
                f"policy name {name!r} is declared by several packages: "
                + ", ".join(f"{d} ({v})" for v, d in sorted(values))
            )
        out[name] = found[0]
    return out


def names() -> list[str]:
    """Every registered policy's name."""
    return list(policies())


@functools.cache
def _load_value(value: str) -> Any:
    module, _, attr = value.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def load(name: str) -> Any:
    """What a registered name's entry point names (imported now).

    Raises:
        ValueError: for a name nobody registered (naming the registered ones).
        ImportError: when the declaring package cannot be imported.
    """
    registered = policies()
    if name not in registered:
        raise ValueError(f"no policy is registered as {name!r}; registered are {list(registered)}")
    return _load_value(registered[name].value)


def family_seeds(name: str) -> tuple[int, ...] | None:
    """The seeds of a registered family, or None for a policy that is not a family."""
    seeds = getattr(load(name), "seeds", None)
    return None if seeds is None else tuple(int(s) for s in seeds)


def families() -> list[str]:
    """Every registered family of trained seeds (``sac-rig``, ``dagger``), sorted by name.

    A family whose package cannot be imported (an optional dependency missing) is left out.
    """
    out = []
    for name in names():
        try:
            if family_seeds(name):
                out.append(name)
        except ImportError:
            continue
    return out


def make(name: str, dt: float = 0.001, seed: int | None = None, **options: Any) -> Any:
    """The policy a registered name makes.

    Args:
        name: a registered name.
        dt: the env's control period (s).
        seed: the member of a family (required for a family, refused otherwise).
        **options: the class's or factory's keyword arguments.

    Returns:
        An object with ``predict``.

    Raises:
        ValueError: for an unknown name, a seed for a policy that is not a family, or a family
            without a seed.
        TypeError: for options the class or factory does not take.
    """
    obj = load(name)
    seeds = getattr(obj, "seeds", None)
    if seeds is not None:
        if seed is None:
            raise ValueError(
                f"{name!r} is a family of {len(tuple(seeds))} seeds {tuple(seeds)}; make one "
                f"with {name}@SEED"
            )
        return obj(dt=dt, seed=seed, **options)
    if seed is not None:
        raise ValueError(f"{name!r} is not a family of seeds; {name}@{seed} names nothing")
    if hasattr(obj, "predict") and not isinstance(obj, type):
        if options:
            raise ValueError(f"{name!r} is a ready policy object; it takes no options")
        return obj
    return obj(dt=dt, **options)


def file_loaders() -> Mapping[str, Any]:
    """The registered policy-file loaders by name, in name order."""
    return {
        name: _load_value(found[0].value) for name, found in sorted(_entries(FILE_GROUP).items())
    }
