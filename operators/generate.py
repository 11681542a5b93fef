"""recad.generate: models from noise, laid out side by side at the 3D cursor."""

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty, StringProperty

from ..recad_blender.generation import generate_random
from ..recad_blender.preferences import settings
from ..recad_core import defaults
from ..recad_core.options import parse_guidance
from .base import RecadOperator


class RECAD_OT_generate(RecadOperator, bpy.types.Operator):
    """Generate CAD models from noise with the RECAD model"""

    bl_idname = "recad.generate"
    bl_label = "Generate Models"
    bl_options = {"REGISTER", "UNDO"}

    count: IntProperty(name="Count", default=4, min=1, max=256, description="How many models to make")
    seed: IntProperty(name="Seed", default=defaults.SEED, min=0,
                      description="Noise seed: the same seed gives the same models")
    extrusions: IntProperty(name="Extrusions", default=0, min=0, max=16,
                            description="Number of extrusions per model (0: as in the training parts)")
    guidance: StringProperty(name="Kinds", default="",
                             description="Kinds of extrusions, e.g. 'z:union,z:subtract' (empty: sampled)")
    size: FloatProperty(name="Size", default=2.0, min=1e-4, subtype="DISTANCE",
                        description="Extent of each model")
    replace: BoolProperty(name="Replace earlier", default=True,
                          description="Remove the models this operator made before")

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT" and context.scene is not None

    def run(self, context, progress) -> str:
        guidance = parse_guidance(self.guidance) if self.guidance.strip() else None
        outcome = generate_random(context, settings(context), count=self.count, seed=self.seed, guidance=guidance,
                                  extrusions=self.extrusions or None, size=self.size,
                                  location=tuple(context.scene.cursor.location), replace=self.replace,
                                  progress=progress)
        return outcome.describe("Generate")
