"""recad.export: the selected results as the mesh files Export Result offers, or STEP when
OCP is installed (File > Export > RECAD Result; the formats are `formats.TABLE`'s)."""

from pathlib import Path

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from ..recad_blender.generation import export_result
from ..recad_blender.objects import scene_results
from ..recad_blender.step_export import export_step, step_available
from ..recad_core.errors import ValidationError
from ..recad_core.geometry.formats import STEP, Front, offered_by
from .base import RecadOperator, active_result

#: The enum items of what Export Result offers (`formats.TABLE`), without and with STEP; kept
#: at module level, as Blender needs for a dynamic enum.
_ITEMS = {step: [(f.name.upper(), f.label, f.description) for f in offered_by(Front.BLENDER_EXPORT, step=step)]
          for step in (False, True)}


def format_items(self, context) -> list:
    """The mesh formats, and STEP when OCP is installed."""
    return _ITEMS[step_available()]


def targets(context) -> list:
    """The results to export: the active one first, then the other selected ones."""
    chosen = scene_results(context.selected_objects)
    active = active_result(context)
    if active is not None and active not in chosen:
        chosen.insert(0, active)
    return chosen


def extension(fmt: str) -> str:
    return "." + fmt.lower()


def default_filename(context, fmt: str) -> str:
    """The file browser's starting name: the first result's name with the format's extension."""
    chosen = targets(context)
    return bpy.path.ensure_ext(bpy.path.clean_name(chosen[0].name) if chosen else "recad", extension(fmt))


def _format_changed(self, context) -> None:
    """The file browser filters by the chosen format, and the name follows it."""
    self.filter_glob = "*" + extension(self.format)
    if Path(self.filepath).name:
        self.filepath = bpy.path.ensure_ext(str(Path(self.filepath).with_suffix("")), extension(self.format))


class RECAD_OT_export(RecadOperator, ExportHelper, bpy.types.Operator):
    """Export the selected RECAD results as closed meshes, rebuilt from their models, placed where they are"""

    bl_idname = "recad.export"
    bl_label = "Export RECAD Result"
    bl_options = {"REGISTER"}

    format: EnumProperty(name="Format", items=format_items, default=0, update=_format_changed,
                         description="File format: a closed mesh, or a STEP B-rep")
    filter_glob: StringProperty(default="*.stl", options={"HIDDEN"})

    @property
    def filename_ext(self) -> str:  # ExportHelper's extension check follows the chosen format
        return extension(self.format)

    @classmethod
    def poll(cls, context):
        if not targets(context):
            cls.poll_message_set("Select a RECAD result")
            return False
        return True

    def invoke(self, context, event):
        if not self.filepath:
            self.filepath = default_filename(context, self.format)
        self.filter_glob = "*" + extension(self.format)
        return ExportHelper.invoke(self, context, event)

    def run(self, context, progress) -> str:
        if not self.filepath:
            raise ValidationError("no file chosen for the export")
        chosen = targets(context)
        base = Path(bpy.path.abspath(self.filepath))
        suffix = extension(self.format)
        paths = [base.with_suffix(suffix)] if len(chosen) == 1 else \
            [base.with_name(f"{base.stem}_{i}{suffix}") for i in range(len(chosen))]
        fmt = self.format.lower()
        write = export_step if fmt == STEP else lambda r, p: export_result(r, p, fmt)
        for k, (result, path) in enumerate(zip(chosen, paths)):
            write(result, path)
            progress((k + 1) / len(chosen))
        return f"exported {len(paths)} result(s) to {paths[0].parent}"
