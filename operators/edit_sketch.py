"""recad.edit_sketch: get an extrusion's sketch image ready for painting."""

import bpy
from bpy.props import StringProperty

from ..recad_blender.generation import prepare_sketch_edit
from ..recad_blender.preferences import settings
from .base import RecadOperator, extrusion_target


class RECAD_OT_edit_sketch(RecadOperator, bpy.types.Operator):
    """Prepare the extrusion's sketch image for painting (white adds material, black removes it)"""

    bl_idname = "recad.edit_sketch"
    bl_label = "Edit Sketch"
    bl_options = {"REGISTER", "UNDO"}

    extrusion: StringProperty(name="Extrusion", description="The extrusion object (default: the active one)")

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def run(self, context, progress) -> str:
        image = prepare_sketch_edit(extrusion_target(context, self.extrusion), settings(context).paint_resolution)
        paint = context.scene.tool_settings.image_paint
        paint.mode = "IMAGE"
        paint.canvas = image
        for area in (context.screen.areas if context.screen else ()):
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = image
        return (f"{image.name} ({image.size[0]} px) is ready: paint it in the Image Editor (Paint mode), "
                "then Apply Sketch Edit")
