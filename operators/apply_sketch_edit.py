"""recad.apply_sketch_edit: rebuild an extrusion (and its result) from its painted sketch."""

import bpy

from ..recad_blender.generation import apply_sketch_edit
from .base import ExtrusionOperator


class RECAD_OT_apply_sketch_edit(ExtrusionOperator, bpy.types.Operator):
    """Rebuild the extrusion and the result's Booleans from the painted sketch (the canvas stays for more strokes)"""

    bl_idname = "recad.apply_sketch_edit"
    bl_label = "Apply Sketch Edit"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, progress) -> str:
        target = self.target(context)
        apply_sketch_edit(target)
        return f"rebuilt {target.parent.name} from the painted sketch of {target.name}"
