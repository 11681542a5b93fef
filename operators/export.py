"""recad.export: the selected results as STL / OBJ / GLB files."""


from pathlib import Path

import bpy
from bpy.props import EnumProperty, StringProperty

from ..recad_blender.generation import export_result
from ..recad_blender.objects import scene_results
from ..recad_core.errors import ValidationError
from .base import RecadOperator, active_result

FORMATS = [("STL", "STL", "Stereolithography"), ("OBJ", "OBJ", "Wavefront OBJ"), ("GLB", "GLB", "Binary glTF")]


def _targets(context) -> list:
    chosen = scene_results(context.selected_objects)
    active = active_result(context)
    if active is not None and active not in chosen:
        chosen.insert(0, active)
    return chosen


class RECAD_OT_export(RecadOperator, bpy.types.Operator):
    """Export the selected RECAD results as watertight meshes"""

    bl_idname = "recad.export"
    bl_label = "Export Result"
    bl_options = {"REGISTER"}

    filepath: StringProperty(name="File", subtype="FILE_PATH", description="Where to write (several results: "
                             "one file each, numbered)")
    format: EnumProperty(name="Format", items=FORMATS, default="STL")

    @classmethod
    def poll(cls, context):
        if not _targets(context):
            cls.poll_message_set("Select a RECAD result")
            return False
        return True

    def invoke(self, context, event):
        if not self.filepath:
            name = bpy.path.clean_name(_targets(context)[0].name)
            self.filepath = bpy.path.ensure_ext(name, "." + self.format.lower())
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def run(self, context, progress) -> str:
        if not self.filepath:
            raise ValidationError("no file chosen for the export")
        targets = _targets(context)
        base = Path(bpy.path.abspath(self.filepath))
        suffix = "." + self.format.lower()
        paths = [base.with_suffix(suffix)] if len(targets) == 1 else \
            [base.with_name(f"{base.stem}_{i}{suffix}") for i in range(len(targets))]
        for k, (result, path) in enumerate(zip(targets, paths)):
            export_result(result, path, self.format.lower())
            progress((k + 1) / len(targets))
        return f"exported {len(paths)} result(s) to {paths[0].parent}"
