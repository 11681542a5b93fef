"""What every RECAD operator shares: user errors become a one-line report, a RECAD bug is
logged with its traceback and reported in one line, a failed action leaves no half-built
objects behind, long work shows progress, and targets are found the same way."""

from __future__ import annotations

import logging

import bpy
from bpy.props import StringProperty

from ..recad_blender.box_empties import is_box
from ..recad_blender.properties import TAG
from ..recad_core.errors import RecadError, ValidationError

log = logging.getLogger("recad")

#: The data RECAD actions create; what a failed action created of these is removed again.
_MADE_IN = ("objects", "meshes", "materials", "images", "collections")


def _tagged_data() -> dict[str, set[int]]:
    return {kind: {d.as_pointer() for d in getattr(bpy.data, kind) if d.get(TAG) or _is_recad_object(d)}
            for kind in _MADE_IN}


def _is_recad_object(data) -> bool:
    return isinstance(data, bpy.types.Object) and data.recad.role in {"EXTRUSION", "RESULT", "CANVAS"}


def _remove_made_since(before: dict[str, set[int]]) -> None:
    """Delete RECAD data made since `before` (objects first, so the rest loses its users)."""
    for kind in _MADE_IN:
        collection = getattr(bpy.data, kind)
        for item in [d for d in collection if (d.get(TAG) or _is_recad_object(d))
                     and d.as_pointer() not in before[kind]]:
            collection.remove(item)


class RecadOperator:
    """Mixin: subclasses implement `run(context, progress) -> str` (the INFO line)."""

    def execute(self, context):
        wm = context.window_manager
        before = _tagged_data()
        wm.progress_begin(0, 100)
        try:
            message = self.run(context, lambda fraction: wm.progress_update(int(100 * fraction)))
        except (RecadError, OSError) as exc:
            _remove_made_since(before)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Exception as exc:  # the operators' boundary: a RECAD bug, logged with its traceback
            log.exception("%s failed", type(self).bl_idname)
            _remove_made_since(before)
            self.report({"ERROR"}, f"RECAD internal error in {self.bl_label} ({type(exc).__name__}: {exc}); "
                                   "the traceback is in the system console")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        if message:
            self.report({"INFO"}, message)
        return {"FINISHED"}


def active_result(context):
    """The active RESULT (or the result of the active EXTRUSION or CANVAS), else None."""
    obj = context.active_object
    if obj is not None and obj.recad.role == "CANVAS":
        obj = obj.parent
    if obj is not None and obj.recad.role == "EXTRUSION":
        obj = obj.parent
    return obj if obj is not None and obj.recad.role == "RESULT" else None


class ExtrusionOperator(RecadOperator):
    """Mixin of the sketch operators: they act on one extrusion, named or active, in Object
    mode or while its canvas is being painted."""

    extrusion: StringProperty(name="Extrusion", description="The extrusion object (default: the active one, or "
                              "the extrusion of the active canvas)", options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.mode in {"OBJECT", "PAINT_TEXTURE"}

    def target(self, context):
        return extrusion_target(context, self.extrusion)


def extrusion_target(context, name: str):
    """The extrusion named `name`, or else the active object when it is an extrusion (or the
    canvas of one)."""
    obj = bpy.data.objects.get(name) if name else context.active_object
    if obj is not None and obj.recad.role == "CANVAS":
        obj = obj.parent
    if obj is None or obj.recad.role != "EXTRUSION":
        what = f"'{name}'" if name else "the active object"
        raise ValidationError(f"{what} is not a RECAD extrusion: choose one in the RECAD panel or the Outliner")
    return obj


def any_box(context) -> bool:
    return any(is_box(o) for o in context.scene.objects)
