"""Where sketches become solids: sketch -> CrossSection on the box face -> prism over
the box's height -> ordered Booleans -> one watertight manifold.

`build_solid` returns an invalid model with a reason instead of raising: manifold3d reports
no error for geometry it cannot make sense of (its `status()` only covers construction), so
emptiness and volume are checked after every Boolean. Exceptions are RECAD bugs and surface.

Why the prisms are cleaned before the Booleans (issue 10): manifold3d's Booleans are exact,
with a symbolic perturbation that merges faces which coincide *exactly* (a union of two
boxes sharing a face is one box). Planes that a CAD model means to share but that come out
1e-16 apart (the same coordinate reached through two sketch frames) are kept as two sheets
instead, and so are outlines of one sketch that meet along a seam sampled twice. Such a
part is a manifold to manifold3d, but once its mesh is exported (float32 in STL) and
coincident vertices are welded, the sheets fall onto each other and leave edges with four
or more faces. So, in `face_section` and `face_prism`:

- every prism vertex is snapped to a grid of GRID normalized units: coordinates that agree
  to within the grid become identical, and manifold3d's perturbation merges them;
- a sketch's material is closed on its face (grown and shrunk back by CLOSE), so that
  seams, gaps and slivers thinner than 2 * CLOSE between its regions fill in;
- every prism carries a manifold3d tolerance of a quarter step, so each Boolean collapses
  the edges much shorter than the grid that it creates where nearly coincident faces cross;
- outlines of a raster sketch that touch at a point (8-connected pixels) are joined by a
  neck; vector outlines that do are left alone, as two solids sharing an edge are.

Solids that touch only along an edge by design (two cubes sharing an edge) stay pinched: no
tolerance tells merged from apart there, and `validity.check_part` reports them.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from weakref import WeakKeyDictionary

import numpy as np
from manifold3d import CrossSection, FillRule, JoinType, Manifold, OpType

from ..part.boxes import ExtrusionBox, Op, frame_matrix
from ..part.model import CADModel, Extrusion
from ..part.sketch import Sketch
from .contours import extract_cross_section, join_pinches

#: Smallest volume (normalized units, the model spans [-1, 1]^3) a valid solid may have.
MIN_VOLUME = 1e-9
#: Grid (normalized units) every prism vertex is snapped to: 2^-20, about a millionth of
#: the model's half-size. A power of two keeps every grid point of [-1, 1] exact in float32,
#: the precision STL stores. Finer grids leave vertices that the read-back weld (1e-8)
#: merges once a part is written in source units. Measured on the 296 DeepCAD samples
#: (normalized / source units valid): 2^-18 293 / 293, 2^-20 293 / 293, 2^-22 293 / 289,
#: 2^-24 292 / 244.
GRID = 2.0**-20
#: A sketch's material is grown and shrunk back by this much (normalized units of its
#: face): gaps and slivers between its regions thinner than twice this fill in. Two grid
#: steps, so that outlines the snap would make touch are merged first.
CLOSE = 2.0 * GRID
#: manifold3d tolerance of every prism, inherited by the Booleans, which collapse the edges
#: shorter than it that they make where nearly coincident faces cross. A quarter step: the
#: prisms' own edges are at least a step long, but after the snap a vertex can lie 0.29
#: steps from another outline (measured), which a tolerance of half a step pinches.
TOLERANCE = GRID / 4
#: Half-diagonal (normalized units) of the neck that joins raster outlines which still touch
#: at a point once on the grid (contour extraction's quarter-pixel necks are finer than
#: the grid on a face narrower than about 32 * 4 grid steps, or squashed by its aspect).
RASTER_NECK = 4.0 * GRID


class LoopSource(str, enum.Enum):
    """Which loops a sketch is built from."""

    AUTO = "auto"        # vector profiles when present, else contour extraction
    CONTOUR = "contour"  # contour extraction of the finest raster, even when vectors exist


def _from_profiles(sketch: Sketch, source: LoopSource) -> bool:
    """Whether the sketch is built from its vector profiles (else from its raster's contours)."""
    return bool(sketch.profiles) and source is LoopSource.AUTO


#: Each sketch's unit section by loop source, made once: holding a part together looks at the
#: same retrieved sketches for many candidates. Sketches are immutable and compared by identity.
_UNIT_SECTIONS: WeakKeyDictionary[Sketch, dict[LoopSource, CrossSection]] = WeakKeyDictionary()


def unit_cross_section(sketch: Sketch, source: LoopSource = LoopSource.AUTO) -> CrossSection:
    """The sketch's material in unit-square coordinates of its box face."""
    source = LoopSource(source)
    made = _UNIT_SECTIONS.setdefault(sketch, {})
    if source not in made:
        if _from_profiles(sketch, source):
            regions = [CrossSection(polys, FillRule.EvenOdd) for polys in sketch.unit_polygons()]
            made[source] = CrossSection.batch_boolean(regions, OpType.Add)
        else:
            made[source] = extract_cross_section(sketch.finest_raster)
    return made[source]


def snap(points: np.ndarray) -> np.ndarray:
    """Coordinates rounded to the nearest multiple of GRID."""
    return np.round(points / GRID) * GRID


def face_section(box: ExtrusionBox, section: CrossSection, *, raster: bool = False) -> CrossSection:
    """A unit-square section mapped onto the box face (world u, v), closed by CLOSE and
    snapped to the grid; a `raster` section's outlines that touch at a point are joined.

    The map is t -> lo * (1 - t) + hi * t, exact at t = 0 and 1, so a full sketch covers
    exactly the face. The closing uses mitred joins, which give back every corner of an
    outline; round joins would add arcs of vertices closer than the grid (measured: 289
    instead of 293 of the 296 DeepCAD samples valid, 273 instead of 293 in source units).
    Vector outlines that touch at a point stay so: extruded, they are two solids sharing an
    edge."""
    u0, u1, v0, v1 = box.face_bounds
    lo, hi = np.array([u0, v0]), np.array([u1, v1])

    def place(t: np.ndarray) -> np.ndarray:
        return lo * (1.0 - t) + hi * t

    closed = section.warp_batch(place).offset(CLOSE, JoinType.Miter).offset(-CLOSE, JoinType.Miter)
    snapped = closed.warp_batch(snap)
    return join_pinches(snapped, RASTER_NECK) if raster else snapped


def face_prism(box: ExtrusionBox, face: CrossSection) -> Manifold:
    """Prism of a section on the box face (`face_section`'s, in world u, v), over the box's
    height, with its vertices on the GRID and TOLERANCE as its tolerance, so extrusions that
    share a face or a plane share it exactly (no sliver gap that would leave them as two
    sheets)."""
    h0, h1 = box.height_range

    def lift(p: np.ndarray) -> np.ndarray:
        # (u, v) are on the grid already, up to Clipper's rounding (1e-8)
        out = p.copy()
        out[:, 2] = h0 * (1.0 - p[:, 2]) + h1 * p[:, 2]
        return snap(out)

    prism = Manifold.extrude(face, 1.0).warp_batch(lift)
    prism = prism.transform(np.hstack([frame_matrix(box.direction), np.zeros((3, 1))]))
    return prism.set_tolerance(TOLERANCE)


def extrusion_solid(box: ExtrusionBox, section: CrossSection, *, raster: bool = False) -> Manifold:
    """Prism of a unit-square section on the box face (`face_section`, `face_prism`)."""
    return face_prism(box, face_section(box, section, raster=raster))


def extrusion_face(ext: Extrusion, source: LoopSource = LoopSource.AUTO) -> CrossSection:
    """One extrusion's material on its box face (world u, v), as its prism has it."""
    source = LoopSource(source)
    return face_section(ext.box, unit_cross_section(ext.sketch, source), raster=not _from_profiles(ext.sketch, source))


def extrusion_prism(ext: Extrusion, source: LoopSource = LoopSource.AUTO) -> Manifold:
    """One extrusion's prism, as `build_solid` makes it (empty when its sketch is)."""
    return face_prism(ext.box, extrusion_face(ext, source))


@dataclass(frozen=True, eq=False)
class Solid:
    """A built model: the manifold when valid, else the reason it is not (a short category
    for counting, e.g. "empty solid") and a detail saying where; `steps` are the solids after
    each extrusion of a valid build (the last is `manifold`), which a rebuild with a later
    extrusion changed starts from (`combine`)."""

    manifold: Manifold | None
    reason: str | None = None
    detail: str = ""
    steps: tuple[Manifold, ...] = ()

    @property
    def valid(self) -> bool:
        return self.reason is None

    @property
    def volume(self) -> float:
        return self.manifold.volume() if self.manifold is not None else 0.0


def _problem(solid: Manifold) -> str | None:
    if solid.status().name != "NoError":
        return f"manifold error {solid.status().name}"
    if solid.is_empty() or solid.volume() <= MIN_VOLUME:
        return "empty solid"
    return None


def build_solid(model: CADModel, source: LoopSource = LoopSource.AUTO) -> Solid:
    """Build the model's Booleans in order; bad geometry is a reason, not an exception.

    Nothing is caught: a validated model keeps every coordinate in the unit square and
    [-1, 1]^3, where Clipper2 and manifold3d do not raise. (Clipper2's error for in-memory
    input, a RuntimeError "Values exceed permitted range", needs coordinates beyond 4.6e10;
    manifold3d reports through `status()`; OpenCV's contour calls only see uint8 images.)"""
    return combine((extrusion_prism(ext, source) for ext in model.extrusions), [ext.box.op for ext in model.extrusions])


def combine(prisms: Iterable[Manifold], ops: Sequence[Op], *, prefix: Sequence[Manifold] = ()) -> Solid:
    """The extrusions' prisms (`extrusion_prism`, taken one at a time) combined by their ops in
    order, as `build_solid` does. A caller that rebuilds a model with one extrusion changed
    passes the steps before it (`Solid.steps[:k]` of the model's build) and the prisms and ops
    from extrusion k on: the Booleans are evaluated one step at a time, so going on from
    those steps gives the very solid a build from the start gives, without the first k."""
    steps = list(prefix)
    for i, (prism, op) in enumerate(zip(prisms, ops), start=len(steps)):
        if prism.is_empty():
            return Solid(None, "empty sketch", f"extrusion {i}")
        result = steps[-1] if steps else None
        if op is Op.UNION:
            result = prism if result is None else result + prism
        else:
            result = result - prism
        reason = _problem(result)
        if reason:
            return Solid(None, reason, f"after extrusion {i} ({op.value})")
        steps.append(result)
    return Solid(steps[-1], steps=tuple(steps))
