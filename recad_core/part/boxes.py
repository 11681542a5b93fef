"""Extrusion boxes: the paper's 8-parameter E = (min, max, direction, op), and the one
(u, v) -> world mapping that ties a sketch image to a box face.

Mapping (right-handed, cyclic): for direction z the sketch's u axis is world x and v is y;
for x, u = y and v = z; for y, u = z and v = x. In every case u x v = +direction, so a
sketch looked at from the +direction side (looking down -direction) reads with u to the
right and v up, and extruding it along +direction never mirrors it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..errors import ValidationError
from ..fields import finite_floats

#: Coordinates of a normalized model lie in [-LIMIT, LIMIT]^3.
LIMIT = 1.0
#: Slack allowed on the range check, so values rounded at the border still pass.
RANGE_TOLERANCE = 1e-6
#: Smallest box edge, in normalized units; a thinner box is degenerate.
MIN_SIZE = 1e-4


class Direction(str, Enum):
    X = "x"
    Y = "y"
    Z = "z"

    @property
    def axis(self) -> int:
        return "xyz".index(self.value)

    @property
    def frame(self) -> tuple[int, int, int]:
        """World axes (u, v, normal) for this direction."""
        return _FRAMES[self]


class Op(str, Enum):
    UNION = "union"
    SUBTRACT = "subtract"


_FRAMES = {Direction.Z: (0, 1, 2), Direction.X: (1, 2, 0), Direction.Y: (2, 0, 1)}


def frame_matrix(direction: Direction) -> np.ndarray:
    """3x3 matrix whose columns are the world vectors of local (u, v, normal)."""
    m = np.zeros((3, 3))
    for local, world in enumerate(direction.frame):
        m[world, local] = 1.0
    return m


def _vec3(value, name: str) -> tuple[float, float, float]:
    vals = finite_floats(value, 3)
    if vals is None:
        raise ValidationError(f"box {name} must be 3 finite numbers, got {value!r:.60}")
    return vals


@dataclass(frozen=True)
class ExtrusionBox:
    """An axis-aligned box in the model's normalized [-1, 1]^3 with an extrusion direction
    and a Boolean op. The sketch fills the face across `direction`; the range along
    `direction` is the extrusion height."""

    min: tuple[float, float, float]
    max: tuple[float, float, float]
    direction: Direction
    op: Op

    def __post_init__(self) -> None:
        lo, hi = _vec3(self.min, "min"), _vec3(self.max, "max")
        object.__setattr__(self, "min", lo)
        object.__setattr__(self, "max", hi)
        try:
            object.__setattr__(self, "direction", Direction(self.direction))
        except ValueError:
            raise ValidationError(f"box direction must be x, y or z, got {self.direction!r}") from None
        try:
            object.__setattr__(self, "op", Op(self.op))
        except ValueError:
            raise ValidationError(f"box op must be union or subtract, got {self.op!r}") from None
        for axis in range(3):
            size = hi[axis] - lo[axis]
            if size < 0:
                raise ValidationError(f"box is inverted along {'xyz'[axis]}: min {lo[axis]} > max {hi[axis]}")
            if size < MIN_SIZE:
                raise ValidationError(f"box has zero size along {'xyz'[axis]} ({size:g} < {MIN_SIZE:g})")
        bound = LIMIT + RANGE_TOLERANCE
        if min(lo) < -bound or max(hi) > bound:
            raise ValidationError(f"box {lo}..{hi} leaves the normalized range [-1, 1]")

    @property
    def size(self) -> np.ndarray:
        return np.subtract(self.max, self.min)

    @property
    def face_bounds(self) -> tuple[float, float, float, float]:
        """(u_min, u_max, v_min, v_max) in world units of the sketch face."""
        u, v, _ = self.direction.frame
        return self.min[u], self.max[u], self.min[v], self.max[v]

    @property
    def height_range(self) -> tuple[float, float]:
        n = self.direction.axis
        return self.min[n], self.max[n]

    def to_dict(self) -> dict:
        return {"min": list(self.min), "max": list(self.max),
                "direction": self.direction.value, "op": self.op.value}

    @classmethod
    def from_dict(cls, data: dict) -> "ExtrusionBox":
        if not isinstance(data, dict):
            raise ValidationError(f"a box must be an object, got {type(data).__name__}")
        missing = {"min", "max", "direction", "op"} - data.keys()
        if missing:
            raise ValidationError(f"box is missing {sorted(missing)}")
        return cls(data["min"], data["max"], data["direction"], data["op"])
