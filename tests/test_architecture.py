"""The import direction of docs/architecture.md, enforced on every import statement (module level and
inside functions) of the package, the scripts and the tools."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FOUNDATION = (
    "fllwr_gym.provenance",
    "fllwr_gym.fllwr.params",
    "fllwr_gym.fllwr.params.faults",
    "fllwr_gym.errors",
    "fllwr_gym.kernels",
    "fllwr_gym.c_entries",
)
"""Declarations with units and sources, the numba guard and the optional kernels' C-function machinery:
import nothing of the package above them."""
CONTROLLER = (
    "fllwr_gym.fllwr.controller",
    "fllwr_gym.fllwr.kinematics",
    "fllwr_gym.fllwr.hardware.sensors",
    "fllwr_gym.fllwr.hardware.actuation",
)
"""The controller: reads sensor arrays, writes torque commands; knows nothing of MuJoCo or the fronts."""
PHYSICS = (
    "fllwr_gym.fllwr.model",
    "fllwr_gym.fllwr.model.terrain",
    "fllwr_gym.fllwr.simulation.loop",
    "fllwr_gym.fllwr.simulation.compile_helper",
    "fllwr_gym.fllwr.simulation.stopping",
    "fllwr_gym.fllwr.simulation.options",
    "fllwr_gym.fllwr.simulation.result",
    "fllwr_gym.fllwr.simulation.metrics",
    "fllwr_gym.fllwr.simulation.simulate",
    "fllwr_gym.fllwr.simulation.rig",
    "fllwr_gym.fllwr.simulation.batch",
)
"""One landing: conditions + parameters → model → controller tick → metrics."""
TASK = (
    "fllwr_gym.fllwr.objectives",
    "fllwr_gym.parameter_space",
    "fllwr_gym.task",
    "fllwr_gym.fllwr.spaces",
    "fllwr_gym.fllwr.forms",
    "fllwr_gym.fllwr.presentation",
    "fllwr_gym.fllwr.system",
    "fllwr_gym.registry",
    "fllwr_gym.param_sets",
)
"""The task contract the fronts share: constraints, reward, parameter and condition spaces, files."""
FRONTS = (
    "fllwr_gym.envs",
    "fllwr_gym.tuning",
    "fllwr_gym.policy",
    "fllwr_gym.zoo",
    "fllwr_gym.wrappers",
    "fllwr_gym.cli",
)
"""What users drive: the Gymnasium envs, the sweeps and atlas, the SB3 policies, the command."""
SCRIPTS = ("train", "evaluate", "tools")

FORBIDDEN: dict[tuple[str, ...], tuple[str, ...]] = {
    FOUNDATION: (*CONTROLLER, *PHYSICS, *TASK, *FRONTS, *SCRIPTS, "fllwr_gym.impedance_leg"),
    CONTROLLER: ("mujoco", *PHYSICS, *TASK, *FRONTS, *SCRIPTS, "fllwr_gym.impedance_leg"),
    PHYSICS: (*TASK, *FRONTS, *SCRIPTS),
    TASK: (*FRONTS, *SCRIPTS),
    ("fllwr_gym",): SCRIPTS,
}
"""{importing modules: modules they may not import}, each a dotted prefix."""


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, root: Path) -> list[tuple[int, str]]:
    """(line, imported module) of every import in ``path``; ``from a import b`` gives ``a.b`` too, so an
    imported submodule counts; relative imports are resolved."""
    module = _module_name(path, root)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            found.append((node.lineno, base))
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
    return found


def _within(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _sources(root: Path) -> list[Path]:
    return sorted(
        p for top in ("fllwr_gym", *SCRIPTS) if (root / top).is_dir() for p in (root / top).rglob("*.py")
    )


def breaches(root: Path, importers: tuple[str, ...], forbidden: tuple[str, ...]) -> list[str]:
    """Every import under ``root`` by a module in ``importers`` of a module in ``forbidden``."""
    return [
        f"{path.relative_to(root)}:{line} imports {name}"
        for path in _sources(root)
        if _within(_module_name(path, root), importers)
        for line, name in _imports(path, root)
        if _within(name, forbidden)
    ]


SHARED = ("fllwr_gym.task", "fllwr_gym.parameter_space", "fllwr_gym.command_line")
"""Modules above both landers (the contract, the parameter box, the command-line framework)."""


def test_the_shared_modules_import_no_robot():
    found = breaches(ROOT, SHARED, ("fllwr_gym.fllwr", "fllwr_gym.impedance_leg"))
    assert not found, "\n".join(found)


def test_the_layers_name_existing_modules():
    names = {_module_name(p, ROOT) for p in _sources(ROOT)}
    for prefix in (*FOUNDATION, *CONTROLLER, *PHYSICS, *TASK, *FRONTS, *SCRIPTS):
        assert any(_within(n, (prefix,)) for n in names), f"no module {prefix}: update the layers"


@pytest.mark.parametrize(
    "importers", list(FORBIDDEN), ids=["foundation", "controller", "physics", "task", "package"]
)
def test_import_direction(importers):
    found = breaches(ROOT, importers, FORBIDDEN[importers])
    assert not found, "\n".join(found)


def test_the_scan_finds_function_level_and_relative_imports(tmp_path):
    controller = tmp_path / "fllwr_gym" / "fllwr" / "controller"
    controller.mkdir(parents=True)
    (controller / "probe.py").write_text("def f():\n    from ..model import x\n    import mujoco\n")
    (tmp_path / "fllwr_gym" / "fllwr" / "simulate.py").write_text(
        "from fllwr_gym.fllwr.controller import probe\n"
    )
    found = breaches(tmp_path, CONTROLLER, FORBIDDEN[CONTROLLER])
    assert found == [
        "fllwr_gym/fllwr/controller/probe.py:2 imports fllwr_gym.fllwr.model",
        "fllwr_gym/fllwr/controller/probe.py:2 imports fllwr_gym.fllwr.model.x",
        "fllwr_gym/fllwr/controller/probe.py:3 imports mujoco",
    ]
    assert breaches(tmp_path, PHYSICS, FORBIDDEN[PHYSICS]) == []
