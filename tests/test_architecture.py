"""The layers of docs/architecture.md (declared in tools/architecture.py), enforced on every import
statement (module level, inside functions, under TYPE_CHECKING) of the package, the scripts and the
tools; no import circle; the page's module tables as the code has them."""

from __future__ import annotations

from pathlib import Path

from tools import architecture
from tools.architecture import LAYERS, Layer, breaches, import_circles, import_graph, module_table, unplaced


def test_every_module_is_in_a_layer():
    assert unplaced() == []


def test_every_layer_holds_a_module_and_bounds_only_known_names():
    names = {layer.name for layer in LAYERS} | set(architecture._GROUPS)
    modules = {architecture.module_name(p) for p in architecture.sources()}
    for layer in LAYERS:
        assert any(architecture.layer_of(m) is layer for m in modules), f"layer {layer.name} holds no module"
        for bound in layer.may_not_import:
            assert bound in names or bound == "mujoco", f"{layer.name}: unknown bound {bound}"


def test_import_direction():
    found = breaches()
    assert not found, "\n".join(found)


def test_no_import_circle():
    circles = import_circles(import_graph())
    assert not circles, "\n".join(" -> ".join(group) for group in circles)


def test_the_architecture_page_lists_the_modules_as_they_are():
    page = architecture.TARGET.read_text(encoding="utf-8")
    assert module_table() in page, "docs/architecture.md is stale: run `python -m tools.architecture`"


_PROBE_LAYERS = (
    Layer("low", ("fllwr_gym.low",), ("high", "mujoco"), ""),
    Layer("high", ("fllwr_gym.high",), (), ""),
)


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_the_scan_finds_function_level_and_relative_imports(tmp_path):
    root = _tree(
        tmp_path,
        {
            "fllwr_gym/low/probe.py": "def f():\n    from ..high import x\n    import mujoco\n",
            "fllwr_gym/high/__init__.py": "from fllwr_gym.low import probe\n",
            "fllwr_gym/high/x.py": "",
        },
    )
    assert breaches(root, _PROBE_LAYERS) == [
        "fllwr_gym/low/probe.py:2 imports fllwr_gym.high (low: not high)",
        "fllwr_gym/low/probe.py:2 imports fllwr_gym.high.x (low: not high)",
        "fllwr_gym/low/probe.py:3 imports mujoco (low: not mujoco)",
    ]


def test_the_circle_finder_finds_a_circle_through_three_modules(tmp_path):
    root = _tree(
        tmp_path,
        {
            "fllwr_gym/a.py": "from fllwr_gym import b\n",
            "fllwr_gym/b.py": "def f():\n    from fllwr_gym.c import g\n",
            "fllwr_gym/c.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import fllwr_gym.a\n",
            "fllwr_gym/d.py": "import fllwr_gym.a\n",
        },
    )
    assert import_circles(import_graph(root)) == [["fllwr_gym.a", "fllwr_gym.b", "fllwr_gym.c"]]


def test_the_package_never_imports_a_script(tmp_path):
    root = _tree(tmp_path, {"fllwr_gym/high/y.py": "import train.sweep\n", "train/sweep.py": ""})
    assert breaches(root, _PROBE_LAYERS) == [
        "fllwr_gym/high/y.py:1 imports train.sweep (the package imports no script)"
    ]
