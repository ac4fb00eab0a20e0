"""Fuzz of the files the package reads: parameter-set files (either system), condition sets, atlases
and journals, each a valid file damaged by a seeded mutation: cut short, bytes flipped, a field of the
wrong type, a key removed or added, nested deeper than anything the package writes, not UTF-8.

Property: each reader either loads the file (the types it documents) or raises its documented error
(a ``ValueError``, :class:`~fllwr_gym.param_sets.ParamFileError` included, or a
:class:`~fllwr_gym.errors.UserError`) in one line naming the file; never another exception. A journal
is read by ``fllwr repair-journal`` (exit status 0, or 2 with one ``error:`` line naming it; the journal
unchanged) and by the storage that sweeps open (a study loads, or a one-line error naming it).

The CI profile (default) runs :data:`MUTATIONS` mutations of each file; ``FLLWR_FUZZ_PROFILE=long``
runs ten times as many (``FLLWR_FUZZ_REPORT``: the counts, also printed at the end of the run).
"""

from __future__ import annotations

import collections
import contextlib
import copy
import io
import json
import os
import random
import shutil
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import optuna

from evaluate import reproduce_paper
from fllwr_gym import cli
from fllwr_gym.errors import UserError
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import (
    ParamSetFile,
    load_conditions,
    load_options,
    load_param_file,
    load_param_sets,
    load_params,
    save_param_file,
    save_param_sets,
    save_params,
)
from fllwr_gym.policy import load_condition_set, save_condition_set
from fllwr_gym.registry import get_system
from fllwr_gym.tuning.atlas_query import ATLAS_FORMAT, atlas_lookup, load_atlas
from fllwr_gym.tuning.storage import open_storage

PROFILE = os.environ.get("FLLWR_FUZZ_PROFILE", "ci")
MUTATIONS = 60 if PROFILE == "ci" else 600
"""Mutations of each valid file (per kind: one set, several sets, the impedance lander's, ...)."""
JOURNAL_MUTATIONS = 25 if PROFILE == "ci" else 250
COUNTS: collections.Counter[str] = collections.Counter()
PROBLEMS: list[str] = []

WRONG_VALUES = [None, "x", "nan", True, [], {}, 1e308, -1, 0, 1.5, [1.0, "a"], {"a": 1}, "", -1e308]


# --- the mutations --------------------------------------------------------------------------------


def _paths(document: Any, prefix: tuple = ()) -> Iterator[tuple]:
    """Every path (tuple of keys and indices) to a value inside the document."""
    yield prefix
    if isinstance(document, dict):
        for key, value in document.items():
            yield from _paths(value, (*prefix, key))
    elif isinstance(document, list):
        for i, value in enumerate(document):
            yield from _paths(value, (*prefix, i))


def _at(document: Any, path: tuple) -> Any:
    for key in path:
        document = document[key]
    return document


def _replace(document: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    _at(document, path[:-1])[path[-1]] = value
    return document


def _mutate(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    """(what, damaged bytes) of one mutation of the JSON document ``data``."""
    kind = rng.choice(
        ["truncate", "flip", "wrong_type", "wrong_type", "remove_key", "unknown_key", "nest", "utf8"]
    )
    if kind == "truncate":
        return kind, data[: rng.randrange(len(data))]
    if kind == "flip":
        damaged = bytearray(data)
        for _ in range(rng.randint(1, 3)):
            damaged[rng.randrange(len(damaged))] = rng.randrange(256)
        return kind, bytes(damaged)
    if kind == "utf8":
        i = rng.randrange(len(data))
        return kind, data[:i] + rng.choice([b"\xff", b"\xc3", b"\xed\xa0\x80", b"\x00"]) + data[i:]
    document = json.loads(data)
    paths = list(_paths(document))
    if kind == "wrong_type":
        document = _replace(document, rng.choice(paths), copy.deepcopy(rng.choice(WRONG_VALUES)))
    elif kind == "nest":  # a value wrapped in lists or objects, written as text (json.dumps recurses)
        depth = rng.choice([7, 101, 2000, 100_000])
        path = rng.choice(paths)
        inner = json.dumps(_at(document, path))
        opening, closing = ("[", "]") if rng.random() < 0.5 else ('{"a":', "}")
        text = json.dumps(_replace(document, path, "@NEST@"))
        return kind, text.replace('"@NEST@"', opening * depth + inner + closing * depth, 1).encode()
    else:
        objects = [
            p
            for p in paths
            if isinstance(_at(document, p), dict) and (_at(document, p) or kind != "remove_key")
        ]
        if not objects:
            return kind, data
        target = _at(document, rng.choice(objects))
        if kind == "remove_key":
            del target[rng.choice(sorted(target))]
        else:
            target[rng.choice(["condtions", "x", "", "params", "sets", "extra", "format"]) + "_"] = 1
    return kind, json.dumps(document).encode()


# --- the valid files ------------------------------------------------------------------------------


def _write_files(root: Path) -> dict[str, Path]:
    options = SimulationOptions(duration_after_touchdown=0.3)
    parabolic, vertical = PAPER_CASES["parabolic"], PAPER_CASES["vertical"]
    metrics = {"torque_margin": 0.1, "height_margin": 0.2, "success": True}
    impedance = get_system("impedance-leg")
    files = {
        "one set": save_params(
            root / "best.json", BASELINE_PARAMS, conditions=parabolic, options=options, metrics=metrics
        ),
        "sets": save_param_sets(
            root / "pareto.json",
            [(BASELINE_PARAMS, metrics, {"trial": 3}), (BASELINE_PARAMS, None, None)],
            conditions=vertical,
            options=options,
        ),
        "impedance sets": save_param_file(
            root / "impedance.json",
            impedance,
            [(impedance.default_base(), [0.0] * 6, metrics, {"trial": 1})],
            conditions=impedance.default_conditions(),
            options=impedance.default_options(),
        ),
        "conditions": save_condition_set(root / "heldout.json", [parabolic, vertical], seed=3),
    }
    params = get_system("fllwr").forms.params_to_dict(BASELINE_PARAMS)
    cells = [
        {"vertical_velocity": vz, "horizontal_velocity": 0.0, "payload": 140.0, "study": f"atlas/vz={vz}"}
        | ({"status": "safe", "params": params, "metrics": metrics} if vz < -2 else {"params": None})
        for vz in (-1.5, -2.1, -2.7)
    ]
    atlas = {
        "format": ATLAS_FORMAT,
        "system": "fllwr",
        "prefix": "atlas",
        "axes": {"vertical_velocity": [-1.5, -2.1, -2.7], "horizontal_velocity": [0.0], "payload": [140.0]},
        "objective": "margins",
        "tuned": ["k0", "b0"],
        "cells": cells,
    }
    files["fields"] = root / "fields.json"  # evaluate.reproduce_paper --params: fields replaced
    files["fields"].write_text(json.dumps({"k2": 900.0, "b0": 12.5}))
    files["atlas"] = root / "atlas.json"
    files["atlas"].write_text(json.dumps(atlas, indent=2))
    return files


READERS: dict[str, list[tuple[str, Callable[[Path], Any], type | tuple[type, ...]]]] = {
    "one set": [
        ("load_param_file", load_param_file, ParamSetFile),
        ("load_params", load_params, ComplianceParams),
        ("load_param_sets", load_param_sets, list),
        ("load_conditions", load_conditions, (DescentConditions, type(None))),
        ("load_options", load_options, (SimulationOptions, type(None))),
    ],
    "impedance sets": [("load_param_file", load_param_file, ParamSetFile)],
    "conditions": [("load_condition_set", load_condition_set, list)],
    "atlas": [("load_atlas", load_atlas, dict)],
    "fields": [("reproduce_paper.load_params", reproduce_paper.load_params, ComplianceParams)],
}
READERS["sets"] = READERS["one set"]
ATLAS_LOOKUP = [
    ("atlas_lookup", lambda path: atlas_lookup(path, PAPER_CASES["vertical"]), (ComplianceParams, type(None)))
]
"""The atlas's cells, read when a set is looked up (``evaluate.compare_methods --atlas``)."""


def _documented(error: BaseException, path: Path) -> str:
    """'' where ``error`` is a reader's documented refusal of ``path``, else what is wrong with it."""
    message = str(error)
    if not isinstance(error, ValueError | UserError):
        return f"{type(error).__name__}: {message[:300]}"
    if str(path) not in message:
        return f"{type(error).__name__} not naming the file: {message[:300]}"
    if "\n" in message:
        return f"{type(error).__name__} of several lines: {message[:300]!r}"
    return ""


def _fuzz_readers(tmp_path: Path, readers: dict[str, list], known: bool = False) -> list[str]:
    """The problems of every reader of ``readers`` over :data:`MUTATIONS` mutations of each file kind."""
    files = _write_files(tmp_path / "valid")
    problems = []
    for kind, valid in files.items():
        if kind not in readers:
            continue
        for _, read, _ in readers[kind]:
            read(valid)  # the valid file loads
        rng = random.Random(f"fuzz files {kind}")
        for i in range(MUTATIONS):
            mutation, data = _mutate(valid.read_bytes(), rng)
            path = tmp_path / kind.replace(" ", "_") / f"{i}-{mutation}.json"
            path.parent.mkdir(exist_ok=True)
            path.write_bytes(data)
            COUNTS[f"{kind}: files"] += not known
            for name, read, returns in readers[kind]:
                try:
                    value = read(path)
                except Exception as error:  # the property: only the documented errors
                    problem = _documented(error, path)
                    COUNTS[f"{kind}: {name} refused"] += not problem
                else:
                    problem = "" if isinstance(value, returns) else f"returned a {type(value).__name__}"
                    COUNTS[f"{kind}: {name} loaded"] += not problem
                if problem:
                    COUNTS["known problems" if known else "problems"] += 1
                    problems.append(f"{name}({path.name}): {problem}")
    PROBLEMS.extend(problems)
    return problems


def test_damaged_files_load_or_are_refused_in_one_line_naming_them(tmp_path: Path) -> None:
    problems = _fuzz_readers(tmp_path, READERS)
    summary = ", ".join(f"{k} {v}" for k, v in sorted(COUNTS.items()) if not k.startswith("journal"))
    assert not problems, f"{len(problems)} problems ({summary}):\n" + "\n".join(problems)


def test_damaged_atlas_cells_are_refused_in_one_line_naming_the_file(tmp_path: Path) -> None:
    problems = _fuzz_readers(tmp_path, {"atlas": ATLAS_LOOKUP}, known=True)
    assert not problems, f"{len(problems)} problems:\n" + "\n".join(problems)


# --- journals -------------------------------------------------------------------------------------


def _journal(path: Path) -> Path:
    study = optuna.create_study(study_name="s", storage=open_storage(path), directions=["maximize"] * 2)
    study.set_user_attr("sweep_spec", {"objective": "margins"})
    study.optimize(lambda t: (t.suggest_float("x", 0.0, 1.0), t.suggest_int("n", 0, 3)), n_trials=3)
    return path


def _journal_mutation(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    """A damaged journal: a JSON mutation of one of its lines, or of the file's bytes."""
    choice = rng.random()
    if choice < 0.15:
        return "truncate", data[: rng.randrange(len(data))]
    if choice < 0.3:
        flipped = bytearray(data)
        flipped[rng.randrange(len(flipped))] = rng.randrange(256)
        return "flip", bytes(flipped)
    lines = data.split(b"\n")
    i = rng.randrange(len(lines) - 1)  # the last one is empty
    what, line = _mutate(lines[i], rng)
    return what, b"\n".join([*lines[:i], line.replace(b"\n", b" "), *lines[i + 1 :]])


def _repair(journal: Path, out: Path) -> tuple[Any, str]:
    stderr = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(stderr):
        try:
            status = cli.main(["repair-journal", "--journal", str(journal), "--out", str(out)])
        except SystemExit as stop:
            status = stop.code
        except Exception as error:  # what the property forbids: reported, not raised
            status = f"{type(error).__name__}: {str(error)[:300]}"
    return status, stderr.getvalue()


def test_damaged_journals_are_repaired_or_refused_in_one_line_naming_them(tmp_path: Path) -> None:
    valid = _journal(tmp_path / "valid" / "journal.log")
    data = valid.read_bytes()
    rng = random.Random("fuzz journals")
    problems = []
    for i in range(JOURNAL_MUTATIONS):
        mutation, damaged = _journal_mutation(data, rng)
        folder = tmp_path / f"j{i}-{mutation}"
        folder.mkdir()
        journal = folder / "journal.log"
        journal.write_bytes(damaged)
        COUNTS["journal: files"] += 1
        status, stderr = _repair(journal, folder / "repaired.log")
        lines = stderr.strip().splitlines()
        if status in (0, None):
            COUNTS["journal: repair-journal wrote a copy"] += 1
        elif status == 2 and len(lines) == 1 and lines[0].startswith("error: ") and str(journal) in lines[0]:
            COUNTS["journal: repair-journal refused"] += 1
        else:
            problems.append(
                f"repair-journal {journal.parent.name}: status {status}, stderr {stderr[-300:]!r}"
            )
        if journal.read_bytes() != damaged:
            problems.append(f"repair-journal {journal.parent.name}: changed the journal it only reads")
        opened = folder / "opened.log"  # the storage may mend a torn tail: a copy of its own
        shutil.copyfile(journal, opened)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a torn tail mended: warned
                storage = open_storage(opened)
                names = [study.study_name for study in storage.get_all_studies()]  # the whole log replayed
                if "s" in names:
                    optuna.load_study(study_name="s", storage=storage).get_trials()
        except Exception as error:
            problem = _documented(error, opened)
            COUNTS["journal: storage refused"] += not problem
        else:
            problem = ""
            COUNTS["journal: storage loaded" if "s" in names else "journal: storage loaded, no study"] += 1
        if problem:
            problems.append(f"open_storage {journal.parent.name}: {problem}")
    COUNTS["problems"] += len(problems)
    PROBLEMS.extend(problems)
    summary = ", ".join(f"{k} {v}" for k, v in sorted(COUNTS.items()) if k.startswith("journal"))
    assert not problems, f"{len(problems)} problems ({summary}):\n" + "\n".join(problems)
