"""The documentation cannot rot: every ```python block of README.md and docs/*.md runs, and every
`fllwr ...` command the docs show names a job that exists.

A file's blocks run in order in one namespace (a later block may use an earlier one's imports), in a
temporary working directory, as ``__main__``. A snippet that needs a long run is fenced as ``bash`` or
``text`` in the docs, not as ``python``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fllwr_gym import __version__
from fllwr_gym.cli import EVALUATE_JOBS, JOBS, main

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])
PYTHON_BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.S | re.M)


def python_blocks(path: Path) -> list[str]:
    return PYTHON_BLOCK.findall(path.read_text(encoding="utf-8"))


WITH_SNIPPETS = [path for path in DOCS if python_blocks(path)]


def test_the_docs_have_snippets():
    assert ROOT / "README.md" in WITH_SNIPPETS
    assert len(WITH_SNIPPETS) >= 5


@pytest.mark.parametrize("path", WITH_SNIPPETS, ids=lambda p: str(p.relative_to(ROOT)))
def test_python_snippets_run(path, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict[str, object] = {"__name__": "__main__"}
    no_gl = []
    for i, block in enumerate(python_blocks(path)):
        code = compile(block, f"{path.relative_to(ROOT)}[python block {i + 1}]", "exec")
        try:
            exec(code, namespace)  # a failure names the file and the block
        except RuntimeError as error:
            if "no OpenGL context" not in str(error):
                raise
            no_gl.append(i + 1)  # a rendering snippet on a machine without EGL/OSMesa: the rest still runs
    if no_gl:
        pytest.skip(f"python block(s) {no_gl} need OpenGL (EGL or OSMesa), which this machine lacks")


def commands(path: Path) -> list[tuple[str, ...]]:
    """``fllwr JOB`` / ``fllwr evaluate JOB`` as written in the file's code blocks and inline code."""
    text = path.read_text(encoding="utf-8")
    spans = FENCE.findall(text) + re.findall(r"`([^`\n]+)`", FENCE.sub("", text))
    found = []
    for span in spans:
        for match in re.finditer(r"(?:^|[\s$(])fllwr ([a-z][a-z-]*)(?: ([a-z][a-z-]*))?", span):
            found.append(tuple(g for g in match.groups() if g))
    return found


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_fllwr_commands_name_real_jobs(path):
    for command in commands(path):
        if command[0] == "evaluate" and len(command) > 1:
            assert command[1] in EVALUATE_JOBS, f"{path.name}: fllwr evaluate {command[1]} is no job"
        else:
            assert command[0] in {*JOBS, "evaluate"}, f"{path.name}: fllwr {command[0]} is no job"


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_commands_work_after_pip_install(path):
    # the repository's top-level modules (train/, evaluate/, tools/) are not importable after a plain
    # install: the docs name the `fllwr` job or the installed module (python -m fllwr_gym.tools.X)
    text = re.sub(r"<!--.*?-->", "", path.read_text(encoding="utf-8"), flags=re.S)  # comments: not shown
    assert not re.findall(r"python3? -m\s+(?:train|evaluate|tools)\.", text), path.name


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip().endswith(f" {__version__}")  # "<prog> 0.1.0"
