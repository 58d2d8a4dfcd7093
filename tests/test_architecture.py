"""The layers of docs/architecture.md, enforced on the imports the source holds (function bodies too)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The layers, lowest first, by the modules that make them (the repository's folders): the
#: physics (parameters, equations, integrator, the number parser), the env core (everything else
#: of the package but the lab: the envs, their compiled kernels, scenarios, profiles, the policy
#: contract), the rig (the sensor/actuator model, and the SB3 adapter that can put it in the loop).
PHYSICS = {"params", "dynamics", "fuzzy", "integrator", "_xp", "model", "validation"}
RIG = {"wrappers", "sb3"}


def _layer(path: Path) -> str:
    """The layer of a source file of the repository."""
    parts = path.relative_to(ROOT).parts
    if parts[0] == "controllers":
        return "controllers"
    if parts[0] == "agents":
        return "agents"
    if parts[0] == "scripts":
        return "scripts"
    assert parts[0] == "ballbeam_gym", path
    if len(parts) > 2 and parts[1] == "lab":
        return "lab"
    stem = Path(parts[-1]).stem
    if stem in PHYSICS:
        return "physics"
    return "rig" if stem in RIG else "env"


#: What each layer may import of the project (besides itself).
ALLOWED = {
    "physics": {"physics"},
    "env": {"physics", "env"},
    "rig": {"physics", "env", "rig"},
    "lab": {"physics", "env", "rig", "lab"},
    "controllers": {"physics", "env", "rig", "controllers"},
    "agents": {"physics", "env", "rig", "lab", "agents"},
    "scripts": {"physics", "env", "rig", "lab", "controllers", "agents"},
}


def _target(module: str) -> str | None:
    """The layer an absolute import ``ballbeam_gym...`` lands in (None: not the project's)."""
    parts = module.split(".")
    if parts[0] in ("controllers", "agents"):
        return "forbidden top-level name"  # installed as ballbeam_gym.controllers / .agents
    if parts[0] != "ballbeam_gym":
        return None
    if len(parts) == 1:
        return "env"  # the package itself: it registers the env
    if parts[1] in ("controllers", "agents", "lab"):
        return parts[1]
    if parts[1] in PHYSICS:
        return "physics"
    return "rig" if parts[1] in RIG else "env"


def _package(path: Path) -> list[str]:
    """The dotted package a file's relative imports start from, as installed."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[0] in ("controllers", "agents"):
        parts = ["ballbeam_gym", *parts]
    return parts[:-1]


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package(path)[: len(_package(path)) - node.level + 1]
                module = ".".join([*base, *([node.module] if node.module else [])])
                names = [module] if node.module else [f"{module}.{a.name}" for a in node.names]
                found += [(node.lineno, n) for n in names]
            else:
                assert node.module is not None
                found.append((node.lineno, node.module))
                found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return found


SOURCES = sorted(
    p
    for folder in ("ballbeam_gym", "controllers", "agents", "scripts")
    for p in (ROOT / folder).rglob("*.py")
)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_module_imports_only_what_its_layer_may(path):
    layer = _layer(path)
    bad = []
    for line, module in _imports(path):
        target = _target(module)
        if target is not None and target not in ALLOWED[layer]:
            bad.append(f"line {line}: {module} ({target})")
    assert not bad, f"{layer} may import {sorted(ALLOWED[layer])} only: {bad}"


def test_the_core_and_the_lab_never_name_the_policy_packages():
    """Not even in a string that would import them (the registry names them, in pyproject.toml)."""
    for path in (ROOT / "ballbeam_gym").rglob("*.py"):
        for line, module in _imports(path):
            assert not module.startswith(("ballbeam_gym.controllers", "ballbeam_gym.agents")), (
                path,
                line,
                module,
            )


def test_the_layers_cover_every_source_file():
    assert {_layer(p) for p in SOURCES} == set(ALLOWED)
