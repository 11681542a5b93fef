"""The symmetries that keep an axis-aligned part a valid part of this representation, for
training augmentation: the three cyclic relabellings of the axes (x -> y -> z -> x) and the
eight mirror flips, 24 in all.

The sketch frames are cyclic (`boxes.Direction.frame`), so relabelling the axes carries every
sketch image over unchanged; a mirror across a face's u or v axis flips its sketch image, one
across the extrusion axis only moves the box. Real parts come in the orientation their
designer happened to draw them in, and these maps show the networks every part in every
orientation a user could lay out.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..generation.encoding import DIRECTIONS, box_coords, guidance_vector
from ..part.boxes import ExtrusionBox
from ..part.curves import Loop, Profile
from ..part.model import CADModel, Extrusion
from ..part.sketch import Sketch

#: Raster flip codes 0..3: bit 0 mirrors u (the image's columns), bit 1 mirrors v (its rows).
FLIP_U, FLIP_V = 1, 2
FLIP_CODES = (0, FLIP_U, FLIP_V, FLIP_U | FLIP_V)


@dataclass(frozen=True)
class Symmetry:
    """World axis a becomes axis (a + shift) % 3, then the axes with `mirror[b]` are negated."""

    shift: int
    mirror: tuple[bool, bool, bool]

    def flip_code(self, direction: int) -> int:
        """How the sketch image of an extrusion along `direction` (after the map) flips."""
        u, v, _ = DIRECTIONS[direction].frame
        return (FLIP_U if self.mirror[u] else 0) | (FLIP_V if self.mirror[v] else 0)


SYMMETRIES = tuple(Symmetry(shift, (mx, my, mz)) for shift in range(3)
                   for mx in (False, True) for my in (False, True) for mz in (False, True))


def transform_boxes(coords: np.ndarray, guide: np.ndarray, symmetry: Symmetry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E_c (..., 6) and E_g (..., 5) under the map, and each extrusion's raster flip code."""
    lo, hi = np.roll(coords[..., :3], symmetry.shift, -1), np.roll(coords[..., 3:], symmetry.shift, -1)
    mirror = np.asarray(symmetry.mirror)
    lo, hi = np.where(mirror, -hi, lo), np.where(mirror, -lo, hi)
    guide = np.concatenate([np.roll(guide[..., :3], symmetry.shift, -1), guide[..., 3:]], -1)
    codes = np.array([symmetry.flip_code(d) for d in np.argmax(guide[..., :3], -1).ravel()], np.int64)
    return np.concatenate([lo, hi], -1).astype(coords.dtype), guide, codes.reshape(guide.shape[:-1])


def transform_model(model: CADModel, symmetry: Symmetry) -> CADModel:
    """The whole part under the map, the same solid moved (training moves only its arrays;
    this is what they stand for, and a part laid out in another orientation)."""
    extrusions = []
    for e in model.extrusions:
        coords, guide, code = transform_boxes(box_coords(e.box).astype(float),
                                              guidance_vector(e.box.direction, e.box.op), symmetry)
        moved = ExtrusionBox(tuple(coords[:3]), tuple(coords[3:]), DIRECTIONS[int(np.argmax(guide[:3]))], e.box.op)
        extrusions.append(Extrusion(moved, flip_sketch(e.sketch, int(code))))
    return replace(model, extrusions=tuple(extrusions))


def flip_raster(raster: np.ndarray, code: int) -> np.ndarray:
    """The image mirrored as the code says (row 0 is v = 1, column 0 is u = 0)."""
    if code & FLIP_U:
        raster = raster[..., :, ::-1]
    if code & FLIP_V:
        raster = raster[..., ::-1, :]
    return np.ascontiguousarray(raster)


def _mirror_loop(loop: Loop, axis: int, extent: float) -> Loop:
    def f(p):
        q = list(p)
        q[axis] = extent - q[axis]
        return tuple(q)

    return loop.mapped(f)


def flip_sketch(sketch: Sketch, code: int) -> Sketch:
    """The sketch mirrored in its own frame: rasters as `flip_raster`, vector loops exactly."""
    profiles = sketch.profiles
    for bit, axis in ((FLIP_U, 0), (FLIP_V, 1)):
        if code & bit:
            profiles = tuple(Profile(_mirror_loop(p.outer, axis, sketch.frame[axis]),
                                     tuple(_mirror_loop(h, axis, sketch.frame[axis]) for h in p.holes)) for p in profiles)
    hi = None if sketch.raster_hi is None else flip_raster(sketch.raster_hi, code)
    return Sketch(flip_raster(sketch.raster, code), profiles, sketch.frame, hi)

