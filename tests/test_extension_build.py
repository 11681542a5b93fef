"""The extension zip that users install: built by scripts/build_extension.py with Blender's
own extension tool, with the dependencies as manifest wheels for Linux x86_64 / CPython 3.11
(numpy excluded: Blender ships it), and accepted by the tool's validator."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("bpy", reason="the build uses Blender's extension tool from the bpy module")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
build_extension = importlib.import_module("build_extension")


def test_the_wheel_list_goes_into_the_manifest_as_top_level_key():
    text = 'id = "recad"\nblender_version_min = "4.2.0"\n\n[permissions]\nfiles = "x"\n'
    out = tomllib.loads(build_extension.manifest_with_wheels(text, ["a-1.0-py3-none-any.whl"], "3.11"))
    assert out["wheels"] == ["./wheels/a-1.0-py3-none-any.whl"] and out["permissions"] == {"files": "x"}


def test_wheels_for_one_python_are_only_offered_to_the_blenders_that_run_it():
    text = (Path(build_extension.ROOT) / "blender_manifest.toml").read_text()
    assert "blender_version_max" not in tomllib.loads(text)  # no wheels: any Blender with the packages
    py311 = tomllib.loads(build_extension.manifest_with_wheels(text, ["a.whl"], "3.11"))
    assert (py311["blender_version_min"], py311["blender_version_max"]) == ("4.2.0", "5.1.0")  # 5.1 runs 3.13
    py313 = tomllib.loads(build_extension.manifest_with_wheels(text, ["a.whl"], "3.13"))
    assert py313["blender_version_min"] == "5.1.0" and "blender_version_max" not in py313
    with pytest.raises(SystemExit, match="no known Blender runs Python 3.12"):
        build_extension.build(Path("unused"), python="3.12")


def test_the_zip_asks_for_the_base_install_without_torch_and_leaves_numpy_to_blender():
    reqs = build_extension.requirements("3.11")
    assert "onnxruntime==1.30.0" in reqs and "numpy==1.26.4" in reqs  # numpy: resolved, then not bundled
    assert not any(r.split("==")[0] in ("torch", "diffusers", "onnx") for r in reqs)
    assert "numpy" in build_extension.requirements("3.13")  # 1.26.4 has no 3.13 wheels; any numpy resolves the others


def test_with_step_adds_the_step_extras_pinned_ocp_and_the_default_does_not():
    step = tomllib.loads((Path(build_extension.ROOT) / "pyproject.toml").read_text())[
        "project"]["optional-dependencies"]["step"]
    assert step == ["cadquery-ocp-novtk==7.9.3.1.1"]
    assert set(step) <= set(build_extension.requirements("3.11", with_step=True))
    assert not set(step) & set(build_extension.requirements("3.11"))
    assert build_extension.STEP_LINUX_X64[0] == "manylinux_2_31_x86_64"  # OCP's oldest glibc
    assert "manylinux_2_31_x86_64" not in build_extension.LINUX_X64  # the default zip stays as it was
    with pytest.raises(SystemExit, match="--with-step bundles OCP's wheels"):
        build_extension.build(Path("unused"), wheels=False, with_step=True)


@pytest.fixture(scope="module")
def full_zip(tmp_path_factory) -> Path:
    """Built once: downloads the wheels from the package index (about 290 MB) and validates."""
    return build_extension.build(tmp_path_factory.mktemp("full"), python="3.11", wheels=True)


@pytest.mark.network
def test_the_full_zip_bundles_the_wheels(full_zip):
    archive = zipfile.ZipFile(full_zip)
    manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    wheels = manifest["wheels"]
    names = {Path(w).name.split("-")[0].lower() for w in wheels}
    assert {"onnxruntime", "opencv_contrib_python_headless", "manifold3d", "trimesh", "safetensors"} <= names
    assert not names & {"numpy", "torch", "diffusers"}  # Blender's numpy; the networks run in ONNX Runtime
    assert {f"wheels/{Path(w).name}" for w in wheels} <= set(archive.namelist())
    assert all("cp311" in w or "-py3-none-" in w or "abi3" in w for w in wheels)
    assert manifest["platforms"] == ["linux-x64"]
    assert (manifest["blender_version_min"], manifest["blender_version_max"]) == ("4.2.0", "5.1.0")


@pytest.mark.network
@pytest.mark.slow
def test_the_step_zip_adds_ocp_and_its_proxy_to_the_full_zips_wheels(full_zip, tmp_path):
    step_zip = build_extension.build(tmp_path, python="3.11", wheels=True, with_step=True)
    assert step_zip.name.endswith("-linux_x64-py311-step.zip")
    wheels, with_step = (
        {Path(w).name for w in tomllib.loads(zipfile.ZipFile(z).read("blender_manifest.toml").decode())["wheels"]}
        for z in (full_zip, step_zip))
    added = sorted(w.split("-")[0] for w in with_step - wheels)
    assert added == ["cadquery_ocp_novtk", "cadquery_ocp_proxy"] and wheels <= with_step


#: Run by a Python that has only bpy (and the numpy it brings), like a Blender install.
BARE_SCRIPT = """
import os, sys
import bpy
bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo="user_default", enable_on_install=True)
pkg = "bl_ext.user_default.recad"
assert pkg in bpy.context.preferences.addons, "not enabled"
rc = sys.modules[pkg].cli_main(["generate", "--count", "2", "--out", sys.argv[2], "--no-preview"])
import onnxruntime, cv2, manifold3d
print(rc, "torch" in sys.modules,
      *(m.__file__.startswith(os.environ["BLENDER_USER_RESOURCES"]) for m in (onnxruntime, cv2, manifold3d)))
"""


@pytest.mark.network
@pytest.mark.slow
def test_the_full_zip_generates_in_a_python_that_has_only_bpy(full_zip, tmp_path):
    """What a Blender user gets: every dependency comes from the bundled wheels."""
    venv = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    bare = venv / "bin" / "python"
    subprocess.run([str(bare), "-m", "pip", "install", "-q", "bpy==5.0.1"], check=True, capture_output=True)
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user"), "OMP_NUM_THREADS": "1"}
    done = subprocess.run([str(bare), "-c", BARE_SCRIPT, str(full_zip), str(tmp_path / "out")], env=env,
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split()[-5:] == ["0", "False", "True", "True", "True"]
    assert len(json.loads((tmp_path / "out" / "summary.json").read_text())["files"]) == 2
