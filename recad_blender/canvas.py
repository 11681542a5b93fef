"""The sketch canvas: a plane on an extrusion's sketch face that the user paints on in the
3D viewport's Texture Paint mode.

It lies on the face at the +direction end of the extrusion's box, a hair outside the solid
so that it is what the brush hits, and its one UV map is the face's (u, v) frame (u to the
image's right, v up: the core's raster convention), so a stroke at a point of the face
lands on the pixel the core reads for that point. Its material shows the sketch image
unlit (white is material, black is empty)."""

from __future__ import annotations

import bpy
import numpy as np

from ..recad_core.errors import ValidationError
from ..recad_core.part.model import CADModel
from .properties import TAG, canvas_of

#: How far the canvas floats outside the face, in normalized units (the model spans [-1, 1]).
OFFSET = 1e-3
#: The canvas's custom property with the 3D viewports' shading before painting started.
VIEWS_KEY = "recad_views_before"
#: The face's corners in (u, v), counter-clockwise seen from +direction: also the UVs.
CORNERS = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)])


def face_corners(model: CADModel, index: int) -> np.ndarray:
    """(4, 3) corners of extrusion `index`'s sketch face, lifted off it, in the model's units."""
    box = model.extrusions[index].box
    u_axis, v_axis, n_axis = box.direction.frame
    u0, u1, v0, v1 = box.face_bounds
    corners = np.zeros((4, 3))
    corners[:, u_axis] = u0 + CORNERS[:, 0] * (u1 - u0)
    corners[:, v_axis] = v0 + CORNERS[:, 1] * (v1 - v0)
    corners[:, n_axis] = box.height_range[1] + OFFSET
    return model.normalization.to_source(corners)


def _material(image):
    """Emission of the image (no lighting), sampled without smoothing so pixels stay crisp;
    the image node is the active one, which is what Solid shading's Texture colour shows."""
    material = bpy.data.materials.new(f"{image.name} canvas")
    material[TAG] = True
    if material.node_tree is None:  # Blender before 5.0 makes materials without nodes
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    texture.interpolation = "Closest"
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(texture.outputs["Color"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    nodes.active = texture
    return material


def fit_canvas(canvas, model: CADModel, index: int) -> None:
    """Put the canvas plane on the face of extrusion `index` (after the box or units changed)."""
    canvas.data.vertices.foreach_set("co", face_corners(model, index).astype(np.float32).ravel())
    canvas.data.update()


def add_canvas(extrusion, model: CADModel, index: int):
    """A canvas for the extrusion (its parent), showing and painting the extrusion's sketch image."""
    image = extrusion.recad.sketch
    mesh = bpy.data.meshes.new(f"{extrusion.name} canvas")
    mesh[TAG] = True
    mesh.from_pydata(face_corners(model, index).tolist(), [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="Sketch")
    uv.data.foreach_set("uv", CORNERS.astype(np.float32).ravel())
    mesh.materials.append(_material(image))
    canvas = bpy.data.objects.new(f"{extrusion.name} canvas", mesh)
    canvas.recad.role = "CANVAS"
    canvas.recad.sketch = image
    canvas.show_in_front = True  # a sketch face inside the part (a leg under a table top) stays in view
    for collection in extrusion.users_collection:
        collection.objects.link(canvas)
    canvas.parent = extrusion
    return canvas


def remove_canvas(canvas) -> None:
    """Delete the canvas with the mesh and material RECAD made for it (the image stays: it is
    the extrusion's sketch)."""
    mesh = canvas.data
    materials = [m for m in mesh.materials if m is not None and m.get(TAG)]
    bpy.data.objects.remove(canvas)
    if mesh.users == 0:
        bpy.data.meshes.remove(mesh)
    for material in materials:
        if material.users == 0:
            bpy.data.materials.remove(material)


def start_painting(context, canvas) -> None:
    """Texture Paint on the canvas: its image is the paint canvas, the brush paints white
    (material) and the secondary colour is black (X swaps them)."""
    if context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for obj in context.selected_objects:
        obj.select_set(False)
    canvas.select_set(True)
    context.view_layer.objects.active = canvas
    bpy.ops.object.mode_set(mode="TEXTURE_PAINT")
    paint = context.scene.tool_settings.image_paint
    paint.mode = "IMAGE"
    paint.canvas = canvas.recad.sketch
    # Blender 5.0 keeps the unified colours per paint mode; before, one set in the tool settings
    colours = getattr(paint, "unified_paint_settings", None) or context.scene.tool_settings.unified_paint_settings
    colours.use_unified_color = True
    colours.color = (1.0, 1.0, 1.0)
    colours.secondary_color = (0.0, 0.0, 0.0)
    views = _views(context)
    if VIEWS_KEY not in canvas:  # what stop_painting gives back
        canvas[VIEWS_KEY] = [[v.shading.type, v.shading.color_type] for v in views]
    for view in views:
        if view.shading.type == "WIREFRAME":
            view.shading.type = "SOLID"
        view.shading.color_type = "TEXTURE"  # Solid shading shows the canvas image
    for area in (context.screen.areas if context.screen else ()):
        if area.type == "IMAGE_EDITOR":
            area.spaces.active.image = canvas.recad.sketch


def _views(context) -> list:
    """The 3D viewports' spaces of the current screen, in the screen's order."""
    return [a.spaces.active for a in (context.screen.areas if context.screen else ()) if a.type == "VIEW_3D"]


def stop_painting(context, canvas) -> None:
    """Back to Object mode when the canvas is being painted, and the 3D viewports' shading as
    it was before (when the screen still has the same viewports)."""
    if context.view_layer.objects.active == canvas and context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    views, before = _views(context), canvas.get(VIEWS_KEY)
    if before is not None and len(before) == len(views):
        for view, (kind, colour) in zip(views, before):
            view.shading.type, view.shading.color_type = kind, colour


def finish_painting(context, extrusion) -> None:
    """Done: leave Texture Paint, remove the extrusion's canvas and make its result active
    (strokes not applied stay in the sketch image)."""
    canvas = canvas_of(extrusion)
    if canvas is None:
        raise ValidationError(f"'{extrusion.name}' has no canvas: Edit Sketch makes one")
    stop_painting(context, canvas)
    remove_canvas(canvas)
    for obj in context.selected_objects:
        obj.select_set(False)
    extrusion.parent.select_set(True)
    context.view_layer.objects.active = extrusion.parent
