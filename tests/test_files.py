"""Parameter-set files are checked: every error names the path and the offending key; a partial set is
refused unless filled from the baseline on purpose."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, ComplianceParams
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import (
    ParamFileError,
    load_conditions,
    load_options,
    load_param_file,
    load_param_sets,
    load_params,
    params_to_dict,
    save_param_sets,
    save_params,
)

OPTIONS = SimulationOptions(duration_after_touchdown=0.3)


def written(tmp_path: Path) -> Path:
    return save_params(
        tmp_path / "best.json", BASELINE_PARAMS, conditions=PAPER_CASES["parabolic"], options=OPTIONS
    )


def document_with(tmp_path: Path, name: str, change) -> Path:
    document = json.loads(written(tmp_path).read_text())
    change(document)
    path = tmp_path / name
    path.write_text(json.dumps(document))
    return path


def test_a_complete_file_loads_as_written(tmp_path):
    path = written(tmp_path)
    assert load_params(path) == BASELINE_PARAMS and load_param_sets(path) == [BASELINE_PARAMS]
    assert load_conditions(path) == PAPER_CASES["parabolic"] and load_options(path) == OPTIONS


@pytest.mark.parametrize("damage", ["empty", "blank", "truncated", "cut"])
def test_empty_and_truncated_files_name_the_path(tmp_path, damage):
    text = written(tmp_path).read_text()
    path = tmp_path / f"{damage}.json"
    path.write_text(
        {"empty": "", "blank": " \n", "truncated": text[: len(text) // 2], "cut": text[:-3]}[damage]
    )
    for load in (load_params, load_param_sets, load_conditions, load_options):
        with pytest.raises(ParamFileError) as caught:
            load(path)
        message = str(caught.value)
        assert str(path) in message and ("empty" in message or "not valid JSON" in message), message
        assert not isinstance(caught.value, json.JSONDecodeError)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nothing\.json"):
        load_params(tmp_path / "nothing.json")


def test_empty_or_partial_sets_are_refused_unless_filled_from_the_baseline(tmp_path):
    empty = tmp_path / "empty_set.json"
    empty.write_text("{}")  # loaded as the uncalibrated ComplianceParams() before
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"params": {"k0": 1234.5, "b2": 7.0}}))
    for path in (empty, partial):
        for load in (load_params, load_param_sets):
            with pytest.raises(ParamFileError, match="partial set, missing") as caught:
                load(path)
            assert str(path) in str(caught.value) and "fill_from_baseline" in str(caught.value)
    assert load_params(empty, fill_from_baseline=True) == BASELINE_PARAMS
    filled = dataclasses.replace(BASELINE_PARAMS, k0=1234.5, b2=7.0)
    assert load_param_sets(partial, fill_from_baseline=True) == [filled] != [ComplianceParams()]
    missing = str(caught.value).split("missing ")[1]
    assert "'k0'" not in missing and "'b0'" in missing  # names exactly the fields it lacks


@pytest.mark.parametrize(
    ("change", "key", "shown"),
    [
        (lambda d: d["params"].update(k0=None), "k0", "None"),
        (lambda d: d["params"].update(k0="nan"), "k0", "'nan'"),
        (lambda d: d["params"].update(k0=float("nan")), "k0", "nan"),
        (lambda d: d["params"].update(b0="5.0"), "b0", "'5.0'"),
        (lambda d: d["params"].update(b2=True), "b2", "True"),
        (lambda d: d["params"].update(k2=[1.0]), "k2", "[1.0]"),
        (lambda d: d["params"].update(kk0=1.0), "kk0", "kk0"),
        (lambda d: d.update(params="abc"), "params must be an object", "'abc'"),
        (lambda d: d.update(params=[1.0, 2.0]), "params must be an object", "[1.0, 2.0]"),
        (lambda d: d.update(format="something/2"), "'format'", "something/2"),
    ],
    ids=[
        "null",
        "nan-string",
        "nan",
        "string",
        "bool",
        "list",
        "unknown",
        "params-string",
        "params-list",
        "format",
    ],
)
def test_bad_params_name_path_and_key(tmp_path, change, key, shown):
    path = document_with(tmp_path, "bad.json", change)
    with pytest.raises(ParamFileError) as caught:
        load_params(path)
    message = str(caught.value)
    assert str(path) in message and key in message and shown in message, message


def test_every_set_of_a_multi_set_file_is_checked_and_named(tmp_path):
    sets = [(BASELINE_PARAMS, None, None), (BASELINE_PARAMS, None, None)]
    path = save_param_sets(tmp_path / "pareto.json", sets, conditions=PAPER_CASES["vertical"])
    document = json.loads(path.read_text())
    document["sets"][1]["params"]["k0"] = None
    path.write_text(json.dumps(document))
    assert load_params(path, 0) == BASELINE_PARAMS
    for load in (lambda: load_params(path, 1), lambda: load_param_sets(path)):
        with pytest.raises(
            ParamFileError, match=r"sets\[1\]\.params: ComplianceParams\.k0 must be a real number"
        ):
            load()
    for sets_value, shown in (
        ("x", "'sets' must be a non-empty list"),
        ([], "'sets' must be"),
        ([{"p": 1}], "sets[0]"),
    ):
        path.write_text(json.dumps({**document, "sets": sets_value}))
        with pytest.raises(ParamFileError) as caught:
            load_param_sets(path)
        assert shown in str(caught.value) and str(path) in str(caught.value)
    path.write_text(json.dumps({"conditions": document["conditions"]}))
    with pytest.raises(ParamFileError, match="no 'params' or 'sets'"):
        load_params(path)


@pytest.mark.parametrize(
    ("section", "key", "value", "loader"),
    [
        ("conditions", "pitch", None, load_conditions),
        ("conditions", "payload", "100", load_conditions),
        ("conditions", "payload", True, load_conditions),
        ("conditions", "foot_offsets", [0, 0, 0, None], load_conditions),
        ("conditions", "mass", 1.0, load_conditions),
        ("options", "early_stop", "no", load_options),
        ("options", "imu_rate", True, load_options),
        ("options", "control_rate", None, load_options),
    ],
)
def test_bad_conditions_and_options_name_path_and_key(tmp_path, section, key, value, loader):
    path = document_with(tmp_path, "bad.json", lambda d: d[section].update({key: value}))
    with pytest.raises(ParamFileError) as caught:
        loader(path)
    message = str(caught.value)
    assert str(path) in message and f"{section}" in message and key in message, message
    path = document_with(tmp_path, "not_object.json", lambda d: d.update({section: "abc"}))
    with pytest.raises(ParamFileError, match=f"{section} must be an object"):
        loader(path)


def test_a_bare_dict_of_every_field_loads(tmp_path):
    path = tmp_path / "baseline.json"  # what evaluate/calibrate_baseline.py writes
    path.write_text(json.dumps(params_to_dict(BASELINE_PARAMS)))
    assert load_params(path) == BASELINE_PARAMS
    path.write_text(json.dumps({**params_to_dict(BASELINE_PARAMS), "k0": None}))
    with pytest.raises(ParamFileError, match="k0 must be a real number"):
        load_params(path)


def test_a_damaged_impedance_set_file_names_its_path_and_key(tmp_path):
    from fllwr_gym.param_sets import ParamFileError, load_param_file

    path = tmp_path / "sets.json"
    for text, key in (
        ("", "empty"),
        ('{"system": "impedance-leg", "params"', "not valid JSON"),
        ('{"params": {}}', "partial set"),  # no 'system': an FLLWR file
        ('{"system": "impedance-legs", "params": {}}', "'system'"),
        ('{"system": "impedance-leg", "params": {"m_fx": -1.0}}', "'params'"),
        ('{"system": "impedance-leg", "params": {}, "action": ["a"]}', "'action'"),
        ('{"system": "impedance-leg", "sets": []}', "'sets'"),
    ):
        path.write_text(text)
        with pytest.raises(ParamFileError, match=key) as error:
            load_param_file(path)
        assert str(path) in str(error.value)


def test_one_loader_reads_the_old_files_of_every_system(tmp_path):
    """load_param_file reads what sweeps saved before the one format: an FLLWR file without 'system' and
    an impedance file whose conditions hold the ground as a nested 'ground' object."""
    import dataclasses
    import json

    from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
    from fllwr_gym.impedance_leg.params import CASE_A, PAPER_CONDITIONS
    from fllwr_gym.param_sets import load_param_file

    fllwr = tmp_path / "fllwr.json"
    fllwr.write_text(
        json.dumps(
            {
                "format": "fllwr_gym.param_sets/1",
                "conditions": {"vertical_velocity": -2.1, "payload": 140.0},
                "params": dataclasses.asdict(BASELINE_PARAMS),
            }
        )
    )
    document = load_param_file(fllwr)
    assert document.system == "fllwr" and document.params == [BASELINE_PARAMS] and document.actions == [None]
    assert document.conditions.vertical_velocity == -2.1 and document.options is None
    assert PAPER_CASES["vertical"].vertical_velocity == -2.1
    impedance = tmp_path / "impedance.json"
    impedance.write_text(
        json.dumps(
            {
                "format": "fllwr_gym.param_sets/1",
                "system": "impedance-leg",
                "env": "ImpedanceLegLanding-v0",
                "conditions": {
                    "velocity": -0.2,
                    "height": 10.85,
                    "gravity": 0.001,
                    "ground": {"stiffness": 12000.0, "damping": 1000.0, "friction": 0.5},
                },
                "options": {"criteria": {"torque_limit": 90.0, "bounce_limit": 0.8}},
                "sets": [{"params": dataclasses.asdict(CASE_A), "action": [0.0] * 6, "trial": 3}],
            }
        )
    )
    document = load_param_file(impedance)
    wanted = dataclasses.replace(PAPER_CONDITIONS, velocity=-0.2, ground_stiffness=12000.0)
    assert document.conditions == wanted
    assert document.params == [CASE_A] and document.actions == [[0.0] * 6]
    assert document.options.criteria.torque_limit == 90.0


def test_options_of_old_studies_with_the_retired_controller_field_load():
    from fllwr_gym.fllwr.forms import options_from_dict
    from fllwr_gym.fllwr.simulation.simulate import SimulationOptions

    assert options_from_dict({"controller": "compiled", "start": "touchdown"}) == SimulationOptions()
    with pytest.raises(ValueError, match="controller='reference'"):
        options_from_dict({"controller": "reference"})


# --- the keys of a file, its text: refused with the file named ----------------------------------------


def refused(load, path: Path, *needles: str) -> str:
    with pytest.raises(ParamFileError) as caught:
        load(path)
    message = str(caught.value)
    assert str(path) in message and "\n" not in message, message
    for needle in needles:
        assert needle in message, message
    return message


def test_unknown_keys_are_refused_naming_the_key_the_file_and_the_allowed_keys(tmp_path):
    typo = document_with(tmp_path, "typo.json", lambda d: d.update(condtions=d.pop("conditions")))
    for load in (load_params, load_param_sets, load_conditions, load_options, load_param_file):
        refused(
            load, typo, "'condtions'", "allowed: format, system, env, conditions, options, source, params"
        )
    sets = save_param_sets(tmp_path / "pareto.json", [(BASELINE_PARAMS, {"a": 1.0}, {"trial": 3})] * 2)
    document = json.loads(sets.read_text())
    assert document["sets"][0]["extra"] == {"trial": 3}  # extras go in the set's "extra" object
    document["sets"][1]["metrcs"] = document["sets"][1].pop("metrics")
    sets.write_text(json.dumps(document))
    refused(load_param_sets, sets, "sets[1]", "'metrcs'", "allowed: params, action, metrics, extra")
    for change, needle in (
        (lambda d: d.update(extra=[1]), "'extra' must be an object"),
        (lambda d: d.update(sets=[{"params": d["params"]}]), "holds 'sets' and ['params']"),
        (lambda d: d.update(note="x", tags=[]), "unknown keys 'note', 'tags'"),
    ):
        refused(load_params, document_with(tmp_path, "bad.json", change), needle)
    bare = tmp_path / "bare.json"  # a bare dict of fields: an unknown key is an unknown field
    bare.write_text(json.dumps({**params_to_dict(BASELINE_PARAMS), "condtions": {}}))
    refused(load_params, bare, "condtions")


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"[" * 100_000, "nested more than 100 deep"),  # a RecursionError before
        (b'{"params": ' * 150 + b"1" + b"}" * 150, "nested more than 100 deep"),  # parses, still refused
        (b'{"params": {"k0": 1.0}, "note": "caf\xe9"}', "not UTF-8 text (byte 0xe9 at offset 36)"),
        (b"\xff\xfe{\x00}\x00", "not UTF-8 text (byte 0xff at offset 0)"),  # UTF-16
    ],
    ids=["deep-unclosed", "deep-valid", "latin-1", "utf-16"],
)
def test_deep_nesting_and_non_utf8_bytes_name_the_file(tmp_path, content, needle):
    from fllwr_gym.param_sets import read_json
    from fllwr_gym.policy import load_condition_set
    from fllwr_gym.tuning.atlas_query import load_atlas

    path = tmp_path / "bad.json"
    path.write_bytes(content)
    for load in (load_params, load_param_file, load_condition_set, load_atlas):
        refused(load, path, needle)
    with pytest.raises(ValueError, match="^" + str(path)):
        read_json(path)


def test_every_parameter_set_file_the_package_writes_loads_back(tmp_path):
    """Round trip of each writer: save_params / save_param_sets (with extras), save_param_file of both
    systems, one set or several (as the sweep export, evaluate.robust_comparison and
    evaluate.fault_tolerance write them), and calibrate_baseline's bare dict."""
    from fllwr_gym.impedance_leg.params import CASE_A
    from fllwr_gym.param_sets import save_param_file
    from fllwr_gym.registry import get_system

    conditions, extra = PAPER_CASES["parabolic"], {"label": "robust", "landings_spent": 400}
    one = save_params(tmp_path / "one.json", BASELINE_PARAMS, conditions=conditions, options=OPTIONS,
                      metrics={"success": True}, source={"script": "x"}, extra=extra)  # fmt: skip
    assert load_params(one) == BASELINE_PARAMS and load_param_file(one).extras == [extra]
    many = save_param_sets(tmp_path / "many.json", [(BASELINE_PARAMS, None, {"trial": 1})] * 3,
                           conditions=conditions, options=OPTIONS, source={"study": "s"})  # fmt: skip
    assert (
        load_param_sets(many) == [BASELINE_PARAMS] * 3 and load_param_file(many).extras == [{"trial": 1}] * 3
    )
    for name, params, action in (("fllwr", BASELINE_PARAMS, None), ("impedance-leg", CASE_A, [0.0] * 6)):
        system = get_system(name)
        for single in (True, False):
            path = save_param_file(
                tmp_path / f"{name}-{single}.json", system, [(params, action, {"m": 1.0}, extra)],
                conditions=system.default_conditions(), options=system.default_options(),
                source={"script": "y", "run": {}}, single=single,
            )  # fmt: skip
            document = load_param_file(path)
            assert document.params == [params] and document.actions == [action]
            assert document.extras == [extra] and document.metrics == [{"m": 1.0}]
            assert document.conditions == system.default_conditions()
    bare = tmp_path / "baseline.json"  # evaluate.calibrate_baseline's baseline.json
    bare.write_text(json.dumps(params_to_dict(BASELINE_PARAMS), indent=2))
    assert load_params(bare) == BASELINE_PARAMS and load_param_file(bare).extras == [{}]


def test_files_written_before_the_extra_object_still_load(tmp_path):
    """Extras were keys of their own: a pareto.json's "trial", robust_comparison's "label" and
    "landings_spent"; they still load, as extras."""
    path = document_with(tmp_path, "old.json", lambda d: d.update(label="nominal", landings_spent=200))
    assert load_params(path) == BASELINE_PARAMS
    assert load_param_file(path).extras == [{"label": "nominal", "landings_spent": 200}]
    old = tmp_path / "old_pareto.json"
    old.write_text(json.dumps({"format": "fllwr_gym.param_sets/1", "sets": [
        {"params": params_to_dict(BASELINE_PARAMS), "metrics": {}, "trial": 7}]}))  # fmt: skip
    assert load_param_file(old).extras == [{"trial": 7}]


def test_condition_sets_and_atlases_refuse_unknown_keys_and_load_what_is_written(tmp_path):
    import optuna

    from fllwr_gym.atomic import write_json_atomic
    from fllwr_gym.policy import load_condition_set, save_condition_set
    from fllwr_gym.run_info import run_info
    from fllwr_gym.tuning import atlas as atlas_mod
    from fllwr_gym.tuning.sweep import SweepSpec

    path = save_condition_set(tmp_path / "heldout.json", [PAPER_CASES["vertical"]], seed=3, env={}, run={})
    assert load_condition_set(path) == [PAPER_CASES["vertical"]]
    with pytest.raises(TypeError, match="seeds"):
        save_condition_set(tmp_path / "x.json", [PAPER_CASES["vertical"]], seeds=3)
    document = json.loads(path.read_text())
    path.write_text(json.dumps({**document, "sed": 3}))
    refused(load_condition_set, path, "'sed'", "allowed: format, seed, env, run, conditions")

    grid = atlas_mod.AtlasGrid(vertical=(-1.5, -2.0), horizontal=(0.0,), payload=(140.0,))
    template = SweepSpec(conditions=grid.base, options=OPTIONS)
    studies = {
        grid.study_name("t", cell): optuna.create_study(study_name=grid.study_name("t", cell))
        for cell in grid.cells()
    }
    written = {**atlas_mod.atlas_document("t", grid, studies, template, None), "run": run_info()}
    written["ranges"] = {"file": "atlas_ranges.json", "run": run_info()}  # as train.atlas adds them
    atlas = write_json_atomic(tmp_path / "atlas.json", written)
    assert atlas_mod.load_atlas(atlas) == json.loads(json.dumps(written))
    (tmp_path / "typo.json").write_text(json.dumps({**written, "cels": []}))
    refused(atlas_mod.load_atlas, tmp_path / "typo.json", "'cels'", "allowed: format, system, prefix")
    (tmp_path / "none.json").write_text(json.dumps({"format": "fllwr_gym.atlas/1", "system": "fllwr"}))
    refused(atlas_mod.load_atlas, tmp_path / "none.json", "not an atlas, no ['axes', 'cells']")
