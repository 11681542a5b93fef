"""CADModel: an ordered list of (box, sketch) extrusions plus where it came from.

Booleans apply in list order; the first extrusion must be a union (there is nothing to
subtract from yet). `Normalization` maps the model's [-1, 1]^3 back to source units:
source = normalized * scale + offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ValidationError
from ..fields import finite_float, finite_floats
from .boxes import ExtrusionBox, Op
from .sketch import Sketch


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
        if not exts:
            raise ValidationError("a model needs at least one extrusion")
        for i, e in enumerate(exts):
            if not isinstance(e, Extrusion):
                raise ValidationError(f"extrusion {i} is a {type(e).__name__}, not an Extrusion")
        if exts[0].box.op is not Op.UNION:
            raise ValidationError("the first extrusion must be a union: there is no material to subtract from")

    @property
    def boxes(self) -> list[ExtrusionBox]:
        return [e.box for e in self.extrusions]

    def __len__(self) -> int:
        return len(self.extrusions)
