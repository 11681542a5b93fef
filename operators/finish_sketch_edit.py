"""recad.finish_sketch_edit: put the canvas away once the sketch is painted and applied."""

import bpy
from bpy.props import StringProperty

from ..recad_blender.canvas import remove_canvas, stop_painting
from ..recad_blender.properties import canvas_of
from ..recad_core.errors import ValidationError
from .base import RecadOperator, extrusion_target


class RECAD_OT_finish_sketch_edit(RecadOperator, bpy.types.Operator):
    """Leave Texture Paint and remove the extrusion's canvas (strokes not applied stay in the sketch image)"""

    bl_idname = "recad.finish_sketch_edit"
    bl_label = "Done"
    bl_options = {"REGISTER", "UNDO"}

    extrusion: StringProperty(name="Extrusion", description="The extrusion object (default: the active one, or "
                              "the extrusion of the active canvas)", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return context.mode in {"OBJECT", "PAINT_TEXTURE"}

    def run(self, context, progress) -> str:
        extrusion = extrusion_target(context, self.extrusion)
        canvas = canvas_of(extrusion)
        if canvas is None:
            raise ValidationError(f"'{extrusion.name}' has no canvas: Edit Sketch makes one")
        stop_painting(context, canvas)
        remove_canvas(canvas)
        result = extrusion.parent
        for obj in context.selected_objects:
            obj.select_set(False)
        result.select_set(True)
        context.view_layer.objects.active = result
        return f"put away the canvas of {extrusion.name}"
