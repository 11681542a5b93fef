"""Build the RECAD Blender extension zip with Blender's own extension tool.

The tool (`blender_ext.py`) ships inside the bpy wheel and needs only the standard library,
so no Blender executable is needed. The extension's files are staged into a scratch folder
with the Python dependencies downloaded as wheels for the target Python, the wheel list is
written into the staged manifest with the range of Blender versions whose Python the wheels
are built for, and the zip is built and then validated.

    python scripts/build_extension.py                 # dist/recad-<version>-linux_x64-py311.zip
    python scripts/build_extension.py --with-step     # ...-py311-step.zip: also OCP, for STEP export
    python scripts/build_extension.py --no-wheels     # dist/recad-<version>-nowheels.zip
    python scripts/build_extension.py --python 3.13   # ...-py313.zip, for Blender 5.1 and later
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: What the installed extension consists of (everything else in the repo stays out).
EXTENSION_FILES = ("blender_manifest.toml", "__init__.py", "LICENSE", "recad_blender", "operators", "recad_core")
#: Blender ships numpy; a second copy in the extension would shadow Blender's own.
PROVIDED_BY_BLENDER = ("numpy",)
#: The Blender versions that run each CPython, as the manifest's range: from the first that
#: runs it to the first that does not (None: no Blender has moved past it yet). A zip with
#: wheels for one Python must not install into a Blender whose Python cannot load them.
BLENDERS_BY_PYTHON = {"3.11": ("4.2.0", "5.1.0"), "3.13": ("5.1.0", None)}
#: manylinux tags a Linux x86_64 Blender (glibc >= 2.28) can load, newest first.
LINUX_X64 = ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_26_x86_64", "manylinux_2_17_x86_64",
             "manylinux2014_x86_64", "manylinux_2_5_x86_64", "manylinux1_x86_64", "linux_x86_64")
#: OCP's wheels (the `step` extra) are built for glibc 2.31 and later only, so a zip with
#: STEP export accepts those tags too, and needs a Linux with glibc >= 2.31.
STEP_LINUX_X64 = ("manylinux_2_31_x86_64", "manylinux_2_30_x86_64", "manylinux_2_29_x86_64", *LINUX_X64)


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
    """The core's pinned dependencies (and the `step` extra's): no torch, the extension runs
    the networks in ONNX Runtime."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    deps = project["dependencies"] + (project["optional-dependencies"]["step"] if with_step else [])
    out = []
    for dep in deps:
        name = dep.split("==")[0].strip().lower()
        if name in PROVIDED_BY_BLENDER and python != "3.11":
            out.append(name)  # resolved only to satisfy the others, then left out; the pin is 3.11's
        else:
            out.append(dep)
    return out


def download_wheels(reqs: list[str], python: str, dest: Path, platforms: tuple[str, ...] = LINUX_X64) -> list[Path]:
    """Binary wheels of `reqs` and their dependencies for CPython `python` on Linux x86_64."""
    tag = python.replace(".", "")
    cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--only-binary=:all:", "--dest", str(dest),
           "--python-version", python, "--implementation", "cp", "--abi", f"cp{tag}"]
    for platform in platforms:
        cmd += ["--platform", platform]
    result = subprocess.run(cmd + reqs, capture_output=True, text=True)
    if result.returncode != 0:
        errors = [ln for ln in result.stderr.splitlines() if ln.startswith("ERROR")]
        raise SystemExit("error: pip could not download the wheels\n" + "\n".join(errors))
    return sorted(p for p in dest.glob("*.whl") if p.name.split("-")[0].lower() not in PROVIDED_BY_BLENDER)


def manifest_with_wheels(text: str, wheels: list[str], python: str) -> str:
    """The manifest with a top-level `wheels` list and the Blender versions whose Python is
    `python` (the version keys are replaced; the new keys go before the first table)."""
    first, past = BLENDERS_BY_PYTHON[python]
    lines = [ln for ln in text.splitlines() if not ln.startswith(("blender_version_min", "blender_version_max"))]
    first_table = next(i for i, ln in enumerate(lines) if ln.startswith("["))
    entry = [f'blender_version_min = "{first}"']
    if past is not None:
        entry.append(f'blender_version_max = "{past}"  # the first Blender whose Python the wheels do not match')
    entry += ["wheels = ["] + [f'  "./wheels/{w}",' for w in wheels] + ["]", ""]
    return "\n".join(lines[:first_table] + entry + lines[first_table:]) + "\n"


def stage(dest: Path, wheels: list[Path], python: str) -> None:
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
        (dest / "blender_manifest.toml").write_text(manifest_with_wheels(text, [w.name for w in wheels], python))


def run_tool(*args: str) -> None:
    result = subprocess.run([sys.executable, str(blender_ext_tool()), *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"error: blender_ext.py {args[0]} failed:\n{result.stdout}{result.stderr}")


def build(out: Path, *, python: str = "3.11", wheels: bool = True, with_step: bool = False) -> Path:
    """Build and validate the zip (`with_step`: OCP's wheels too, for STEP export); returns
    its path."""
    if wheels and python not in BLENDERS_BY_PYTHON:
        raise SystemExit(f"error: no known Blender runs Python {python}; choose {', '.join(BLENDERS_BY_PYTHON)}")
    if with_step and not wheels:
        raise SystemExit("error: --with-step bundles OCP's wheels; it cannot go with --no-wheels")
    version = tomllib.loads((ROOT / "blender_manifest.toml").read_text())["version"]
    out.mkdir(parents=True, exist_ok=True)
    suffix = (f"linux_x64-py{python.replace('.', '')}" + ("-step" if with_step else "")) if wheels else "nowheels"
    target = out / f"recad-{version}-{suffix}.zip"
    with tempfile.TemporaryDirectory(prefix="recad-ext-") as scratch:
        scratch = Path(scratch)
        found: list[Path] = []
        if wheels:
            (scratch / "download").mkdir()
            found = download_wheels(requirements(python, with_step=with_step), python, scratch / "download",
                                    STEP_LINUX_X64 if with_step else LINUX_X64)
        (scratch / "recad").mkdir()
        stage(scratch / "recad", found, python)
        run_tool("build", "--source-dir", str(scratch / "recad"), "--output-filepath", str(target))
    run_tool("validate", str(target))
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "dist", help="output folder (default dist/)")
    parser.add_argument("--python", default="3.11", help="Blender's Python: 3.11 for Blender 4.2-5.0 "
                        "(tested), 3.13 for Blender 5.1+")
    parser.add_argument("--no-wheels", action="store_true", help="leave the dependencies out (for a "
                        "Blender whose Python already has them, and for the tests)")
    parser.add_argument("--with-step", action="store_true", help="bundle OCP (the step extra) too, so Export "
                        "Result offers STEP (about 68 MB more; needs glibc >= 2.31)")
    args = parser.parse_args(argv)
    path = build(args.out, python=args.python, wheels=not args.no_wheels, with_step=args.with_step)
    print(f"{path} ({path.stat().st_size / 2**20:.1f} MiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
