"""recad.interpolate: morph one result's sketch into another's through the latent space."""

import bpy
from bpy.props import BoolProperty, IntProperty

from ..recad_blender.generation import interpolate
from ..recad_blender.preferences import settings
from ..recad_core import defaults
from ..recad_core.generation.interpolation import MIN_FRAMES
from .base import RecadOperator, active_result


def _pair(context):
    a = active_result(context)
    others = [o for o in context.selected_objects if o.recad.role == "RESULT" and o != a]
    return a, (others[0] if others else None)


class RECAD_OT_interpolate(RecadOperator, bpy.types.Operator):
    """Results between the active result's sketch and another selected result's sketch, beside the active one"""

    bl_idname = "recad.interpolate"
    bl_label = "Interpolate Sketches"
    bl_options = {"REGISTER", "UNDO"}

    extrusion_a: IntProperty(name="Extrusion of active", default=0, min=0,
                             description="Which extrusion of the active result morphs (its Boolean order)")
    extrusion_b: IntProperty(name="Extrusion of other", default=0, min=0,
                             description="The extrusion of the other result whose sketch it morphs into")
    steps: IntProperty(name="Steps", default=defaults.INTERPOLATE_FRAMES, min=MIN_FRAMES, max=32,
                       description="Frames from start to end, both included")
    replace: BoolProperty(name="Replace earlier", default=True,
                          description="Remove the frames this operator made before")

    @classmethod
    def poll(cls, context):
        a, b = _pair(context)
        if a is None or b is None:
            cls.poll_message_set("Select two RECAD results (the active one is the start)")
            return False
        return context.mode == "OBJECT"

    def run(self, context, progress) -> str:
        a, b = _pair(context)
        outcome = interpolate(context, settings(context), a, b, extrusion=(self.extrusion_a, self.extrusion_b),
                              frames=self.steps, replace=self.replace)
        return outcome.describe(f"Interpolate {a.name} -> {b.name}")
