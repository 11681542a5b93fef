"""recad.add_extrusion_box: a cube empty that is a RECAD extrusion box."""

import bpy
from bpy.props import EnumProperty, FloatVectorProperty

from ..recad_blender.box_empties import add_box_empty
from ..recad_blender.properties import DIRECTIONS, OPS
from .base import RecadOperator


class RECAD_OT_add_extrusion_box(RecadOperator, bpy.types.Operator):
    """Add a cube empty that RECAD fills with a generated sketch-and-extrude part"""

    bl_idname = "recad.add_extrusion_box"
    bl_label = "Add Extrusion Box"
    bl_options = {"REGISTER", "UNDO"}

    # SKIP_SAVE: the next box goes to the 3D cursor again, not where the redo panel put the last
    location: FloatVectorProperty(name="Location", subtype="TRANSLATION", size=3, options={"SKIP_SAVE"},
                                  description="Centre of the box (default: the 3D cursor)")
    size: FloatVectorProperty(name="Size", subtype="XYZ_LENGTH", size=3, default=(1.0, 1.0, 1.0), min=0.0,
                              description="Full edge lengths of the box")
    direction: EnumProperty(name="Direction", items=DIRECTIONS, default="Z",
                            description="The axis the sketch is extruded along")
    op: EnumProperty(name="Operation", items=OPS, default="UNION",
                     description="Add the extrusion's material, or cut it away")

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT" and context.scene is not None

    def run(self, context, progress) -> str:
        where = self.location if self.properties.is_property_set("location") else context.scene.cursor.location
        obj = add_box_empty(context, tuple(where), tuple(self.size), self.direction, self.op)
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        return f"added {obj.name} ({self.direction} {self.op.lower()}, order {obj.recad.order})"
