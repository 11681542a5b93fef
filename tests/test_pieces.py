"""One-piece parts: pieces of a solid, union boxes that hold together, sketches that fill
their box face, boxes fitted to sampled sketches, and the rule a sampled candidate passes."""

from __future__ import annotations

import numpy as np
import pytest

from recad_core.part.curves import Arc, Line, Loop, Profile
from recad_core.geometry.pieces import (NOT_FILLED, PIECES, PieceRule, fills_face, fit_to_sketch, in_proportion,
                               material_bounds, one_piece, piece_count, union_groups)
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import build_solid

from helpers import N, box, circle_loop, full_sketch, model_of, rect_loop


def raster_with(rows: slice, cols: slice) -> Sketch:
    image = np.zeros((N, N), bool)
    image[rows, cols] = True
    return Sketch(image)


def test_a_solid_is_counted_in_its_connected_pieces():
    joined = model_of((box((-1, -1, -1), (1, 1, 0)), full_sketch()),
                      (box((-0.5, -0.5, 0), (0.5, 0.5, 1)), full_sketch()))
    apart = model_of((box((-1, -1, -1), (-0.5, 1, 1)), full_sketch()), (box((0.5, -1, -1), (1, 1, 1)), full_sketch()))
    assert one_piece(joined) is True and one_piece(apart) is False
    assert piece_count(build_solid(apart).manifold) == 2


def test_a_cut_through_the_middle_makes_two_pieces():
    cut = box((-0.1, -1, -1), (0.1, 1, 1), "z", "subtract")
    assert piece_count(build_solid(model_of((box(), full_sketch()), (cut, full_sketch()))).manifold) == 2


def test_union_boxes_hold_together_when_they_share_a_face_area_or_a_volume():
    top = box((-1, -1, 0.8), (1, 1, 1))
    leg = box((-1, -1, -1), (-0.8, -0.8, 0.8))  # touches the top's underside
    overlapping = box((0.5, 0.5, -1), (0.7, 0.7, 0.9))
    floating = box((0.0, 0.0, -1), (0.2, 0.2, 0.7))  # below the top, 0.1 apart
    edge_only = box((-0.8, -0.8, 0.0), (-0.6, -0.6, 0.5))  # meets `leg` only along a vertical edge
    assert union_groups([top, leg, overlapping]) == [[0, 1, 2]]
    assert union_groups([top, leg, floating]) == [[0, 1], [2]]
    assert union_groups([leg, edge_only]) == [[0], [1]]
    # a cut never joins or separates anything by itself
    assert union_groups([top, box((-1, -1, -1), (1, 1, 1), "z", "subtract"), floating]) == [[0], [2]]


def test_a_sketch_fills_its_face_when_its_material_reaches_all_four_sides():
    assert fills_face(full_sketch())
    assert not fills_face(raster_with(slice(0, N), slice(1, N)))  # the left column is empty
    assert not fills_face(raster_with(slice(0, N - 1), slice(0, N)))  # the bottom row is empty
    cross = np.zeros((N, N), bool)
    cross[N // 2 - 2:N // 2 + 2, :] = cross[:, N // 2 - 2:N // 2 + 2] = True
    assert fills_face(Sketch(cross))  # touching each side once is enough
    inner = Sketch.from_profiles([Profile(rect_loop(0.1, 0.0, 1.0, 1.0))], (1.0, 1.0))
    assert not fills_face(inner)
    assert material_bounds(inner) == pytest.approx((0.1, 0.0, 1.0, 1.0))


def test_a_full_sketch_keeps_its_box():
    b = box((-1, -1, -1), (1, 1, 0))
    sketch = full_sketch()
    fitted = fit_to_sketch(b, sketch, 0.01)
    assert fitted.box == b and fitted.sketch is sketch


def test_a_raster_box_is_fitted_to_the_material_and_the_solid_stays_the_same():
    b = box((-1, -1, -1), (1, 1, 0))
    sketch = raster_with(slice(8, 24), slice(0, 16))  # rows 8..23 (v 0.25..0.75), columns 0..15 (u 0..0.5)
    fitted = fit_to_sketch(b, sketch, 0.01)
    np.testing.assert_allclose(fitted.box.min, (-1, -0.5, -1))
    np.testing.assert_allclose(fitted.box.max, (0, 0.5, 0))
    assert fills_face(fitted.sketch) and fitted.sketch.raster.all()
    before = build_solid(model_of((b, sketch))).manifold
    after = build_solid(model_of((fitted.box, fitted.sketch))).manifold
    assert after.volume() == pytest.approx(before.volume(), rel=1e-9)
    np.testing.assert_allclose(after.bounding_box(), before.bounding_box(), atol=1e-6)


def test_a_vector_box_is_fitted_without_stretching_its_profiles():
    b = box((-1, -1, -1), (1, 1, 1), "x")  # face u = y, v = z
    profile = Profile(rect_loop(0.2, 0.5, 0.6, 0.75))  # in a unit frame
    sketch = Sketch.from_profiles([profile], (1.0, 1.0))
    fitted = fit_to_sketch(b, sketch, 0.01)
    np.testing.assert_allclose(fitted.box.min, (-1, -0.6, 0.0))
    np.testing.assert_allclose(fitted.box.max, (1, 0.2, 0.5))
    assert fitted.sketch.frame == pytest.approx((1.0, 0.625))  # the profile's own aspect, longer side 1
    assert fills_face(fitted.sketch)
    before = build_solid(model_of((b, sketch))).manifold
    after = build_solid(model_of((fitted.box, fitted.sketch))).manifold
    assert after.volume() == pytest.approx(before.volume(), rel=1e-6)
    np.testing.assert_allclose(after.bounding_box(), before.bounding_box(), atol=1e-6)


def disc() -> Sketch:
    return Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.5))], (1.0, 1.0))


def test_a_circle_on_a_face_of_another_aspect_gets_a_square_face_of_the_same_area_and_centre():
    b = box((-1, -0.5, 0), (1, 0, 1))  # face 2 x 0.5 about (0, -0.25)
    fitted = fit_to_sketch(b, disc(), 0.01)
    np.testing.assert_allclose(fitted.box.min, (-0.5, -0.75, 0))
    np.testing.assert_allclose(fitted.box.max, (0.5, 0.25, 1))
    solid = build_solid(model_of((fitted.box, fitted.sketch))).manifold
    np.testing.assert_allclose(solid.bounding_box(), (-0.5, -0.75, 0, 0.5, 0.25, 1), atol=1e-6)  # round, 1 across


def test_a_sketch_without_round_curves_keeps_the_face_it_fills():
    b = box((-1, -0.5, 0), (1, 0, 1))
    square = Sketch.from_profiles([Profile(rect_loop(0.0, 0.0, 1.0, 1.0))], (1.0, 1.0))
    assert not square.has_round_curves and disc().has_round_curves
    assert in_proportion(b, square, 0.01) == b
    assert in_proportion(b, full_sketch(), 0.01) == b  # a raster: no frame of its own


def test_a_proportioned_face_stays_inside_the_normalized_range():
    near_the_side = in_proportion(box((0.6, -1, 0), (1, 1, 1)), disc(), 0.01)  # 0.4 x 2 at the +x side
    side = np.sqrt(0.4 * 2)
    np.testing.assert_allclose(near_the_side.min, (1 - side, -side / 2, 0))
    np.testing.assert_allclose(near_the_side.max, (1, side / 2, 1))
    slot = Sketch.from_profiles([Profile(Loop((Line((0.05, 0.0), (0.95, 0.0)), Arc((0.95, 0.0), (1.0, 0.05), (0.95, 0.1)),
                                               Line((0.95, 0.1), (0.05, 0.1)), Arc((0.05, 0.1), (0.0, 0.05), (0.05, 0.0)))))],
                                (1.0, 0.1))
    # on a 2 x 2 face, the face of equal area would be 6.3 long: the largest one of the slot's aspect inside it
    fitted = in_proportion(box((-1, -1, 0), (1, 1, 1)), slot, 0.01)
    np.testing.assert_allclose(fitted.min, (-1, -0.1, 0))
    np.testing.assert_allclose(fitted.max, (1, 0.1, 1))
    assert in_proportion(box((-1, -1, 0), (1, 1, 1)), slot, 0.5) is None  # thinner than the minimum


def test_a_fitted_face_thinner_than_the_minimum_is_no_extrusion():
    assert fit_to_sketch(box((-1, -1, -1), (1, 1, 0)), raster_with(slice(0, 32), slice(0, 1)), 0.1) is None


def test_the_rule_wants_one_piece_unless_allowed_or_the_layout_falls_apart():
    assert PieceRule.of(boxes=None, allow_pieces=False) == PieceRule(True)
    allowed = PieceRule.of(boxes=None, allow_pieces=True)
    assert not allowed.one_piece and "allow pieces" in allowed.why
    together = (box((-1, -1, 0.8), (1, 1, 1)), box((-1, -1, -1), (-0.8, -0.8, 0.8)))
    assert PieceRule.of(boxes=together, allow_pieces=False) == PieceRule(True, (0, 1))
    apart = (box((-1, -1, 0.8), (1, 1, 1)), box((0, 0, -1), (0.2, 0.2, 0.7)))
    rule = PieceRule.of(boxes=apart, allow_pieces=False)
    assert not rule.one_piece and rule.fill == (0, 1)
    assert rule.why == "the union boxes form 2 separate groups (boxes 0; boxes 1)"
    assert rule.describe() == {"one_piece": False, "fill_boxes": 2, "pieces_allowed_because": rule.why}


def test_the_rule_names_an_unfilled_box_and_a_solid_in_pieces():
    boxes = (box((-1, -1, -1), (1, 1, 0)), box((-1, -1, 0), (1, 1, 1)))
    rule = PieceRule.of(boxes=boxes, allow_pieces=False)
    partial = model_of((boxes[0], full_sketch()), (boxes[1], raster_with(slice(0, N), slice(0, N - 4))))
    reason, detail = rule.sketch_problem(partial)
    assert reason == NOT_FILLED and detail.startswith("extrusion 1:")
    assert rule.sketch_problem(model_of((boxes[0], full_sketch()), (boxes[1], full_sketch()))) is None
    apart = model_of((box((-1, -1, -1), (-0.5, 1, 1)), full_sketch()), (box((0.5, -1, -1), (1, 1, 1)), full_sketch()))
    assert PieceRule(True).solid_problem(build_solid(apart).manifold) == (PIECES, "2 pieces")
    assert PieceRule(False).solid_problem(build_solid(apart).manifold) is None


def test_a_sketch_whose_spike_tip_the_solid_drops_is_not_fitted_rather_than_an_error():
    # a retrieved training sketch (seed 3 of the fusion360 model): two arcs meet in a cusp at
    # (0.075, 0); the solid builder's cleaning drops the cusp's tip, so the material stops short
    # of the profile, and a box fitted to the material could not hold the profile
    arc_spike = {"frame": [0.07500721490182097, 1.0], "profiles": [{"outer": [
        {"type": "arc", "points": [[0.063756132666558, 0.04050834613686416],
                                   [0.061100112438580254, 0.01795399207805015], [0.07500721490182095, 0.0]]},
        {"type": "arc", "points": [[0.07500721490182095, 0.0], [0.02009812265945058, 0.05490909223705598],
                                   [0.0, 0.1299163071388768]]},
        {"type": "line", "points": [[0.0, 0.1299163071388768], [0.0, 1.0]]},
        {"type": "line", "points": [[0.0, 1.0], [0.06743005449209304, 0.05717374241106532]]},
        {"type": "arc", "points": [[0.06743005449209304, 0.05717374241106532],
                                   [0.06680297756713922, 0.04857432278776452], [0.063756132666558, 0.04050834613686416]]}],
        "holes": []}]}
    sketch = Sketch.from_dict({**arc_spike, "raster": full_sketch().to_dict()["raster"]})
    assert not fills_face(sketch)
    assert fit_to_sketch(box((-1, -1, -1), (1, 1, 1)), sketch, 0.01) is None
