"""The extension zips that users install: built by scripts/build_extension.py with Blender's own
extension tool, one per platform, each with the dependencies as manifest wheels for CPython 3.11
and 3.13 (numpy excluded: Blender ships it), accepted by the tool's validator, and listed in the
index.json of a static extensions repository."""

from __future__ import annotations

import glob
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

pytest.importorskip("bpy", reason="the build uses Blender's extension tool from the bpy module")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
build_extension = importlib.import_module("build_extension")
ROOT = build_extension.ROOT
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
#: The base install's distributions that every zip must bring for both Pythons.
BASE = {canonicalize_name(Requirement(d).name) for d in PROJECT["dependencies"]} - {"numpy"}
#: What a wheel's platform tag (each part of a compressed tag set) may be in each platform's zip.
PLATFORM_TAGS = {"linux-x64": r"manylinux\w*_x86_64", "windows-x64": r"win_amd64",
                 "macos-arm64": r"macosx_\d+_\d+_(arm64|universal2)"}
#: What `sysconfig.get_platform()` says in each platform's Blender.
SYSCONFIG_PLATFORMS = {"linux-x64": "linux-x86_64", "windows-x64": "win-amd64", "macos-arm64": "macosx-11.0-arm64"}


def test_the_manifest_lists_the_wheels_and_platforms_and_the_first_blender_that_installs_only_its_pythons():
    text = (ROOT / "blender_manifest.toml").read_text()
    wheels = ["a-1.0-cp311-cp311-win_amd64.whl", "a-1.0-cp313-cp313-win_amd64.whl"]
    out = tomllib.loads(build_extension.manifest_with_wheels(text, wheels, ["linux-x64", "windows-x64"]))
    assert out["wheels"] == [f"./wheels/{w}" for w in wheels]
    assert out["platforms"] == ["linux-x64", "windows-x64"]
    # 4.2.0 installs a cp313 wheel into Python 3.11; no maximum: Blender refuses other Pythons by the wheel names
    assert out["blender_version_min"] == "4.2.13" and "blender_version_max" not in out
    assert out["permissions"] == tomllib.loads(text)["permissions"] and out["build"] == tomllib.loads(text)["build"]


def test_the_zip_without_wheels_installs_on_every_platform_in_every_blender_from_4_2():
    source = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert source["blender_version_min"] == "4.2.0"
    assert "blender_version_max" not in source and "platforms" not in source and "wheels" not in source


def test_the_zips_ask_for_the_pinned_base_install_with_the_numpy_each_blender_ships():
    for python, numpy in (("3.11", "numpy>=1.26,<2"), ("3.13", "numpy>=2.2,<3")):  # bpy 5.0.1's, bpy 5.3.1's
        reqs = build_extension.requirements(python)
        assert numpy in reqs and "onnxruntime==1.30.0" in reqs  # numpy: resolved against, then not bundled
        assert all("==" in r for r in reqs if r != numpy)
        assert not any(Requirement(r).name in ("torch", "diffusers", "onnx") for r in reqs)


def test_with_step_adds_the_step_extras_pinned_ocp_and_the_default_does_not():
    step = PROJECT["optional-dependencies"]["step"]
    assert step == ["cadquery-ocp-novtk==7.9.3.1.1"]
    for python in build_extension.PYTHONS:
        assert set(step) <= set(build_extension.requirements(python, with_step=True))
        assert not set(step) & set(build_extension.requirements(python))


def test_each_platform_gets_the_wheel_tags_its_blender_loads():
    tags = build_extension.wheel_tags
    assert list(build_extension.PLATFORMS) == ["linux-x64", "windows-x64", "macos-arm64"]  # no x86_64 macOS onnxruntime
    assert tags("linux-x64")[0] == "manylinux_2_28_x86_64"  # the glibc that Blender itself needs
    assert tags("linux-x64", with_step=True)[0] == "manylinux_2_31_x86_64"  # OCP's oldest glibc
    assert "manylinux_2_31_x86_64" not in tags("linux-x64")
    assert tags("windows-x64") == tags("windows-x64", with_step=True) == ("win_amd64",)
    assert tags("macos-arm64") == ("macosx_14_0_arm64",)  # onnxruntime 1.30.0's arm64 wheels need macOS 14
    assert build_extension.target("3.13", ("win_amd64",)) == [
        "--only-binary=:all:", "--python-version", "3.13", "--implementation", "cp", "--abi", "cp313",
        "--platform", "win_amd64"]


def test_dependencies_are_followed_under_the_markers_of_the_target_platform_and_python():
    """pip evaluates markers for the machine it runs on: from Linux it leaves out tqdm's colorama,
    which Windows needs."""
    requires = {"tqdm": ['colorama; platform_system == "Windows"', 'requests; extra == "slack"'],
                "opencv": ['numpy>=1.26; python_version >= "3.12"'], "numpy": []}
    roots = [Requirement("tqdm"), Requirement("opencv")]
    markers = {name: platform.markers for name, platform in build_extension.PLATFORMS.items()}
    names, missing = build_extension.needed(roots, requires, {**markers["windows-x64"], "python_version": "3.11"})
    assert names == {"tqdm", "opencv"} and [str(r) for r in missing] == ["colorama"]
    names, missing = build_extension.needed(roots, requires, {**markers["linux-x64"], "python_version": "3.13"})
    assert names == {"tqdm", "opencv", "numpy"} and missing == []
    _, missing = build_extension.needed([Requirement("tqdm[slack]")], requires, markers["linux-x64"])
    assert [str(r) for r in missing] == ["requests"]


@pytest.mark.parametrize("argv, message", [
    (["--no-wheels", "--with-step"], "--with-step bundles OCP's wheels"),
    (["--no-wheels", "--repo", "site"], "--no-wheels builds one zip for every platform"),
    (["--no-wheels", "--platform", "linux-x64"], "--no-wheels builds one zip for every platform"),
    (["--repo", "site", "--out", "dist"], "--repo DIR is where the zips go"),
    (["--platform", "macos-x64"], "invalid choice: 'macos-x64'"),
    (["--python", "3.13"], "unrecognized arguments: --python"),  # every zip carries both Pythons
])
def test_bad_options_are_clear_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        build_extension.main(argv)
    assert message in f"{exit_.value.code}{capsys.readouterr().err}"


def test_a_platform_without_wheels_is_a_clear_error():
    with pytest.raises(SystemExit, match="no wheels are built for macos-x64; choose from linux-x64, windows-x64"):
        build_extension.build(Path("unused"), platforms=("macos-x64",))


def manifest(path: Path) -> dict:
    return tomllib.loads(zipfile.ZipFile(path).read("blender_manifest.toml").decode())


def parse_wheel(wheel: str) -> tuple[str, list[str], str, list[str]]:
    """The distribution, Python tags, ABI tag and platform tags of a wheel file name."""
    parts = Path(wheel).name[:-len(".whl")].split("-")
    return canonicalize_name(parts[0]), parts[-3].split("."), parts[-2], parts[-1].split(".")


def for_python(wheel: str, python: str) -> bool:
    _, pythons, abi, _ = parse_wheel(wheel)
    return f"cp{python.replace('.', '')}" in pythons or abi == "abi3" or "py3" in pythons


@pytest.fixture(scope="module")
def platform_zips(tmp_path_factory) -> dict[str, Path]:
    """Built once: downloads the wheels of every platform for both Pythons (about 300 MiB) and
    validates each zip."""
    return dict(zip(build_extension.PLATFORMS, build_extension.build(tmp_path_factory.mktemp("repo"))))


@pytest.mark.network
def test_there_is_one_zip_per_platform_named_as_blender_writes_the_platform(platform_zips):
    assert {p: z.name for p, z in platform_zips.items()} == {
        "linux-x64": "recad-0.1.0-linux_x64.zip", "windows-x64": "recad-0.1.0-windows_x64.zip",
        "macos-arm64": "recad-0.1.0-macos_arm64.zip"}


@pytest.mark.network
def test_each_zip_carries_the_cp311_and_cp313_wheels_of_every_dependency_for_its_platform(platform_zips):
    for platform, path in platform_zips.items():
        wheels = manifest(path)["wheels"]
        assert {w[len("./"):] for w in wheels} <= set(zipfile.ZipFile(path).namelist())
        for python in build_extension.PYTHONS:
            assert BASE <= {parse_wheel(w)[0] for w in wheels if for_python(w, python)}, (platform, python)
        names = {parse_wheel(w)[0] for w in wheels}
        assert not names & {"numpy", "torch", "diffusers"}  # Blender's numpy; the networks run in ONNX Runtime
        assert all(tag == "any" or re.fullmatch(PLATFORM_TAGS[platform], tag)
                   for w in wheels for tag in parse_wheel(w)[3]), platform


#: Blender's install-time wheel filter (`_extensions_wheel_filter_for_this_system` in the bpy
#: wheel's bl_pkg/bl_extension_ops.py, run from its source without bpy) as if on another platform
#: and Python: prints the wheels that Blender would install.
FILTER_SCRIPT = """
import ast, json, os, sys, sysconfig, types
ops, platform, python, wheels = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
source = open(ops).read()
fn = next(n for n in ast.parse(source).body if getattr(n, "name", "") == "_extensions_wheel_filter_for_this_system")
sys.path.insert(0, os.path.join(os.path.dirname(ops), "cli"))
namespace = {"bpy": types.SimpleNamespace(app=types.SimpleNamespace(debug_python=False))}
exec(ast.get_source_segment(source, fn).replace("from .bl_extension_utils", "from blender_ext"), namespace)
sysconfig.get_platform = lambda: platform
sys.version_info = (*map(int, python.split(".")), 0, "final", 0)
print(json.dumps(namespace[fn.name](wheels)))
"""


@pytest.mark.network
def test_blenders_own_wheel_filter_installs_one_wheel_of_every_dependency_for_its_python(platform_zips):
    ops = build_extension.blender_ext_tool().parent.parent / "bl_extension_ops.py"
    for platform, path in platform_zips.items():
        for python in build_extension.PYTHONS:
            done = subprocess.run([sys.executable, "-c", FILTER_SCRIPT, str(ops), SYSCONFIG_PLATFORMS[platform],
                                   python, json.dumps(manifest(path)["wheels"])], capture_output=True, text=True)
            installed = json.loads(done.stdout)
            names = [parse_wheel(w)[0] for w in installed]
            assert len(names) == len(set(names)) and BASE <= set(names), (platform, python)
            assert all(for_python(w, python) for w in installed), (platform, python)


@pytest.mark.network
def test_each_zip_validates_and_says_its_platform_and_blender_range(platform_zips):
    for platform, path in platform_zips.items():
        build_extension.run_tool("validate", str(path))
        data = manifest(path)
        assert data["platforms"] == [platform]
        assert data["blender_version_min"] == "4.2.13" and "blender_version_max" not in data


@pytest.mark.network
def test_the_repository_index_lists_each_zip_with_its_platform_and_pythons(platform_zips):
    index = json.loads(build_extension.repository(platform_zips["linux-x64"].parent).read_text())
    listed = {entry["archive_url"]: entry for entry in index["data"]}
    assert set(listed) == {f"./{path.name}" for path in platform_zips.values()}
    for platform, path in platform_zips.items():
        entry = listed[f"./{path.name}"]
        assert entry["platforms"] == [platform] and entry["python_versions"] == ["3.11", "3.13"]
        assert (entry["id"], entry["blender_version_min"], entry["archive_size"]) == (
            "recad", "4.2.13", path.stat().st_size)


@pytest.mark.network
def test_a_repository_with_two_zips_for_one_platform_is_a_clear_error(platform_zips, tmp_path):
    for name in ("recad-0.1.0-linux_x64.zip", "recad-0.1.0-linux_x64-step.zip"):
        shutil.copy(platform_zips["linux-x64"], tmp_path / name)
    with pytest.raises(SystemExit, match="one zip per platform and version"):
        build_extension.repository(tmp_path)


@pytest.mark.network
@pytest.mark.slow
def test_the_step_zip_adds_ocp_for_both_pythons_to_the_platform_zips_wheels(platform_zips, tmp_path):
    [step_zip] = build_extension.build(tmp_path, with_step=True, platforms=("linux-x64",))
    assert step_zip.name == "recad-0.1.0-linux_x64-step.zip"
    wheels, with_step = ({Path(w).name for w in manifest(z)["wheels"]} for z in (platform_zips["linux-x64"], step_zip))
    added = sorted((parse_wheel(w)[0], parse_wheel(w)[1][0], parse_wheel(w)[3][0]) for w in with_step - wheels)
    assert added == [("cadquery-ocp-novtk", "cp311", "manylinux_2_31_x86_64"),
                     ("cadquery-ocp-novtk", "cp313", "manylinux_2_31_x86_64"),
                     ("cadquery-ocp-proxy", "py3", "any")]
    assert wheels <= with_step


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


def python_3_13() -> str | None:
    """A CPython 3.13, as Blender 5.1 and later run (on PATH, or installed by pyenv)."""
    found = [shutil.which("python3.13"), *sorted(glob.glob(str(Path.home() / ".pyenv/versions/3.13*/bin/python3.13")))]
    return next((p for p in found if p and subprocess.run([p, "-c", ""], capture_output=True).returncode == 0), None)


@pytest.mark.network
@pytest.mark.slow
@pytest.mark.parametrize("python, bpy", [(sys.executable, "bpy==5.0.1"), ("3.13", "bpy==5.3.1")],
                         ids=["blender-5.0-python-3.11", "blender-5.3-python-3.13"])
def test_the_full_zip_generates_in_a_python_that_has_only_bpy(platform_zips, tmp_path, python, bpy):
    """What a Blender user gets: every dependency comes from the bundled wheels of its Python."""
    if python == "3.13" and (python := python_3_13()) is None:
        pytest.skip("no CPython 3.13 on this machine")
    venv = tmp_path / "bare"
    subprocess.run([python, "-m", "venv", str(venv)], check=True)
    bare = venv / "bin" / "python"
    subprocess.run([str(bare), "-m", "pip", "install", "-q", bpy], check=True, capture_output=True)
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user"), "OMP_NUM_THREADS": "1"}
    done = subprocess.run([str(bare), "-c", BARE_SCRIPT, str(platform_zips["linux-x64"]), str(tmp_path / "out")],
                          env=env, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split()[-5:] == ["0", "False", "True", "True", "True"]
    assert len(json.loads((tmp_path / "out" / "summary.json").read_text())["files"]) == 2
