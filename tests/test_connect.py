"""Pulling sampled union boxes into contact: only the gaps between union groups close, along
the shortest bridges, and a layout that already holds together is left as it is."""

from __future__ import annotations

import numpy as np
import torch

from recad_core.boxes import Direction, ExtrusionBox, Op
from recad_core.connect import MARGIN, pull_together
from recad_core.pieces import union_groups


def boxes_of(x0: torch.Tensor, ops: list[Op]) -> list[ExtrusionBox]:
    c = x0.numpy()
    return [ExtrusionBox(tuple(np.minimum(r[:3], r[3:])), tuple(np.maximum(r[:3], r[3:])), Direction.Z, op)
            for r, op in zip(c, ops)]


def pulled(rows: list[list[float]], ops: list[Op], strength: float = 1.0, movable: list[bool] | None = None):
    x0 = torch.tensor([rows], dtype=torch.float32)
    unions = torch.tensor([[op is Op.UNION for op in ops]])
    movable = torch.tensor([movable or [True] * len(rows)])
    return x0, pull_together(x0, unions, movable, strength=strength)[0]


def test_two_union_boxes_apart_are_pulled_to_an_overlap_of_the_margin():
    x0, out = pulled([[-1, -1, -1, -0.2, 1, 1], [0.2, -1, -1, 1, 1, 1]], [Op.UNION, Op.UNION])
    assert torch.allclose(out[0, 3], torch.tensor(MARGIN / 2), atol=1e-6)  # each face moved half the way
    assert torch.allclose(out[1, 0], torch.tensor(-MARGIN / 2), atol=1e-6)
    rest = [[0, 1, 2, 4, 5], [1, 2, 3, 4, 5]]  # only the facing faces move
    assert all(torch.equal(out[i, rest[i]], x0[0, i, rest[i]]) for i in range(2))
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
    assert torch.equal(out, x0[0])


def test_groups_are_joined_along_the_shortest_gaps():
    # a at the left, b touching a, c far right: c is bridged to b (0.3 away), not to a (1.0 away)
    rows = [[-1, -1, -1, -0.5, 1, 1], [-0.5, -1, -1, 0.0, 1, 1], [0.3, -1, -1, 1, 1, 1]]
    x0, out = pulled(rows, [Op.UNION] * 3)
    assert torch.equal(out[0], x0[0, 0])
    assert out[1, 3] > 0 and out[2, 0] < 0.3
    assert len(union_groups(boxes_of(out, [Op.UNION] * 3))) == 1


def test_a_slot_that_is_not_movable_stays_and_the_other_comes_all_the_way():
    x0, out = pulled([[-1, -1, -1, -0.2, 1, 1], [0.2, -1, -1, 1, 1, 1]], [Op.UNION, Op.UNION],
                     movable=[False, True])
    assert torch.equal(out[0], x0[0, 0])
    assert torch.allclose(out[1, 0], torch.tensor(0.2 - 0.5 * (0.4 + MARGIN)), atol=1e-6)
