"""CAD models -> Blender objects: one hidden mesh per extrusion (with its sketch image) under
one combined result mesh, all tagged as RECAD output, so that regenerating replaces them and
never touches the user's own objects. The result keeps its model as recad JSON, which is
what edits, completion and export rebuild from."""

from __future__ import annotations

import json

import bpy
import numpy as np
from manifold3d import Manifold

from ..recad_core.errors import ValidationError
from ..recad_core.part.model import CADModel
from ..recad_core.part.recad_json import dumps, model_from_dict
from ..recad_core.geometry.solid import extrusion_prism
from .canvas import fit_canvas, remove_canvas
from .images import IMAGE_RESOLUTION, face_size, new_sketch_image, sketch_raster, write_raster
from .properties import TAG, canvas_of, extrusions_of

COLLECTION = "RECAD Results"


def results_collection(scene):
    """The collection RECAD puts its output in (made once, under the scene's collection)."""
    coll = next((c for c in scene.collection.children if c.get(TAG)), None)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION)
        coll[TAG] = True
        scene.collection.children.link(coll)
    return coll


def fill_mesh(mesh, manifold: Manifold, model: CADModel) -> None:
    """Replace the mesh data by the manifold, in the model's (the user's) units."""
    data = manifold.to_mesh()
    verts = model.normalization.to_source(np.asarray(data.vert_properties, np.float64)[:, :3])
    tris = np.asarray(data.tri_verts, np.int32)
    mesh.clear_geometry()
    mesh.vertices.add(len(verts))
    mesh.vertices.foreach_set("co", verts.astype(np.float32).ravel())
    mesh.loops.add(tris.size)
    mesh.loops.foreach_set("vertex_index", tris.ravel())
    mesh.polygons.add(len(tris))
    mesh.polygons.foreach_set("loop_start", np.arange(0, tris.size, 3, dtype=np.int32))
    mesh.update(calc_edges=True)
    mesh.shade_flat()  # CAD faces are planar; smooth normals across their edges look like dents


def _new_object(name: str, manifold: Manifold, model: CADModel, collection, role: str):
    mesh = bpy.data.meshes.new(name)
    mesh[TAG] = True
    fill_mesh(mesh, manifold, model)
    obj = bpy.data.objects.new(name, mesh)
    obj.recad.role = role
    collection.objects.link(obj)
    return obj


def _extrusion_manifold(model: CADModel, index: int) -> Manifold:
    return extrusion_prism(model.extrusions[index])


def _set_extrusion(obj, model: CADModel, index: int) -> None:
    ext = model.extrusions[index]
    obj.recad.direction = ext.box.direction.value.upper()
    obj.recad.op = ext.box.op.value.upper()
    obj.recad.order = index
    raster = sketch_raster(ext.sketch, face_size(ext.box, max(IMAGE_RESOLUTION, ext.sketch.finest_raster.shape[0])))
    if obj.recad.sketch is None:
        obj.recad.sketch = new_sketch_image(f"{obj.name} sketch", raster)
    else:
        write_raster(obj.recad.sketch, raster)


def _add_extrusion(result, model: CADModel, index: int, collection) -> None:
    child = _new_object(f"{result.name}.{index}", _extrusion_manifold(model, index), model, collection, "EXTRUSION")
    child.parent = result
    child.hide_viewport = child.hide_render = True
    _set_extrusion(child, model, index)


def add_result(scene, model: CADModel, manifold: Manifold, group: str, name: str = "RECAD Result"):
    """The result object (the combined solid) with its extrusions as hidden children."""
    coll = results_collection(scene)
    result = _new_object(name, manifold, model, coll, "RESULT")
    result.recad.group = group
    result.recad.model = dumps(model)
    for i in range(len(model)):
        _add_extrusion(result, model, i, coll)
    return result


def result_model(result) -> CADModel:
    """The model a result object was built from."""
    if result is None or result.recad.role != "RESULT" or not result.recad.model:
        raise ValidationError(f"'{getattr(result, 'name', None)}' is not a RECAD result")
    try:
        return model_from_dict(json.loads(result.recad.model))
    except (ValueError, ValidationError) as exc:
        raise ValidationError(f"the model stored on '{result.name}' is unreadable: {exc}") from None


def _same(a, b) -> bool:
    return a.box == b.box and a.sketch.to_dict() == b.sketch.to_dict()


def update_result(result, model: CADModel, manifold: Manifold) -> None:
    """Rebuild the result in place from a changed model. Only the extrusions that changed
    are rebuilt, so strokes painted on the others and not yet applied are kept."""
    before = result_model(result).extrusions
    old = extrusions_of(result)
    coll = result.users_collection[0] if result.users_collection else results_collection(bpy.context.scene)
    fill_mesh(result.data, manifold, model)
    result.recad.model = dumps(model)
    for i in range(len(model)):
        if i >= len(old):
            _add_extrusion(result, model, i, coll)
        elif i >= len(before) or not _same(before[i], model.extrusions[i]):
            fill_mesh(old[i].data, _extrusion_manifold(model, i), model)
            _set_extrusion(old[i], model, i)
            canvas = canvas_of(old[i])
            if canvas is not None:
                fit_canvas(canvas, model, i)
    for child in old[len(model):]:
        remove_object(child)


def remove_object(obj) -> None:
    """Delete a RECAD object (and an extrusion's canvas) with the mesh and sketch image RECAD
    made for it."""
    canvas = canvas_of(obj)
    if canvas is not None:
        remove_canvas(canvas)
    mesh = obj.data if obj.type == "MESH" and obj.data.get(TAG) else None
    image = obj.recad.sketch if obj.recad.sketch is not None and obj.recad.sketch.get(TAG) else None
    bpy.data.objects.remove(obj)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)
    if image is not None and image.users == 0:
        bpy.data.images.remove(image)


def remove_results(scene, group: str) -> int:
    """Remove this scene's results made by `group` (and their extrusions); returns how many."""
    results = [o for o in scene.objects if o.recad.role == "RESULT" and o.recad.group == group]
    for result in results:
        for child in extrusions_of(result):
            remove_object(child)
        remove_object(result)
    return len(results)


def scene_results(objects) -> list:
    return [o for o in objects if o.recad.role == "RESULT"]
