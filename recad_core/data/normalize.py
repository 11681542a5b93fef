"""Where extrusions in source units become a normalized CADModel.

Importers and generators describe each extrusion the way CAD does (profiles drawn on the
face in world units, a height range along the direction); this module fits the uniform
normalization that centres the union boxes and sends their longest side onto [-1, 1],
clips cut boxes that reach outside that cube (a through-all cut), and re-expresses every
profile in its sketch's isotropic frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from manifold3d import CrossSection, FillRule, OpType

from ..errors import ValidationError
from ..fields import finite_floats
from ..geometry.contours import polygon_profiles
from ..part.boxes import Direction, ExtrusionBox, Op
from ..part.curves import Profile, profiles_bounds
from ..part.model import CADModel, Extrusion, Normalization, check_first_union
from ..part.sketch import Sketch

#: Rounding slack when checking normalized boxes against [-1, 1].
_RANGE_SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class SourceExtrusion:
    """One extrusion in source units: profiles in world (u, v) of `direction`'s face
    (see boxes.py for the mapping), extruded over `height` along the direction."""

    direction: Direction
    op: Op
    profiles: tuple[Profile, ...]
    height: tuple[float, float]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        (u0, v0), (u1, v1) = profiles_bounds(self.profiles)
        lo, hi = np.zeros(3), np.zeros(3)
        u, v, n = self.direction.frame
        lo[[u, v, n]] = u0, v0, self.height[0]
        hi[[u, v, n]] = u1, v1, self.height[1]
        return lo, hi


def _clip_profiles(profiles, lo: np.ndarray, hi: np.ndarray) -> list[Profile]:
    """Profiles cut to the face rectangle lo..hi (u, v); arcs cut this way become polygons."""
    try:
        regions = [CrossSection(p.polygons(), FillRule.EvenOdd) for p in profiles]
        rect = CrossSection.square((hi[0] - lo[0], hi[1] - lo[1])).translate((lo[0], lo[1]))
    except RuntimeError as exc:  # Clipper's "Values exceed permitted range": beyond about 2e10
        raise ValidationError(f"cut profiles reach beyond the range they can be clipped in ({exc})") from None
    return polygon_profiles(CrossSection.batch_boolean(regions, OpType.Add) ^ rect)


def _normalized(ext: SourceExtrusion, norm: Normalization) -> Extrusion | None:
    """The extrusion in [-1, 1]^3, or None for a cut with nothing of it inside the cube."""
    src_lo, src_hi = ext.bounds()
    lo, hi = norm.to_normalized(src_lo), norm.to_normalized(src_hi)
    profiles = ext.profiles
    if lo.min() < -1.0 - _RANGE_SLACK or hi.max() > 1.0 + _RANGE_SLACK:
        if ext.op is Op.UNION:  # the normalization fits the union boxes, so this is a caller's bug
            raise ValidationError(f"union box {lo}..{hi} leaves the normalized cube")
        clip_lo = np.maximum(src_lo, norm.to_source(np.full(3, -1.0)))
        clip_hi = np.minimum(src_hi, norm.to_source(np.ones(3)))
        if (clip_hi - clip_lo).min() <= 0:
            return None
        face = list(ext.direction.frame[:2])
        if (clip_lo[face] > src_lo[face]).any() or (clip_hi[face] < src_hi[face]).any():
            profiles = _clip_profiles(profiles, clip_lo[face], clip_hi[face])
            if not profiles:
                return None
            clip_lo[face], clip_hi[face] = profiles_bounds(profiles)
        lo, hi = norm.to_normalized(clip_lo), norm.to_normalized(clip_hi)
    (u0, v0), (u1, v1) = (map(float, corner) for corner in profiles_bounds(profiles))
    side = max(u1 - u0, v1 - v0)
    if not 0 < side < math.inf or 1.0 / side == math.inf:
        raise ValidationError(f"sketch profiles of size {side:g} cannot be scaled to their frame")
    frame = ((u1 - u0) / side, (v1 - v0) / side)
    local = [p.transformed((1.0 / side, 1.0 / side), (-u0 / side, -v0 / side)) for p in profiles]
    box = ExtrusionBox(tuple(np.clip(lo, -1, 1)), tuple(np.clip(hi, -1, 1)), ext.direction, ext.op)
    return Extrusion(box, Sketch.from_profiles(local, frame))


def normalized_model(extrusions: list[SourceExtrusion], provenance: dict | None = None,
                     model_id: str = "") -> CADModel:
    """The CADModel of source-unit extrusions; ValidationError for degenerate ones.
    Cuts left with nothing inside the cube are dropped and counted in the provenance."""
    check_first_union([e.op for e in extrusions], "extrusion")
    bounds = [e.bounds() for e in extrusions if e.op is Op.UNION]
    norm = Normalization.fitting(np.min([b[0] for b in bounds], axis=0), np.max([b[1] for b in bounds], axis=0))
    kept = [e for e in (_normalized(x, norm) for x in extrusions) if e is not None]
    provenance = dict(provenance or {})
    if len(kept) < len(extrusions):
        provenance["dropped_cuts_outside"] = len(extrusions) - len(kept)
    return CADModel(tuple(kept), norm, provenance, model_id)


def normalized_boxes(boxes: list[dict]) -> tuple[list[ExtrusionBox], Normalization]:
    """User boxes `{"min", "max", "direction", "op"}` in the user's units -> boxes in the
    normalized cube and the normalization back (the union boxes fill it, as for models).
    The boxes keep their order, so the first must be a union, as in a model. A cut box
    reaching outside the cube is clipped; one wholly outside is an error."""
    if not isinstance(boxes, list) or not boxes:
        raise ValidationError("boxes must be a non-empty list of {min, max, direction, op} objects")
    raw = []
    for i, b in enumerate(boxes):
        if not isinstance(b, dict) or not {"min", "max", "direction", "op"} <= b.keys():
            raise ValidationError(f"box {i} must be an object with min, max, direction and op")
        lo, hi = finite_floats(b["min"], 3), finite_floats(b["max"], 3)
        if lo is None or hi is None:
            raise ValidationError(f"box {i}: min and max must be 3 finite numbers, got {b['min']!r:.40} and {b['max']!r:.40}")
        lo, hi = np.array(lo), np.array(hi)
        try:
            direction, op = Direction(str(b["direction"]).lower()), Op(str(b["op"]).lower())
        except ValueError:
            raise ValidationError(f"box {i}: direction must be x, y or z and op union or subtract, "
                                  f"got {b['direction']!r:.20} and {b['op']!r:.20}") from None
        if (hi <= lo).any():
            raise ValidationError(f"box {i}: max must exceed min along every axis, got {lo.tolist()}..{hi.tolist()}")
        raw.append((lo, hi, direction, op))
    check_first_union([op for *_, op in raw], "box")
    unions = [(lo, hi) for lo, hi, _, op in raw if op is Op.UNION]
    norm = Normalization.fitting(np.min([u[0] for u in unions], axis=0), np.max([u[1] for u in unions], axis=0))
    out = []
    for i, (lo, hi, direction, op) in enumerate(raw):
        nlo, nhi = np.clip(norm.to_normalized(lo), -1, 1), np.clip(norm.to_normalized(hi), -1, 1)
        if (nhi - nlo).min() <= 0:
            raise ValidationError(f"box {i} ({op.value}) lies wholly outside the union boxes' extent")
        out.append(ExtrusionBox(tuple(nlo), tuple(nhi), direction, op))
    return out, norm
