"""The wheel carries the MJCF, and a non-editable install finds it without the source tree."""

import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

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
        "import fllwr_gym, fllwr_gym.model as m; "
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


def test_committed_assets_are_what_the_builder_writes(tmp_path):
    from fllwr_gym.model import write_assets

    for path in write_assets(tmp_path):
        assert path.read_text() == (ROOT / "assets" / path.name).read_text(), (
            f"assets/{path.name} is stale: run `python -m fllwr_gym.model`"
        )


def test_committed_scene_compiles_to_the_builders_model():
    import mujoco
    import numpy as np

    from fllwr_gym.model import assets_dir, robot_xml, scene_xml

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
    from fllwr_gym.params import GroundParams, RobotParams
    from fllwr_gym.provenance import describe

    text = (ROOT / "assets" / "README.md").read_text()
    for params in (RobotParams(), GroundParams()):
        assert describe(params) in text, f"regenerate the {type(params).__name__} table in assets/README.md"
