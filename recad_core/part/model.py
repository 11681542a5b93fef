"""CADModel: an ordered list of (box, sketch) extrusions plus where it came from.

Booleans apply in list order, so the first extrusion must be a union (there is nothing to
subtract from yet): `check_first_union` is that rule for every ordered list of extrusions
or boxes (models, user box layouts, box conditioning). `Normalization` maps the model's
[-1, 1]^3 back to source units: source = normalized * scale + offset.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ValidationError
from ..fields import finite_float, finite_floats
from .boxes import ExtrusionBox, Op
from .sketch import Sketch


def starts_with_union(ops: Sequence[Op]) -> bool:
    """Whether Booleans applied in this order have material to start from."""
    return bool(ops) and Op(ops[0]) is Op.UNION


def check_first_union(ops: Sequence[Op], what: str) -> None:
    """A ValidationError unless the first of `ops` (of `what`: extrusions, boxes) is a union."""
    if not ops:
        raise ValidationError(f"at least one {what} is needed")
    if not starts_with_union(ops):
        raise ValidationError(f"the first {what} must be a union: there is no material to subtract from yet")


@dataclass(frozen=True)
class Normalization:
    scale: float = 1.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        s = finite_float(self.scale)
        if s is None or s <= 0:
            raise ValidationError(f"normalization scale must be positive, got {self.scale!r:.30}")
        off = finite_floats(self.offset, 3)
        if off is None:
            raise ValidationError(f"normalization offset must be 3 finite numbers, got {self.offset!r:.60}")
        object.__setattr__(self, "scale", s)
        object.__setattr__(self, "offset", off)

    @classmethod
    def fitting(cls, lo, hi) -> "Normalization":
        """The uniform map that centres the box lo..hi and sends its longest side onto [-1, 1]."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        with np.errstate(over="ignore"):  # an extent beyond the float range is refused below
            half, centre = float((hi - lo).max()) / 2.0, tuple((lo + hi) / 2.0)
        if not 0 < half < math.inf:
            raise ValidationError(f"cannot normalize the extent {lo}..{hi}: it is degenerate or beyond the float range")
        return cls(half, centre)

    def to_source(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points) * self.scale + np.asarray(self.offset)

    def to_normalized(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points) - np.asarray(self.offset)) / self.scale

    def to_dict(self) -> dict:
        return {"scale": self.scale, "offset": list(self.offset)}


@dataclass(frozen=True, eq=False)
class Extrusion:
    box: ExtrusionBox
    sketch: Sketch


@dataclass(frozen=True, eq=False)
class CADModel:
    extrusions: tuple[Extrusion, ...]
    normalization: Normalization = Normalization()
    provenance: dict = field(default_factory=dict)
    id: str = ""

    def __post_init__(self) -> None:
        exts = tuple(self.extrusions)
        object.__setattr__(self, "extrusions", exts)
        for i, e in enumerate(exts):
            if not isinstance(e, Extrusion):
                raise ValidationError(f"extrusion {i} is a {type(e).__name__}, not an Extrusion")
        check_first_union([e.box.op for e in exts], "extrusion")

    def __len__(self) -> int:
        return len(self.extrusions)

    def with_extrusion(self, index: int, extrusion: Extrusion) -> "CADModel":
        """The model with extrusion `index` replaced; normalization, provenance and id kept."""
        i = self._existing(index)
        return replace(self, extrusions=(*self.extrusions[:i], extrusion, *self.extrusions[i + 1:]))

    def without_extrusion(self, index: int) -> "CADModel":
        """The model with extrusion `index` left out (a model keeps at least one)."""
        i = self._existing(index)
        return replace(self, extrusions=(*self.extrusions[:i], *self.extrusions[i + 1:]))

    def with_sketch(self, index: int, sketch: Sketch) -> "CADModel":
        """The model with extrusion `index` drawn from `sketch` on the same box (a sketch edit,
        an interpolation frame)."""
        return self.with_extrusion(index, Extrusion(self.extrusions[self._existing(index)].box, sketch))

    def _existing(self, index: int) -> int:
        if not 0 <= index < len(self.extrusions):
            raise ValidationError(f"extrusion {index} does not exist (the model has {len(self.extrusions)})")
        return index
