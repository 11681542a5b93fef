"""Painting a sketch in the 3D viewport: Edit Sketch puts a canvas on the extrusion's sketch
face, the canvas's UV map ties every point of the face to a pixel of the sketch image (in the
face's proportions), and Apply Sketch Edit builds what was painted. Brush strokes cannot run
headless (the paint operators need a window and a GPU), so these write the pixels a stroke
would, found through the canvas's UV map."""

from __future__ import annotations

import importlib
import logging
import os
import shutil
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from bpy_session import (PKG, add_box, add_table, blender, bpy, canvases, draw_panel, extension_zip,  # noqa: F401
                         fill, inside, installed, paint_disc, results, uv_at, world_bounds)

#: Where the canvas may float above the face: outside the solid, yet on it to the eye.
MOST_OFFSET = 1e-3 * 120


def table_top():
    add_table()
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    (result,) = results()
    return result, next(c for c in result.children if c.recad.order == 0)


def result_mesh(result) -> trimesh.Trimesh:
    """The result object's mesh in world space."""
    result.data.calc_loop_triangles()
    verts = np.empty(len(result.data.vertices) * 3)
    result.data.vertices.foreach_get("co", verts)
    tris = np.empty(len(result.data.loop_triangles) * 3, np.int64)
    result.data.loop_triangles.foreach_get("vertices", tris)
    mesh = trimesh.Trimesh(verts.reshape(-1, 3), tris.reshape(-1, 3), process=False)
    return mesh.apply_transform(np.array(result.matrix_world))


def world(obj, point) -> np.ndarray:
    return (np.array(obj.matrix_world) @ np.append(point, 1.0))[:3]


def painted_box(location, size, **kw):
    """One box filled by Generate from Boxes, with Edit Sketch's canvas on its extrusion:
    (result, extrusion, canvas)."""
    add_box(location, size, **kw)
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    (result,) = results()
    (extrusion,) = result.children
    assert bpy.ops.recad.edit_sketch(extrusion=extrusion.name) == {"FINISHED"}
    (canvas,) = canvases()
    return result, extrusion, canvas


def test_edit_sketch_lays_a_paintable_canvas_on_the_sketch_face(blender):
    result, top = table_top()
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    (canvas,) = canvases()
    assert canvas.parent == top and canvas.recad.sketch == top.recad.sketch
    lo, hi = world_bounds(canvas)
    np.testing.assert_allclose(lo[:2], [0.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(hi[:2], [120.0, 80.0], atol=1e-3)
    assert 75.0 < lo[2] == hi[2] < 75.0 + MOST_OFFSET  # a hair above the table top
    assert len(canvas.data.uv_layers) == 1
    assert np.allclose(uv_at(canvas, (0.0, 0.0, hi[2])), (0.0, 0.0), atol=1e-6)
    assert np.allclose(uv_at(canvas, (120.0, 80.0, hi[2])), (1.0, 1.0), atol=1e-6)
    assert np.allclose(uv_at(canvas, (30.0, 60.0, hi[2])), (0.25, 0.75), atol=1e-6)  # u right, v up
    image = top.recad.sketch
    assert tuple(image.size) == (256, 171)  # the 120 x 80 face's proportions, longer side 256
    nodes = canvas.active_material.node_tree.nodes
    assert nodes.active.type == "TEX_IMAGE" and nodes.active.image == image
    assert {n.type for n in nodes} == {"TEX_IMAGE", "EMISSION", "OUTPUT_MATERIAL"}  # unlit
    assert bpy.context.mode == "PAINT_TEXTURE" and bpy.context.active_object == canvas
    paint = bpy.context.scene.tool_settings.image_paint
    assert paint.mode == "IMAGE" and paint.canvas == image
    colours = paint.unified_paint_settings
    assert colours.use_unified_color
    assert tuple(colours.color) == (1.0, 1.0, 1.0) and tuple(colours.secondary_color) == (0.0, 0.0, 0.0)
    views = [a.spaces.active for a in bpy.context.screen.areas if a.type == "VIEW_3D"]
    assert views and all(v.shading.color_type == "TEXTURE" for v in views)
    assert result.visible_get()  # the rest of the part stays in view around the canvas
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    assert canvases() == [canvas]  # again: the same canvas
    panel = draw_panel(SimpleNamespace(active_object=canvas))  # while painting, the panel shows its result
    assert panel.count(("operator", "recad.apply_sketch_edit")) == 5
    assert panel.count(("operator", "recad.finish_sketch_edit")) == 1  # Done, for the extrusion being painted


def test_a_disc_painted_through_the_uv_map_is_cut_from_the_exported_part(blender, tmp_path):
    result, top = table_top()
    result.location = (200.0, -50.0, 10.0)
    bpy.context.view_layer.update()
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    (canvas,) = canvases()
    image = top.recad.sketch
    fill(image, 1.0)
    p = world(result, (40.0, 30.0, 75.0))  # on the table top's face
    radius = 8.0  # cm
    paint_disc(image, uv_at(canvas, p + [0.0, 0.0, MOST_OFFSET / 2]), radius / 120.0 * image.size[0], 0.0)
    assert bpy.ops.recad.apply_sketch_edit() == {"FINISHED"}  # the active canvas names its extrusion
    assert canvases() == [canvas] and bpy.context.mode == "PAINT_TEXTURE"  # left for more strokes
    path = tmp_path / "table.stl"
    assert bpy.ops.recad.export(filepath=str(path), format="STL") == {"FINISHED"}
    mesh = trimesh.load(path, force="mesh")
    down = np.array([0.0, 0.0, -2.5])  # halfway through the 5 cm top
    inside_disc = [p + down, p + down + [0.6 * radius, 0.0, 0.0], p + down + [0.0, -0.6 * radius, 0.0]]
    untouched = [p + down + [1.5 * radius, 0.0, 0.0], p + down + [0.0, 1.5 * radius, 0.0],
                 world(result, (100.0, 60.0, 72.5)), world(result, (10.0, 70.0, 72.5))]
    assert not inside(mesh, inside_disc).any()
    assert inside(mesh, untouched).all()


@pytest.mark.parametrize("direction", ["X", "Y", "Z"])
def test_on_every_direction_a_stroke_cuts_the_part_where_it_was_painted_never_mirrored(blender, direction):
    axis = "XYZ".index(direction)
    size = np.array([3.0, 2.0, 2.5])
    result, extrusion, canvas = painted_box((0.0, 0.0, 0.0), tuple(size), direction=direction)
    image = extrusion.recad.sketch
    fill(image, 1.0)
    p = np.zeros(3)
    p[axis] = size[axis] / 2  # on the +direction face ...
    across = [a for a in range(3) if a != axis]
    p[across] = 0.25 * size[across]  # ... off its centre in both face directions
    paint_disc(image, uv_at(canvas, p), 0.15 * max(image.size), 0.0)
    assert bpy.ops.recad.apply_sketch_edit() == {"FINISHED"}
    mesh = result_mesh(result)
    below = -0.25 * size[axis] * np.eye(3)[axis]
    mirrored = [p * np.where(np.arange(3) == a, -1.0, 1.0) for a in across] + [p * np.where(np.arange(3) == axis, 1, -1)]
    assert not inside(mesh, [p + below]).any()
    assert inside(mesh, [m + below for m in mirrored]).all()


def test_a_circle_painted_on_a_two_to_one_face_comes_back_round(blender):
    result, extrusion, canvas = painted_box((0.0, 0.0, 0.5), (4.0, 2.0, 1.0))
    image = extrusion.recad.sketch
    assert tuple(image.size) == (256, 128)
    fill(image, 0.0)
    top = world_bounds(canvas)[1][2]
    paint_disc(image, uv_at(canvas, (0.5, -0.2, top)), 40.0, 1.0)
    assert bpy.ops.recad.apply_sketch_edit() == {"FINISHED"}
    lo, hi = world_bounds(result)
    width, depth = (hi - lo)[:2]
    assert width == pytest.approx(depth, rel=0.05)
    assert width == pytest.approx(2 * 40.0 / 256 * 4.0, rel=0.05)
    np.testing.assert_allclose((lo + hi)[:2] / 2, (0.5, -0.2), atol=0.05)


def test_done_puts_the_canvas_away_and_keeps_the_sketch(blender):
    result, top = table_top()
    (view,) = [a.spaces.active for a in bpy.context.screen.areas if a.type == "VIEW_3D"]
    view.shading.type, view.shading.color_type = "WIREFRAME", "OBJECT"
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    assert (view.shading.type, view.shading.color_type) == ("SOLID", "TEXTURE")
    (canvas,) = canvases()
    mesh, material = canvas.data.name, canvas.active_material.name
    paint_disc(top.recad.sketch, (0.5, 0.5), 10.0, 0.0)  # a stroke not applied yet
    assert bpy.ops.recad.finish_sketch_edit() == {"FINISHED"}
    assert not canvases() and bpy.context.mode == "OBJECT" and bpy.context.active_object == result
    assert (view.shading.type, view.shading.color_type) == ("WIREFRAME", "OBJECT")  # the viewport as it was
    assert mesh not in bpy.data.meshes and material not in bpy.data.materials
    assert top.recad.sketch.name in bpy.data.images and top.recad.sketch.packed_file is not None
    with pytest.raises(RuntimeError, match="no canvas"):
        bpy.ops.recad.finish_sketch_edit(extrusion=top.name)
    view.shading.type, view.shading.color_type = "SOLID", "MATERIAL"  # the factory viewport, for the next tests


def test_regenerating_removes_the_canvases_with_their_results(blender):
    _, top = table_top()
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    assert bpy.ops.recad.generate_from_boxes(seed=1) == {"FINISHED"}
    assert not canvases() and not bpy.data.materials


def test_a_recad_bug_is_logged_with_its_traceback_and_leaves_no_half_built_canvas(blender, monkeypatch, caplog):
    _, top = table_top()
    edit = sys.modules[f"{PKG}.operators.edit_sketch"]

    def broken(context, canvas):
        raise TypeError("a bug")

    monkeypatch.setattr(edit, "start_painting", broken)
    with caplog.at_level(logging.ERROR, logger="recad"), \
            pytest.raises(RuntimeError, match=r"RECAD internal error in Edit Sketch \(TypeError: a bug\)"):
        bpy.ops.recad.edit_sketch(extrusion=top.name)
    (record,) = [r for r in caplog.records if r.name == "recad"]
    assert record.exc_info is not None and "recad.edit_sketch" in record.getMessage()
    assert not canvases() and not bpy.data.materials


def test_the_canvas_renders_with_its_painted_sketch_in_workbench_textured_shading(blender, tmp_path):
    """The picture of docs/blender.md (written there when RECAD_DOCS_PICTURES names a folder)."""
    result, top = table_top()
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    (canvas,) = canvases()
    image = top.recad.sketch
    paint_disc(image, uv_at(canvas, world(result, (40.0, 40.0, 75.0 + MOST_OFFSET / 2))), 20.0, 0.0)
    paint_disc(image, uv_at(canvas, world(result, (85.0, 40.0, 75.0 + MOST_OFFSET / 2))), 12.0, 0.0)
    render_preview = importlib.import_module(f"{PKG}.recad_blender.render_preview")
    path = render_preview.render([result, canvas], tmp_path / "canvas.png", textured=True)
    picture = bpy.data.images.load(str(path))
    px = np.empty(len(picture.pixels), np.float32)
    picture.pixels.foreach_get(px)
    rgb = px.reshape(-1, 4)[:, :3]
    assert (rgb.max(axis=1) < 0.1).mean() > 0.005  # the black discs (the background is mid-grey)
    if os.environ.get("RECAD_DOCS_PICTURES"):
        shutil.copy(path, os.path.join(os.environ["RECAD_DOCS_PICTURES"], "blender-canvas.png"))


def test_a_saved_blend_keeps_the_canvas_and_what_was_painted(blender, tmp_path):
    _, top = table_top()
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    paint_disc(top.recad.sketch, (0.5, 0.5), 20.0, 0.0)
    painted = np.empty(len(top.recad.sketch.pixels), np.float32)
    top.recad.sketch.pixels.foreach_get(painted)
    path = tmp_path / "painting.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    (canvas,) = canvases()
    assert canvas.parent.recad.role == "EXTRUSION" and len(canvas.data.uv_layers) == 1
    image = canvas.active_material.node_tree.nodes.active.image
    assert image == canvas.recad.sketch == canvas.parent.recad.sketch
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    np.testing.assert_allclose(pixels, painted, atol=1 / 255)
