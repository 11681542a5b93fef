"""build123d semantics: a read model (`reader.ModelSpec`) -> extrusions in centimetres.

What each construct means, as build123d defines it:

* `Plane(origin, x_dir, z_dir)` maps sketch (x, y) to origin + x * x_dir + y * y_dir with
  y_dir = z_dir x x_dir; the named planes are build123d's (`reader.NAMED_PLANES`). RECAD
  boxes are axis-aligned, so the plane's normal must be (the DeepCAD importer's rule).
* `Line(p0, p1)`; `CenterArc(c, r, start, size)` in degrees, counter-clockwise for a
  positive size, a whole circle at 360; `Circle(r)` at its `Locations` point (or the origin);
  `Ellipse` / `EllipticalCenterArc` and the `_nurbs_edge` B-splines become polylines within
  curves.CHORD_TOLERANCE of the curve's size (a sketch is at least that large, and the
  vector loops are drawn at that tolerance of their sketch).
* `make_face()` turns one BuildLine's edges, chained end to start, into a face that adds
  to the sketch (a BuildLine holding several closed loops is one Fusion profile: the largest
  loop with the others as its holes); `make_face(mode=Mode.SUBTRACT)` cuts that face out of every face before it.
  The result is kept as vector profiles (a cut inside one face becomes its hole); only a cut
  that crosses a face's outline leaves polygons of the Boolean region.
* `extrude(amount)` extrudes the faces of every sketch since the previous extrude (build123d's
  pending faces), each along its plane normal (a negative amount the other way);
  `both=True` runs `amount` to each side; consecutive extrudes of one sketch with one mode
  (TwoSides) are one extrusion over both ranges; `Mode.SUBTRACT` is a cut. A taper and
  `Mode.INTERSECT` have no RECAD form.
"""

from __future__ import annotations

import math
import re

import numpy as np
from manifold3d import CrossSection, FillRule

from ...errors import ImportSkip, ValidationError
from ...geometry.contours import polygon_profiles
from ...part.boxes import Direction, Op
from ...part.curves import CHORD_TOLERANCE, Arc, Circle, Curve, Line, Loop, Profile
from ...part.model import CADModel
from ..normalize import SourceExtrusion
from ..source_models import AXIS_ALIGNED_DOT, CHAIN_TOLERANCE, chain_loop, imported_model
from .reader import CenterArcSpec, CircleSpec, EllipseSpec, FaceSpec, LineSpec, ModelSpec, NurbsSpec, SketchSpec
from .sampling import ellipse_polyline, nurbs_polyline

#: Share of a loop's area below which two loops count as apart, and within which one covers
#: the other (the polygons of one curve drawn twice differ by rounding only).
AREA_SLACK = 1e-6
#: The source unit of the scripts (Fusion's internal unit).
SOURCE_UNITS = "cm"
_FEATURE = re.compile(r"(\S+) -> (\S+) \((\w+)\)")


class _Plane:
    """An axis-aligned build123d plane: sketch (x, y) -> RECAD (u, v) of its direction."""

    def __init__(self, sketch: SketchSpec) -> None:
        origin = np.asarray(sketch.origin, float)
        x_dir, z_dir = np.asarray(sketch.x_dir, float), np.asarray(sketch.z_dir, float)
        nx, nz = np.linalg.norm(x_dir), np.linalg.norm(z_dir)
        if not (nx > 0 and nz > 0) or abs(float(x_dir @ z_dir)) > 1e-6 * nx * nz:
            raise ImportSkip("malformed sketch plane", f"line {sketch.line}: x_dir {sketch.x_dir}, z_dir {sketch.z_dir}")
        x_dir, z_dir = x_dir / nx, z_dir / nz
        y_dir = np.cross(z_dir, x_dir)
        axis = int(np.argmax(np.abs(z_dir)))
        if abs(z_dir[axis]) < AXIS_ALIGNED_DOT:
            raise ImportSkip("non-axis-aligned sketch plane", f"line {sketch.line}: normal {z_dir.round(4).tolist()}")
        self.direction = Direction("xyz"[axis])
        self.sign = 1.0 if z_dir[axis] > 0 else -1.0
        self.offset = float(origin[axis])
        u, v, _ = self.direction.frame
        self.linear = np.array([[x_dir[u], y_dir[u]], [x_dir[v], y_dir[v]]])
        self.shift = origin[[u, v]]

    def uv(self, points) -> np.ndarray:
        """(N, 2) sketch points -> (N, 2) world (u, v)."""
        return np.asarray(points, float) @ self.linear.T + self.shift

    def height(self, amount: float, both: bool) -> tuple[float, float]:
        if both:
            return self.offset - abs(amount), self.offset + abs(amount)
        ends = (self.offset, self.offset + self.sign * amount)
        return min(ends), max(ends)


def _polar(center, radius: float, degrees: float) -> tuple[float, float]:
    a = math.radians(degrees)
    return center[0] + radius * math.cos(a), center[1] + radius * math.sin(a)


def _tolerance(spec: EllipseSpec | NurbsSpec) -> float:
    """CHORD_TOLERANCE of the curve's own size (not its sketch's), so that one curve drawn
    in two sketches gives the same points and the solids meeting on it share a face."""
    if isinstance(spec, EllipseSpec):
        return CHORD_TOLERANCE * 2.0 * max(abs(spec.x_radius), abs(spec.y_radius))
    return CHORD_TOLERANCE * float(np.ptp(np.asarray(spec.control_points, float), axis=0).max())


def _polyline(points: np.ndarray, closed: bool) -> list[Curve]:
    pts = [tuple(p) for p in points]
    if closed:
        pts.append(pts[0])
    return [Line(a, b) for a, b in zip(pts[:-1], pts[1:]) if a != b]


def _curves(spec, plane: _Plane, line: int) -> list[Curve]:
    """One curve spec as RECAD curves in world (u, v); [] for a zero-length line."""
    uv = plane.uv
    if isinstance(spec, LineSpec):
        a, b = (tuple(p) for p in uv([spec.start, spec.end]))
        return [] if a == b else [Line(a, b)]
    if isinstance(spec, CircleSpec):
        if not spec.radius > 0:
            raise ImportSkip("malformed circle", f"line {line}: radius {spec.radius}")
        return [Circle(tuple(uv([spec.center])[0]), spec.radius)]
    if isinstance(spec, CenterArcSpec):
        if not spec.radius > 0:
            raise ImportSkip("malformed arc", f"line {line}: radius {spec.radius}")
        if abs(spec.arc_size) >= 360.0:
            return [Circle(tuple(uv([spec.center])[0]), spec.radius)]
        ends = [_polar(spec.center, spec.radius, spec.start_angle + f * spec.arc_size) for f in (0.0, 0.5, 1.0)]
        s, m, e = (tuple(p) for p in uv(ends))
        try:
            return [Arc(s, m, e)]
        except ValidationError:  # too flat to have a circle: a line
            return [] if s == e else [Line(s, e)]
    if isinstance(spec, EllipseSpec):
        full = math.isclose((spec.end_angle - spec.start_angle) % 360.0, 0.0, abs_tol=1e-9) or \
            math.isclose((spec.end_angle - spec.start_angle) % 360.0, 360.0, abs_tol=1e-9)
        sweep = 360.0 if full else (spec.end_angle - spec.start_angle) % 360.0
        if math.isclose(spec.x_radius, spec.y_radius, rel_tol=1e-12):  # a circle: keep it one
            circle = CenterArcSpec(spec.center, spec.x_radius, spec.start_angle + spec.rotation, sweep)
            return _curves(circle, plane, line)
        pts = ellipse_polyline(spec.center, spec.x_radius, spec.y_radius, math.radians(spec.start_angle),
                               math.radians(sweep), rotation=math.radians(spec.rotation), tolerance=_tolerance(spec))
        return _polyline(uv(pts[:-1] if full else pts), closed=full)
    points = nurbs_polyline(spec.control_points, spec.weights, spec.knots, spec.degree, tolerance=_tolerance(spec))
    return _polyline(uv(points), closed=False)


def _components(curves: list[Curve]) -> list[list[Curve]]:
    """The curves grouped into chains that share end points (a circle is a group of its
    own), after dropping dangling curves (an end no other curve meets: a seam or a stray
    construction edge of the profile) until none is left."""
    ends = np.array([p for c in curves for p in ((c.center, c.center) if isinstance(c, Circle) else (c.start, c.end))])
    tol = CHAIN_TOLERANCE * max(float(np.ptp(ends, axis=0).max()), 1e-12)
    near = np.linalg.norm(ends[:, None, :] - ends[None, :, :], axis=2) <= tol
    np.fill_diagonal(near, False)
    curve_of = np.arange(len(ends)) // 2
    circle = np.array([isinstance(c, Circle) for c in curves])
    near &= ~circle[curve_of][:, None] & ~circle[curve_of][None, :]
    alive = np.ones(len(curves), bool)
    while True:
        meets = (near & alive[curve_of][None, :]).any(axis=1)
        dangling = alive & ~circle & ~(meets[0::2] & meets[1::2])
        if not dangling.any():
            break
        alive &= ~dangling
    label = list(range(len(curves)))

    def root(i: int) -> int:
        while label[i] != i:
            label[i] = label[label[i]]
            i = label[i]
        return i

    for a, b in zip(*np.nonzero(near)):
        if alive[curve_of[a]] and alive[curve_of[b]]:
            label[root(curve_of[a])] = root(curve_of[b])
    groups: dict[int, list[Curve]] = {}
    for i, c in enumerate(curves):
        if alive[i]:
            groups.setdefault(root(i), []).append(c)
    return list(groups.values())


def _area(loop: Loop) -> float:
    return _section(loop).area()


def _face(face: FaceSpec, plane: _Plane) -> Profile:
    """One face's region: its loop, or, when one BuildLine holds several closed loops (the
    outer and inner loops of one Fusion profile) or dangling curves, the largest closed loop
    with the others as holes."""
    curves = [c for spec in face.curves for c in _curves(spec, plane, face.line)]
    if not curves:
        raise ImportSkip("empty sketch loop", f"line {face.line}")
    try:
        return Profile(chain_loop(curves))
    except ImportSkip as skip:
        groups = _components(curves)
        if len(groups) == 1 and len(groups[0]) == len(curves):
            raise ImportSkip(skip.reason, f"line {face.line}: {skip.detail}") from None
    if not groups:
        raise ImportSkip("open sketch loop", f"line {face.line}: every curve has a free end")
    try:
        loops = sorted((chain_loop(g) for g in groups), key=_area, reverse=True)
    except ImportSkip as skip:
        raise ImportSkip(skip.reason, f"line {face.line}: {skip.detail}") from None
    outer = _section(loops[0])
    for hole in loops[1:]:
        if (outer ^ _section(hole)).area() < (1.0 - AREA_SLACK) * _area(hole):
            raise ImportSkip("malformed sketch loop", f"line {face.line}: one BuildLine holds loops that do not nest")
    return Profile(loops[0], tuple(loops[1:]))


def _section(loop: Loop) -> CrossSection:
    return CrossSection([loop.polygon()], FillRule.EvenOdd)


class _Crossing(Exception):
    """A cut crosses a face's outline: the region is not a set of outer loops with holes."""


def _cut(profiles: list[Profile], loop: Loop) -> list[Profile]:
    """The profiles with `loop`'s face cut out of each, kept as vector loops."""
    cut = _section(loop)
    cut_area = cut.area()
    out = []
    for p in profiles:
        outer = _section(p.outer)
        inter = (outer ^ cut).area()
        if inter <= AREA_SLACK * min(cut_area, outer.area()):
            out.append(p)  # apart
        elif inter >= (1.0 - AREA_SLACK) * outer.area():
            continue  # the cut covers the whole face
        elif inter < (1.0 - AREA_SLACK) * cut_area:
            raise _Crossing
        else:  # the cut lies inside the outline: a new hole, unless it lies in one already
            holes, in_hole = [], False
            for h in p.holes:
                hole = _section(h)
                overlap = (hole ^ cut).area()
                if overlap <= AREA_SLACK * min(cut_area, hole.area()):
                    holes.append(h)
                elif overlap >= (1.0 - AREA_SLACK) * cut_area:
                    in_hole = True
                    break
                elif overlap < (1.0 - AREA_SLACK) * hole.area():
                    raise _Crossing
                # else the cut swallows this hole: it replaces it
            out.append(p if in_hole else Profile(p.outer, (*holes, loop)))
    return out


def sketch_profiles(sketch: SketchSpec, plane: _Plane) -> tuple[list[Profile], bool]:
    """The sketch's material as profiles in world (u, v), and whether they had to become
    polygons (a cut crossing a face's outline)."""
    faces = [(_face(f, plane), f.subtract) for f in sketch.faces]
    profiles: list[Profile] = []
    try:
        for face, subtract in faces:
            if subtract and face.holes:
                raise _Crossing  # a cut with holes: only the Boolean region says what is left
            profiles = _cut(profiles, face.outer) if subtract else profiles + [face]
        polygons = False
    except _Crossing:
        region = CrossSection()
        for face, subtract in faces:
            section = CrossSection(face.polygons(), FillRule.EvenOdd)
            region = region - section if subtract else region + section
        profiles, polygons = polygon_profiles(region), True
    if not profiles:
        raise ImportSkip("empty sketch", f"line {sketch.line}: its cuts remove every face")
    return profiles, polygons


def _feature(sketch: SketchSpec, extrude_comments: tuple[str, ...]) -> dict:
    """The original Fusion feature from the comments: its operation and extent type."""
    out: dict = {}
    for text in sketch.comments:
        m = _FEATURE.fullmatch(text)
        if m:
            out.update(sketch=m.group(1), feature=m.group(2), operation=m.group(3))
    notes = [t for t in extrude_comments if "extrude" in t]
    if notes:
        out.update(extent=notes[0].split()[0], note=notes[0])
    return out


def source_extrusions(model: ModelSpec) -> tuple[list[SourceExtrusion], list[dict], int]:
    """The model's extrusions in centimetres, the features they come from, and how many
    sketches had to be polygonized."""
    for e in model.extrudes:
        if e.mode == "INTERSECT":
            raise ImportSkip("unsupported operation: intersect", f"line {e.line}")
        if e.taper != 0.0:
            raise ImportSkip("unsupported extrude: taper", f"line {e.line}: taper {e.taper:g} degrees")
    # consecutive extrudes of one sketch with one mode are one extrusion (TwoSides)
    groups: list[list] = []
    for e in model.extrudes:
        if groups and groups[-1][0].sketches == e.sketches and groups[-1][0].mode == e.mode:
            groups[-1].append(e)
        else:
            groups.append([e])
    built: dict[int, tuple[_Plane, list[Profile]]] = {}
    raws, features, polygonized = [], [], 0
    for group in groups:
        for index in group[0].sketches:  # a plain extrude takes every sketch since the last one
            if index not in built:
                plane = _Plane(model.sketches[index])
                profiles, polygons = sketch_profiles(model.sketches[index], plane)
                built[index] = plane, profiles
                polygonized += polygons
            plane, profiles = built[index]
            ranges = [plane.height(e.amount, e.both) for e in group]
            height = (min(r[0] for r in ranges), max(r[1] for r in ranges))
            op = Op.SUBTRACT if group[0].mode == "SUBTRACT" else Op.UNION
            raws.append(SourceExtrusion(plane.direction, op, tuple(profiles), height))
            features.append({**_feature(model.sketches[index], group[0].comments), "op": op.value,
                             "lines": [e.line for e in group]})
    return raws, features, polygonized


def import_model(model: ModelSpec, source_name: str = "") -> CADModel:
    """One read model as a normalized CADModel (centimetres as the source unit);
    ImportSkip says why it cannot be one."""
    try:
        raws, features, polygonized = source_extrusions(model)
    except ValidationError as exc:
        raise ImportSkip("invalid sketch geometry", str(exc)) from None
    provenance = {"source": "fusion360", "file": source_name, "units": SOURCE_UNITS, "name": model.name,
                  "description": model.description, "features": features}
    if polygonized:
        provenance["polygonized_sketches"] = polygonized
    return imported_model(raws, provenance, model.id)
