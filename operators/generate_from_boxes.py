"""recad.generate_from_boxes: sketches for the box empties (all, or the selected ones)."""

import bpy
from bpy.props import BoolProperty, IntProperty

from ..recad_blender.box_empties import scene_boxes
from ..recad_blender.generation import generate_from_boxes
from ..recad_blender.preferences import settings
from ..recad_core import defaults
from .base import RecadOperator, any_box


class RECAD_OT_generate_from_boxes(RecadOperator, bpy.types.Operator):
    """Fill the RECAD boxes (all, or only the selected ones) with generated sketches and build the part"""

    bl_idname = "recad.generate_from_boxes"
    bl_label = "Generate from Boxes"
    bl_options = {"REGISTER", "UNDO"}

    count: IntProperty(name="Variants", default=1, min=1, max=64,
                       description="The first fills the boxes; more stand beside them")
    seed: IntProperty(name="Seed", default=defaults.SEED, min=0,
                      description="Noise seed: the same seed gives the same models")
    only_selected: BoolProperty(name="Only selected", default=False,
                                description="Use only the selected boxes (default: every box in the scene)")
    replace: BoolProperty(name="Replace earlier", default=True,
                          description="Remove the results this operator made before")

    @classmethod
    def poll(cls, context):
        if not any_box(context):
            cls.poll_message_set("Add RECAD extrusion boxes first")
            return False
        return context.mode == "OBJECT"

    def run(self, context, progress) -> str:
        boxes = scene_boxes(context, selected_only=self.only_selected)
        outcome = generate_from_boxes(context, settings(context), boxes, count=self.count, seed=self.seed,
                                      replace=self.replace, progress=progress)
        return outcome.describe(f"Generate from {len(boxes)} boxes")
