"""recad.apply_sketch_edit: rebuild an extrusion (and its result) from its painted sketch."""

import bpy
from bpy.props import StringProperty

from ..recad_blender.generation import apply_sketch_edit
from .base import RecadOperator, extrusion_target


class RECAD_OT_apply_sketch_edit(RecadOperator, bpy.types.Operator):
    """Rebuild the extrusion and the result's Booleans from the painted sketch (the canvas stays for more strokes)"""

    bl_idname = "recad.apply_sketch_edit"
    bl_label = "Apply Sketch Edit"
    bl_options = {"REGISTER", "UNDO"}

    extrusion: StringProperty(name="Extrusion", description="The extrusion object (default: the active one, or "
                              "the extrusion of the active canvas)", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return context.mode in {"OBJECT", "PAINT_TEXTURE"}

    def run(self, context, progress) -> str:
        target = extrusion_target(context, self.extrusion)
        apply_sketch_edit(target)
        return f"rebuilt {target.parent.name} from the painted sketch of {target.name}"
