"""Sampled boxes that nearly share an axis are put on it (`generation/align.py`)."""

from __future__ import annotations

import numpy as np

from recad_core.generation import encoding as enc
from recad_core.generation.align import align_axes
from recad_core.part.boxes import Direction, Op

Z, X = enc.guidance_vector(Direction.Z, Op.UNION), enc.guidance_vector(Direction.X, Op.UNION)
SHAFT = [-0.2, -0.2, -1.0, 0.2, 0.2, 1.0]


def collar(dx: float, dy: float) -> list[float]:
    return [-0.5 + dx, -0.5 + dy, -0.1, 0.5 + dx, 0.5 + dy, 0.1]


def aligned(boxes, guides, movable=None, radius: float = 0.05) -> np.ndarray:
    coords, guide = np.array([boxes], np.float32), np.array([guides], np.float32)
    movable = np.ones(coords.shape[:2], bool) if movable is None else np.array([movable])
    return align_axes(coords, guide, movable, radius)[0]


def test_a_shaft_near_its_collar_s_axis_is_put_on_it_and_keeps_its_size():
    out = aligned([SHAFT, collar(0.03, -0.04)], [Z, Z])
    np.testing.assert_allclose(out[1], collar(0.03, -0.04))  # the larger cross-section stays
    np.testing.assert_allclose(out[0], [-0.17, -0.24, -1.0, 0.23, 0.16, 1.0], atol=1e-6)


def test_boxes_further_apart_than_the_radius_or_of_other_directions_stay():
    far = [SHAFT, collar(0.06, 0.0)]
    np.testing.assert_array_equal(aligned(far, [Z, Z]), np.array(far, np.float32))
    across = [SHAFT, collar(0.03, 0.0)]
    np.testing.assert_array_equal(aligned(across, [Z, X]), np.array(across, np.float32))


def test_a_given_box_never_moves_and_the_larger_box_is_not_moved_onto_it():
    boxes = [SHAFT, collar(0.03, 0.0)]
    np.testing.assert_array_equal(aligned(boxes, [Z, Z], movable=[False, True]), np.array(boxes, np.float32))


def test_a_box_is_aligned_to_where_a_larger_box_was_moved_not_where_it_was_sampled():
    pin = [-0.05 + 0.09, -0.05, -1.2, 0.05 + 0.09, 0.05, 1.2]  # 0.045 from the shaft as sampled
    shaft = [v + 0.045 if k % 3 == 0 else v for k, v in enumerate(SHAFT)]
    out = aligned([collar(0.0, 0.0), shaft, pin], [Z, Z, Z])
    centres = (out[:, :2] + out[:, 3:5]) / 2
    np.testing.assert_allclose(centres[1], (0.0, 0.0), atol=1e-6)  # onto the collar's axis
    np.testing.assert_allclose(centres[2], (0.09, 0.0), atol=1e-6)  # 0.09 from both axes now: it stays
