"""recad.autocomplete: keep a result's extrusions and add more."""

import bpy
from bpy.props import IntProperty

from ..recad_blender.generation import autocomplete
from ..recad_blender.preferences import settings
from ..recad_core import defaults
from .base import RecadOperator, active_result


class RECAD_OT_autocomplete(RecadOperator, bpy.types.Operator):
    """Keep the active result's extrusions and let the model add more"""

    bl_idname = "recad.autocomplete"
    bl_label = "Autocomplete"
    bl_options = {"REGISTER", "UNDO"}

    seed: IntProperty(name="Seed", default=defaults.SEED, min=0,
                      description="Noise seed: the same seed gives the same models")

    @classmethod
    def poll(cls, context):
        if active_result(context) is None:
            cls.poll_message_set("Make a RECAD result active")
            return False
        return context.mode == "OBJECT"

    def run(self, context, progress) -> str:
        result = active_result(context)
        before = len(result.children)
        autocomplete(settings(context), result, seed=self.seed, progress=progress)
        return f"{result.name}: {before} -> {len(result.children)} extrusions"
