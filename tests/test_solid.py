"""build_solid: sketches placed on box faces, prisms on the grid, ordered Booleans, reasons for
bad geometry and exceptions for bugs."""

import math

import numpy as np
import pytest

from recad_core.geometry import solid as solid_mod
from recad_core.part.boxes import Direction
from recad_core.part.curves import CHORD_TOLERANCE, Arc, Line, Loop, Profile
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import (GRID, MIN_VOLUME, LoopSource, build_solid, extrusion_prism, extrusion_solid, snap,
                              unit_cross_section)
from recad_core.geometry.validity import check_part

from helpers import box, circle_loop, full_raster, full_sketch, model_of, rect_loop, square_profile

# an off-centre box with different sizes on every axis, so a swapped axis shows
LO, HI = (-0.5, -0.3, -0.2), (0.7, 0.4, 0.9)
#: The most a coordinate moves onto the grid: half a step, after Clipper's rounding (1e-8).
SNAPPED = GRID


def bounds(solid):
    bb = np.asarray(solid.manifold.bounding_box())
    return bb[:3], bb[3:]


def corner_sketch(rows: slice, cols: slice) -> Sketch:
    r = np.zeros((32, 32), bool)
    r[rows, cols] = True
    return Sketch(r)


def sketches_of_the_whole_face(direction):
    b = box(LO, HI, direction)
    u0, u1, v0, v1 = b.face_bounds
    w, h = u1 - u0, v1 - v0
    frame = (w / max(w, h), h / max(w, h))  # isotropic frame, longer side 1
    return {
        "raster": Sketch(full_raster()),
        "vector unit frame": Sketch.from_profiles([square_profile()], (1.0, 1.0)),
        "vector isotropic frame": Sketch.from_profiles([square_profile(*frame)], frame),
        "fine raster": Sketch.from_raster(full_raster(256)),
    }


@pytest.mark.parametrize("direction", list(Direction))
@pytest.mark.parametrize("source", list(LoopSource))
@pytest.mark.parametrize("kind", ["raster", "vector unit frame", "vector isotropic frame", "fine raster"])
def test_full_sketch_gives_exactly_the_box(direction, source, kind):
    sketch = sketches_of_the_whole_face(direction)[kind]
    b = box(LO, HI, direction)
    s = build_solid(model_of((b, sketch)), source)
    assert s.valid, s.reason
    lo, hi = bounds(s)
    # exactly the box with its corners on the grid
    np.testing.assert_array_equal(lo, snap(np.array(LO)))
    np.testing.assert_array_equal(hi, snap(np.array(HI)))
    assert s.volume == pytest.approx(float(np.prod(snap(np.array(HI)) - snap(np.array(LO)))), rel=1e-12)


@pytest.mark.parametrize("direction", list(Direction))
def test_top_left_pixels_land_at_u_min_v_max(direction):
    b = box(LO, HI, direction)
    u_axis, v_axis, n_axis = direction.frame
    u0, u1, v0, v1 = b.face_bounds
    s = build_solid(model_of((b, corner_sketch(slice(0, 4), slice(0, 4)))))
    assert s.valid, s.reason
    lo, hi = bounds(s)
    du, dv = 4 / 32 * (u1 - u0), 4 / 32 * (v1 - v0)
    assert (lo[u_axis], hi[u_axis]) == pytest.approx((u0, u0 + du), abs=SNAPPED)
    assert (lo[v_axis], hi[v_axis]) == pytest.approx((v1 - dv, v1), abs=SNAPPED)
    assert (lo[n_axis], hi[n_axis]) == pytest.approx(b.height_range, abs=SNAPPED)


@pytest.mark.parametrize("direction", list(Direction))
def test_bottom_right_pixels_land_at_u_max_v_min(direction):
    b = box(LO, HI, direction)
    u_axis, v_axis, _ = direction.frame
    u0, u1, v0, v1 = b.face_bounds
    s = build_solid(model_of((b, corner_sketch(slice(28, 32), slice(24, 32)))))
    lo, hi = bounds(s)
    assert (lo[u_axis], hi[u_axis]) == pytest.approx((u1 - 8 / 32 * (u1 - u0), u1), abs=SNAPPED)
    assert (lo[v_axis], hi[v_axis]) == pytest.approx((v0, v0 + 4 / 32 * (v1 - v0)), abs=SNAPPED)


@pytest.mark.parametrize("direction", list(Direction))
def test_vector_profile_corner_matches_raster_corner(direction):
    # the vector frame's (0, 1) corner is the raster's top-left
    b = box(LO, HI, direction)
    vec = Sketch.from_profiles([Profile(rect_loop(0.0, 0.875, 0.125, 1.0))], (1.0, 1.0))
    ras = corner_sketch(slice(0, 4), slice(0, 4))
    sv, sr = build_solid(model_of((b, vec))), build_solid(model_of((b, ras)))
    for a, c in zip(bounds(sv), bounds(sr)):
        np.testing.assert_allclose(a, c, atol=1e-9)


def test_extrusion_solid_is_a_prism_over_the_height():
    b = box((-1, -1, -0.25), (1, 1, 0.75), "z")
    section = unit_cross_section(Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.25))], (1, 1)))
    prism = extrusion_solid(b, section)
    # the unit disc of radius 0.25 on a 2 x 2 face is a disc of radius 0.5; its polygon is
    # inscribed, short by at most perimeter x CHORD_TOLERANCE (relative: 2 tol / r)
    exact = math.pi * 0.5**2 * 1.0
    assert exact * (1 - 2 * CHORD_TOLERANCE / 0.25) <= prism.volume() < exact
    np.testing.assert_allclose(prism.bounding_box(), (-0.5, -0.5, -0.25, 0.5, 0.5, 0.75), atol=1e-12)


# --- Booleans ----------------------------------------------------------------------------

def test_union_of_overlapping_boxes():
    a = box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5), "z")
    b = box((0.0, -0.5, -0.5), (1.0, 0.5, 0.5), "x")
    s = build_solid(model_of((a, full_sketch()), (b, full_sketch())))
    assert s.valid
    assert s.volume == pytest.approx(1.5, rel=1e-12)
    assert s.manifold.genus() == 0


def test_union_of_disjoint_boxes_is_one_solid_of_both():
    a = box((-1, -1, -1), (-0.5, -0.5, -0.5))
    b = box((0.5, 0.5, 0.5), (1, 1, 1), "y")
    s = build_solid(model_of((a, full_sketch()), (b, full_sketch())))
    assert s.valid and s.volume == pytest.approx(2 * 0.125)
    assert len(s.manifold.decompose()) == 2


def test_subtract_a_through_hole_vector_circle():
    base = box((-1, -1, -0.5), (1, 1, 0.5), "z")
    # radius 0.25 of the unit face = 0.5 world units, through the whole height
    hole = box((-1, -1, -0.5), (1, 1, 0.5), "z", "subtract")
    disc = Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.25))], (1, 1))
    s = build_solid(model_of((base, full_sketch()), (hole, disc)))
    assert s.valid
    expected = 4.0 - math.pi * 0.5**2 * 1.0
    # the polygon is inscribed, within CHORD_TOLERANCE (frame units) of the circle
    assert s.volume == pytest.approx(expected, rel=1e-3)
    assert s.volume > expected
    assert s.manifold.genus() == 1


def test_subtract_a_through_hole_raster_square_is_exact():
    base = box((-1, -1, -1), (1, 1, 1), "y")
    r = np.ones((32, 32), bool)
    r[8:24, 8:24] = False  # hole: half the face's width and height
    s = build_solid(model_of((base, full_sketch()), (box(direction="y", op="subtract"), corner_sketch(slice(8, 24), slice(8, 24)))))
    t = build_solid(model_of((base, Sketch(r))))
    assert s.valid and t.valid
    assert s.volume == pytest.approx(8.0 - 2.0, rel=1e-12)
    assert t.volume == pytest.approx(8.0 - 2.0, rel=1e-12)
    assert s.manifold.genus() == t.manifold.genus() == 1


def test_booleans_apply_in_order():
    whole = box((-1, -1, -1), (1, 1, 1))
    cut = box((-0.5, -0.5, -1), (0.5, 0.5, 1), op="subtract")
    refill = box((-0.5, -0.5, -0.25), (0.5, 0.5, 0.25))
    first_cut = build_solid(model_of((whole, full_sketch()), (cut, full_sketch()), (refill, full_sketch())))
    last_cut = build_solid(model_of((whole, full_sketch()), (refill, full_sketch()),
                                    (box((-0.5, -0.5, -1), (0.5, 0.5, 1), op="subtract"), full_sketch())))
    assert first_cut.volume == pytest.approx(8 - 2 + 0.5)
    assert last_cut.volume == pytest.approx(8 - 2)


def test_subtract_outside_the_material_changes_nothing():
    a = box((-1, -1, -1), (0, 0, 0))
    far = box((0.5, 0.5, 0.5), (1, 1, 1), op="subtract")
    s = build_solid(model_of((a, full_sketch()), (far, full_sketch())))
    assert s.valid and s.volume == pytest.approx(1.0)


def test_subtract_everything_is_reason_empty_solid():
    a = box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))
    all_of_it = box(op="subtract")
    s = build_solid(model_of((a, full_sketch()), (all_of_it, full_sketch())))
    assert not s.valid
    assert s.reason == "empty solid"
    assert "extrusion 1" in s.detail and "subtract" in s.detail
    assert s.manifold is None and s.volume == 0.0


def test_too_small_a_solid_is_empty():
    tiny = box((0, 0, 0), (1e-4, 1e-4, 1e-4))
    s = build_solid(model_of((tiny, full_sketch())))
    assert s.volume == 0.0 and s.reason == "empty solid" and 1e-12 < MIN_VOLUME


def test_sketch_of_only_specks_is_reason_empty_sketch():
    r = np.zeros((32, 32), bool)
    r[3, 3] = r[20, 27] = True  # single pixels: contour extraction drops them
    s = build_solid(model_of((box(), full_sketch()), (box(op="subtract"), Sketch(r))))
    assert s.reason == "empty sketch" and s.detail == "extrusion 1" and s.manifold is None


def test_contour_of_a_sketch_too_small_for_its_raster_is_reason_empty_sketch():
    tiny = Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.004))], (1, 1))
    assert build_solid(model_of((box(), tiny))).valid  # the vector profile has an area
    s = build_solid(model_of((box(), tiny)), LoopSource.CONTOUR)
    assert s.reason == "empty sketch" and s.detail == "extrusion 0"


def test_a_recad_bug_surfaces_as_an_exception(monkeypatch):
    # bad geometry is a reason, but an error in RECAD's own code must not become one
    def broken(*args, **kwargs):
        raise TypeError("a bug in contour extraction")

    monkeypatch.setattr(solid_mod, "extract_cross_section", broken)
    with pytest.raises(TypeError, match="a bug in contour extraction"):
        build_solid(model_of((box(), full_sketch())))


def test_loop_source_accepts_its_string_values():
    m = model_of((box(), Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.3))], (1, 1))))
    assert build_solid(m, "contour").volume == build_solid(m, LoopSource.CONTOUR).volume
    assert build_solid(m, "auto").volume == build_solid(m, LoopSource.AUTO).volume


def test_valid_model_is_watertight_manifold():
    m = model_of(
        (box((-1, -1, -0.5), (1, 1, 0.5), "z"), Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.45))], (1, 1))),
        (box((-0.2, -1, -0.2), (0.2, 1, 0.2), "y", "subtract"), full_sketch()),
        (box((-1, -0.1, -0.1), (1, 0.1, 0.8), "x"), corner_sketch(slice(0, 32), slice(0, 16))),
    )
    s = build_solid(m)
    assert s.valid and s.reason is None and s.detail == ""
    man = s.manifold
    assert man.status().name == "NoError"
    assert not man.is_empty() and man.volume() > 0
    mesh = man.to_mesh()
    tris = np.asarray(mesh.tri_verts)
    # closed 2-manifold: every edge is shared by exactly two triangles, in opposite directions
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    directed = {tuple(e) for e in edges}
    assert len(directed) == len(edges)
    assert all((b, a) in directed for a, b in directed)
    # and it stays inside the union of its boxes
    lo, hi = bounds(s)
    assert (lo >= -1 - 1e-9).all() and (hi <= 1 + 1e-9).all()


# --- loop sources ------------------------------------------------------------------------

SHAPES = {
    "disc": [Profile(circle_loop(0.5, 0.5, 0.4))],
    "plate with hole": [Profile(rect_loop(0.1, 0.2, 0.9, 0.8), (circle_loop(0.5, 0.5, 0.15),))],
}


# CONTOUR traces the finest raster. Measured (contour - auto) / auto volume: 32x32 only:
# disc +0.031, plate +0.042 (the 32x32 raster's quantization); with a 256x256 raster:
# disc +0.0011, plate -0.0018.
@pytest.mark.parametrize("hi, bound", [(None, 0.06), (256, 0.005)])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_contour_and_auto_agree_in_volume(shape, hi, bound):
    sketch = Sketch.from_profiles(SHAPES[shape], (1, 1), hi_resolution=hi)
    m = model_of((box((-0.5, -0.5, 0), (0.5, 0.5, 0.5), "x"), sketch))
    auto, contour = build_solid(m, LoopSource.AUTO), build_solid(m, LoopSource.CONTOUR)
    assert auto.valid and contour.valid
    assert abs(contour.volume - auto.volume) / auto.volume <= bound


def test_auto_uses_contours_when_there_are_no_profiles():
    r = np.zeros((32, 32), bool)
    r[4:20, 6:30] = True
    m = model_of((box(), Sketch(r)))
    assert build_solid(m, LoopSource.AUTO).volume == build_solid(m, LoopSource.CONTOUR).volume
    assert build_solid(m).volume == pytest.approx(4 * 2 * (16 * 24) / 1024)


# --- shared faces and planes ---------------------------------------------------------------

def vertices(solid):
    return np.asarray(solid.manifold.to_mesh().vert_properties)[:, :3]


def test_every_vertex_of_a_prism_is_on_the_grid():
    sketch = Sketch.from_profiles([Profile(rect_loop(0.1, 0.1, 0.9, 0.7), (circle_loop(0.4, 0.4, 0.17),))], (1, 0.8))
    v = vertices(build_solid(model_of((box(LO, HI, "y"), sketch))))
    np.testing.assert_array_equal(v, snap(v))


@pytest.mark.parametrize("gap", [3e-16, -3e-16, 3e-9, -3e-9])
def test_unions_meant_to_share_a_face_merge_into_one_solid(gap):
    # the faces at x = -0.3 are `gap` apart: as two solids, the export would weld them into
    # a double wall
    a = box((-1, -0.5, -0.5), (-0.3, 0.5, 0.5))
    b = box((-0.3 + gap, -0.2, -0.5), (0.6, 0.2, 0.1))
    checked = check_part(model_of((a, full_sketch()), (b, full_sketch())))
    assert checked.valid
    assert len(checked.solid.manifold.decompose()) == 1
    assert checked.solid.volume == pytest.approx(0.7 + 0.9 * 0.4 * 0.6, rel=1e-5)


def test_a_plane_reached_through_two_sketch_frames_is_one_plane():
    # the inner face of the first block is 1/7 of the way across a frame of height 1/3; the
    # second box starts there, computed the other way round
    frame = (1.0, 1.0 / 3.0)
    block = Sketch.from_profiles([Profile(rect_loop(0.0, 0.0, 1.0 / 7.0, 1.0 / 3.0))], frame)
    bridge = box((-1 + 2 / 7, -0.2, -0.5), (0.5, 0.2, 0.0))
    s = build_solid(model_of((box((-1, -1 / 3, -0.5), (1, 1 / 3, 0.5)), block), (bridge, full_sketch())))
    assert s.valid and len(s.manifold.decompose()) == 1 and s.manifold.genus() == 0


def test_adjacent_profiles_of_one_sketch_merge_into_one_region():
    # two halves of a disc (arcs sampled from opposite ends) and a rectangle sharing an edge
    top = Profile(Loop((Arc((0.2, 0.5), (0.5, 0.8), (0.8, 0.5)), Line((0.8, 0.5), (0.2, 0.5)))))
    bottom = Profile(Loop((Arc((0.8, 0.5), (0.5, 0.2), (0.2, 0.5)), Line((0.2, 0.5), (0.8, 0.5)))))
    side = Profile(rect_loop(0.8, 0.4, 0.95, 0.6))
    checked = check_part(model_of((box(), Sketch.from_profiles([top, bottom, side], (1, 1)))))
    assert checked.valid
    assert len(checked.solid.manifold.decompose()) == 1 and checked.solid.manifold.genus() == 0


@pytest.mark.parametrize("seed", range(20))
def test_raster_outlines_stay_joined_on_a_face_only_a_few_grid_steps_a_pixel(seed):
    # 0.1 x 0.000101: a pixel is 3.3 grid steps across the thin side, so contour
    # extraction's quarter-pixel necks vanish on the grid and the grid-sized ones join
    rng = np.random.default_rng(seed)
    raster = rng.random((32, 32)) < rng.uniform(0.05, 0.95)
    checked = check_part(model_of((box((0, 0, 0), (0.1, 0.1, 0.000101), "y"), Sketch(raster))))
    assert checked.valid, checked.detail


@pytest.mark.parametrize("source", list(LoopSource))
def test_extrusion_prism_is_the_prism_build_solid_makes(source):
    r = np.zeros((32, 32), bool)
    r[10, 10] = r[11, 11] = True  # joined by a neck only on the raster path
    for sketch in (Sketch(r), Sketch.from_profiles(SHAPES["plate with hole"], (1, 1), hi_resolution=64)):
        model = model_of((box(LO, HI, "y"), sketch))
        prism = extrusion_prism(model.extrusions[0], source)
        assert prism.volume() == build_solid(model, source).volume
        assert prism.num_vert() == build_solid(model, source).manifold.num_vert()


def test_a_build_that_goes_on_from_the_first_steps_is_the_build_from_the_start():
    """What holding a part together relies on when it rebuilds a model with one extrusion swapped."""
    extrusions = ((box((-1, -1, -1), (1, 1, 0)), full_sketch()),
                  (box((-0.4, -0.4, 0), (0.4, 0.4, 1)), Sketch.from_profiles(SHAPES["plate with hole"], (1, 1))),
                  (box((-0.2, -1, -1), (0.2, 1, 1), "x", op="subtract"), corner_sketch(slice(4, 20), slice(2, 30))))
    model = model_of(*extrusions)
    whole = build_solid(model)
    assert whole.valid and len(whole.steps) == 3 and whole.steps[-1] is whole.manifold
    for k in (1, 2):
        rest = model.extrusions[k:]
        again = solid_mod.combine([extrusion_prism(e) for e in rest], [e.box.op for e in rest], prefix=whole.steps[:k])
        a, b = whole.manifold.to_mesh(), again.manifold.to_mesh()
        assert np.array_equal(a.vert_properties, b.vert_properties) and np.array_equal(a.tri_verts, b.tri_verts)
        assert again.steps[:k] == whole.steps[:k]


def test_a_build_that_fails_says_where_counting_the_steps_it_went_on_from():
    model = model_of((box(), full_sketch()), (box(op="subtract"), full_sketch()))
    first = build_solid(model_of((box(), full_sketch())))
    failed = solid_mod.combine([extrusion_prism(model.extrusions[1])], [model.extrusions[1].box.op],
                               prefix=first.steps)
    assert (failed.reason, failed.detail) == ("empty solid", "after extrusion 1 (subtract)")
    assert failed.steps == ()
