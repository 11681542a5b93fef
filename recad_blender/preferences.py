"""Add-on preferences (model, device, backend, sketch and box sampling steps, sketch mode, weights, pieces)
and the settings every RECAD action reads from them. The sampling defaults are the core's (`recad_core.defaults`),
the same the command line uses."""


from dataclasses import dataclass

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..recad_core.generation import bundled

from ..recad_core import defaults

#: The extension's package (e.g. "bl_ext.user_default.recad"): the preferences' id.
ADDON = __package__.rpartition(".")[0]

SKETCH_MODES = [
    ("RETRIEVAL", "Retrieval", "Each generated sketch takes the vector loops of its nearest training sketch"),
    ("CONTOUR", "Contour", "Contour extraction of the decoded raster sketch"),
]
#: The bundled models; each item's description is the terms it is used under (its folder's NOTICE).
MODELS = [(m.name, m.name, f"Trained on {m.trained_on}. {m.licence}") for m in bundled.MODELS.values()]
MODEL_DESCRIPTION = f"The bundled model that generates (when Weights is empty). {bundled.choosing_help()}"
DEVICES = [("CPU", "CPU", "Run the model on the CPU"), ("CUDA", "CUDA", "Run the model on an NVIDIA GPU")]
#: What runs the networks (`backend.BACKENDS`, in its order).
BACKENDS = [("AUTO", "Automatic", "ONNX Runtime on the CPU, torch on CUDA"),
            ("ONNX", "ONNX Runtime", "The networks' ONNX graphs in ONNX Runtime (CPU only; bundled)"),
            ("TORCH", "torch", "The networks in torch (CPU or CUDA); needs torch and diffusers in Blender's Python")]
#: Pixels along the longer side of a sketch image prepared for painting.
PAINT_RESOLUTION = 256
#: CPU threads for the model: the few models an action samples gain little from more, and
#: threads that compete with Blender's own slow down many times.
THREADS = 1
#: Models an action samples per pipeline call: progress is reported between calls.
CHUNK = 8


@dataclass(frozen=True)
class Settings:
    """The preferences as plain values, and the sampling options no preference holds (the
    core's defaults, but an action's small batches); the batch command's options replace
    any of them. Fields named as `options.Sampling`'s are what `options.sampling_of` reads."""

    model: str = defaults.MODEL
    device: str = defaults.DEVICE
    backend: str = defaults.BACKEND
    steps: int = defaults.STEPS
    box_steps: int = defaults.BOX_STEPS
    mode: str = defaults.MODE
    weights: str = ""  # empty: the bundled `model`
    paint_resolution: int = PAINT_RESOLUTION
    threads: int = THREADS
    allow_pieces: bool = defaults.ALLOW_PIECES
    sampler: str = defaults.SAMPLER
    batch_size: int = CHUNK
    max_candidates: int = defaults.MAX_CANDIDATES
    connect: float = defaults.CONNECT
    align: float = defaults.ALIGN


class RecadPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    model: EnumProperty(name="Model", items=MODELS, default=defaults.MODEL, description=MODEL_DESCRIPTION)
    device: EnumProperty(name="Device", items=DEVICES, default=defaults.DEVICE.upper(),
                         description="Where the model runs")
    backend: EnumProperty(name="Backend", items=BACKENDS, default=defaults.BACKEND.upper(),
                          description="What runs the model's networks (the same parts either way)")
    steps: IntProperty(name="Sketch sampling steps", default=defaults.STEPS, min=2, max=1000,
                       description="Sampling steps of the sketches: fewer is faster, more is closer to the trained "
                                   "model")
    box_steps: IntProperty(name="Box sampling steps", default=defaults.BOX_STEPS, min=2, max=1000,
                           description="Sampling steps of the boxes, where a part's layout is generated (not in "
                                       "Generate from Boxes): fewer is faster, more is closer to real layouts")
    sketch_mode: EnumProperty(name="Sketch mode", items=SKETCH_MODES, default=defaults.MODE.upper(),
                              description="Where a generated sketch's curves come from")
    weights_path: StringProperty(name="Weights", subtype="DIR_PATH", default="",
                                 description="A folder saved by RecadPipeline.save_pretrained, used instead "
                                             "of the bundled Model; empty for the bundled Model")
    paint_resolution: IntProperty(name="Paint resolution", default=PAINT_RESOLUTION, min=64, max=2048,
                                  description="Pixels along the longer side of a sketch prepared for painting "
                                              "(the shorter side follows the sketch face's proportions)")
    threads: IntProperty(name="CPU threads", default=THREADS, min=0, max=256,
                         description="Threads for the model on the CPU (0: all cores). One is the default: "
                                     "the few models an action samples gain little from more, and threads "
                                     "that compete with Blender's own slow down many times")
    allow_pieces: BoolProperty(name="Allow pieces", default=defaults.ALLOW_PIECES,
                               description="Keep generated parts that fall into several pieces. Off: a part "
                                           "in pieces (or a sketch that does not reach all four sides of a "
                                           "given box) is drawn again, up to "
                                           f"{defaults.MAX_CANDIDATES} candidates")

    def draw(self, context):
        from . import deps
        from .step_export import STEP_HINT, step_available

        layout = self.layout
        missing = deps.missing()
        if missing:
            layout.label(text=deps.message(missing), icon="ERROR")
        if not step_available():
            layout.label(text=STEP_HINT, icon="INFO")
        layout.prop(self, "model")
        layout.prop(self, "device")
        layout.prop(self, "backend")
        layout.prop(self, "steps")
        layout.prop(self, "box_steps")
        layout.prop(self, "sketch_mode")
        layout.prop(self, "weights_path")
        layout.prop(self, "paint_resolution")
        layout.prop(self, "threads")
        layout.prop(self, "allow_pieces")


def settings(context=None) -> Settings:
    """The preferences as plain values (the defaults where the add-on has no preferences)."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON)
    prefs = getattr(addon, "preferences", None)
    if prefs is None:
        return Settings()
    return Settings(model=prefs.model, device=prefs.device.lower(), backend=prefs.backend.lower(), steps=prefs.steps,
                    box_steps=prefs.box_steps, mode=prefs.sketch_mode.lower(),
                    weights=bpy.path.abspath(prefs.weights_path) if prefs.weights_path else "",
                    paint_resolution=prefs.paint_resolution, threads=prefs.threads, allow_pieces=prefs.allow_pieces)
