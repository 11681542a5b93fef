"""Headless Blender (the bpy module) for the extension tests.

bpy can be imported once per process and keeps global state, so every extension test runs
in this one process: the user folders point at a private temporary directory (before bpy
is imported), the extension zip is built with Blender's own tool and installed and enabled
the way a user does it, and each test starts from an emptied scene."""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

USER = tempfile.mkdtemp(prefix="recad-blender-user-")
os.environ.setdefault("BLENDER_USER_RESOURCES", USER)
atexit.register(shutil.rmtree, USER, ignore_errors=True)  # the installed extension, 53 MB a session

bpy = pytest.importorskip("bpy", reason="the extension tests need the bpy module (pip install bpy==5.0.1)")
import addon_utils  # noqa: E402  (Blender's, importable once bpy is)

ROOT = Path(__file__).resolve().parent.parent
PKG = "bl_ext.user_default.recad"
BUILD = [sys.executable, str(ROOT / "scripts" / "build_extension.py")]


#: Every operator the extension registers (bpy.ops.recad.<name>).
OPERATORS = ("add_extrusion_box", "generate", "generate_from_boxes", "autocomplete", "edit_sketch",
             "apply_sketch_edit", "finish_sketch_edit", "interpolate", "export")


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
    if bpy.context.mode != "OBJECT" and bpy.context.active_object is not None:
        bpy.ops.object.mode_set(mode="OBJECT")  # a canvas left in Texture Paint
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.images, bpy.data.cameras,
                       bpy.data.materials, bpy.data.collections):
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


def canvases() -> list:
    return [o for o in bpy.data.objects if o.recad.role == "CANVAS"]


def uv_at(canvas, point) -> tuple[float, float]:
    """The UV of a world point on the canvas, read from its mesh (corner positions and the
    UV map), the way a brush stroke finds the pixel under it."""
    import numpy as np

    local = np.linalg.inv(np.array(canvas.matrix_world)) @ np.append(point, 1.0)
    mesh = canvas.data
    uvs = mesh.uv_layers.active.data
    for poly in mesh.polygons:
        loops = list(poly.loop_indices)
        for a, b in zip(loops[1:], loops[2:]):  # the polygon as a triangle fan
            tri = [loops[0], a, b]
            corners = np.array([mesh.vertices[mesh.loops[i].vertex_index].co for i in tri])
            edges = np.stack([corners[1] - corners[0], corners[2] - corners[0]], axis=1)
            weights, *_ = np.linalg.lstsq(edges, local[:3] - corners[0], rcond=None)
            bary = np.array([1.0 - weights.sum(), *weights])
            if (bary >= -1e-9).all():
                uv = bary @ np.array([uvs[i].uv for i in tri])
                return float(uv[0]), float(uv[1])
    raise AssertionError(f"{tuple(point)} is not on {canvas.name}")


def paint_disc(image, uv, radius_px: float, value: float) -> None:
    """A disc of grey `value` (0 black: empty, 1 white: material) centred on the image pixel
    at `uv`, as a brush stroke leaves it (Blender's pixel rows run bottom-up, like v)."""
    import numpy as np

    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(h, w, 4)
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    px[(xx - uv[0] * w) ** 2 + (yy - uv[1] * h) ** 2 <= radius_px ** 2, :3] = value
    image.pixels.foreach_set(px.ravel())


def fill(image, value: float) -> None:
    """The whole image in grey `value`, as a fill stroke leaves it."""
    import numpy as np

    px = np.full(len(image.pixels), value, np.float32)
    px[3::4] = 1.0
    image.pixels.foreach_set(px)


def inside(mesh, points):
    """Which points a closed triangle mesh contains, by the generalized winding number (the
    sum of the solid angles its triangles subtend; trimesh's `contains` needs rtree, which
    the project does not install)."""
    import numpy as np

    tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]  # (F, 3, 3)
    out = []
    for p in np.atleast_2d(points):
        a, b, c = (tris[:, k] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        div = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
               + np.einsum("ij,ij->i", c, a) * lb)
        out.append(abs(np.arctan2(det, div).sum() * 2.0 / (4.0 * np.pi)) > 0.5)
    return np.array(out)


class FakeLayout:
    """Records what a panel draws (a real UI layout exists only with a window)."""

    def __init__(self, log: list):
        self.log = log

    def label(self, text="", icon="NONE"):
        self.log.append(("label", text))

    def operator(self, idname, text="", icon="NONE"):
        self.log.append(("operator", idname))
        return type("Props", (), {})()

    def prop(self, data, name, **kw):
        self.log.append(("prop", name))

    def box(self):
        return self

    row = column = lambda self, **kw: self


def draw_panel(context) -> list:
    """What the RECAD panel draws for `context` (its active object), as (kind, name) pairs."""
    panel = bpy.types.VIEW3D_PT_recad
    log: list = []
    fake = type("Panel", (), {"layout": FakeLayout(log), "_draw_box": staticmethod(panel._draw_box),
                              "_draw_result": staticmethod(panel._draw_result)})()
    panel.draw(fake, context)
    return log
