"""Making a sampled part hold together: pulling union boxes into contact (only the gaps
between union groups close, along the shortest bridges, and a layout that already holds
together is left as it is), and swapping in other near sketches where they join a part in
pieces."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from recad_core.part.boxes import Direction, ExtrusionBox, Op
from recad_core.generation.connect import (MARGIN, MOST_SKETCH_CHOICES, SKETCH_CHOICES, hold_together, pull_together,
                                          sketch_choices)
from recad_core.part.curves import Profile
from recad_core.part.model import Extrusion
from recad_core.geometry.pieces import piece_count, union_groups
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import build_solid
from recad_core.geometry.validity import check_part

from helpers import N, box, circle_loop, full_raster, full_sketch, model_of, rect_loop


def boxes_of(x0: np.ndarray, ops: list[Op]) -> list[ExtrusionBox]:
    c = x0
    return [ExtrusionBox(tuple(np.minimum(r[:3], r[3:])), tuple(np.maximum(r[:3], r[3:])), Direction.Z, op)
            for r, op in zip(c, ops)]


def pulled(rows: list[list[float]], ops: list[Op], strength: float = 1.0, movable: list[bool] | None = None):
    x0 = np.array([rows], dtype=np.float32)
    unions = np.array([[op is Op.UNION for op in ops]])
    movable = np.array([movable or [True] * len(rows)])
    return x0, pull_together(x0, unions, movable, strength=strength)[0]


def test_two_union_boxes_apart_are_pulled_to_an_overlap_of_the_margin():
    x0, out = pulled([[-1, -1, -1, -0.2, 1, 1], [0.2, -1, -1, 1, 1, 1]], [Op.UNION, Op.UNION])
    assert np.isclose(out[0, 3], MARGIN / 2, atol=1e-6)  # each face moved half the way
    assert np.isclose(out[1, 0], -MARGIN / 2, atol=1e-6)
    rest = [[0, 1, 2, 4, 5], [1, 2, 3, 4, 5]]  # only the facing faces move
    assert all(np.array_equal(out[i, rest[i]], x0[0, i, rest[i]]) for i in range(2))
    assert len(union_groups(boxes_of(out, [Op.UNION, Op.UNION]))) == 1


def test_corners_may_come_in_either_order():
    _, out = pulled([[-0.2, 1, 1, -1, -1, -1], [1, 1, 1, 0.2, -1, -1]], [Op.UNION, Op.UNION])
    assert len(union_groups(boxes_of(out, [Op.UNION, Op.UNION]))) == 1


def test_a_strength_below_one_goes_part_of_the_way():
    _, out = pulled([[-1, -1, -1, -0.2, 1, 1], [0.2, -1, -1, 1, 1, 1]], [Op.UNION, Op.UNION], strength=0.5)
    gap = float(out[1, 0] - out[0, 3])
    assert np.isclose(gap, 0.4 - 0.5 * (0.4 + MARGIN), atol=1e-6)


def test_a_layout_that_holds_together_and_the_cuts_are_left_alone():
    rows = [[-1, -1, 0.8, 1, 1, 1], [-1, -1, -1, -0.8, -0.8, 0.8], [0.5, 0.5, -1, 0.9, 0.9, 0.5]]
    x0, out = pulled(rows, [Op.UNION, Op.UNION, Op.SUBTRACT])  # the cut floats below the top
    assert np.array_equal(out, x0[0])


def test_groups_are_joined_along_the_shortest_gaps():
    # a at the left, b touching a, c far right: c is bridged to b (0.3 away), not to a (1.0 away)
    rows = [[-1, -1, -1, -0.5, 1, 1], [-0.5, -1, -1, 0.0, 1, 1], [0.3, -1, -1, 1, 1, 1]]
    x0, out = pulled(rows, [Op.UNION] * 3)
    assert np.array_equal(out[0], x0[0, 0])
    assert out[1, 3] > 0 and out[2, 0] < 0.3
    assert len(union_groups(boxes_of(out, [Op.UNION] * 3))) == 1


def test_a_slot_that_is_not_movable_stays_and_the_other_comes_all_the_way():
    x0, out = pulled([[-1, -1, -1, -0.2, 1, 1], [0.2, -1, -1, 1, 1, 1]], [Op.UNION, Op.UNION],
                     movable=[False, True])
    assert np.array_equal(out[0], x0[0, 0])
    assert np.isclose(out[1, 0], 0.2 - 0.5 * (0.4 + MARGIN), atol=1e-6)


# Two union boxes that overlap on x in [-0.1, 0.1]; a sketch filling the left half of the
# first box's face (x in [-1, -0.45]) leaves the part in two pieces.
LEFT, RIGHT = box(hi=(0.1, 1, 1)), box(lo=(-0.1, -1, -1))


def left_part(share: float) -> Sketch:
    raster = np.zeros((N, N), bool)
    raster[:, : int(N * share)] = True
    return Sketch(raster)


def test_a_part_in_pieces_takes_the_nearest_other_sketch_that_joins_it():
    part = model_of((LEFT, left_part(0.5)), (RIGHT, full_sketch()))
    offered = {0: [Extrusion(LEFT, left_part(0.75)), Extrusion(LEFT, full_sketch()), Extrusion(LEFT, left_part(0.99))]}
    joined, solid = hold_together(part, lambda i: offered.get(i, []))
    assert piece_count(build_solid(part).manifold) == 2 and piece_count(solid.manifold) == 1
    assert solid.volume == build_solid(joined).volume  # the returned solid is the joined part's
    assert np.array_equal(joined.extrusions[0].sketch.raster, full_raster())  # 0.75 does not reach; 0.99 is later
    assert joined.extrusions[1] is part.extrusions[1]


def test_a_part_that_is_one_piece_keeps_its_sketches():
    part = model_of((LEFT, full_sketch()), (RIGHT, full_sketch()))

    def never(i: int) -> list[Extrusion]:
        raise AssertionError("a one-piece part needs no other sketches")

    kept, solid = hold_together(part, never)
    assert kept is part and solid.volume == build_solid(part).volume


def test_swaps_that_do_not_join_pieces_are_not_taken():
    part = model_of((LEFT, left_part(0.5)), (RIGHT, full_sketch()))
    kept, solid = hold_together(part, lambda i: [Extrusion(LEFT, left_part(0.25))] if i == 0 else [])
    assert kept is part and piece_count(solid.manifold) == 2


@pytest.mark.parametrize("k", [1, 3])
def test_retrieval_gives_the_nearest_sketches_nearest_first(k):
    from recad_core.generation.retrieval import SketchRetrieval

    database = np.array([[0.0], [3.0], [1.0], [10.0]], np.float32)
    retrieval = SketchRetrieval(database, [full_sketch().to_dict()] * 4)
    assert retrieval.nearest(np.array([[0.9], [9.0]], np.float32), k).tolist() == [[2, 0, 1][:k], [3, 1, 2][:k]]


def test_a_swap_is_kept_only_when_the_part_passes_the_validity_check(monkeypatch):
    """Solids that meet along an edge only can count as one piece and still fail the check."""
    import recad_core.generation.connect as connect

    part = model_of((LEFT, left_part(0.5)), (RIGHT, full_sketch()))
    full, wide = Extrusion(LEFT, full_sketch()), Extrusion(LEFT, left_part(0.9))
    seen = []

    def check(model, **kw):
        seen.append(model.extrusions[0])
        return replace(check_part(model, **kw), reason="non-manifold edges") if model.extrusions[0] is full \
            else check_part(model, **kw)

    monkeypatch.setattr(connect, "check_part", check)
    joined, solid = hold_together(part, lambda i: [full, wide] if i == 0 else [])
    assert seen == [full, wide] and joined.extrusions[0] is wide and piece_count(solid.manifold) == 1


def holed_table():
    """A table top with a hole where each of its four legs stands: (part, top box, top sketch, leg boxes)."""
    holes = tuple(circle_loop(x, y, 0.08) for x in (0.1, 0.9) for y in (0.1, 0.9))
    holed = Sketch.from_profiles([Profile(rect_loop(0, 0, 1, 1), holes)], (1.0, 1.0))
    top, legs = box(lo=(-1, -1, 0.8)), [box(lo=(x, y, -1), hi=(x + 0.1, y + 0.1, 0.85))
                                         for x in (-0.85, 0.75) for y in (-0.85, 0.75)]
    return model_of((top, holed), *((leg, full_sketch()) for leg in legs)), top, holed, legs


def test_trials_the_bound_shows_cannot_join_are_not_built_and_the_part_is_the_same(monkeypatch):
    """A table top with holes where its legs stand, offered tops with and without them."""
    import recad_core.generation.connect as connect

    part, top, holed, legs = holed_table()
    offered = {0: [Extrusion(top, holed), Extrusion(top, left_part(0.5)), Extrusion(top, full_sketch())],
               **{i: [Extrusion(legs[i - 1], left_part(0.3))] for i in range(1, 5)}}
    builds = []

    def counted(*args, **kw):
        builds.append(args)
        return combine(*args, **kw)

    combine = connect.combine
    monkeypatch.setattr(connect, "combine", counted)
    joined, solid = hold_together(part, lambda i: offered.get(i, []))
    with_bound = len(builds)
    monkeypatch.setattr(connect.UnionBound, "at_least", lambda self, extrusions: 0)
    builds.clear()
    unbounded, _ = hold_together(part, lambda i: offered.get(i, []))
    assert piece_count(solid.manifold) == 1 and joined.extrusions[0] is offered[0][2]
    assert unbounded.extrusions[0] is offered[0][2] and unbounded.extrusions[1:] == joined.extrusions[1:]
    # built: the part, the half top (the two legs under it join), the full top; the holed top
    # was shown to leave the legs apart
    assert with_bound == 3 < len(builds) == 4


def test_a_given_box_that_no_sketch_can_join_is_offered_none():
    """The legs stand under the holes of the top: only another top can join them."""
    part, top, holed, legs = holed_table()
    asked = []

    def offered(i: int) -> list[Extrusion]:
        asked.append(i)
        return [Extrusion(top, holed)] if i == 0 else [Extrusion(legs[i - 1], left_part(0.3))]

    kept, solid = hold_together(part, offered, given_boxes=range(5))
    assert asked == [0] and kept is part and piece_count(solid.manifold) == 5
    hold_together(part, offered)  # sampled boxes: every extrusion is offered its near sketches
    assert asked == [0, 0, 1, 2, 3, 4]


# A plate, and a cut through its middle that leaves it in two halves.
PLATE, SEVERING_CUT = box(), box(lo=(-0.2, -1, -1), hi=(0.2, 1, 1), op="subtract")


def test_a_part_still_in_pieces_leaves_out_an_optional_extrusion_that_severs_it():
    part = model_of((PLATE, full_sketch()), (SEVERING_CUT, full_sketch()))
    assert piece_count(build_solid(part).manifold) == 2
    kept, solid = hold_together(part, lambda i: [])
    assert kept is part  # not optional: left as it is
    whole, solid = hold_together(part, lambda i: [], optional=[1])
    assert whole.extrusions == part.extrusions[:1] and piece_count(solid.manifold) == 1
    assert solid.volume == build_solid(whole).volume


def test_a_near_sketch_that_joins_the_part_comes_before_leaving_anything_out():
    part = model_of((LEFT, left_part(0.5)), (RIGHT, full_sketch()))
    joined, _ = hold_together(part, lambda i: [Extrusion(LEFT, full_sketch())] if i == 0 else [], optional=[0, 1])
    assert len(joined.extrusions) == 2 and np.array_equal(joined.extrusions[0].sketch.raster, full_raster())


def test_leaving_out_keeps_a_union_first_and_only_what_leaves_fewer_pieces():
    far = box(lo=(0.5, -1, -1), hi=(1, 1, 1))
    part = model_of((box(hi=(-0.5, 1, 1)), full_sketch()), (far, full_sketch()),
                    (box(lo=(-0.2, -1, -1), hi=(0.2, 1, 1), op="subtract"), full_sketch()))
    # the cut touches nothing; leaving the second union out leaves one piece
    whole, solid = hold_together(part, lambda i: [], optional=[1, 2])
    assert whole.extrusions == (part.extrusions[0], part.extrusions[2]) and piece_count(solid.manifold) == 1
    cut_first = model_of((PLATE, full_sketch()), (SEVERING_CUT, full_sketch()))
    kept, _ = hold_together(cut_first, lambda i: [], optional=[0])  # without the plate it would start with a cut
    assert kept is cut_first


def test_with_pieces_allowed_a_part_in_pieces_leaves_out_what_keeps_it_so_and_with_the_rule_it_is_drawn_again():
    """On the bundled default model (ONNX Runtime): 128 parts from noise, first candidates."""
    from recad_core.generation.judge import Judge
    from recad_core.generation.pipeline import RecadPipeline
    from recad_core.options import Conditioning, Sampling

    pipeline = RecadPipeline.from_pretrained()
    for allow in (True, False):
        sampling = Sampling(allow_pieces=allow, max_candidates=1)
        drawn = pipeline.generate(count=128, seed=4, sampling=sampling, judge=Judge.of(sampling, Conditioning()))
        left = [d for d in drawn if d.candidate.model is not None and "left_out" in d.candidate.model.provenance]
        if allow:
            assert left, "no part left an extrusion out"
            assert all(d.verdict.accepted and piece_count(d.verdict.checked.solid.manifold) == 1 for d in left)
        else:
            assert not left


def test_in_given_boxes_each_candidate_drawn_again_chooses_from_twice_as_many_near_sketches():
    assert [sketch_choices(c, given_boxes=False) for c in range(5)] == [SKETCH_CHOICES] * 5
    widths = [sketch_choices(c, given_boxes=True) for c in range(8)]
    assert widths[:3] == [SKETCH_CHOICES, 2 * SKETCH_CHOICES, 4 * SKETCH_CHOICES]
    assert max(widths) == widths[-1] == MOST_SKETCH_CHOICES


@pytest.mark.parametrize("layout", ["table", "chair", "shelf"])
def test_every_variant_of_the_example_layouts_is_kept(layout):
    """16 variants of each example layout (seed 0, the bundled model) all come out: each one
    piece and filling every box (the judge's rule), within the candidates allowed."""
    from recad_core.commands.generate import read_boxes
    from recad_core.generation.judge import Judge
    from recad_core.generation.pipeline import RecadPipeline
    from recad_core.options import Sampling

    conditioning = read_boxes(Path(__file__).parents[1] / "examples" / f"{layout}_boxes.json")
    sampling = Sampling()
    drawn = RecadPipeline.from_pretrained().generate(count=16, seed=0, sampling=sampling, conditioning=conditioning,
                                                     judge=Judge.of(sampling, conditioning))
    assert [d.verdict.accepted for d in drawn] == [True] * 16
