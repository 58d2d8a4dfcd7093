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

The shipped ones live in ``controllers/configs/<name>.json`` and load by name (``smc-tuned``)
through the policy resolver (:func:`ballbeam_gym.agents.resolve.resolve_policy`); any other file loads by path.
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

__all__ = ["CONFIGS_DIR", "FORMAT", "load_tuned", "load_tuned_file", "tuned_names", "write_tuned"]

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
