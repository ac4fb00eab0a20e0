"""The wheel carries the MJCF and the command-line jobs, and a non-editable install finds them without the
source tree: the model loads, and ``fllwr`` runs every job (its help, which imports the job's module)."""

import json
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from conftest import job_help_code

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("fllwr_gym-*.whl")
    return path


def test_wheel_contains_the_assets(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"fllwr_gym/assets/fllwr.xml", "fllwr_gym/assets/scene.xml", "fllwr_gym/assets/README.md"} <= names


def test_installed_wheel_loads_the_model_outside_the_source_tree(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    # -S skips site-packages' .pth files, so the editable install of this checkout cannot answer the import;
    # the dependencies come from site-packages, put on the path by hand after the installed wheel.
    code = (
        "import fllwr_gym, fllwr_gym.fllwr.model as m; "
        "model = fllwr_gym.load_model(); "
        "print(fllwr_gym.__file__); print(m.assets_dir()); print(model.nu)"
    )
    env = {"PYTHONPATH": f"{target}:{sysconfig.get_paths()['purelib']}", "PATH": "/usr/bin:/bin"}
    result = subprocess.run(
        [sys.executable, "-S", "-c", code], cwd=tmp_path, env=env, check=True, capture_output=True, text=True
    )
    module_file, assets, nu = result.stdout.split()
    assert Path(module_file).is_relative_to(target)
    assert Path(assets).is_relative_to(target)
    assert nu == "12"


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    return target


def test_wheel_ships_the_jobs_and_the_fllwr_command(wheel):
    archive = zipfile.ZipFile(wheel)
    names = set(archive.namelist())
    assert {"fllwr_gym/train/sweep.py", "fllwr_gym/evaluate/compare_methods.py", "fllwr_gym/cli.py"} <= names
    assert {"fllwr_gym/tools/geometry_bound.py", "fllwr_gym/__main__.py"} <= names
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    text = archive.read(entry_points).decode()
    assert "[console_scripts]" in text and "fllwr = fllwr_gym.cli:main" in text


def test_installed_fllwr_command_runs_every_job(installed, tmp_path):
    from fllwr_gym.cli import EVALUATE_JOBS, JOBS

    commands = [[name] for name in JOBS] + [["evaluate", name] for name in EVALUATE_JOBS]
    # Every job's --help in one child (imports each job's module from the installed wheel), then the
    # module each came from; the console script itself is the installed bin/fllwr.
    code = job_help_code(commands, first_line=True) + (
        "out['modules'] = sorted(m.__file__ for n, m in sys.modules.items() if n.split('.')[0] in\n"
        "    ('train', 'evaluate', 'tools') or n.startswith(('fllwr_gym.train', 'fllwr_gym.evaluate')))\n"
        "print(json.dumps(out))\n"
    )
    env = {"PYTHONPATH": f"{installed}:{sysconfig.get_paths()['purelib']}", "PATH": "/usr/bin:/bin"}
    result = subprocess.run(
        [sys.executable, "-S", "-c", code], cwd=tmp_path, env=env, check=True, capture_output=True, text=True
    )
    out = json.loads(result.stdout.strip().splitlines()[-1])
    for command in commands:
        assert out.pop(" ".join(command)).startswith(f"usage: fllwr {' '.join(command)} ")
    assert out["modules"] and all(Path(m).is_relative_to(installed / "fllwr_gym") for m in out["modules"])
    script = subprocess.run(
        [sys.executable, "-S", str(installed / "bin" / "fllwr"), "sweep", "--help"],
        cwd=tmp_path,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    assert script.stdout.startswith("usage: fllwr sweep ")
    assert "--tune NAME [NAME ...]" in script.stdout


def test_committed_assets_are_what_the_builder_writes(tmp_path):
    from fllwr_gym.fllwr.model import write_assets

    for path in write_assets(tmp_path):
        assert path.read_text() == (ROOT / "assets" / path.name).read_text(), (
            f"assets/{path.name} is stale: run `python -m fllwr_gym.fllwr.model`"
        )


def test_committed_scene_compiles_to_the_builders_model():
    import mujoco
    import numpy as np

    from fllwr_gym.fllwr.model import assets_dir, robot_xml, scene_xml

    shipped = mujoco.MjModel.from_xml_path(str(assets_dir() / "scene.xml"))
    built = mujoco.MjModel.from_xml_string(scene_xml(), {"fllwr.xml": robot_xml().encode()})
    for field in (
        "body_mass",
        "body_pos",
        "body_quat",
        "body_inertia",
        "jnt_range",
        "dof_armature",
        "tendon_armature",
        "tendon_stiffness",
        "pair_solref",
        "actuator_forcerange",
        "key_qpos",
    ):
        np.testing.assert_array_equal(getattr(shipped, field), getattr(built, field), err_msg=field)


def test_assets_readme_provenance_table_is_current():
    from fllwr_gym.fllwr.params import GroundParams, RobotParams
    from fllwr_gym.provenance import describe

    text = (ROOT / "assets" / "README.md").read_text()
    for params in (RobotParams(), GroundParams()):
        assert describe(params) in text, f"regenerate the {type(params).__name__} table in assets/README.md"
