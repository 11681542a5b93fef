"""What every RECAD operator shares: user errors become a report (never a traceback), long
work shows progress, and targets are found the same way."""

from __future__ import annotations

import traceback

import bpy

from ..recad_blender.box_empties import is_box
from ..recad_core.errors import RecadError, ValidationError


class RecadOperator:
    """Mixin: subclasses implement `run(context, progress) -> str` (the INFO line)."""

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            message = self.run(context, lambda fraction: wm.progress_update(int(100 * fraction)))
        except (RecadError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Exception as exc:  # a bug: say so plainly, keep the details on the console
            traceback.print_exc()
            self.report({"ERROR"}, f"RECAD internal error ({type(exc).__name__}: {exc}); details on the console")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        if message:
            self.report({"INFO"}, message)
        return {"FINISHED"}


def active_result(context):
    """The active RESULT (or the result of the active EXTRUSION), else None."""
    obj = context.active_object
    if obj is not None and obj.recad.role == "EXTRUSION":
        obj = obj.parent
    return obj if obj is not None and obj.recad.role == "RESULT" else None


def extrusion_target(context, name: str):
    """The extrusion named `name`, or else the active object when it is an extrusion."""
    obj = bpy.data.objects.get(name) if name else context.active_object
    if obj is None or obj.recad.role != "EXTRUSION":
        what = f"'{name}'" if name else "the active object"
        raise ValidationError(f"{what} is not a RECAD extrusion: choose one in the RECAD panel or the Outliner")
    return obj


def any_box(context) -> bool:
    return any(is_box(o) for o in context.scene.objects)
