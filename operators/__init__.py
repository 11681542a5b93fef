"""One module per user action. The base set needs only Blender; the rest need the model and
the geometry core, so the extension registers them only when those import."""

from __future__ import annotations

from .add_extrusion_box import RECAD_OT_add_extrusion_box

BASE_CLASSES = (RECAD_OT_add_extrusion_box,)


def generation_classes() -> tuple:
    """The operators that need the model and the geometry core (`deps.REQUIRED`; imported on call)."""
    from .apply_sketch_edit import RECAD_OT_apply_sketch_edit
    from .autocomplete import RECAD_OT_autocomplete
    from .edit_sketch import RECAD_OT_edit_sketch
    from .export import RECAD_OT_export
    from .finish_sketch_edit import RECAD_OT_finish_sketch_edit
    from .generate import RECAD_OT_generate
    from .generate_from_boxes import RECAD_OT_generate_from_boxes
    from .interpolate import RECAD_OT_interpolate

    return (RECAD_OT_generate, RECAD_OT_generate_from_boxes, RECAD_OT_autocomplete, RECAD_OT_edit_sketch,
            RECAD_OT_apply_sketch_edit, RECAD_OT_finish_sketch_edit, RECAD_OT_interpolate, RECAD_OT_export)
