"""RECAD's entries in Blender's own menus, where Blender users look for them: the box in the
3D viewport's Add menu (Shift+A), the export in File > Export."""

from __future__ import annotations

import bpy

from ..recad_core.geometry.formats import Front, offered_by


def export_text(step: bool) -> str:
    """What File > Export lists for recad.export: the suffixes it writes (STEP only with OCP)."""
    return f"RECAD Result ({'/'.join('.' + f.name for f in offered_by(Front.BLENDER_EXPORT, step=step))})"


def add_entry(self, context) -> None:
    self.layout.operator("recad.add_extrusion_box", icon="CUBE")


def export_entry(self, context) -> None:
    from .step_export import step_available

    self.layout.operator("recad.export", text=export_text(step_available()))


def register_add() -> None:
    bpy.types.VIEW3D_MT_add.append(add_entry)


def register_export() -> None:
    bpy.types.TOPBAR_MT_file_export.append(export_entry)


def unregister() -> None:
    """Remove both entries (removing one that was never added is a no-op)."""
    bpy.types.VIEW3D_MT_add.remove(add_entry)
    bpy.types.TOPBAR_MT_file_export.remove(export_entry)
