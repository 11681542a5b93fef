"""The "RECAD" tab in the 3D viewport's sidebar. It only draws; every action is an operator."""

from __future__ import annotations

import bpy

from . import deps
from .box_empties import is_box, world_bounds
from .properties import canvas_of, extrusions_of


class VIEW3D_PT_recad(bpy.types.Panel):
    bl_label = "RECAD"
    bl_idname = "VIEW3D_PT_recad"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "RECAD"

    def draw(self, context):
        layout = self.layout
        missing = deps.missing()
        if missing:
            box = layout.box()
            box.label(text="Generation unavailable", icon="ERROR")
            box.label(text="Missing: " + ", ".join(missing))
        layout.operator("recad.add_extrusion_box", icon="CUBE")
        obj = context.active_object
        if is_box(obj):
            self._draw_box(layout, obj)
        if missing:
            return
        col = layout.column(align=True)
        col.operator("recad.generate", icon="SHADERFX")
        col.operator("recad.generate_from_boxes", icon="MOD_BUILD")
        result = obj
        while result is not None and result.recad.role in {"CANVAS", "EXTRUSION"}:
            result = result.parent
        if result is not None and result.recad.role != "RESULT":
            result = None
        if result is not None:
            self._draw_result(layout, result)

    @staticmethod
    def _draw_box(layout, obj) -> None:
        box = layout.box()
        box.label(text=f"Box: {obj.name}", icon="MESH_CUBE")
        box.prop(obj.recad, "direction", expand=True)
        box.prop(obj.recad, "op", expand=True)
        box.prop(obj.recad, "order")
        try:
            world_bounds(obj)
        except ValueError as exc:
            box.label(text=str(exc).split(";")[0], icon="ERROR")

    @staticmethod
    def _draw_result(layout, result) -> None:
        box = layout.box()
        box.label(text=f"Result: {result.name}", icon="OBJECT_DATA")
        for child in extrusions_of(result):
            row = box.row(align=True)
            row.label(text=f"{child.recad.order}: {child.recad.direction} {child.recad.op.lower()}")
            edit = row.operator("recad.edit_sketch", text="", icon="BRUSH_DATA")
            edit.extrusion = child.name
            apply = row.operator("recad.apply_sketch_edit", text="", icon="FILE_REFRESH")
            apply.extrusion = child.name
            if canvas_of(child) is not None:
                done = row.operator("recad.finish_sketch_edit", text="", icon="CHECKMARK")
                done.extrusion = child.name
        row = box.row(align=True)
        row.operator("recad.autocomplete", icon="ADD")
        row.operator("recad.export", icon="EXPORT")
        box.operator("recad.interpolate", icon="IPO_EASE_IN_OUT")


CLASSES = (VIEW3D_PT_recad,)
