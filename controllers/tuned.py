"""Tuned controller configurations: small JSON files with their provenance, loaded by name.

A tuned configuration is a controller's name, the design parameters that differ from its defaults
and where they came from (``scripts/tune.py`` writes them; see the README, "Fair baselines"):

```json
{
  "format": 1,
  "name": "smc-tuned",
  "controller": "smc",
  "params": {"pole": 4.1, "k": 25.0, "eta": 1.5, "phi": 0.02},
  "provenance": {"study": "smc", "trials": 200, "budget_episode_seconds": 40000, "seed": 0,
                 "score": 0.93, "command": "python scripts/tune.py ..."}
}
```

The shipped ones live in ``controllers/configs/<name>.json`` and load by name (``smc-tuned``):
the policy registry (:mod:`ballbeam_gym.lab.registry`) names each by an entry point of this module
(``smc-tuned = "ballbeam_gym.controllers.tuned:smc_tuned"``, a :class:`TunedConfiguration`); any
other file loads by path through :data:`TUNED_FILES`, the resolver's loader of these files.
The files hold plain JSON, so loading one runs no code. The defaults of every controller stay the
paper's (or, for SMC, LQR and NMPC, this project's documented ones). Every field is checked when a
file loads: ``format`` the integer 1, ``controller`` a name, ``params`` an object whose numbers go
through the controller's own checks (:mod:`ballbeam_gym.validation`: ``"4"`` and ``true`` are not
numbers), ``provenance`` an object.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ballbeam_gym.validation import describe, integer

__all__ = [
    "CONFIGS_DIR",
    "FORMAT",
    "TUNED_FILES",
    "TunedConfiguration",
    "TunedFiles",
    "load_tuned",
    "load_tuned_file",
    "tuned_names",
    "write_tuned",
]

CONFIGS_DIR = Path(__file__).parent / "configs"
FORMAT = 1
_KEYS = {"format", "name", "controller", "params", "provenance"}


def tuned_names() -> list[str]:
    """Names of the shipped tuned configurations."""
    return sorted(p.stem for p in CONFIGS_DIR.glob("*.json"))


def _build(
    data: Any, source: str, dt: float, overrides: dict[str, Any]
) -> tuple[Any, dict[str, Any]]:
    from . import CONTROLLERS

    if not isinstance(data, dict):
        raise ValueError(
            f"tuned configuration {source} must be a JSON object, got {type(data).__name__}"
        )
    unknown, missing = set(data) - _KEYS, {"format", "controller", "params"} - set(data)
    if unknown or missing:
        raise ValueError(
            f"tuned configuration {source}: unknown field(s) {sorted(unknown)}, missing "
            f"{sorted(missing)}; the fields are {sorted(_KEYS)}"
        )
    version = integer(data["format"], f"tuned configuration {source}: format")
    if version != FORMAT:
        raise ValueError(f"tuned configuration {source}: format {version}, expected {FORMAT}")
    name = data["controller"]
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise ValueError(
            f"tuned configuration {source}: unknown controller {describe(name)}; valid are "
            f"{sorted(CONTROLLERS)}"
        )
    for field in ("name", "provenance"):
        if field in data and not isinstance(data[field], str if field == "name" else dict):
            kind = "a string" if field == "name" else "an object"
            raise ValueError(
                f"tuned configuration {source}: {field} must be {kind}, got {describe(data[field])}"
            )
    params = data["params"]
    if not isinstance(params, dict):
        raise ValueError(
            f"tuned configuration {source}: params must be an object, got {describe(params)}"
        )
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in {**params, **overrides}.items()}
    try:
        controller = CONTROLLERS[name](dt=dt, **kwargs)
    except TypeError as err:
        raise ValueError(f"tuned configuration {source}: bad parameter for {name}: {err}") from None
    except ValueError as err:
        raise ValueError(f"tuned configuration {source}: {err}") from None
    info = {
        "controller": name,
        "params": params,
        "provenance": data.get("provenance", {}),
        "file": source,
    }
    return controller, info


def load_tuned_file(
    path: str | Path, dt: float = 0.001, **overrides: Any
) -> tuple[Any, dict[str, Any]]:
    """A controller from a tuned configuration file.

    Args:
        path: the JSON file.
        dt: the env's control period (s).
        **overrides: design parameters to set on top of the file's.

    Returns:
        ``(controller, info)`` with the file's parameters and provenance.

    Raises:
        ValueError: for a missing or unreadable file, a bad field or value, naming the file.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"tuned configuration {path} cannot be read ({err})") from None
    return _build(data, str(path), dt, overrides)


def load_tuned(name: str, dt: float = 0.001, **overrides: Any) -> tuple[Any, dict[str, Any]]:
    """A shipped tuned configuration by name (see :func:`tuned_names`).

    Raises:
        ValueError: for an unknown name or a bad file.
    """
    if name not in tuned_names():
        raise ValueError(f"unknown tuned configuration {name!r}; shipped are {tuned_names()}")
    return load_tuned_file(CONFIGS_DIR / f"{name}.json", dt=dt, **overrides)


def write_tuned(
    path: str | Path, controller: str, params: dict[str, Any], provenance: dict[str, Any]
) -> Path:
    """Write a tuned configuration (checked by building it once).

    Args:
        path: the JSON file; its stem is the configuration's name.
        controller: the controller's name (``"smc"``, ...).
        params: the design parameters (JSON values; tuples as lists).
        provenance: study, trials, budget, seed, score, command.

    Returns:
        The path.
    """
    path = Path(path)
    data = {
        "format": FORMAT,
        "name": path.stem,
        "controller": controller,
        "params": params,
        "provenance": provenance,
    }
    _build(json.loads(json.dumps(data)), str(path), 0.001, {})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


class TunedConfiguration:
    """A shipped tuned configuration as the registry sees it: called with ``dt`` and overrides.

    Args:
        name: the configuration's name (``"smc-tuned"``).
    """

    def __init__(self, name: str) -> None:
        self.name = name

    def __call__(self, dt: float = 0.001, **overrides: Any) -> Any:
        """The tuned controller (``overrides`` set design parameters on top of the file's)."""
        return load_tuned(self.name, dt=dt, **overrides)[0]

    @property
    def provenance(self) -> dict[str, Any]:
        """What the file records: the controller, its parameters, the study that chose them."""
        return json.loads((CONFIGS_DIR / f"{self.name}.json").read_text())

    def __repr__(self) -> str:
        return f"TunedConfiguration({self.name!r})"


def __getattr__(attribute: str) -> TunedConfiguration:
    """``smc_tuned`` is the shipped configuration ``smc-tuned`` (what the entry points name)."""
    name = attribute.replace("_", "-")
    if not attribute.startswith("_") and name in tuned_names():
        return TunedConfiguration(name)
    raise AttributeError(f"module {__name__!r} has no attribute {attribute!r}")


class TunedFiles:
    """The tuned-configuration file format as the evaluation layer sees it, through the registry.

    The resolver asks :meth:`accepts` and :meth:`load`; the tuner writes with :meth:`write` and
    asks :meth:`written_here` before it replaces a file, and whether a path is in
    :attr:`shipped_dir`, the package's own configurations.
    """

    #: Where the package's own configurations live.
    shipped_dir = CONFIGS_DIR

    @staticmethod
    def accepts(path: str | Path) -> bool:
        """Whether ``path`` is a ``.json`` file alone (an agent's has its ``.npz`` beside it).

        Whatever is wrong inside it, :meth:`load` names.
        """
        path = Path(path)
        return path.suffix == ".json" and path.is_file() and not path.with_suffix(".npz").is_file()

    @staticmethod
    def load(path: str | Path, dt: float = 0.001, **overrides: Any) -> tuple[Any, dict[str, Any]]:
        """The controller of a configuration file and what the file records."""
        return load_tuned_file(path, dt=dt, **overrides)

    @staticmethod
    def written_here(path: str | Path) -> str | None:
        """The controller of a configuration this format wrote at ``path`` (None if it is not one)."""
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        if isinstance(data, dict) and data.get("format") == FORMAT and "provenance" in data:
            return str(data.get("controller"))
        return None

    @staticmethod
    def params(path: str | Path) -> dict[str, Any]:
        """A configuration's design parameters (tuples as tuples)."""
        data = json.loads(Path(path).read_text())
        return {k: tuple(v) if isinstance(v, list) else v for k, v in data["params"].items()}

    write = staticmethod(write_tuned)


#: The instance the ``ballbeam_gym.policy_files`` entry point names.
TUNED_FILES = TunedFiles()
