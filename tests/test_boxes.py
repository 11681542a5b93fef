"""ExtrusionBox: the 8-parameter box, its validation, and the (u, v) -> world mapping."""

import math

import numpy as np
import pytest

from recad_core.part.boxes import (LIMIT, MIN_SIZE, RANGE_TOLERANCE, Direction, ExtrusionBox, Op,
                              frame_matrix)
from recad_core.errors import RecadError, ValidationError

AXES = np.eye(3)


# --- the (u, v) -> world mapping ---------------------------------------------------------

@pytest.mark.parametrize("direction", list(Direction))
def test_frame_is_right_handed(direction):
    m = frame_matrix(direction)
    u, v, n = m[:, 0], m[:, 1], m[:, 2]
    np.testing.assert_array_equal(np.cross(u, v), n)
    np.testing.assert_array_equal(n, AXES[direction.axis])
    assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-12)
    # a rotation: orthonormal columns
    np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("direction, u_axis, v_axis", [("z", 0, 1), ("x", 1, 2), ("y", 2, 0)])
def test_frame_axes_are_the_documented_cyclic_ones(direction, u_axis, v_axis):
    d = Direction(direction)
    assert d.frame == (u_axis, v_axis, d.axis)
    m = frame_matrix(d)
    np.testing.assert_array_equal(m[:, 0], AXES[u_axis])
    np.testing.assert_array_equal(m[:, 1], AXES[v_axis])


def test_direction_axis_index():
    assert [Direction(c).axis for c in "xyz"] == [0, 1, 2]


@pytest.mark.parametrize("direction, face, height", [
    ("z", (-0.1, 0.4, -0.2, 0.5), (-0.3, 0.6)),
    ("x", (-0.2, 0.5, -0.3, 0.6), (-0.1, 0.4)),
    ("y", (-0.3, 0.6, -0.1, 0.4), (-0.2, 0.5)),
])
def test_face_bounds_and_height_range_follow_the_frame(direction, face, height):
    b = ExtrusionBox((-0.1, -0.2, -0.3), (0.4, 0.5, 0.6), direction, "union")
    assert b.face_bounds == pytest.approx(face)
    assert b.height_range == pytest.approx(height)
    np.testing.assert_allclose(b.size, (0.5, 0.7, 0.9))


# --- construction ------------------------------------------------------------------------

def test_valid_box_normalizes_types():
    b = ExtrusionBox([-1, -1, -1], np.array([1, 1, 1]), "y", "subtract")
    assert b.min == (-1.0, -1.0, -1.0) and all(type(x) is float for x in b.min + b.max)
    assert b.direction is Direction.Y and b.op is Op.SUBTRACT
    assert ExtrusionBox((0, 0, 0), (1, 1, 1), Direction.X, Op.UNION).direction is Direction.X


def test_box_is_frozen():
    b = ExtrusionBox((0, 0, 0), (1, 1, 1), "z", "union")
    with pytest.raises(AttributeError):
        b.op = Op.SUBTRACT  # type: ignore[misc]


def test_box_at_the_range_limit_with_rounding_slack_is_accepted():
    eps = RANGE_TOLERANCE / 2
    b = ExtrusionBox((-LIMIT - eps,) * 3, (LIMIT + eps,) * 3, "z", "union")
    assert b.max[0] > LIMIT


@pytest.mark.parametrize("lo, hi, words", [
    ((0.5, 0, 0), (0.1, 1, 1), ["inverted", "along x"]),
    ((0, 0, 0.9), (1, 1, 0.2), ["inverted", "along z"]),
    ((0, 0, 0), (1, 0, 1), ["zero size", "along y"]),
    ((0, 0, 0), (1, 1, MIN_SIZE / 2), ["zero size", "along z"]),
    ((-1.1, 0, 0), (1, 1, 1), ["normalized range"]),
    ((0, 0, 0), (1, 1, 1 + 10 * RANGE_TOLERANCE), ["normalized range"]),
    ((0, 0, 0), (1, 1, 3.0), ["normalized range"]),
    ((math.nan, 0, 0), (1, 1, 1), ["min", "3 finite numbers"]),
    ((0, 0, 0), (1, math.inf, 1), ["max", "3 finite numbers"]),
    ((0, 0), (1, 1, 1), ["min", "3 finite numbers"]),
    ((0, 0, 0), (1, 1, 1, 1), ["max", "3 finite numbers"]),
    (None, (1, 1, 1), ["min", "3 finite numbers"]),
    ((0, "a", 0), (1, 1, 1), ["min", "3 finite numbers"]),
    ((10 ** 400, 0, 0), (1, 1, 1), ["min", "3 finite numbers"]),
    ("123", (1, 1, 1), ["min", "3 finite numbers"]),
    ((0, 0, 0), (1, True, 1), ["max", "3 finite numbers"]),
])
def test_bad_box_numbers_raise_validation_error(lo, hi, words):
    with pytest.raises(ValidationError) as info:
        ExtrusionBox(lo, hi, "z", "union")
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("direction", ["w", "X", "", None, 2, ["x"]])
def test_bad_direction_raises(direction):
    with pytest.raises(ValidationError, match="direction must be x, y or z"):
        ExtrusionBox((0, 0, 0), (1, 1, 1), direction, "union")


@pytest.mark.parametrize("op", ["add", "Union", "intersect", "", None, 0])
def test_bad_op_raises(op):
    with pytest.raises(ValidationError, match="op must be union or subtract"):
        ExtrusionBox((0, 0, 0), (1, 1, 1), "z", op)


def test_validation_error_is_a_value_error_and_a_recad_error():
    with pytest.raises(ValueError):
        ExtrusionBox((1, 0, 0), (0, 1, 1), "z", "union")
    assert issubclass(ValidationError, RecadError)


# --- dict form ---------------------------------------------------------------------------

def test_dict_round_trip():
    b = ExtrusionBox((-0.25, -1.0, 0.125), (0.75, 1.0, 0.5), "x", "subtract")
    d = b.to_dict()
    assert d == {"min": [-0.25, -1.0, 0.125], "max": [0.75, 1.0, 0.5], "direction": "x", "op": "subtract"}
    assert ExtrusionBox.from_dict(d) == b


def test_from_dict_names_missing_fields():
    with pytest.raises(ValidationError, match=r"missing \['direction', 'op'\]"):
        ExtrusionBox.from_dict({"min": [0, 0, 0], "max": [1, 1, 1]})


def test_from_dict_rejects_non_objects():
    with pytest.raises(ValidationError, match="must be an object"):
        ExtrusionBox.from_dict([[0, 0, 0], [1, 1, 1], "z", "union"])
