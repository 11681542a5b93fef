"""What Blender users expect of an add-on, as Blender's own add-ons do it: entries in the Add
and File > Export menus, an ExportHelper export whose extension and file filter follow the
format, add operators that place at the 3D cursor each time, and a tooltip on every button."""

from __future__ import annotations

import importlib
from types import SimpleNamespace

from bpy_session import OPERATORS, PKG, FakeLayout, blender, bpy, extension_zip, installed, results  # noqa: F401
from bpy_extras.io_utils import ExportHelper  # importable once bpy is


def menu_entries(menu) -> list:
    log: list = []
    for draw in menu._dyn_ui_initialize():
        if draw.__module__.startswith(PKG):
            draw(SimpleNamespace(layout=FakeLayout(log)), bpy.context)
    return log


def test_the_box_is_in_the_add_menu_and_the_export_in_file_export(blender):
    assert menu_entries(bpy.types.VIEW3D_MT_add) == [("operator", "recad.add_extrusion_box")]
    assert menu_entries(bpy.types.TOPBAR_MT_file_export) == [("operator", "recad.export")]
    menus = importlib.import_module(f"{PKG}.recad_blender.menus")
    assert menus.export_text(step=False) == "RECAD Result (.stl/.obj/.glb)"
    bpy.ops.preferences.addon_disable(module=PKG)
    try:
        assert not menu_entries(bpy.types.VIEW3D_MT_add) and not menu_entries(bpy.types.TOPBAR_MT_file_export)
    finally:
        bpy.ops.preferences.addon_enable(module=PKG)


def test_export_is_an_export_helper_whose_name_and_filter_follow_the_format(blender):
    export = bpy.types.RECAD_OT_export
    assert issubclass(export, ExportHelper) and export.check_extension is True
    props = bpy.ops.recad.export.get_rna_type().properties
    assert props["filter_glob"].is_hidden and props["filter_glob"].default == "*.stl"
    assert props["filepath"].subtype == "FILE_PATH"
    module = importlib.import_module(f"{PKG}.operators.export")
    chosen = SimpleNamespace(format="GLB", filepath="/parts/table.stl", filter_glob="*.stl", check_extension=True)
    module._format_changed(chosen, bpy.context)
    assert (chosen.filter_glob, chosen.filepath) == ("*.glb", "/parts/table.glb")
    assert export.filename_ext.fget(SimpleNamespace(format="OBJ")) == ".obj"
    typed = SimpleNamespace(format="OBJ", filepath="/parts/chair", check_extension=True, filename_ext=".obj")
    assert ExportHelper.check(typed, bpy.context) and typed.filepath == "/parts/chair.obj"


def test_the_export_file_name_starts_as_the_result_name(blender):
    module = importlib.import_module(f"{PKG}.operators.export")
    assert module.default_filename(bpy.context, "STL") == "recad.stl"  # nothing selected yet
    assert bpy.ops.recad.add_extrusion_box(size=(2.0, 2.0, 1.0)) == {"FINISHED"}
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    (result,) = results()
    bpy.context.view_layer.objects.active = result
    assert module.default_filename(bpy.context, "GLB") == "RECAD_Boxes_Result.glb"


def test_placement_and_targets_are_not_remembered_between_calls(blender):
    def skip_save(op: str, prop: str) -> bool:
        return getattr(bpy.ops.recad, op).get_rna_type().properties[prop].is_skip_save

    assert skip_save("add_extrusion_box", "location")
    for op in ("edit_sketch", "apply_sketch_edit", "finish_sketch_edit"):
        assert skip_save(op, "extrusion"), op


def test_every_operator_and_option_has_a_tooltip(blender):
    for name in OPERATORS:
        rna = getattr(bpy.ops.recad, name).get_rna_type()
        assert rna.description.strip(), name
        for prop in rna.properties:
            if prop.identifier != "rna_type" and not prop.is_hidden and prop.identifier not in ExportHelper.__annotations__:
                assert prop.description.strip(), f"{name}.{prop.identifier}"
