"""Telling that a union of prisms stays in pieces without its Booleans: prisms that share a
face or a volume may touch, prisms apart by more than APART do not, and the bound is never
above the pieces the solid builder makes."""

from __future__ import annotations

import numpy as np
import pytest

from recad_core.geometry.apart import APART, UnionBound
from recad_core.geometry.pieces import piece_count
from recad_core.geometry.solid import build_solid, extrusion_face
from recad_core.part.curves import Profile
from recad_core.part.sketch import Sketch

from helpers import N, box, circle_loop, full_sketch, model_of, rect_loop


def bound_of(model) -> int:
    return UnionBound(extrusion_face).at_least(model.extrusions)


def pieces_of(model) -> int:
    return piece_count(build_solid(model).manifold)


def ring(hole: float = 0.3) -> Sketch:
    """The whole face with a round hole of radius `hole` in its middle."""
    return Sketch.from_profiles([Profile(rect_loop(0, 0, 1, 1), (circle_loop(0.5, 0.5, hole),))], (1.0, 1.0))


@pytest.mark.parametrize("gap, pieces", [(0.0, 1), (-0.1, 1), (1e-3, 2), (APART / 2, 1)])
def test_side_by_side_prisms_are_one_group_unless_they_are_apart(gap, pieces):
    part = model_of((box(hi=(0.0, 1, 1)), full_sketch()), (box(lo=(gap, -1, -1)), full_sketch()))
    assert bound_of(part) == pieces
    if gap != APART / 2:  # closer than APART is "may touch", whatever the solid makes of it
        assert pieces_of(part) == pieces


@pytest.mark.parametrize("leg_at, pieces", [((-0.1, 0.1), 2), ((-0.95, -0.8), 1)])
def test_a_leg_under_the_hole_of_its_top_is_a_piece_of_its_own(leg_at, pieces):
    lo, hi = leg_at
    top = (box(lo=(-1, -1, 0.8), hi=(1, 1, 1)), ring())
    leg = (box(lo=(lo, lo, -1), hi=(hi, hi, 0.85)), full_sketch())
    part = model_of(top, leg)
    assert bound_of(part) == pieces_of(part) == pieces


@pytest.mark.parametrize("material, pieces", [((0.4, 0.6), 1), ((0.8, 1.0), 2)])
def test_prisms_along_different_directions_meet_only_where_their_sections_do(material, pieces):
    """A column along z through a slab extruded along x, whose sketch (u = y, v = z) has
    material only in a band of y."""
    column = (box(lo=(-0.1, -0.1, -1), hi=(0.1, 0.1, 1)), full_sketch())
    lo, hi = material
    band = Sketch.from_profiles([Profile(rect_loop(lo, 0, hi, 1))], (1.0, 1.0))
    slab = (box(lo=(-0.5, -1, -1), hi=(0.5, 1, 1), direction="x"), band)
    part = model_of(column, slab)
    assert bound_of(part) == pieces_of(part) == pieces


def random_sketch(rng: np.random.Generator) -> Sketch:
    kind = rng.integers(3)
    if kind == 0:
        x0, y0 = rng.uniform(0, 0.5, 2)
        return Sketch.from_profiles([Profile(rect_loop(x0, y0, x0 + rng.uniform(0.1, 0.5), y0 + rng.uniform(0.1, 0.5)))],
                                    (1.0, 1.0))
    if kind == 1:
        return ring(rng.uniform(0.1, 0.45))
    raster = np.zeros((N, N), bool)
    for _ in range(rng.integers(1, 4)):
        (r0, c0), (h, w) = rng.integers(0, N - 4, 2), rng.integers(2, N // 2, 2)
        raster[r0:r0 + h, c0:c0 + w] = True
    return Sketch(raster)


def test_the_bound_is_never_above_the_pieces_of_the_solid_and_mostly_equal():
    rng = np.random.default_rng(0)
    equal, total = 0, 60
    for _ in range(total):
        pairs = []
        for _ in range(rng.integers(2, 5)):
            lo = rng.uniform(-1, 0.4, 3)
            hi = np.minimum(lo + rng.uniform(0.1, 1.2, 3), 1.0)
            pairs.append((box(lo=tuple(lo), hi=tuple(hi), direction=str(rng.choice(["x", "y", "z"]))), random_sketch(rng)))
        part = model_of(*pairs)
        solid = build_solid(part)
        assert solid.valid
        bound, pieces = bound_of(part), piece_count(solid.manifold)
        assert bound <= pieces, part.to_dict()
        equal += bound == pieces
    assert equal >= 0.9 * total


def test_prisms_at_right_angles_that_overlap_in_their_boxes_may_still_be_apart():
    """A seat with a notch at its rear left, and a chair back (along y) whose only material
    down at the seat is a post over that notch: each meets the other's box, not the other."""
    from helpers import polygon_loop

    notched = Sketch.from_profiles([Profile(polygon_loop([(0, 0), (1, 0), (1, 1), (0.25, 1), (0.25, 0.8), (0, 0.8)]))],
                                   (1.0, 1.0))
    post_and_bar = Sketch.from_profiles([Profile(polygon_loop([(0, 0), (1, 0), (1, 1), (0.5, 1), (0.5, 0.1), (0, 0.1)]))],
                                        (1.0, 1.0))  # u is z, v is x on a face along y
    seat = (box(lo=(-1, -1, 0), hi=(1, 1, 0.2)), notched)
    back = (box(lo=(-1, 0.8, 0), hi=(1, 1, 1), direction="y"), post_and_bar)
    part = model_of(seat, back)
    assert bound_of(part) == pieces_of(part) == 2
    moved = model_of(seat, (back[0], Sketch.from_profiles([Profile(polygon_loop([(0, 0.9), (1, 0.9), (1, 1), (0, 1)]))],
                                                          (1.0, 1.0))))  # a post at the right, over the seat
    assert bound_of(moved) == pieces_of(moved) == 1


def test_a_box_that_no_sketch_can_join_to_the_rest_is_bounded_without_looking_at_one():
    top = (box(lo=(-1, -1, 0.8), hi=(1, 1, 1)), ring())
    leg = (box(lo=(-0.1, -0.1, -1), hi=(0.1, 0.1, 0.85)), full_sketch())  # under the top's hole
    part = model_of(top, leg)
    bound = UnionBound(extrusion_face)
    assert bound.at_least_in_box(part.extrusions, 1) == 2  # the top, and whatever stands in the leg's box
    assert bound.at_least_in_box(part.extrusions, 0) == 0  # a top without the hole would join the leg
