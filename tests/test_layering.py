"""The arrows point down: `__init__.py -> operators -> recad_blender -> recad_core`.
recad_core imports without Blender, and no layer imports one above it; inside recad_core,
each room imports only the rooms below it (`ROOMS`)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_EVERY_CORE_MODULE_WITHOUT_BPY = """
import importlib, importlib.abc, pkgutil, sys

class NoBlender(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "bpy" or name.startswith(("bpy.", "bpy_extras", "mathutils")):
            raise ImportError(f"recad_core must not import {name}")
        return None

sys.meta_path.insert(0, NoBlender())
import recad_core
names = [m.name for m in pkgutil.walk_packages(recad_core.__path__, "recad_core.")]
for name in names:
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as exc:  # training and the torch backend, without the torch extra
        if exc.name.partition(".")[0] not in ("torch", "diffusers", "onnx"):
            raise
print(len(names))
"""


def test_every_recad_core_module_imports_with_bpy_unimportable():
    done = subprocess.run([sys.executable, "-c", _EVERY_CORE_MODULE_WITHOUT_BPY], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.split()[-1]) > 20  # the walk found the package's modules


def _imported_modules(path: Path) -> set[tuple[str, ...]]:
    """The dotted names (as tuples) a module imports, relative imports resolved from the repo
    root; `from X import a` counts as X.a, so importing a module through its package counts."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = path.relative_to(ROOT).parts[:-1]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(tuple(alias.name.split(".")) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                target = tuple(node.module.split("."))
            else:
                base = package[: len(package) - node.level + 1]
                target = (*base, *(node.module.split(".") if node.module else ()))
            names.update((*target, alias.name) for alias in node.names)
    return names


def _imported(path: Path) -> set[str]:
    """Top-level package names a module imports."""
    return {name[0] for name in _imported_modules(path) if name}


def test_layers_import_only_downwards():
    above = {"recad_core": {"recad_blender", "operators", "bpy"},
             "recad_blender": {"operators"}}
    for layer, forbidden in above.items():
        for path in (ROOT / layer).rglob("*.py"):
            assert not (_imported(path) & forbidden), f"{path.relative_to(ROOT)} imports {_imported(path) & forbidden}"


#: recad_core's rooms and the rooms each may import (the base modules are everyone's).
BASE = {"errors", "extras", "defaults", "fields", "fileio", "hardware"}
ROOMS = {
    "options": {"part"},
    "part": set(),
    "geometry": {"part"},
    "data": {"part", "geometry"},
    "generation": {"options", "part", "geometry"},
    "training": {"options", "part", "geometry", "data", "generation"},
    "evaluation": {"options", "part", "geometry", "data", "generation"},
    "batch": {"options", "part", "geometry", "data", "generation"},
    "commands": {"options", "part", "geometry", "data", "generation", "training", "evaluation", "batch"},
    "cli": {"commands"},
    "__main__": {"cli"},
}


def _room(path: Path) -> str:
    rel = path.relative_to(ROOT / "recad_core")
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def test_every_core_module_lives_in_a_known_room():
    rooms = {_room(p) for p in (ROOT / "recad_core").rglob("*.py")}
    assert rooms <= set(ROOMS) | BASE | {"__init__"}, rooms - set(ROOMS) - BASE


def test_core_rooms_import_only_the_rooms_below_them():
    for path in (ROOT / "recad_core").rglob("*.py"):
        room = _room(path)
        allowed = BASE if room in BASE else ROOMS.get(room, set()) | BASE | {room}
        used = {name[1] for name in _imported_modules(path) if len(name) > 1 and name[0] == "recad_core"}
        assert used <= allowed | {"__version__"}, f"{path.relative_to(ROOT)} ({room}) imports {used - allowed}"

