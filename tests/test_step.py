"""STEP export (issue 14): the B-rep keeps lines, arcs and circles exact, every STEP file is
read back and its volume compared with the manifold solid's, and a missing OCP is a clear
error. Tests that build need OCP (the `step` extra) and skip without it; the Fusion 360
tests read real parts from ../shared and skip when it is absent."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import box, circle_loop, full_raster, model_of, rect_loop

from recad_core.geometry import brep as brep_module
from recad_core.generation import bundled
from recad_core.geometry.brep import (INVALID_BREP, Brep, StepUnavailable, build_brep, occt_errors, ocp_problem,
                                      shape_volume)
from recad_core.part.curves import Arc, Circle, Line, Loop, Profile
from recad_core.part.model import Normalization
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import LoopSource, build_solid
from recad_core.geometry.step import VOLUME_TOLERANCE, check_brep, check_step, read_step

needs_ocp = pytest.mark.skipif(ocp_problem() is not None, reason=f"{ocp_problem()}")
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fusion360_build123d"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason=f"the Fusion 360 scripts are not at {SHARED}")
#: Part 891 of `recad generate --count 1500 --seed 77` (fusion360 model, commit 575a042), whose
#: B-rep build raised Standard_ConstructionError (../shared/data/regressions/README.md).
ZERO_NORM_PART = SHARED.parent / "regressions" / "occt-zero-norm-direction.recad.json"
needs_zero_norm_part = pytest.mark.skipif(not ZERO_NORM_PART.is_file(), reason=f"no regression part at {ZERO_NORM_PART}")

R, T = 0.25, 0.4  # the plate's hole radius (in its 1 x 1 frame) and its thickness
HOLE = 2 * R  # the hole's radius on the plate, which spans [-1, 1]^2
PLATE_VOLUME = (4 - math.pi * HOLE**2) * T


def plate(frame=(1.0, 1.0), hole=Circle((0.5, 0.5), R), holes=(), **kw):
    """A 2 x 2 x T plate with a hole through it (a circle), or with these hole loops."""
    w, h = frame
    sketch = Sketch.from_profiles([Profile(rect_loop(0, 0, w, h), (Loop((hole,)),) if hole else holes)], frame)
    return model_of((box((-1, -1, -T / 2), (1, 1, T / 2)), sketch), **kw)


def flat_arc_plate(**kw):
    """A plate whose top side is an arc 1e-9 off its chord: the mesh takes it as the line it
    nearly is, OCCT makes no arc of it (GC_MakeArcOfCircle raises StdFail_NotDone)."""
    loop = Loop((Line((0.1, 0.1), (0.9, 0.1)), Line((0.9, 0.1), (0.9, 0.9)), Arc((0.9, 0.9), (0.5, 0.9 + 1e-9), (0.1, 0.9)),
                 Line((0.1, 0.9), (0.1, 0.1))))
    return model_of((box((-1, -1, -T / 2), (1, 1, T / 2)), Sketch.from_profiles([Profile(loop)], (1.0, 1.0))), **kw)


OCCT_FLAT_ARC = "StdFail_NotDone: GC_MakeArcOfCircle::Value() - no result"


def pinched():
    """Two cubes sharing only an edge: not a 2-manifold mesh, but a valid B-rep."""
    return model_of((box((-1, -1, -1), (0, 0, 1)), Sketch(full_raster())),
                    (box((0, 0, -1), (1, 1, 1)), Sketch(full_raster())))


def faces(shape) -> list[str]:
    """The surface type of each face (GeomAbs names without the prefix)."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out, explorer = [], TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        out.append(str(BRepAdaptor_Surface(TopoDS.Face_s(explorer.Current())).GetType()).split("_")[-1])
        explorer.Next()
    return sorted(out)


def area(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props)
    return props.Mass()


def bounds(shape) -> np.ndarray:
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    b = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, b, False, False)
    return np.array(b.Get()).reshape(2, 3)


# --- without OCP -----------------------------------------------------------------------

def test_without_ocp_building_is_an_error_that_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "OCP.BRepAlgoAPI", None)  # what an absent package raises on import
    assert "pip install 'recad[step]'" in ocp_problem()
    with pytest.raises(StepUnavailable, match=r"pip install 'recad\[step\]'"):
        build_brep(plate())
    with pytest.raises(StepUnavailable):
        check_step(plate())


def test_the_core_imports_without_loading_ocp():
    import subprocess

    code = ("import sys, recad_core.geometry.brep, recad_core.geometry.step, recad_core.batch.mesh; "
            "print(any(m == 'OCP' or m.startswith('OCP.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


# --- the B-rep -------------------------------------------------------------------------

@needs_ocp
def test_a_plate_with_a_circular_hole_has_a_cylindrical_face_and_its_exact_area():
    checked = check_step(plate())
    assert checked.valid, checked.detail
    back = read_step(checked.data)
    assert faces(back) == ["Cylinder", "Plane", "Plane", "Plane", "Plane", "Plane", "Plane"]
    exact_area = 2 * (4 - math.pi * HOLE**2) + 4 * 2 * T + 2 * math.pi * HOLE * T
    assert area(back) == pytest.approx(exact_area, rel=1e-9)
    assert checked.volume == pytest.approx(PLATE_VOLUME, rel=1e-9)
    # the mesh's polygon is inscribed in the circle: its hole is smaller, its volume larger
    assert checked.solid_volume > checked.volume and abs(checked.volume_difference) < VOLUME_TOLERANCE


@needs_ocp
def test_three_point_arcs_are_arcs_of_the_circle_through_them():
    # a slot: two half circles of radius 0.1 joined by lines
    slot = Loop((Line((0.3, 0.4), (0.7, 0.4)), Arc((0.7, 0.4), (0.8, 0.5), (0.7, 0.6)),
                 Line((0.7, 0.6), (0.3, 0.6)), Arc((0.3, 0.6), (0.2, 0.5), (0.3, 0.4))))
    sketch = Sketch.from_profiles([Profile(slot)], (1.0, 1.0))
    model = model_of((box((-1, -1, 0), (1, 1, 1)), sketch))
    shape = build_brep(model).shape
    assert faces(shape).count("Cylinder") == 2
    # on a 2 x 2 face the slot is 0.8 x 0.4 with half circles of radius 0.2, 1 high
    assert shape_volume(shape) == pytest.approx(0.8 * 0.4 + math.pi * 0.2**2, rel=1e-9)


@needs_ocp
def test_a_frame_stretched_onto_its_face_turns_circles_into_ellipses():
    # a 1 x 1 frame on a 4 x 2 face: the circle of radius 0.25 is an ellipse of radii 1 and 0.5
    sketch = Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.25))], (1.0, 1.0))
    model = model_of((box((-1, -0.5, -0.5), (1, 0.5, 0.5), direction="x"), sketch))  # face: y 1 wide, z 1 high
    stretched = model_of((box((-1, -1, -0.5), (1, 1, 0.5), direction="x"), sketch))  # y 2 wide, z 1 high
    assert shape_volume(build_brep(model).shape) == pytest.approx(2 * math.pi * 0.25**2, rel=1e-9)
    shape = build_brep(stretched).shape
    assert shape_volume(shape) == pytest.approx(2 * math.pi * 0.5 * 0.25, rel=1e-6)
    assert "Cylinder" not in faces(shape)  # an elliptic cylinder is a surface of extrusion


def segment_area(radius: float, chord: float) -> float:
    """Area between a circle's chord and the shorter arc over it."""
    theta = 2 * math.asin(chord / (2 * radius))
    return 0.5 * radius**2 * (theta - math.sin(theta))


def reversed_loop(loop: Loop) -> Loop:
    return Loop(tuple(c.reversed() for c in reversed(loop.curves)))


@needs_ocp
@pytest.mark.parametrize("clockwise", [False, True], ids=["counter-clockwise loop", "clockwise loop"])
def test_arcs_of_either_sense_stay_the_arcs_through_their_points_in_a_stretched_frame(clockwise):
    # a square with a bump (an arc of radius 0.5) on its right side and a notch (radius
    # 0.925) in its top, both over chords of 0.6: walking the loop, one arc turns
    # counter-clockwise and the other clockwise (GC_MakeArcOfEllipse's Sense=False gives
    # the complementary arc, so a clockwise arc is made as its reverse)
    loop = Loop((Line((0.2, 0.2), (0.8, 0.2)), Arc((0.8, 0.2), (0.9, 0.5), (0.8, 0.8)),
                 Arc((0.8, 0.8), (0.5, 0.75), (0.2, 0.8)), Line((0.2, 0.8), (0.2, 0.2))))
    assert [np.sign(c.sweep()[1]) for c in loop.curves if isinstance(c, Arc)] == [1, -1]
    sketch = Sketch.from_profiles([Profile(reversed_loop(loop) if clockwise else loop)], (1.0, 1.0))
    model = model_of((box((-1, -0.5, 0), (1, 0.5, 1)), sketch))  # the 1 x 1 frame on a 2 x 1 face
    checked = check_step(model)
    assert checked.valid, checked.detail
    exact_area = 0.36 + segment_area(0.5, 0.6) - segment_area(0.925, 0.6)
    assert checked.volume == pytest.approx(2 * exact_area, rel=1e-6)


@needs_ocp
def test_the_volume_allowance_is_the_slivers_between_arcs_and_their_polygons():
    # the hole's polygon is inscribed in its circle: the mesh has that much more material
    checked = check_step(plate())
    gap = build_brep(plate()).polygon_gap
    assert checked.solid_volume - checked.volume == pytest.approx(gap, abs=1e-5 * checked.volume)  # the rest: the grid
    # lines are not polygonized, so they are allowed nothing, however their profiles overlap
    overlapping = [Profile(rect_loop(0.1, 0.1, 0.6, 0.6)), Profile(rect_loop(0.4, 0.4, 0.9, 0.9))]
    model = model_of((box(), Sketch.from_profiles(overlapping, (1.0, 1.0))))
    assert build_brep(model).polygon_gap == 0.0
    assert check_step(model).valid


@needs_ocp
def test_a_hole_that_encloses_no_area_is_left_out_as_the_mesh_leaves_it():
    # a slit that runs out and back twice, coming back 6.6e-10 beside where it started, as in
    # the fusion360 model's part 566 (seed 0): the mesh has no material from it; OCCT took
    # the face for one of bad orientation (here, of negative volume)
    a, b, c, back = (0.3, 0.5), (0.4, 0.55), (0.45, 0.45), (0.3 + 6.6e-10, 0.5)
    slit = Loop((Line(a, c), Line(c, back), Line(back, b), Line(b, a)))
    checked = check_step(plate(hole=None, holes=(slit,)))
    assert checked.valid, checked.detail
    assert checked.volume == pytest.approx(4 * T, rel=1e-12)


@needs_ocp
def test_extrusions_keep_the_mesh_builders_frame_and_booleans():
    # z plate minus an x-directed hole through its middle, the same in both builders
    hole = Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.2))], (1.0, 1.0))
    model = model_of((box((-1, -1, -1), (1, 1, 1)), Sketch(full_raster())),
                     (box((-1, -0.5, 0.0), (1, 0.5, 1.0), direction="x", op="subtract"), hole))
    shape = build_brep(model).shape
    assert shape_volume(shape) == pytest.approx(8 - 2 * math.pi * 0.2**2, rel=1e-9)
    np.testing.assert_allclose(bounds(shape), [[-1, -1, -1], [1, 1, 1]], atol=1e-7)
    assert shape_volume(shape) == pytest.approx(build_solid(model).volume, rel=VOLUME_TOLERANCE)


@needs_ocp
def test_a_raster_sketch_uses_the_polygons_the_mesh_extrudes():
    raster = np.zeros((32, 32), bool)
    raster[4:28, 4:28] = True
    raster[12:20, 12:20] = False
    model = model_of((box((-1, -1, 0), (1, 1, 0.5)), Sketch(raster)))
    checked = check_step(model)
    assert checked.valid and abs(checked.volume_difference) < 1e-6
    profiles = [Profile(rect_loop(0.1, 0.1, 0.9, 0.9), (rect_loop(0.4, 0.4, 0.6, 0.6),))]
    vector = model_of((box((-1, -1, 0), (1, 1, 0.5)), Sketch.from_profiles(profiles, (1.0, 1.0))))
    from_contours = build_brep(vector, LoopSource.CONTOUR).shape
    assert shape_volume(from_contours) == pytest.approx(build_solid(vector, LoopSource.CONTOUR).volume, rel=1e-6)


@needs_ocp
def test_denormalize_writes_source_units_and_the_same_part_gives_the_same_bytes():
    model = plate(normalization=Normalization(10.0, (100.0, 0.0, -5.0)))
    checked = check_step(model, denormalize=True)
    assert checked.valid
    assert checked.volume == pytest.approx(PLATE_VOLUME * 1000, rel=1e-9)
    np.testing.assert_allclose(bounds(read_step(checked.data)), [[90, -10, -7], [110, 10, -3]], atol=1e-6)
    assert check_step(model, denormalize=True).data == checked.data
    assert b"FILE_SCHEMA(('AUTOMOTIVE_DESIGN" in checked.data  # AP214


@needs_ocp
def test_a_transform_that_is_not_a_similarity_still_places_the_part():
    stretch = np.diag([2.0, 1.0, 1.0, 1.0])
    stretch[:3, 3] = (5.0, 0.0, 0.0)
    checked = check_step(plate(), transform=stretch)
    assert checked.valid
    # the stretch makes B-spline surfaces, integrated to about 1e-7
    assert checked.volume == pytest.approx(2 * PLATE_VOLUME, rel=1e-6)
    np.testing.assert_allclose(bounds(read_step(checked.data))[:, 0], [3, 7], atol=1e-6)


@needs_ocp
def test_a_part_that_fails_the_mesh_check_has_no_step_file_and_says_why():
    model = pinched()
    checked = check_step(model)
    assert not checked.valid and checked.data is None and checked.reason == "non-manifold edges"
    assert check_brep(model).valid  # the peers' check takes it: OCCT's solids may share an edge


@needs_ocp
def test_a_volume_that_disagrees_with_the_mesh_is_invalid_with_both_volumes(monkeypatch):
    monkeypatch.setattr("recad_core.geometry.step.shape_volume", lambda shape: 1.0)
    checked = check_step(plate())
    assert checked.reason == "STEP volume differs" and checked.data is None
    assert "STEP 1 vs solid" in checked.detail and f"+ {100 * VOLUME_TOLERANCE:g}%)" in checked.detail


# --- OCCT's exceptions -----------------------------------------------------------------

@needs_ocp
def test_occt_errors_are_every_exception_class_ocp_binds_whatever_its_base():
    from OCP.gp import gp_Dir
    from OCP.Standard import Standard_Failure
    from OCP.StdFail import StdFail_NotDone

    with pytest.raises(occt_errors()) as raised:
        gp_Dir(0.0, 0.0, 0.0)
    assert type(raised.value).__name__ == "Standard_ConstructionError"
    assert {Standard_Failure, StdFail_NotDone} <= set(occt_errors())
    assert not {Exception, ValueError, StepUnavailable} & set(occt_errors())


@needs_ocp
def test_an_exception_occt_raises_is_the_parts_reason_with_its_message():
    model = flat_arc_plate()
    assert build_brep(model).reason == INVALID_BREP and build_brep(model).detail == OCCT_FLAT_ARC
    checked = check_step(model)
    assert checked.checked.valid  # the mesh check passes: the B-rep is what fails
    assert (checked.reason, checked.detail, checked.data) == (INVALID_BREP, OCCT_FLAT_ARC, None)
    peers = check_brep(model)
    assert (peers.reason, peers.detail, peers.shape) == (INVALID_BREP, OCCT_FLAT_ARC, None)


@needs_ocp
def test_an_exception_occt_raises_after_the_build_is_the_parts_reason_too(monkeypatch):
    from OCP.TopoDS import TopoDS_Shape

    # a B-rep that came out as a null shape: OCCT raises Standard_NullObject on moving it
    monkeypatch.setattr("recad_core.geometry.step.build_brep", lambda model, source: Brep(TopoDS_Shape()))
    checked = check_step(plate(), transform=np.diag([2.0, 1.0, 1.0, 1.0]))
    assert (checked.reason, checked.detail, checked.data) == (INVALID_BREP, "Standard_NullObject", None)


@needs_ocp
@needs_zero_norm_part
def test_the_part_whose_b_rep_build_raised_is_written_as_step_once_each_extrusion_is_one_tool():
    # one Boolean of its second extrusion's seven prisms, which share arcs, left an invalid
    # solid on which merging faces raised Standard_ConstructionError
    from recad_core.part import recad_json

    model = recad_json.load(ZERO_NORM_PART)
    checked = check_step(model)
    assert checked.valid, (checked.reason, checked.detail)
    assert check_brep(model).valid


# --- the command line ------------------------------------------------------------------

@needs_ocp
def test_recad_mesh_writes_step_files_and_counts_the_invalid(tmp_path, capsys):
    from recad_core.part import recad_json
    from recad_core.cli import main

    src = tmp_path / "in"
    recad_json.save(plate(id="plate", normalization=Normalization(2.0)), src / "plate.recad.json")
    recad_json.save(replace(pinched(), id="pinched"), src / "pinched.recad.json")
    assert main(["mesh", str(src), "--out", str(tmp_path / "out"), "--format", "step", "--denormalize"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert (summary["format"], summary["valid"], summary["invalid"]) == ("step", 1, {"non-manifold edges": 1})
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["plate.step", "summary.json"]
    back = read_step((tmp_path / "out" / "plate.step").read_bytes())
    assert shape_volume(back) == pytest.approx(PLATE_VOLUME * 8, rel=1e-9)
    assert "meshed 1 of 2 models" in capsys.readouterr().out


@needs_ocp
def test_recad_mesh_counts_an_occt_exception_as_the_parts_reason_and_meshes_the_rest(tmp_path):
    from recad_core.part import recad_json
    from recad_core.cli import main

    src = tmp_path / "in"
    recad_json.save(plate(id="plate"), src / "plate.recad.json")
    recad_json.save(flat_arc_plate(id="flat"), src / "flat.recad.json")
    assert main(["mesh", str(src), "--out", str(tmp_path / "out"), "--format", "step"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert (summary["valid"], summary["invalid"]) == (1, {INVALID_BREP: 1})
    assert summary["failures"][0]["id"] == "flat" and summary["failures"][0]["detail"] == OCCT_FLAT_ARC
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["plate.step", "summary.json"]


def test_recad_mesh_step_without_ocp_is_one_error_naming_the_extra(tmp_path, monkeypatch, capsys):
    from recad_core.part import recad_json
    from recad_core.cli import main

    monkeypatch.setitem(sys.modules, "OCP.BRepAlgoAPI", None)
    recad_json.save(plate(id="plate"), tmp_path / "plate.recad.json")
    rc = main(["mesh", str(tmp_path / "plate.recad.json"), "--out", str(tmp_path / "out"), "--format", "step"])
    assert rc != 0 and "pip install 'recad[step]'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# --- recad evaluate --------------------------------------------------------------------

@needs_ocp
def test_a_set_counts_valid_b_rep_beside_the_strict_mesh_valid():
    from recad_core.evaluation.evaluate import models_set

    parts = models_set("parts", [plate(), pinched()], brep=True)
    assert (parts.valid, parts.brep_valid, parts.valid_brep) == (1, 2, 100.0)


@needs_ocp
def test_a_set_counts_an_occt_exception_as_an_invalid_b_rep_with_its_message():
    from recad_core.evaluation.evaluate import models_set

    parts = models_set("parts", [plate(id="plate"), flat_arc_plate(id="flat")], brep=True)
    assert (parts.valid, parts.brep_valid, parts.valid_brep) == (2, 1, 50.0)
    assert parts.brep_failures == [{"id": "flat", "reason": INVALID_BREP, "detail": OCCT_FLAT_ARC}]


@pytest.mark.slow
@needs_ocp
def test_the_evaluation_table_has_valid_b_rep_beside_valid():
    from recad_core.evaluation.evaluate import Protocol, evaluate, format_table, models_set

    parts = models_set("parts", [plate(), pinched()], brep=True)
    flawed = models_set("flawed", [flat_arc_plate(id="flat")], brep=True)
    result = evaluate([parts, flawed], [parts], Protocol(points=64, n_ref=4, runs=1))
    row, flawed_row = result["tables"][0]["rows"]
    assert (row["Valid"], row["Valid_brep"], row["Valid_brep_invalid"]) == (50.0, 100.0, {})
    assert (flawed_row["Valid"], flawed_row["Valid_brep"], flawed_row["Valid_brep_invalid"]) == \
        (100.0, 0.0, {INVALID_BREP: 1})
    assert flawed_row["Valid_brep_failures"][0]["detail"] == OCCT_FLAT_ARC
    header, _, line = format_table(result).splitlines()[1:4]
    cells = dict(zip([c.strip() for c in header.split("|")], [c.strip() for c in line.split("|")]))
    assert (cells["Valid %"], cells["Valid (B-rep) %"]) == ("50.00", "100.00")


def test_valid_b_rep_is_not_computed_without_ocp_and_the_table_says_why(monkeypatch):
    from recad_core.evaluation.evaluate import models_set

    monkeypatch.setitem(sys.modules, "OCP.BRepAlgoAPI", None)
    parts = models_set("parts", [plate()], brep=True)
    assert parts.valid_brep is None and "pip install 'recad[step]'" in parts.brep_note


# --- real parts ------------------------------------------------------------------------

#: Fusion 360 Gallery parts (02_3ops/batch_001.py) whose sketches have arcs and circles only.
FUSION_IDS = ("102314_91648bfc_0000", "103284_e25015aa_0003", "104453_aba0f2d1_0008", "107247_b9ff3971_0000",
              "109880_aebcec75_0002")


@needs_ocp
@needs_shared
def test_fusion_parts_with_arcs_match_fusions_volume_more_closely_than_the_mesh():
    from recad_core.data.fusion360.reader import read_batch
    from recad_core.data.fusion360.semantics import import_model

    batch = read_batch((SHARED / "02_3ops" / "batch_001.py").read_text())
    specs = {m.id: m for m in batch.models}
    for model_id in FUSION_IDS:
        model = import_model(specs[model_id], "02_3ops/batch_001.py")
        curves = [c for e in model.extrusions for p in e.sketch.profiles for loop in p.loops() for c in loop.curves]
        assert any(isinstance(c, (Arc, Circle)) for c in curves)
        checked = check_step(model, denormalize=True)  # centimetres, as Fusion's MODELS volumes
        assert checked.valid, (model_id, checked.reason, checked.detail)
        fusion = batch.reference[model_id][0]
        step_error, mesh_error = abs(checked.volume / fusion - 1), abs(checked.solid_volume / fusion - 1)
        assert step_error < 1e-9 and step_error < mesh_error, (model_id, step_error, mesh_error)


@pytest.mark.slow
@pytest.mark.usefixtures("one_torch_thread")
@needs_ocp
def test_two_hundred_generated_parts_are_all_written_and_read_back(tmp_path):
    """Of the procedural model's parts. The fusion360 model's are measured instead
    (docs/step.md): 992 of its 994 mesh-valid parts of 1,000 (seed 0) pass, and part 32,
    one of the two that do not, is among its first 200."""
    from recad_core.batch.generate import run_generate
    from recad_core.generation.pipeline import RecadPipeline

    out = tmp_path / "gen"
    summary = run_generate(RecadPipeline.from_pretrained(bundled.model("procedural").folder), out, count=200, seed=0,
                           fmt="step", progress=False)
    assert not [r for r in summary["invalid"] if "STEP" in r or "B-rep" in r], summary["invalid"]
    files = sorted(out.glob("*.step"))
    assert len(files) == summary["valid"] >= 150
    for path in files:
        back = read_step(path.read_bytes())
        assert back is not None and brep_module.analyzer_valid(back) and shape_volume(back) > 0, path.name
