"""One-piece parts: how many pieces a solid falls into, whether a box layout's union boxes
hold together as one group, whether a sketch reaches all four sides of its box face (boxes
are the extrusions' extents, as the paper defines them), fitting a sampled box to its
sketch, and the rule a sampled candidate must pass beyond being a valid part (`PieceRule`;
the judge that applies it is `generation/judge.py`).

A sketch's material is taken as the solid builds it (`solid.unit_cross_section`): its
vector profiles, or the contours of its finest raster.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import trimesh
from manifold3d import Manifold, Mesh

from ..errors import ValidationError
from ..part.boxes import ExtrusionBox, Op
from ..part.model import CADModel, Extrusion
from ..part.sketch import Sketch
from .solid import GRID, build_solid, unit_cross_section

#: A sketch reaches a side of its face when its material comes this close (unit-square units).
REACH_TOLERANCE = 1e-6
#: Two boxes touch when their gap along an axis is at most this (normalized units; the solid
#: builder snaps every vertex to this grid, so closer faces become one).
TOUCH_TOLERANCE = GRID
#: Most times a raster sketch is cropped to its material: the cropped raster, resampled, can
#: lose a speck or a simplified corner at a side, so the crop is repeated until it fills.
FIT_ROUNDS = 4
#: The reasons a candidate is dropped by the rule (summary keys).
PIECES = "pieces"
NOT_FILLED = "does not fill its box"


def piece_count(manifold: Manifold) -> int:
    """Connected solids the manifold falls into."""
    return len(manifold.decompose())


def mesh_piece_count(mesh: trimesh.Trimesh) -> int:
    """Connected solids of a closed, welded mesh (one `validity.read_back` accepted)."""
    return piece_count(Manifold(Mesh(vert_properties=np.asarray(mesh.vertices, np.float32),
                                     tri_verts=np.asarray(mesh.faces, np.uint32))))


def one_piece(model: CADModel) -> bool | None:
    """Whether the model's solid is one connected piece; None when it does not build."""
    solid = build_solid(model)
    return piece_count(solid.manifold) == 1 if solid.valid else None


def gaps_between(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N, N, 3) gaps between N boxes' corners lo, hi (N, 3) along each axis (> 0: apart)."""
    return np.maximum(lo[:, None], lo[None]) - np.minimum(hi[:, None], hi[None])


def touching(gaps: np.ndarray) -> np.ndarray:
    """Whether boxes share a face area or a volume, from their gaps (..., 3). An edge or a
    corner is not enough: a solid joined there is not a 2-manifold."""
    return (gaps <= TOUCH_TOLERANCE).all(-1) & ((gaps < -TOUCH_TOLERANCE).sum(-1) >= 2)


def touch_groups(touch: np.ndarray, members: list[int]) -> list[list[int]]:
    """`members` in groups that touch transitively (`touch`: an (N, N) bool matrix), sorted."""
    groups: list[list[int]] = []
    for i in members:
        joined = [g for g in groups if any(touch[i, j] for j in g)]
        groups = [g for g in groups if g not in joined] + [sorted([i, *(j for g in joined for j in g)])]
    return sorted(groups)


def union_groups(boxes: tuple[ExtrusionBox, ...] | list[ExtrusionBox]) -> list[list[int]]:
    """The union boxes' indices in groups that touch or overlap (transitively), in order."""
    lo, hi = np.array([b.min for b in boxes], float), np.array([b.max for b in boxes], float)
    return touch_groups(touching(gaps_between(lo, hi)), [i for i, b in enumerate(boxes) if b.op is Op.UNION])


def material_bounds(sketch: Sketch) -> tuple[float, float, float, float]:
    """(u0, v0, u1, v1) of the sketch's material in the unit square of its face."""
    return unit_cross_section(sketch).bounds()


def fills_face(sketch: Sketch) -> bool:
    """Whether the sketch's material reaches all four sides of its box face."""
    return _reaches_all_sides(material_bounds(sketch))


def _cropped_sketch(sketch: Sketch, bounds: tuple[float, float, float, float]) -> Sketch | None:
    """The sketch re-expressed on the part of its face that `bounds` covers: vector profiles
    moved (and scaled uniformly back to a frame of longer side 1), a raster cropped to the
    pixels the material spans and resampled. None when the profiles reach past the material
    (a spike whose tip the solid builder's cleaning drops), so they would leave the frame."""
    u0, v0, u1, v1 = bounds
    if sketch.profiles:
        w, h = sketch.frame
        x0, y0, dx, dy = u0 * w, v0 * h, (u1 - u0) * w, (v1 - v0) * h
        side = max(dx, dy)
        moved = [p.transformed((1.0 / side, 1.0 / side), (-x0 / side, -y0 / side)) for p in sketch.profiles]
        hi = sketch.raster_hi.shape[0] if sketch.raster_hi is not None else None
        try:
            return Sketch.from_profiles(moved, (dx / side, dy / side), hi)
        except ValidationError:  # the profiles leave the cropped frame
            return None
    image = sketch.finest_raster
    n = image.shape[0]
    c0, c1 = int(round(u0 * n)), int(round(u1 * n))
    r0, r1 = int(round((1.0 - v1) * n)), int(round((1.0 - v0) * n))  # row 0 is the top (v = 1)
    crop = image[r0:r1, c0:c1].astype(np.uint8)
    # nearest: each side's k pixels become n without blurring, the border pixels stay on the border
    return Sketch.from_raster(cv2.resize(crop, (n, n), interpolation=cv2.INTER_NEAREST).astype(bool))


def _reaches_all_sides(bounds: tuple[float, float, float, float]) -> bool:
    u0, v0, u1, v1 = bounds
    return max(u0, v0) <= REACH_TOLERANCE and min(u1, v1) >= 1.0 - REACH_TOLERANCE


def in_proportion(box: ExtrusionBox, sketch: Sketch, min_size: float) -> ExtrusionBox | None:
    """`box` with its face given the aspect of the sketch's frame where the sketch has round
    curves (`Sketch.has_round_curves`), about the face's centre and with its area, moved back
    inside [-1, 1] (where a side would be longer than 2: the largest face of that aspect
    inside the given one); other boxes as they are; None when the face ends up thinner than
    `min_size`. A real sketch's frame has its face's aspect, so a sampled box and a retrieved
    sketch that disagree would otherwise extrude a circle as an elliptic cylinder."""
    if not sketch.has_round_curves:
        return box
    fu0, fu1, fv0, fv1 = box.face_bounds
    w, h = sketch.frame
    scale = np.sqrt((fu1 - fu0) * (fv1 - fv0) / (w * h))
    if scale * max(w, h) > 2.0:
        scale = min((fu1 - fu0) / w, (fv1 - fv0) / h)
    sizes = np.array([w * scale, h * scale])
    if sizes.min() < min_size:
        return None
    centres = np.clip([(fu0 + fu1) / 2, (fv0 + fv1) / 2], -1.0 + sizes / 2, 1.0 - sizes / 2)
    lo, hi = np.array(box.min, float), np.array(box.max, float)
    u, v, _ = box.direction.frame
    lo[[u, v]], hi[[u, v]] = centres - sizes / 2, centres + sizes / 2
    return ExtrusionBox(tuple(lo), tuple(hi), box.direction, box.op)


def fit_to_sketch(box: ExtrusionBox, sketch: Sketch, min_size: float) -> Extrusion | None:
    """The extrusion with its box shrunk on the face to the sketch's material (the height
    is kept) and the sketch re-expressed in it, so the box is the extrusion's true extent,
    then put in the sketch's proportions (`in_proportion`); None when the sketch is empty,
    the fitted face is thinner than `min_size`, its profiles reach past its material
    (`_cropped_sketch`), or a raster crop still leaves a side after FIT_ROUNDS."""
    for _ in range(FIT_ROUNDS + 1):
        section = unit_cross_section(sketch)
        if section.is_empty():
            return None
        bounds = section.bounds()
        if _reaches_all_sides(bounds):
            proportioned = in_proportion(box, sketch, min_size)
            return Extrusion(proportioned, sketch) if proportioned is not None else None
        u0, v0, u1, v1 = bounds
        fu0, fu1, fv0, fv1 = box.face_bounds
        lo, hi = np.array(box.min, float), np.array(box.max, float)
        u, v, _ = box.direction.frame
        lo[u], hi[u] = fu0 + (fu1 - fu0) * u0, fu0 + (fu1 - fu0) * u1
        lo[v], hi[v] = fv0 + (fv1 - fv0) * v0, fv0 + (fv1 - fv0) * v1
        if (hi - lo).min() < min_size:
            return None
        box, sketch = ExtrusionBox(tuple(lo), tuple(hi), box.direction, box.op), _cropped_sketch(sketch, bounds)
        if sketch is None:
            return None
    return None


@dataclass(frozen=True)
class PieceRule:
    """What a sampled candidate must be beyond a valid part: one piece (when `one_piece`),
    and with every extrusion in `fill` (given boxes whose sketches were sampled) reaching
    all four sides of its box face. `why` says why pieces are allowed when they are."""

    one_piece: bool
    fill: tuple[int, ...] = ()
    why: str = ""

    @classmethod
    def of(cls, *, boxes: tuple[ExtrusionBox, ...] | None, allow_pieces: bool) -> "PieceRule":
        """The rule for a run: one piece unless allowed, or unless the given `boxes` (a
        layout) fall into separate groups; a layout's sketches must fill their boxes."""
        fill = tuple(range(len(boxes))) if boxes is not None else ()
        if allow_pieces:
            return cls(False, fill, "pieces allowed by the options (allow pieces)")
        if boxes is not None:
            groups = union_groups(boxes)
            if len(groups) > 1:
                listed = "; ".join("boxes " + ", ".join(map(str, g)) for g in groups)
                return cls(False, fill, f"the union boxes form {len(groups)} separate groups ({listed})")
        return cls(True, fill)

    def sketch_problem(self, model: CADModel) -> tuple[str, str] | None:
        """(NOT_FILLED, which extrusion) when a given box's sketch leaves a side untouched."""
        for i in self.fill:
            if not fills_face(model.extrusions[i].sketch):
                u0, v0, u1, v1 = material_bounds(model.extrusions[i].sketch)
                return NOT_FILLED, f"extrusion {i}: material spans u {u0:.3g}..{u1:.3g}, v {v0:.3g}..{v1:.3g}"
        return None

    def solid_problem(self, manifold: Manifold) -> tuple[str, str] | None:
        """(PIECES, how many) when the rule wants one piece and the solid is several."""
        if not self.one_piece:
            return None
        count = piece_count(manifold)
        return (PIECES, f"{count} pieces") if count > 1 else None

    def describe(self) -> dict:
        return {"one_piece": self.one_piece, "fill_boxes": len(self.fill), "pieces_allowed_because": self.why or None}
