"""recad.finish_sketch_edit: put the canvas away once the sketch is painted and applied."""

import bpy

from ..recad_blender.canvas import finish_painting
from .base import ExtrusionOperator


class RECAD_OT_finish_sketch_edit(ExtrusionOperator, bpy.types.Operator):
    """Leave Texture Paint and remove the extrusion's canvas (strokes not applied stay in the sketch image)"""

    bl_idname = "recad.finish_sketch_edit"
    bl_label = "Done"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, progress) -> str:
        extrusion = self.target(context)
        finish_painting(context, extrusion)
        return f"put away the canvas of {extrusion.name}"
