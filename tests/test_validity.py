"""The one validity check: a part is valid when it builds, its exported file reads back, and
the welded mesh has exactly two oppositely oriented faces on every edge."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import trimesh

from recad_core.part import recad_json
from recad_core.part.curves import Profile
from recad_core.data.deepcad import import_deepcad
from recad_core.geometry.formats import MESH_FORMATS
from recad_core.part.model import Normalization
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import LoopSource
from recad_core.data.synth.generate import synth_model
from recad_core.geometry.validity import check_part, read_back

from helpers import box, circle_loop, full_sketch, model_of, rect_loop

DEEPCAD_SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "deepcad_samples"
#: The imported samples that are pinched by design, like two cubes sharing an edge: no
#: tolerance can tell merged from apart there, so the check must report them. 00340253: a
#: plate that meets a U-shaped block only along the edges of its channel; 00820585: a panel
#: that meets two others only along edges. Four touch only along a circle, which sampling
#: every circle on one angle grid (curves.py) makes exact: 00380092 and 00380593 stack tubes
#: whose lower bore is the upper tube's outer circle, 00340336 ends rods at a plate's holes of
#: the same radius, 00380253 puts a cylinder under a plate whose outline hugs its circle.
DEEPCAD_PINCHED = {"00340253", "00820585", "00340336", "00380092", "00380253", "00380593"}


def unit_cube(lo=(0.0, 0.0, 0.0)):
    return box(lo, tuple(c + 1.0 for c in lo)), full_sketch()


def welded(data: bytes, fmt: str) -> trimesh.Trimesh:
    mesh = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh")
    mesh.merge_vertices()
    return mesh


def as_bytes(mesh: trimesh.Trimesh, fmt: str) -> bytes:
    data = mesh.export(file_type=fmt)
    return data.encode() if isinstance(data, str) else data


# --- what is valid ------------------------------------------------------------------------

@pytest.mark.parametrize("fmt", MESH_FORMATS)
def test_a_closed_box_is_valid_in_every_format(fmt):
    checked = check_part(model_of(unit_cube((-0.5, -0.5, -0.5))), fmt=fmt)
    assert checked.valid and checked.reason is None and checked.detail == ""
    assert checked.solid.valid and checked.solid.volume == pytest.approx(1.0)
    back = welded(checked.data, fmt)
    assert back.is_watertight and back.is_winding_consistent
    assert back.volume == pytest.approx(1.0)
    assert checked.mesh.volume == pytest.approx(1.0)


def test_two_cubes_sharing_only_an_edge_are_invalid_and_not_exported():
    checked = check_part(model_of(unit_cube((-1.0, -1.0, -0.5)), unit_cube((0.0, 0.0, -0.5))))
    assert checked.solid.valid  # manifold3d itself is satisfied: it keeps the edge twice
    assert not checked.valid
    assert checked.reason == "non-manifold edges"
    assert checked.detail.startswith("1 edges with 4 faces, first near (0, 0,")
    assert checked.data is None and checked.mesh is None


def test_regions_of_one_sketch_touching_at_a_corner_are_the_same_case():
    # extruded, two squares that touch at a corner are two boxes sharing an edge
    sketch = Sketch.from_profiles([Profile(rect_loop(0.1, 0.1, 0.5, 0.5)), Profile(rect_loop(0.5, 0.5, 0.9, 0.9))],
                                  (1.0, 1.0))
    checked = check_part(model_of((box(), sketch)))
    assert checked.reason == "non-manifold edges" and "with 4 faces" in checked.detail


def test_an_invalid_solid_gives_the_solid_reason():
    checked = check_part(model_of(unit_cube(), (box(op="subtract"), full_sketch())))
    assert not checked.valid and checked.reason == "empty solid" and checked.data is None
    assert "extrusion 1" in checked.detail


# --- reading foreign or broken files ------------------------------------------------------

def test_a_mesh_with_one_flipped_face_has_inconsistent_winding():
    cube = trimesh.creation.box()
    faces = cube.faces.copy()
    faces[0] = faces[0][::-1]
    for fmt in ("stl", "ply", "obj"):
        mesh, problem = read_back(as_bytes(trimesh.Trimesh(cube.vertices, faces, process=False), fmt), fmt)
        assert mesh is None
        assert problem[0] == "inconsistent winding" and "first near" in problem[1]


def test_an_inside_out_mesh_is_not_positive():
    cube = trimesh.creation.box()
    inside_out = trimesh.Trimesh(cube.vertices, cube.faces[:, ::-1], process=False)
    _, problem = read_back(as_bytes(inside_out, "stl"), "stl")
    assert problem == ("export not positive", "stl volume -1")


def test_an_open_mesh_has_edges_with_one_face():
    cube = trimesh.creation.box()
    _, problem = read_back(as_bytes(trimesh.Trimesh(cube.vertices, cube.faces[:-2], process=False), "stl"), "stl")
    assert problem[0] == "non-manifold edges" and problem[1].startswith("4 edges with 1 faces")


@pytest.mark.parametrize("data, fmt", [(b"definitely not a mesh", "glb"), (b"PK\x03\x04 truncated", "3mf"),
                                       (b"v 0 0 0\nv 1 0 0\nf 1 2 9\n", "obj")])
def test_an_unreadable_file_is_a_reason(data, fmt):
    mesh, problem = read_back(data, fmt)
    assert mesh is None
    assert problem[0] == "export unreadable" and problem[1].startswith(f"{fmt}: ")


def test_an_empty_file_has_no_triangles():
    assert read_back(b"solid empty\nendsolid empty\n", "stl") == (None, ("export has no triangles", ""))


# --- where the checked mesh is ------------------------------------------------------------

def plate_with_hole():
    plate = Sketch.from_profiles([Profile(rect_loop(0.0, 0.0, 1.0, 0.5), (circle_loop(0.3, 0.25, 0.1),))],
                                 (1.0, 0.5))
    return model_of((box((-1, -0.5, -0.1), (1, 0.5, 0.1), "z"), plate),
                    (box((0.2, -0.3, 0.1), (0.8, 0.3, 0.5), "z"), full_sketch()),
                    normalization=Normalization(25.0, (100.0, -50.0, 10.0)))


@pytest.mark.parametrize("fmt", MESH_FORMATS)
def test_denormalize_checks_the_mesh_in_source_units(fmt):
    model = plate_with_hole()
    normalized, source = check_part(model, fmt=fmt), check_part(model, fmt=fmt, denormalize=True)
    assert normalized.valid and source.valid
    np.testing.assert_allclose(welded(source.data, fmt).bounds,
                               model.normalization.to_source(welded(normalized.data, fmt).bounds), atol=1e-4)
    assert source.mesh.volume == pytest.approx(normalized.mesh.volume * 25.0**3, rel=1e-5)


def test_transform_moves_the_checked_mesh():
    model = plate_with_hole()
    turn = np.array([[0.0, -1.0, 0.0, 3.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, -2.0], [0.0, 0.0, 0.0, 1.0]])
    plain, moved = check_part(model), check_part(model, transform=turn)
    assert moved.valid
    expected = trimesh.transform_points(plain.mesh.vertices, turn)
    np.testing.assert_allclose(moved.mesh.bounds, [expected.min(axis=0), expected.max(axis=0)], atol=1e-6)
    assert moved.mesh.volume == pytest.approx(plain.mesh.volume, rel=1e-6)


# --- real and synthetic parts -------------------------------------------------------------

@pytest.fixture(scope="module")
def deepcad_models(tmp_path_factory):
    if not DEEPCAD_SAMPLES.is_dir():
        pytest.skip(f"the shared DeepCAD samples are not at {DEEPCAD_SAMPLES}")
    out = tmp_path_factory.mktemp("deepcad")
    report = import_deepcad(DEEPCAD_SAMPLES, out, check_bbox=False)
    assert report["imported"] > 0
    return {recad_json.model_id(p): recad_json.load(p) for p in sorted(out.rglob("*" + recad_json.SUFFIX))}


@pytest.mark.parametrize("denormalize", [False, True], ids=["normalized", "source units"])
def test_every_imported_deepcad_sample_but_the_pinched_ones_is_valid(deepcad_models, denormalize):
    invalid = {}
    for name, model in deepcad_models.items():
        checked = check_part(model, denormalize=denormalize)
        if not checked.valid:
            invalid[name] = checked.reason
            continue
        back = welded(checked.data, "stl")
        assert back.is_watertight and back.is_winding_consistent, name
    assert invalid == {name: "non-manifold edges" for name in DEEPCAD_PINCHED}


@pytest.mark.parametrize("source", list(LoopSource))
def test_synthetic_parts_are_valid(source):
    for i in range(300):
        checked = check_part(synth_model(0, i), source=source)
        assert checked.valid, (i, checked.reason, checked.detail)
        back = welded(checked.data, "stl")
        assert back.is_watertight and back.is_winding_consistent, i
