"""Headless Blender (the bpy module) for the extension tests.

bpy can be imported once per process and keeps global state, so every extension test runs
in this one process: the user folders point at a private temporary directory (before bpy
is imported), the extension zip is built with Blender's own tool and installed and enabled
the way a user does it, and each test starts from an emptied scene."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

USER = tempfile.mkdtemp(prefix="recad-blender-user-")
os.environ.setdefault("BLENDER_USER_RESOURCES", USER)

bpy = pytest.importorskip("bpy", reason="the extension tests need the bpy module (pip install bpy==5.0.1)")
import addon_utils  # noqa: E402  (Blender's, importable once bpy is)

ROOT = Path(__file__).resolve().parent.parent
PKG = "bl_ext.user_default.recad"
BUILD = [sys.executable, str(ROOT / "scripts" / "build_extension.py")]


def build_zip(out: Path, *args: str) -> Path:
    done = subprocess.run([*BUILD, "--out", str(out), *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return Path(done.stdout.split(" (")[0])


def enabled() -> bool:
    return PKG in bpy.context.preferences.addons


def package():
    return sys.modules[PKG]


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory) -> Path:
    return build_zip(tmp_path_factory.mktemp("dist"), "--no-wheels")


@pytest.fixture(scope="session")
def installed(extension_zip: Path) -> str:
    """The zip installed into the user repository and enabled (checked: the operator says
    FINISHED even for some failed installs)."""
    bpy.ops.extensions.package_install_files(filepath=str(extension_zip), repo="user_default",
                                             enable_on_install=True)
    assert enabled(), "the extension did not enable after installing"
    return PKG


def clear_scene() -> None:
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.images, bpy.data.cameras,
                       bpy.data.collections):
        for item in list(collection):
            collection.remove(item)
    bpy.context.scene.cursor.location = (0.0, 0.0, 0.0)


@pytest.fixture
def blender(installed: str, one_torch_thread):
    """bpy with the extension enabled and an empty scene."""
    if not enabled():
        addon_utils.enable(PKG, default_set=True)
    assert enabled()
    clear_scene()
    yield bpy
    clear_scene()


def add_box(location, size, direction="Z", op="UNION"):
    assert bpy.ops.recad.add_extrusion_box(location=location, size=size, direction=direction, op=op) == {"FINISHED"}
    return bpy.context.active_object


def layout_boxes(path: Path) -> list[tuple[tuple, tuple]]:
    """(centre, size) of each box of a JSON box layout."""
    import json

    return [(tuple((a + b) / 2 for a, b in zip(box["min"], box["max"])),
             tuple(b - a for a, b in zip(box["min"], box["max"]))) for box in json.loads(path.read_text())]


#: The example table in centimetres: a 120 x 80 x 5 top on four 6 x 6 x 71 legs.
TABLE = layout_boxes(ROOT / "examples" / "table_boxes.json")


def add_table() -> list:
    return [add_box(loc, size) for loc, size in TABLE]


def results() -> list:
    return [o for o in bpy.data.objects if o.recad.role == "RESULT"]


def world_bounds(obj):
    import numpy as np

    verts = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", verts)
    verts = verts.reshape(-1, 3) @ np.array(obj.matrix_world)[:3, :3].T + np.array(obj.matrix_world)[:3, 3]
    return verts.min(axis=0), verts.max(axis=0)


def mesh_manifold(obj):
    """The object's mesh as a manifold3d solid (status NoError only for a closed 2-manifold)."""
    import numpy as np
    from manifold3d import Manifold, Mesh

    obj.data.calc_loop_triangles()
    verts = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", verts)
    tris = np.empty(len(obj.data.loop_triangles) * 3, np.int32)
    obj.data.loop_triangles.foreach_get("vertices", tris)
    return Manifold(Mesh(verts.reshape(-1, 3), tris.reshape(-1, 3).astype(np.uint32)))
