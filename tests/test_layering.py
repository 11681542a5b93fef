"""The arrows point down: `__init__.py -> operators -> recad_blender -> recad_core`.
recad_core imports without Blender, and no layer imports one above it."""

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
    importlib.import_module(name)
print(len(names))
"""


def test_every_recad_core_module_imports_with_bpy_unimportable():
    done = subprocess.run([sys.executable, "-c", _EVERY_CORE_MODULE_WITHOUT_BPY], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.split()[-1]) > 20  # the walk found the package's modules


def _imported(path: Path) -> set[str]:
    """Top-level package names a module imports, relative imports resolved from the repo root."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = path.relative_to(ROOT).parts[:-1]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                names.add(node.module.split(".")[0])
            else:
                base = package[: len(package) - node.level + 1]
                target = (*base, *(node.module.split(".") if node.module else ()))
                names.add(target[0] if target else "")
    return names


def test_layers_import_only_downwards():
    above = {"recad_core": {"recad_blender", "operators", "bpy"},
             "recad_blender": {"operators"}}
    for layer, forbidden in above.items():
        for path in (ROOT / layer).rglob("*.py"):
            assert not (_imported(path) & forbidden), f"{path.relative_to(ROOT)} imports {_imported(path) & forbidden}"
