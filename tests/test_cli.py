"""The ``fllwr`` command and the jobs' help: usage lines show what to type, each default is shown once,
several values are named, the valid names of --tune / --ranges are listed, unknown jobs are refused."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import job_help_code

from fllwr_gym import cli
from fllwr_gym.command_line import build_parser, field
from fllwr_gym.fllwr.params import ComplianceParams
from fllwr_gym.parameter_space import tunable_fields

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class _Args:
    workers: int = field(2, "workers (default: the available cores)")
    plots: bool = field(True, "write plots")
    names: tuple[str, ...] = field(("a",), "names")
    files: tuple[Path, ...] = field((), "files")
    ranges: tuple[str, ...] = field((), "ranges", metavar="FIELD=LOW:HIGH")


def test_build_parser_shows_each_default_once_and_names_values() -> None:
    text = build_parser(_Args, "Say ``this``.", prog="fllwr demo").format_help()
    assert text.startswith("usage: fllwr demo ")
    assert "Say this." in text and "``" not in text
    assert text.count("(default") == 5 and "(default: none)" in text  # workers' is its own
    assert "--names NAME [NAME ...]" in text and "--files PATH [PATH ...]" in text
    assert "--ranges FIELD=LOW:HIGH [FIELD=LOW:HIGH ...]" in text
    assert "(default: the available cores) (default" not in " ".join(text.split())


def test_unknown_job_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["nope"]) == 2
    assert "unknown job 'nope'" in capsys.readouterr().err
    assert cli.main(["evaluate", "nope"]) == 2
    assert cli.main([]) == 2
    capsys.readouterr()
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {name} " in out for name in ("sweep", "atlas", "train", "evaluate", "reproduce"))


def test_every_job_help_from_the_repository() -> None:
    """``python -m fllwr_gym JOB --help`` and ``python -m MODULE --help`` for every job, in one child each."""
    commands = [[name] for name in cli.JOBS] + [["evaluate", name] for name in cli.EVALUATE_JOBS]
    code = job_help_code(commands, argv0="fllwr") + "print(json.dumps(out))\n"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    helps = json.loads(done.stdout.strip().splitlines()[-1])
    for command, text in helps.items():
        assert text.startswith(f"usage: fllwr {command} "), text[:80]
        flat = " ".join(text.split())
        entries = re.split(r" (?=--[a-z])", flat)  # one piece per flag
        twice = [e[:60] for e in entries if len(re.findall(r"\(default", e)) > 1]
        assert not twice, (command, twice)
        assert "``" not in text and " V [V ...]" not in text and "{," not in text, command
    for command in ("sweep", "atlas", "train"):
        assert " ".join(tunable_fields(ComplianceParams)) in " ".join(helps[command].split()), command
    assert "FIELD=LOW:HIGH [FIELD=LOW:HIGH ...]" in helps["train"] and "ground_damping" in helps["train"]


@pytest.mark.parametrize("module", ["train.sweep", "evaluate.render_landing"])
def test_python_dash_m_usage_names_the_module(module: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", module, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith(f"usage: python -m {module} ")
