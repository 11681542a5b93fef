"""recad.edit_sketch: a canvas on the extrusion's sketch face, ready for Texture Paint."""

import bpy
from bpy.props import StringProperty

from ..recad_blender.canvas import add_canvas, start_painting
from ..recad_blender.generation import prepare_sketch_edit, sketch_target
from ..recad_blender.preferences import settings
from ..recad_blender.properties import canvas_of
from .base import RecadOperator, extrusion_target


class RECAD_OT_edit_sketch(RecadOperator, bpy.types.Operator):
    """Paint the extrusion's sketch in the 3D viewport: a canvas on its sketch face in Texture Paint mode (white adds material, black removes it; X swaps the colours)"""

    bl_idname = "recad.edit_sketch"
    bl_label = "Edit Sketch"
    bl_options = {"REGISTER", "UNDO"}

    extrusion: StringProperty(name="Extrusion", description="The extrusion object (default: the active one, or "
                              "the extrusion of the active canvas)", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.mode in {"OBJECT", "PAINT_TEXTURE"}

    def run(self, context, progress) -> str:
        extrusion = extrusion_target(context, self.extrusion)
        image = prepare_sketch_edit(extrusion, settings(context).paint_resolution)
        canvas = canvas_of(extrusion)
        if canvas is None:
            canvas = add_canvas(extrusion, *sketch_target(extrusion))
        start_painting(context, canvas)
        return (f"paint {image.name} ({image.size[0]} x {image.size[1]} px) on {canvas.name}: white is material, "
                "black is empty (X swaps); then Apply Sketch Edit")
