"""The extension as a user gets it: built with Blender's extension tool, installed from the
zip, enabled, registered in two phases, saved and reloaded, disabled without leftovers."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import pytest

from bpy_session import (OPERATORS, PKG, USER, add_table, blender, bpy, draw_panel, enabled,  # noqa: F401
                         extension_zip, installed, package)



def test_the_zip_holds_the_extension_and_nothing_else(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert {"blender_manifest.toml", "__init__.py", "LICENSE"} <= set(names)
    assert {"recad_core/weights/procedural/vae/diffusion_pytorch_model.safetensors",
            "recad_core/weights/fusion360/NOTICE", "recad_core/weights/fusion360/LICENSE"} <= set(names)
    tops = {n.split("/")[0] for n in names}
    assert tops == {"blender_manifest.toml", "__init__.py", "LICENSE", "recad_blender", "operators", "recad_core"}
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)


def test_installing_the_zip_enables_it_and_registers_every_operator(blender):
    assert enabled()
    assert package().__file__.startswith(USER)  # the installed copy, not the source tree
    for name in OPERATORS:
        assert hasattr(bpy.ops.recad, name), name
    assert hasattr(bpy.types, "VIEW3D_PT_recad")
    assert bpy.context.preferences.addons[PKG].preferences.steps == sys.modules[f"{PKG}.recad_core.defaults"].STEPS
    obj = bpy.data.objects.new("plain", None)
    assert obj.recad.role == "NONE"


def test_the_model_preference_offers_the_bundled_models_with_their_terms_and_a_change_reloads(blender, monkeypatch,
                                                                                             tmp_path):
    bundled = sys.modules[f"{PKG}.recad_core.generation.bundled"]
    defaults = sys.modules[f"{PKG}.recad_core.defaults"]
    preferences = sys.modules[f"{PKG}.recad_blender.preferences"]
    loader = sys.modules[f"{PKG}.recad_blender.model_loader"]
    prefs = bpy.context.preferences.addons[PKG].preferences
    prop = prefs.bl_rna.properties["model"]
    assert prefs.model == defaults.MODEL and prop.default == defaults.MODEL
    assert [item.identifier for item in prop.enum_items] == ["procedural", "fusion360"]
    assert prop.enum_items["fusion360"].description.endswith(bundled.model("fusion360").licence)
    assert "non-commercial research only" in prop.enum_items["fusion360"].description.lower()
    assert "fusion360: Non-commercial research only" in prop.description and defaults.MODEL_REASON in prop.description
    # two installed models (both the procedural weights) and one that is not
    root = tmp_path / "weights"
    root.mkdir()
    for name in ("procedural", "fusion360"):
        (root / name).symlink_to(bundled.WEIGHTS / "procedural", target_is_directory=True)
    monkeypatch.setattr(bundled, "WEIGHTS", root)
    other = next(name for name in bundled.NAMES if name != defaults.MODEL)
    loader.forget()
    try:
        first = loader.pipeline(preferences.settings(bpy.context))
        assert loader.pipeline(preferences.settings(bpy.context)) is first
        prefs.model = other
        assert preferences.settings(bpy.context).model == other
        assert loader.pipeline(preferences.settings(bpy.context)) is not first
        (root / other).unlink()
        (root / other).mkdir()
        loader.forget()
        with pytest.raises(sys.modules[f"{PKG}.recad_core.errors"].RecadFileError,
                           match=f"'{other}' is not installed"):
            loader.pipeline(preferences.settings(bpy.context))
    finally:
        prefs.model = defaults.MODEL
        loader.forget()


def test_the_backend_preference_offers_the_core_s_backends_and_the_torch_one_says_what_it_needs(blender):
    backend = sys.modules[f"{PKG}.recad_core.generation.backend"]
    preferences = sys.modules[f"{PKG}.recad_blender.preferences"]
    loader = sys.modules[f"{PKG}.recad_blender.model_loader"]
    extras = sys.modules[f"{PKG}.recad_core.extras"]
    prefs = bpy.context.preferences.addons[PKG].preferences
    prop = prefs.bl_rna.properties["backend"]
    assert [item.identifier.lower() for item in prop.enum_items] == list(backend.BACKENDS)
    assert prefs.backend == "AUTO" and preferences.settings(bpy.context).backend == "auto"
    try:
        prefs.backend = "TORCH"
        assert preferences.settings(bpy.context).backend == "torch"
        if extras.missing("torch"):
            with pytest.raises(extras.MissingExtra, match=r"pip install 'recad\[torch\]'"):
                loader.pipeline(preferences.settings(bpy.context))
        else:
            assert loader.pipeline(preferences.settings(bpy.context)).networks.runtime()["backend"] == "torch"
    finally:
        prefs.backend = "AUTO"
        loader.forget()


def test_without_a_generation_package_only_the_base_registers_and_says_what_is_missing(blender, monkeypatch, capsys):
    pkg = package()
    deps = sys.modules[f"{PKG}.recad_blender.deps"]
    pkg.unregister()
    monkeypatch.setitem(deps.REQUIRED, "recad_no_such_module", "recad-no-such-package")
    try:
        pkg.register()
        assert "recad-no-such-package" in capsys.readouterr().out
        assert hasattr(bpy.types, "RECAD_OT_add_extrusion_box") and hasattr(bpy.types, "VIEW3D_PT_recad")
        assert not hasattr(bpy.types, "RECAD_OT_generate")
        assert pkg.cli_main(["generate", "--count", "1", "--out", USER]) == 1
        assert "recad-no-such-package" in capsys.readouterr().err
    finally:
        pkg.unregister()
        monkeypatch.undo()
        pkg.register()
    assert hasattr(bpy.types, "RECAD_OT_generate")


def test_registering_imports_neither_torch_nor_the_model(installed):
    """A fresh Blender process enabling the installed extension: torch stays unimported."""
    code = ("import os, sys, time; import bpy, addon_utils; t = time.perf_counter(); "
            f"addon_utils.enable({PKG!r}, default_set=True); dt = time.perf_counter() - t; "
            f"assert {PKG!r} in bpy.context.preferences.addons; "
            "print('torch' in sys.modules, 'diffusers' in sys.modules, round(dt, 3))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**__import__("os").environ, "BLENDER_USER_RESOURCES": USER})
    assert done.returncode == 0, done.stderr
    torch_loaded, diffusers_loaded, _seconds = done.stdout.split()[-3:]
    assert (torch_loaded, diffusers_loaded) == ("False", "False")


def test_without_the_geometry_packages_the_first_phase_still_registers(installed):
    """A fresh Blender process in which OpenCV, manifold3d, trimesh, torch and diffusers cannot
    be imported: the box operator, the panel and the menus register all the same."""
    code = ("import sys; import bpy, addon_utils\n"
            "for m in ('cv2', 'manifold3d', 'trimesh', 'torch', 'diffusers'): sys.modules[m] = None\n"
            f"addon_utils.enable({PKG!r}, default_set=True)\n"
            f"assert {PKG!r} in bpy.context.preferences.addons\n"
            "print(hasattr(bpy.types, 'RECAD_OT_add_extrusion_box'), hasattr(bpy.types, 'RECAD_OT_generate'), "
            "bpy.ops.recad.add_extrusion_box() == {'FINISHED'})")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**__import__("os").environ, "BLENDER_USER_RESOURCES": USER})
    assert done.returncode == 0, done.stderr
    assert "RECAD cannot generate: missing Python package(s)" in done.stdout
    assert done.stdout.split()[-3:] == ["True", "False", "True"]


def test_disabling_leaves_nothing_registered(blender):
    bpy.ops.preferences.addon_disable(module=PKG)
    try:
        assert not enabled()
        assert not hasattr(bpy.types, "VIEW3D_PT_recad")
        assert not any(hasattr(bpy.types, f"RECAD_OT_{name}") for name in OPERATORS)
        assert not hasattr(bpy.types.Object, "recad")
    finally:
        bpy.ops.preferences.addon_enable(module=PKG)
    assert enabled() and hasattr(bpy.types, "RECAD_OT_generate")


def test_saving_and_reloading_keeps_images_and_properties(blender, tmp_path):
    import numpy as np

    add_table()
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    before = {o.name: (o.recad.role, o.recad.direction, o.recad.op, o.recad.order, o.recad.model,
                       o.recad.sketch.name if o.recad.sketch else None) for o in bpy.data.objects}
    pixels = {}
    for img in bpy.data.images:
        buf = np.empty(len(img.pixels), np.float32)
        img.pixels.foreach_get(buf)
        pixels[img.name] = buf
    path = tmp_path / "layout.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    after = {o.name: (o.recad.role, o.recad.direction, o.recad.op, o.recad.order, o.recad.model,
                      o.recad.sketch.name if o.recad.sketch else None) for o in bpy.data.objects}
    assert after == before
    assert set(pixels) == {img.name for img in bpy.data.images} and len(pixels) == 5
    for img in bpy.data.images:
        assert img.packed_file is not None
        buf = np.empty(len(img.pixels), np.float32)
        img.pixels.foreach_get(buf)
        np.testing.assert_allclose(buf, pixels[img.name], atol=1 / 255)


def test_the_panel_shows_the_active_box_and_the_result_extrusions(blender):
    from types import SimpleNamespace

    box = add_table()[0]
    assert ("prop", "direction") in draw_panel(SimpleNamespace(active_object=box))
    box.rotation_euler = (0.3, 0.0, 0.0)
    bpy.context.scene.view_layers[0].update()
    assert any(kind == "label" and "rotated" in text for kind, text in draw_panel(SimpleNamespace(active_object=box)))
    box.rotation_euler = (0.0, 0.0, 0.0)
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    result = next(o for o in bpy.data.objects if o.recad.role == "RESULT")
    log = draw_panel(SimpleNamespace(active_object=result))
    assert log.count(("operator", "recad.edit_sketch")) == 5 and ("operator", "recad.export") in log


def test_the_panel_says_what_is_missing(blender, monkeypatch):
    from types import SimpleNamespace

    deps = sys.modules[f"{PKG}.recad_blender.deps"]
    monkeypatch.setitem(deps.REQUIRED, "recad_no_such_module", "recad-no-such-package")
    log = draw_panel(SimpleNamespace(active_object=None))
    assert ("label", "Missing: recad-no-such-package") in log
    assert ("operator", "recad.generate") not in log
