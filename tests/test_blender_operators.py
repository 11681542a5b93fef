"""Every operator driven through bpy.ops, as scripts and batch users call them. Paint
operators and undo do not run headless, so a painted edit is written as pixels."""

from __future__ import annotations

import dataclasses
import importlib
import json

import numpy as np
import pytest
import trimesh
from recad_core.part.sketch import Sketch
from bpy_session import (PKG, TABLE, add_box, add_table, blender, bpy, installed, extension_zip,  # noqa: F401
                         mesh_manifold, results, world_bounds)


def scene_state() -> dict:
    return {o.name: (o.recad.role, o.recad.model, tuple(o.location)) for o in bpy.data.objects}


def table_result():
    add_table()
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    (result,) = results()
    return result


def test_add_extrusion_box_makes_a_tagged_cube_empty_at_the_cursor(blender):
    bpy.context.scene.cursor.location = (1.0, 2.0, 3.0)
    assert bpy.ops.recad.add_extrusion_box(size=(2.0, 4.0, 1.0), direction="X", op="SUBTRACT") == {"FINISHED"}
    box = bpy.context.active_object
    assert (box.type, box.empty_display_type, box.recad.role) == ("EMPTY", "CUBE", "BOX")
    assert (box.recad.direction, box.recad.op, box.recad.order) == ("X", "SUBTRACT", 0)
    bpy.context.view_layer.update()
    lo, hi = np.array(box.matrix_world)[:3, 3] - np.array(box.scale), np.array(box.matrix_world)[:3, 3] + box.scale
    np.testing.assert_allclose(lo, [0.0, 0.0, 2.5])
    np.testing.assert_allclose(hi, [2.0, 4.0, 3.5])
    assert add_box((0, 0, 0), (1, 1, 1)).recad.order == 1


def test_a_five_box_table_gives_five_extrusions_inside_their_boxes_and_a_manifold(blender):
    result = table_result()
    children = sorted(result.children, key=lambda c: c.recad.order)
    assert [c.recad.role for c in children] == ["EXTRUSION"] * 5
    assert all(c.hide_viewport and c.hide_render for c in children)
    for child, (centre, size) in zip(children, TABLE):
        lo, hi = world_bounds(child)
        tol = 1e-3 * 120
        assert (lo >= np.subtract(centre, np.divide(size, 2)) - tol).all(), child.name
        assert (hi <= np.add(centre, np.divide(size, 2)) + tol).all(), child.name
        assert child.recad.sketch is not None and child.recad.sketch.packed_file is not None
    solid = mesh_manifold(result)
    assert solid.status().name == "NoError" and solid.volume() > 0
    lo, hi = world_bounds(result)
    assert (lo >= -0.12).all() and (hi <= np.array([120.0, 80.0, 75.0]) + 0.12).all()


def test_regenerating_replaces_only_recad_objects(blender):
    mine = bpy.data.objects.new("my part", bpy.data.meshes.new("my mesh"))
    bpy.context.scene.collection.objects.link(mine)
    my_image = bpy.data.images.new("my image", 8, 8)
    my_image.use_fake_user = True
    first = table_result()
    first_name = first.name
    assert bpy.ops.recad.generate_from_boxes(seed=1) == {"FINISHED"}
    assert len(results()) == 1
    assert len([o for o in bpy.data.objects if o.recad.role == "EXTRUSION"]) == 5
    assert len(bpy.data.images) == 6 and "my image" in bpy.data.images
    assert "my part" in bpy.data.objects and "my mesh" in bpy.data.meshes
    assert len([o for o in bpy.data.objects if o.recad.role == "BOX"]) == 5
    assert results()[0].name == first_name  # the old one went first, so its name is free again
    assert bpy.ops.recad.generate_from_boxes(seed=2, replace=False) == {"FINISHED"}
    assert len(results()) == 2


def _paint_disc(image, radius: float) -> None:
    """A black disc (a hole) in the centre of the image, as a brush would leave it."""
    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(h, w, 4)
    yy, xx = np.mgrid[0:h, 0:w]
    px[(xx - w / 2) ** 2 + (yy - h / 2) ** 2 < (radius * w) ** 2, :3] = 0.0
    image.pixels.foreach_set(px.ravel())


def test_a_painted_hole_rebuilds_a_smaller_part(blender):
    result = table_result()
    top = next(c for c in result.children if c.recad.order == 0)
    volume = mesh_manifold(result).volume()
    assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
    assert tuple(top.recad.sketch.size) == (256, 171)  # the 120 x 80 top's proportions
    assert bpy.context.scene.tool_settings.image_paint.canvas == top.recad.sketch
    _paint_disc(top.recad.sketch, 0.2)
    assert bpy.ops.recad.apply_sketch_edit(extrusion=top.name) == {"FINISHED"}
    smaller = mesh_manifold(result)
    assert smaller.status().name == "NoError"
    assert smaller.volume() < volume
    model = json.loads(result.recad.model)
    assert model["provenance"]["edited"] == [0]
    painted = Sketch.from_dict(model["extrusions"][0]["sketch"])
    assert painted.finest_raster.shape == (256, 256)  # stretched onto the face's unit square
    assert not painted.finest_raster[128 - 35:128 + 35, 128 - 35:128 + 35].any()  # a square inside the disc


def test_a_sketch_edit_that_empties_or_breaks_the_part_changes_nothing(blender):
    result = table_result()
    leg = next(c for c in result.children if c.recad.order == 1)
    before = scene_state()
    leg.recad.sketch.pixels.foreach_set(np.zeros(len(leg.recad.sketch.pixels), np.float32))
    with pytest.raises(RuntimeError, match="empty"):
        bpy.ops.recad.apply_sketch_edit(extrusion=leg.name)
    assert scene_state() == before
    with pytest.raises(RuntimeError, match="not a RECAD extrusion"):
        bpy.ops.recad.apply_sketch_edit(extrusion=result.name)


def test_bad_box_layouts_report_and_change_nothing(blender):
    boxes = add_table()
    boxes[2].rotation_euler = (0.0, 0.0, 0.3)
    before = scene_state()
    with pytest.raises(RuntimeError, match="rotated"):
        bpy.ops.recad.generate_from_boxes()
    assert scene_state() == before
    boxes[2].rotation_euler = (0.0, 0.0, 0.0)
    boxes[0].recad.op = "SUBTRACT"
    with pytest.raises(RuntimeError, match="must be a union"):
        bpy.ops.recad.generate_from_boxes()
    boxes[0].recad.op = "UNION"
    boxes[1].scale.x = 0.0
    with pytest.raises(RuntimeError, match="no size along x"):
        bpy.ops.recad.generate_from_boxes()
    with pytest.raises(RuntimeError, match="positive"):
        bpy.ops.recad.add_extrusion_box(size=(1.0, 0.0, 1.0))
    assert scene_state() == before
    assert not results()


def test_operators_without_a_target_do_not_run(blender):
    for op in (bpy.ops.recad.generate_from_boxes, bpy.ops.recad.autocomplete, bpy.ops.recad.export,
               bpy.ops.recad.interpolate):
        with pytest.raises(RuntimeError, match="poll"):
            op()
    with pytest.raises(RuntimeError, match="not a RECAD extrusion"):
        bpy.ops.recad.edit_sketch()
    assert not bpy.data.objects


def test_only_selected_boxes_are_used_when_asked(blender):
    boxes = add_table()
    for b in boxes:
        b.select_set(b is boxes[0])
    assert bpy.ops.recad.generate_from_boxes(only_selected=True) == {"FINISHED"}
    assert len(results()[0].children) == 1


def test_generate_lays_models_out_side_by_side(blender):
    bpy.context.scene.cursor.location = (10.0, 0.0, 0.0)
    assert bpy.ops.recad.generate(count=4, seed=3, size=2.0) == {"FINISHED"}
    made = results()
    assert len(made) == 4
    bounds = [world_bounds(r) for r in made]
    for i, (lo_a, hi_a) in enumerate(bounds):
        assert (hi_a - lo_a).max() <= 2.0 + 1e-4
        for lo_b, hi_b in bounds[i + 1:]:
            assert (hi_a < lo_b).any() or (hi_b < lo_a).any()  # apart along some axis
    assert bpy.ops.recad.generate(count=2, seed=4) == {"FINISHED"}
    assert len(results()) == 2
    assert bpy.ops.recad.generate(count=2, seed=4, guidance="z:union,z:union", replace=False) == {"FINISHED"}
    with pytest.raises(RuntimeError, match="direction:op"):
        bpy.ops.recad.generate(guidance="w:union")


def test_autocomplete_keeps_the_extrusions_and_adds_more(blender):
    add_box((0.0, 0.0, 0.5), (2.0, 2.0, 1.0))
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    result = results()[0]
    kept = result.recad.model
    bpy.context.view_layer.objects.active = result
    assert bpy.ops.recad.autocomplete(seed=0) == {"FINISHED"}
    assert len(result.children) > 1
    old, new = json.loads(kept)["extrusions"], json.loads(result.recad.model)["extrusions"]
    assert new[0] == old[0]
    assert mesh_manifold(result).status().name == "NoError"


def test_interpolate_puts_frames_beside_the_start_where_it_was_moved(blender):
    assert bpy.ops.recad.generate(count=2, seed=5) == {"FINISHED"}
    a, b = results()
    a.location = (3.0, -40.0, 7.0)
    bpy.context.view_layer.update()
    a.select_set(True)
    b.select_set(True)
    bpy.context.view_layer.objects.active = a
    assert bpy.ops.recad.interpolate(steps=4) == {"FINISHED"}
    frames = [r for r in results() if r.recad.group == "interpolate"]
    assert 1 <= len(frames) <= 4
    lo_a, hi_a = world_bounds(a)
    for frame in frames:
        lo, hi = world_bounds(frame)
        assert lo[0] > hi_a[0]  # beside it along +x
        assert lo[1] < hi_a[1] and hi[1] > lo_a[1] and lo[2] < hi_a[2] and hi[2] > lo_a[2]  # level with it


@pytest.mark.parametrize("fmt", ["STL", "OBJ", "GLB"])
def test_export_writes_a_watertight_mesh_where_the_result_is(blender, tmp_path, fmt):
    result = table_result()
    result.location = (-30.0, 200.0, 5.0)  # moved, so placement by matrix_world is really checked
    result.rotation_euler = (0.0, 0.0, 0.5)
    bpy.context.view_layer.update()
    result.select_set(True)
    bpy.context.view_layer.objects.active = result
    path = tmp_path / f"table.{fmt.lower()}"
    assert bpy.ops.recad.export(filepath=str(path), format=fmt) == {"FINISHED"}
    mesh = trimesh.load(path, force="mesh")
    mesh.merge_vertices()
    assert mesh.is_watertight and mesh.is_winding_consistent
    lo, hi = world_bounds(result)
    np.testing.assert_allclose(mesh.bounds, [lo, hi], atol=1e-3)


# --- one piece -------------------------------------------------------------------------

def _installed(module: str):
    return importlib.import_module(f"{PKG}.{module}")


def _models(outcome) -> list:
    objects = _installed("recad_blender.objects")
    return [objects.result_model(r) for r in outcome.results]


def test_table_variants_are_one_piece_and_fill_every_box(blender):
    generation, prefs = _installed("recad_blender.generation"), _installed("recad_blender.preferences")
    pieces = _installed("recad_core.geometry.pieces")
    outcome = generation.generate_from_boxes(bpy.context, prefs.settings(bpy.context), add_table(), count=3, seed=0)
    assert len(outcome.results) == 3
    assert set(outcome.dropped) <= {pieces.PIECES, pieces.NOT_FILLED}
    for model in _models(outcome):
        assert pieces.one_piece(model) and all(pieces.fills_face(e.sketch) for e in model.extrusions)


def test_generated_parts_are_one_piece_unless_pieces_are_allowed(blender):
    generation, prefs = _installed("recad_blender.generation"), _installed("recad_blender.preferences")
    pieces = _installed("recad_core.geometry.pieces")
    settings = prefs.settings(bpy.context)
    ruled = generation.generate_random(bpy.context, settings, count=6, seed=3)
    assert ruled.results and all(pieces.one_piece(m) for m in _models(ruled))
    allowed = generation.generate_random(bpy.context, dataclasses.replace(settings, allow_pieces=True), count=6,
                                         seed=3)
    assert pieces.PIECES not in allowed.dropped
    assert all(pieces.fills_face(e.sketch) for m in _models(allowed) for e in m.extrusions)  # fitted boxes
