"""Build the RECAD Blender extension zips, one per platform, with Blender's own extension tool.

The tool (`blender_ext.py`) ships inside the bpy wheel and needs only the standard library, so no
Blender executable is needed. For each platform the dependencies are resolved and downloaded as
wheels for both Pythons that Blender runs (3.11: Blender 4.2 to 5.0; 3.13: 5.1 and later), staged
with a manifest that lists them and the platform, built into a zip and validated. Blender installs
the wheels of its own Python from the list, so one zip serves Blender 4.2 to 5.3. (`build
--split-platforms` would copy every platform-independent wheel into every zip: Windows' colorama
would ride in the others, and a zip would depend on which other platforms were built with it.)

    python scripts/build_extension.py                   # dist/recad-<version>-<platform>.zip, per platform
    python scripts/build_extension.py --platform linux-x64
    python scripts/build_extension.py --with-step       # ...-<platform>-step.zip: also OCP, for STEP export
    python scripts/build_extension.py --repo site/      # the zips and the index.json of a static repository
    python scripts/build_extension.py --no-wheels       # dist/recad-<version>-nowheels.zip
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Literal, NamedTuple, overload
from urllib.parse import unquote

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parent.parent
#: What the installed extension consists of (everything else in the repo stays out).
EXTENSION_FILES = ("blender_manifest.toml", "__init__.py", "LICENSE", "recad_blender", "operators", "recad_core")
#: Blender ships numpy; a second copy in the extension would shadow Blender's own.
PROVIDED_BY_BLENDER = ("numpy",)
#: The Pythons of Blender 4.2-5.0 and of Blender 5.1 and later: every zip carries wheels for both.
PYTHONS = ("3.11", "3.13")
#: The numpy that the Blenders of each Python ship (what bpy 5.0.1 and bpy 5.3.1 require): the
#: other wheels are resolved against it, and it is not bundled.
BLENDER_NUMPY = {"3.11": "numpy>=1.26,<2", "3.13": "numpy>=2.2,<3"}
#: The first Blender known to install only the listed wheels of its own Python. Blender 4.2.0's
#: wheel filter ignores the Python tag (its wheel manager then keeps the cp313 copy of a name) and
#: skips macOS universal2 wheels; bpy 4.2.13 (the next 4.2 on PyPI) to 5.3.1 check both
#: (bl_pkg/bl_extension_ops.py, `_extensions_wheel_filter_for_this_system`). No maximum: Blender
#: reads the Python versions from the wheel names and refuses the zip under any other Python.
BLENDER_VERSION_MIN = "4.2.13"
#: manylinux tags a Linux x86_64 Blender (glibc >= 2.28) can load, newest first.
LINUX_X64 = ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_26_x86_64", "manylinux_2_17_x86_64",
             "manylinux2014_x86_64", "manylinux_2_5_x86_64", "manylinux1_x86_64", "linux_x86_64")
#: OCP's wheels (the `step` extra) are built for glibc 2.31 and later only, so a zip with
#: STEP export accepts those tags too, and needs a Linux with glibc >= 2.31.
STEP_LINUX_X64 = ("manylinux_2_31_x86_64", "manylinux_2_30_x86_64", "manylinux_2_29_x86_64", *LINUX_X64)


class Platform(NamedTuple):
    """A platform as Blender names it: the wheel tags pip may pick for it, best first, and the
    environment markers of its Python (pip evaluates markers for the machine it runs on, so from
    Linux it would leave out a Windows-only dependency)."""

    tags: tuple[str, ...]
    markers: dict[str, str]


PLATFORMS = {
    "linux-x64": Platform(LINUX_X64, {"sys_platform": "linux", "platform_system": "Linux",
                                      "platform_machine": "x86_64", "os_name": "posix"}),
    "windows-x64": Platform(("win_amd64",), {"sys_platform": "win32", "platform_system": "Windows",
                                             "platform_machine": "AMD64", "os_name": "nt"}),
    # onnxruntime 1.30.0's arm64 wheels are macosx_14_0, so this zip needs macOS 14; pip expands
    # the tag to the older macosx_*_arm64 and universal2 ones. No macos-x64: onnxruntime has no
    # x86_64 macOS wheel after 1.23.2.
    "macos-arm64": Platform(("macosx_14_0_arm64",), {"sys_platform": "darwin", "platform_system": "Darwin",
                                                     "platform_machine": "arm64", "os_name": "posix"}),
}


def blender_ext_tool() -> Path:
    """Blender's extension CLI inside the installed bpy wheel (found without importing bpy)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("error: the bpy module is not installed; `pip install bpy==5.0.1` provides "
                         "Blender's extension tool")
    found = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise SystemExit(f"error: no blender_ext.py under {Path(spec.origin).parent}")
    return found[-1]


def requirements(python: str, *, with_step: bool = False) -> list[str]:
    """The core's pinned dependencies (and the `step` extra's), with numpy as Blender ships it for
    `python`: no torch, the extension runs the networks in ONNX Runtime."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    deps = project["dependencies"] + (project["optional-dependencies"]["step"] if with_step else [])
    return [BLENDER_NUMPY[python] if Requirement(d).name in PROVIDED_BY_BLENDER else d for d in deps]


def wheel_tags(platform: str, *, with_step: bool = False) -> tuple[str, ...]:
    """The platform tags pip may pick for `platform` (with OCP: newer glibc on Linux)."""
    return STEP_LINUX_X64 if with_step and platform == "linux-x64" else PLATFORMS[platform].tags


def needed(roots: list[Requirement], requires: dict[str, list[str]],
           markers: dict[str, str]) -> tuple[set[str], list[Requirement]]:
    """The distributions that `roots` need where the environment markers are `markers`, walking
    `requires` (each resolved distribution's Requires-Dist), and the requirements that none of
    them satisfies (pip left them out: their markers are false on the machine it runs on)."""
    todo, seen, names, missing = list(roots), set(), set(), []
    while todo:
        req = todo.pop()
        name = canonicalize_name(req.name)
        if (name, frozenset(req.extras)) in seen:
            continue
        seen.add((name, frozenset(req.extras)))
        if name not in requires:
            missing.append(req)
            continue
        names.add(name)
        for spec in requires[name]:
            dep = Requirement(spec)
            if dep.marker is None or any(dep.marker.evaluate({**markers, "extra": e}) for e in ("", *req.extras)):
                dep.marker = None
                todo.append(dep)
    return names, missing


def pip(*args: str) -> None:
    result = subprocess.run([sys.executable, "-m", "pip", *args, "--quiet"], capture_output=True, text=True)
    if result.returncode != 0:
        errors = [ln for ln in result.stderr.splitlines() if ln.startswith("ERROR")]
        raise SystemExit(f"error: pip {args[0]} failed\n" + "\n".join(errors))


def target(python: str, tags: tuple[str, ...]) -> list[str]:
    """pip's options for binary wheels for CPython `python` on a platform with `tags`."""
    return ["--only-binary=:all:", "--python-version", python, "--implementation", "cp",
            "--abi", f"cp{python.replace('.', '')}", *(arg for tag in tags for arg in ("--platform", tag))]


def resolve(reqs: list[str], python: str, platform: str, tags: tuple[str, ...]) -> list[str]:
    """The URLs of the wheels to bundle for CPython `python` on `platform`: everything `reqs` need
    under that platform's markers, except numpy (pip resolves from the index's metadata files)."""
    markers = {**PLATFORMS[platform].markers, "python_version": python, "python_full_version": f"{python}.0"}
    roots = [Requirement(r) for r in reqs]
    while True:
        with tempfile.TemporaryDirectory(prefix="recad-resolve-") as scratch:
            report = Path(scratch) / "report.json"
            pip("install", "--dry-run", "--target", str(Path(scratch) / "unused"),
                "--report", str(report), *target(python, tags), *map(str, roots))
            resolved = {canonicalize_name(item["metadata"]["name"]): item
                        for item in json.loads(report.read_text())["install"]}
        names, missing = needed(roots, {n: item["metadata"].get("requires_dist") or [] for n, item in resolved.items()},
                                markers)
        if not missing:
            return sorted(resolved[n]["download_info"]["url"] for n in names if n not in PROVIDED_BY_BLENDER)
        roots += missing


def download_wheels(reqs: list[str], python: str, platform: str, dest: Path, *, with_step: bool = False) -> list[Path]:
    """The wheels of `reqs` and their dependencies (except numpy) for CPython `python` on `platform`,
    in `dest`; a wheel already there (pure Python, or the stable ABI) is not downloaded again."""
    tags = wheel_tags(platform, with_step=with_step)
    urls = resolve(reqs, python, platform, tags)
    wheels = [dest / unquote(url.rsplit("/", 1)[-1]) for url in urls]
    if todo := [url for url, wheel in zip(urls, wheels) if not wheel.exists()]:
        pip("download", "--no-deps", "--dest", str(dest), *target(python, tags), *todo)
    return wheels


def manifest_with_wheels(text: str, wheels: list[str], platforms: list[str]) -> str:
    """The manifest with top-level `wheels` and `platforms` lists and the first Blender that picks
    the wheels of its own Python (these keys are replaced; they go before the first table)."""
    lines = [ln for ln in text.splitlines() if not ln.startswith(("blender_version_", "platforms", "wheels"))]
    first_table = next(i for i, ln in enumerate(lines) if ln.startswith("["))
    entry = [f'blender_version_min = "{BLENDER_VERSION_MIN}"', f"platforms = {json.dumps(platforms)}", "wheels = ["]
    entry += [f'  "./wheels/{w}",' for w in wheels] + ["]", ""]
    return "\n".join(lines[:first_table] + entry + lines[first_table:]) + "\n"


def stage(dest: Path, wheels: list[Path], platforms: list[str]) -> None:
    dest.mkdir()
    for name in EXTENSION_FILES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(src, dest / name)
    if wheels:
        (dest / "wheels").mkdir()
        for wheel in wheels:
            shutil.copy2(wheel, dest / "wheels" / wheel.name)
        text = (dest / "blender_manifest.toml").read_text()
        (dest / "blender_manifest.toml").write_text(manifest_with_wheels(text, [w.name for w in wheels], platforms))


def package(staging: Path, wheels: list[Path], platforms: list[str], target_zip: Path) -> Path:
    """Stage the extension with `wheels` for `platforms`, build `target_zip` and validate it."""
    stage(staging, sorted(set(wheels)), platforms)
    run_tool("build", "--source-dir", str(staging), "--output-filepath", str(target_zip))
    run_tool("validate", str(target_zip))
    return target_zip


def run_tool(*args: str) -> str:
    result = subprocess.run([sys.executable, str(blender_ext_tool()), *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"error: blender_ext.py {args[0]} failed:\n{result.stdout}{result.stderr}")
    return result.stdout


@overload
def build(out: Path, *, wheels: Literal[False], with_step: bool = ..., platforms: tuple[str, ...] = ...) -> Path: ...
@overload
def build(out: Path, *, wheels: Literal[True] = ..., with_step: bool = ...,
          platforms: tuple[str, ...] = ...) -> list[Path]: ...


def build(out: Path, *, wheels: bool = True, with_step: bool = False,
          platforms: tuple[str, ...] = tuple(PLATFORMS)) -> Path | list[Path]:
    """Build and validate one zip per platform with the wheels of both Pythons (`with_step`: OCP's
    too, for STEP export) and return their paths; `wheels=False`: the one zip without them."""
    if with_step and not wheels:
        raise SystemExit("error: --with-step bundles OCP's wheels; it cannot go with --no-wheels")
    if unknown := [p for p in platforms if p not in PLATFORMS]:
        raise SystemExit(f"error: no wheels are built for {', '.join(unknown)}; choose from {', '.join(PLATFORMS)}")
    version = tomllib.loads((ROOT / "blender_manifest.toml").read_text())["version"]
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="recad-ext-") as scratch:
        scratch = Path(scratch)
        if not wheels:
            return package(scratch / "recad", [], [], out / f"recad-{version}-nowheels.zip")
        (scratch / "download").mkdir()
        built = []
        for platform in platforms:
            found = [wheel for py in PYTHONS for wheel in download_wheels(
                requirements(py, with_step=with_step), py, platform, scratch / "download", with_step=with_step)]
            name = f"recad-{version}-{platform.replace('-', '_')}{'-step' if with_step else ''}.zip"
            built.append(package(scratch / platform, found, [platform], out / name))
    return built


def repository(directory: Path) -> Path:
    """Write the `index.json` of a static extensions repository over the zips in `directory`."""
    output = run_tool("server-generate", "--repo-dir", str(directory))
    if problems := [ln for ln in output.splitlines() if ln.startswith(("WARN", "ERROR"))]:
        raise SystemExit(f"error: the zips in {directory} do not make one repository (one zip per platform and "
                         "version: not both the plain and the -step zips, no nowheels zip):\n" + "\n".join(problems))
    return directory / "index.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="output folder (default dist/)")
    parser.add_argument("--platform", action="append", choices=PLATFORMS, dest="platforms",
                        help="build only this platform's zip (repeatable; default: every platform)")
    parser.add_argument("--no-wheels", action="store_true", help="one zip without the dependencies (for a "
                        "Blender whose Python already has them, and for the tests)")
    parser.add_argument("--with-step", action="store_true", help="bundle OCP (the step extra) too, so Export "
                        "Result offers STEP (on Linux it needs glibc >= 2.31)")
    parser.add_argument("--repo", type=Path, metavar="DIR", help="build the zips into DIR and write DIR/index.json, "
                        "a static extensions repository to host")
    args = parser.parse_args(argv)
    if args.no_wheels and (args.repo or args.platforms):
        parser.error("--no-wheels builds one zip for every platform, without a repository; "
                     "leave out --repo and --platform")
    if args.repo and args.out:
        parser.error("--repo DIR is where the zips go; leave out --out")
    out = args.repo or args.out or ROOT / "dist"
    platforms = tuple(dict.fromkeys(args.platforms or PLATFORMS))
    if args.no_wheels:
        paths = [build(out, wheels=False, with_step=args.with_step)]
    else:
        paths = build(out, with_step=args.with_step, platforms=platforms)
    for path in paths:
        print(f"{path} ({path.stat().st_size / 2**20:.1f} MiB)")
    if args.repo:
        print(f"{repository(args.repo)}: add its URL under Get Extensions > Repositories")
    return 0


if __name__ == "__main__":
    sys.exit(main())
