"""Blender's Export Result offers STEP when OCP is installed and writes the result's B-rep
where the object is, in source units (issue 14). Runs in the one headless-Blender process
of `bpy_session`; skips without bpy or OCP."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
from bpy_session import PKG, blender, bpy, installed, extension_zip  # noqa: F401
from helpers import box, model_of, rect_loop, circle_loop

from recad_core.geometry.brep import ocp_problem, shape_volume
from recad_core.part.curves import Arc, Line, Loop, Profile
from recad_core.part.model import Normalization
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import build_solid
from recad_core.geometry.step import read_step

pytestmark = pytest.mark.skipif(ocp_problem() is not None, reason=f"{ocp_problem()}")


def plate_result():
    """A 20 x 20 x 4 plate (source units) with a hole of radius 5, as a scene result."""
    objects = importlib.import_module(f"{PKG}.recad_blender.objects")
    sketch = Sketch.from_profiles([Profile(rect_loop(0, 0, 1, 1), (circle_loop(0.5, 0.5, 0.25),))], (1.0, 1.0))
    model = model_of((box((-1, -1, -0.2), (1, 1, 0.2)), sketch), normalization=Normalization(10.0))
    return objects.add_result(bpy.context.scene, model, build_solid(model).manifold, "generate", "Plate")


def test_export_offers_step_and_writes_the_b_rep_where_the_result_is(blender, tmp_path):
    export = importlib.import_module(f"{PKG}.operators.export")
    assert [item[0] for item in export.format_items(None, bpy.context)] == ["STL", "OBJ", "GLB", "STEP"]
    result = plate_result()
    result.location = (100.0, 0.0, 5.0)
    bpy.context.view_layer.update()
    result.select_set(True)
    bpy.context.view_layer.objects.active = result
    path = tmp_path / "plate.step"
    assert bpy.ops.recad.export(filepath=str(path), format="STEP") == {"FINISHED"}
    shape = read_step(path.read_bytes())
    assert shape_volume(shape) == pytest.approx((400 - math.pi * 25) * 4, rel=1e-9)
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    bounds = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, bounds, False, False)
    np.testing.assert_allclose(np.reshape(bounds.Get(), (2, 3)), [[90, -10, 3], [110, 10, 7]], atol=1e-6)


def test_the_menu_names_step_and_the_preferences_hint_says_how_to_get_it(blender):
    menus = importlib.import_module(f"{PKG}.recad_blender.menus")
    step_export = importlib.import_module(f"{PKG}.recad_blender.step_export")
    assert step_export.step_available() and menus.export_text(step=True) == "RECAD Result (.stl/.obj/.glb/.step)"
    assert "pip install 'recad[step]'" in step_export.STEP_HINT and "--with-step" in step_export.STEP_HINT


def test_a_result_whose_b_rep_occt_cannot_make_is_refused_with_occts_message(blender, tmp_path):
    objects = importlib.import_module(f"{PKG}.recad_blender.objects")
    # the top side is an arc 1e-9 off its chord: GC_MakeArcOfCircle raises StdFail_NotDone
    loop = Loop((Line((0.1, 0.1), (0.9, 0.1)), Line((0.9, 0.1), (0.9, 0.9)), Arc((0.9, 0.9), (0.5, 0.9 + 1e-9), (0.1, 0.9)),
                 Line((0.1, 0.9), (0.1, 0.1))))
    model = model_of((box((-1, -1, -0.2), (1, 1, 0.2)), Sketch.from_profiles([Profile(loop)], (1.0, 1.0))))
    result = objects.add_result(bpy.context.scene, model, build_solid(model).manifold, "generate", "Flat")
    result.select_set(True)
    bpy.context.view_layer.objects.active = result
    path = tmp_path / "flat.step"
    with pytest.raises(RuntimeError, match=r"not a valid part \(invalid B-rep, StdFail_NotDone: GC_MakeArcOfCircle"):
        bpy.ops.recad.export(filepath=str(path), format="STEP")
    assert not path.exists()
