"""Where a union of prisms is shown to stay in pieces without its Booleans.

Holding a part together (`generation/connect.py`) tries many sketch swaps, and for most
layouts in pieces none of them joins it: each trial paid for the Booleans of the whole part
and its decomposition. For a part made only of unions, a swap can only join pieces whose
prisms come near each other, and whether two prisms *certainly do not touch* is cheap to
tell from their face sections in 2D. Those pairs give a lower bound on the union's pieces:
two prism pieces that no chain of possibly touching pieces links cannot be one solid. A
trial whose bound is no lower than the part's pieces now cannot leave fewer, so it is not
built; the trials that are built are the same, and so are the parts.

The test is conservative by APART: pieces closer than that may touch (the solid builder's
snapping and tolerance act far below it). Prisms along one direction meet where their face
sections do; prisms at right angles meet only where each has material within the other's
height, over a common stretch of the one axis their faces share.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from manifold3d import CrossSection, JoinType

from ..part.boxes import Direction, ExtrusionBox
from ..part.model import Extrusion
from .solid import GRID

#: Prism pieces farther apart than this (normalized units) certainly do not touch: 16 grid
#: steps, well beyond the snap (half a step) and the Booleans' tolerance (a quarter step).
APART = 16 * GRID


@dataclass(frozen=True, eq=False)
class Footprint:
    """Where one extrusion's prism has material: each piece of its face section, grown by
    APART, with the world box (lo, hi) of that piece's prism, also grown."""

    direction: Direction
    grown: tuple[CrossSection, ...]
    lo: np.ndarray  # (pieces, 3)
    hi: np.ndarray

    @property
    def pieces(self) -> int:
        return len(self.grown)


def footprint(box: ExtrusionBox, face: CrossSection) -> Footprint:
    """The footprint of the prism of `face` (a `solid.face_section`) over `box`'s height."""
    pieces = [p for p in face.decompose() if not p.is_empty()]
    u, v, n = box.direction.frame
    h0, h1 = box.height_range
    lo, hi = np.zeros((len(pieces), 3)), np.zeros((len(pieces), 3))
    for k, piece in enumerate(pieces):
        u0, v0, u1, v1 = piece.bounds()
        lo[k, [u, v, n]] = u0, v0, min(h0, h1)
        hi[k, [u, v, n]] = u1, v1, max(h0, h1)
    return Footprint(box.direction, tuple(p.offset(APART, JoinType.Miter) for p in pieces), lo - APART, hi + APART)


def _rect(lo: tuple[float, float], hi: tuple[float, float]) -> CrossSection:
    return CrossSection.square((hi[0] - lo[0], hi[1] - lo[1])).translate(lo)


def _reach(a: Footprint, i: int, b: Footprint, j: int) -> list[tuple[float, float]]:
    """Where piece i of `a` has material within the height of piece j of `b` (another
    direction), along the one world axis both faces share: intervals of that axis."""
    u, v, _ = a.direction.frame
    across, along = (u, v) if b.direction.axis == u else (v, u)  # b's normal lies on a's face
    lo, hi = np.empty(3), np.empty(3)
    lo[across], hi[across] = b.lo[j, across], b.hi[j, across]
    lo[along], hi[along] = a.lo[i, along], a.hi[i, along]
    strip = a.grown[i] ^ _rect((lo[u], lo[v]), (hi[u], hi[v]))
    k = 0 if along == u else 1
    return [(p.bounds()[k], p.bounds()[k + 2]) for p in strip.decompose() if not p.is_empty()]


def may_touch(a: Footprint, b: Footprint) -> np.ndarray:
    """(a.pieces, b.pieces) bool: False where the two prism pieces certainly do not touch.
    Along one direction: their grown sections do not meet. Along two: where each has
    material within the other's height, they cover no common stretch of the axis their
    faces share (two prisms at right angles meet only there)."""
    out = np.zeros((a.pieces, b.pieces), bool)
    for i in range(a.pieces):
        for j in range(b.pieces):
            if (a.lo[i] > b.hi[j]).any() or (b.lo[j] > a.hi[i]).any():
                continue
            if a.direction is b.direction:
                out[i, j] = (a.grown[i] ^ b.grown[j]).area() > 0.0
            else:
                out[i, j] = any(max(p0, q0) <= min(p1, q1) for p0, p1 in _reach(a, i, b, j)
                                for q0, q1 in _reach(b, j, a, i))
    return out


class UnionBound:
    """Lower bounds on the pieces of unions of extrusions' prisms, for many unions that share
    extrusions: each extrusion's footprint and each pair's contacts are made once. `face`
    gives an extrusion's face section (`solid.extrusion_face`, or a cache of it)."""

    def __init__(self, face: Callable[[Extrusion], CrossSection]):
        self._face = face
        self._footprints: dict[int, tuple[Extrusion, Footprint]] = {}  # by id, holding the extrusion
        self._touch: dict[tuple[int, int], np.ndarray] = {}

    def _footprint(self, ext: Extrusion) -> Footprint:
        if id(ext) not in self._footprints:
            self._footprints[id(ext)] = (ext, footprint(ext.box, self._face(ext)))
        return self._footprints[id(ext)][1]

    def _touches(self, a: Extrusion, b: Extrusion) -> np.ndarray:
        key = (id(a), id(b))
        if key not in self._touch:
            self._touch[key] = may_touch(self._footprint(a), self._footprint(b))
        return self._touch[key]

    def at_least(self, extrusions: Sequence[Extrusion]) -> int:
        """The groups of the extrusions' prism pieces that possibly touching pairs link: the
        union of the prisms has at least that many pieces."""
        start = np.cumsum([0, *(self._footprint(e).pieces for e in extrusions)])
        parent = list(range(int(start[-1])))

        def root(k: int) -> int:
            while parent[k] != k:
                parent[k] = parent[parent[k]]
                k = parent[k]
            return k

        groups = len(parent)
        for i, a in enumerate(extrusions):
            for j in range(i + 1, len(extrusions)):
                for p, q in zip(*np.nonzero(self._touches(a, extrusions[j]))):
                    ra, rb = root(int(start[i] + p)), root(int(start[j] + q))
                    if ra != rb:
                        parent[ra] = rb
                        groups -= 1
        return groups

    def at_least_in_box(self, extrusions: Sequence[Extrusion], i: int) -> int:
        """A lower bound on the pieces of `extrusions` with extrusion i's sketch swapped for any
        sketch in its box, without looking at one: where the whole box cannot touch the others,
        their groups and at least one piece of its own; else 0 (no bound)."""
        box = extrusions[i].box
        u0, u1, v0, v1 = box.face_bounds
        whole = footprint(box, _rect((u0, v0), (u1, v1)))
        others = [e for k, e in enumerate(extrusions) if k != i]
        if any(may_touch(whole, self._footprint(e)).any() for e in others):
            return 0
        return self.at_least(others) + 1
