"""recad.edit_sketch: a canvas on the extrusion's sketch face, ready for Texture Paint."""

import bpy

from ..recad_blender.canvas import add_canvas, start_painting
from ..recad_blender.generation import prepare_sketch_edit, sketch_target
from ..recad_blender.preferences import settings
from ..recad_blender.properties import canvas_of
from .base import ExtrusionOperator


class RECAD_OT_edit_sketch(ExtrusionOperator, bpy.types.Operator):
    """Paint the extrusion's sketch in the 3D viewport: a canvas on its sketch face in Texture Paint mode (white adds material, black removes it; X swaps the colours)"""

    bl_idname = "recad.edit_sketch"
    bl_label = "Edit Sketch"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, progress) -> str:
        extrusion = self.target(context)
        image = prepare_sketch_edit(extrusion, settings(context).paint_resolution)
        canvas = canvas_of(extrusion)
        if canvas is None:
            canvas = add_canvas(extrusion, *sketch_target(extrusion))
        start_painting(context, canvas)
        return (f"paint {image.name} ({image.size[0]} x {image.size[1]} px) on {canvas.name}: white is material, "
                "black is empty (X swaps); then Apply Sketch Edit")
