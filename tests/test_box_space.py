"""The box denoiser's coordinate spaces: corners (the paper's E_c), and centre + half-size or
log half-size.
Every box goes into a space and comes back the same box; a change made on corners reaches
the space as a change and nothing else; a saved space is checked when it is read."""

from __future__ import annotations

import numpy as np
import pytest

from recad_core.generation import encoding as enc
from recad_core.part.boxes import Direction, Op

BOXES = np.array([[-1, -1, -1, 1, 1, -0.8],  # a thin plate
                  [-0.2, -0.2, -0.8, 0.2, 0.2, 1],  # a boss on it
                  [0.5, -0.05, 0.1, 0.9, 0.05, 0.3]], np.float32)
#: the plate and the boss extruded along z, the rib along y
GUIDE = np.stack([enc.guidance_vector(Direction.Z, Op.UNION), enc.guidance_vector(Direction.Z, Op.UNION),
                  enc.guidance_vector(Direction.Y, Op.SUBTRACT)])
SPACE = enc.box_space_of(enc.CENTRE_LOG_SIZE, BOXES)
SIZES = (enc.CENTRE_SIZE, enc.CENTRE_LOG_SIZE)
EVERY_SPACE = [(kind, local) for kind in enc.BOX_SPACES for local in (False, True)]


def test_corners_are_the_denoiser_s_coordinates_as_they_are():
    assert enc.box_space_of(enc.CORNERS, BOXES) is None
    assert enc.to_box_space(BOXES, GUIDE, None) is BOXES and enc.from_box_space(BOXES, GUIDE, None) is BOXES


def test_an_unknown_space_is_refused():
    with pytest.raises(ValueError, match="box space 'polar'"):
        enc.box_space_of("polar", BOXES)


@pytest.mark.parametrize("kind", SIZES)
def test_the_sizes_are_standardized_on_the_training_boxes(kind):
    z = enc.to_box_space(BOXES, GUIDE, enc.box_space_of(kind, BOXES))
    np.testing.assert_allclose(z[:, :3], (BOXES[:, :3] + BOXES[:, 3:]) / 2)
    assert abs(z[:, 3:].mean()) < 1e-5 and abs(z[:, 3:].std() - 1) < 1e-5
    # the plate's thickness lies more than two spreads below its width
    assert z[0, 3] == z[0, 4] and z[0, 3] - z[0, 5] > 2


@pytest.mark.parametrize("kind, local", EVERY_SPACE)
def test_every_box_comes_back_from_every_space(kind, local):
    space = enc.box_space_of(kind, BOXES, local=local)
    np.testing.assert_allclose(enc.from_box_space(enc.to_box_space(BOXES, GUIDE, space), GUIDE, space), BOXES, atol=1e-6)


@pytest.mark.parametrize("kind", SIZES)
def test_a_prediction_far_out_comes_back_as_a_finite_box_no_larger_than_the_model(kind):
    space = enc.box_space_of(kind, BOXES)
    z = np.array([[0, 0, 0, 1e4, -1e4, 0]], np.float32)
    with np.errstate(all="raise"):
        corners = enc.from_box_space(z, GUIDE[:1], space)
    half = (corners[0, 3:] - corners[0, :3]) / 2
    mean = np.exp(space["size_mean"]) if kind == enc.CENTRE_LOG_SIZE else space["size_mean"]
    np.testing.assert_allclose(half, [1, enc.SIZE_FLOOR, mean], rtol=1e-5)


@pytest.mark.parametrize("kind", enc.BOX_SPACES)
def test_in_local_frames_an_extrusion_s_height_is_its_third_size_whatever_its_direction(kind):
    z = enc.to_box_space(BOXES, GUIDE, enc.box_space_of(kind, BOXES, local=True))
    heights = z[:, 5] - z[:, 2] if kind == enc.CORNERS else z[:, 5]
    # the plate's 0.2 along z, the boss's 1.8 along z, the rib's 0.1 along y
    assert heights[2] < heights[0] < heights[1]
    # the rib's sketch frame for y is (z, x): its u range is world z's
    assert (z[2, 0], z[2, 3]) == (BOXES[2, 2], BOXES[2, 5]) if kind == enc.CORNERS else z[2, 0] == pytest.approx(0.2)


def test_a_move_on_corners_changes_only_the_boxes_it_moves():
    z = enc.to_box_space(BOXES, GUIDE, SPACE)

    def lift_the_boss(corners: np.ndarray) -> np.ndarray:
        out = corners.copy()
        out[1, [2, 5]] += 0.1
        return out

    moved = enc.moved_on_corners(z, GUIDE, lift_the_boss, SPACE)
    assert np.array_equal(moved[[0, 2]], z[[0, 2]])
    np.testing.assert_allclose(enc.from_box_space(moved, GUIDE, SPACE)[1], lift_the_boss(BOXES)[1], atol=1e-6)
    assert np.array_equal(enc.moved_on_corners(z, GUIDE, lambda c: c, SPACE), z)
    assert enc.moved_on_corners(BOXES, GUIDE, lift_the_boss, None)[1, 2] == pytest.approx(BOXES[1, 2] + 0.1)


@pytest.mark.parametrize("value, ok", [
    (None, True), (SPACE, True),
    ({**SPACE, "kind": enc.CENTRE_SIZE}, True), ({"kind": enc.CORNERS, "local": True}, True),
    ({**SPACE, "kind": "polar"}, False), ({**SPACE, "local": "yes"}, False), ({**SPACE, "size_std": 0}, False),
    ({**SPACE, "size_mean": float("nan")}, False), ({"kind": enc.CENTRE_LOG_SIZE}, False), ("centre_log_size", False),
])
def test_a_saved_space_is_checked_when_it_is_read(value, ok):
    assert enc.is_box_space(value) is ok
