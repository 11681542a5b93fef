"""Vector sketch loops kept as true curves (line, three-point arc, circle).

Curves are polygonized only when a raster or a mesh is made, so exporters that
understand arcs (STEP, later) can still have them.

Every circle and arc is polygonized on one angle grid: a circle's vertices lie at the
angles k * 2 pi / n of the frame's x axis, an arc's at those of the same grid that lie
inside it, plus its start. n is one count for every radius a frame holds (up to
GRID_RADIUS), so a circle shared by two sketches whose frames map onto their faces at
different scales (a hole and a slot whose arc is half of it) gets the same vertices in
both, and the solids meeting on it share their faces instead of leaving slivers between
two polygons. n is a multiple of 4, so every quarter-turn is a vertex and a polygon's
bounding box equals the curve's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Union

import numpy as np

from ..errors import ValidationError
from ..fields import finite_float, finite_floats

Point = tuple[float, float]

#: Largest distance between a curve and its polygon, in sketch-frame units (frame max side 1).
CHORD_TOLERANCE = 5e-4
#: The largest radius a frame holds a circle of (frame units): every circle and arc up to it
#: is polygonized on the grid this radius needs for CHORD_TOLERANCE (72 vertices a turn).
GRID_RADIUS = 0.5
#: Endpoints closer than this (frame units) count as the same point when checking chains.
JOIN_TOLERANCE = 1e-6
#: Most segments of one curve (a circle of a huge radius, a long shallow arc).
_MAX_SEGMENTS = 256
#: Grid angles closer than this (radians) to an arc's end are the end itself.
_ANGLE_SLACK = 1e-9


def _pt(p, name: str) -> Point:
    xy = finite_floats(p, 2)
    if xy is None:
        raise ValidationError(f"{name} must be a 2D point of finite numbers, got {p!r:.60}")
    return xy


def _grid_size(radius: float, sweep: float = 2 * math.pi) -> int:
    """Vertices a turn of the angle grid for a circle or an arc of `sweep` of this radius: a
    multiple of 4 that keeps the sagitta under CHORD_TOLERANCE, the same for every radius up
    to GRID_RADIUS, and no more than the curve's _MAX_SEGMENTS over its sweep."""
    ratio = min(1.0, CHORD_TOLERANCE / max(radius, GRID_RADIUS))
    # acos(1 - r) rounds to 0 for a huge radius; its small-angle form sqrt(2 r) does not
    step = 2.0 * max(math.acos(1.0 - ratio), math.sqrt(2.0 * ratio))
    quarters = math.ceil(2.0 * math.pi / step / 4)
    return 4 * min(quarters, math.floor(_MAX_SEGMENTS * 2.0 * math.pi / abs(sweep) / 4))


def _grid_angles(a0: float, sweep: float, n: int) -> np.ndarray:
    """The angles k * 2 pi / n of the grid strictly inside the arc from a0 over `sweep` (more
    than _ANGLE_SLACK from either end), in the arc's order, as `Circle.points` computes them."""
    step = 2.0 * math.pi / n
    lo, hi = sorted((a0, a0 + sweep))
    k = np.arange(math.ceil((lo + _ANGLE_SLACK) / step), math.floor((hi - _ANGLE_SLACK) / step) + 1)
    return (k[::-1] if sweep < 0 else k) % n * step


@dataclass(frozen=True)
class Line:
    start: Point
    end: Point

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pt(self.start, "line start"))
        object.__setattr__(self, "end", _pt(self.end, "line end"))

    def points(self) -> np.ndarray:
        """Polyline from start to end, end excluded (the next curve starts there)."""
        return np.array([self.start])

    def reversed(self) -> "Line":
        return Line(self.end, self.start)

    def to_dict(self) -> dict:
        return {"type": "line", "points": [list(self.start), list(self.end)]}


@dataclass(frozen=True)
class Arc:
    """Circular arc through three points: start, a point on the arc (mid), end."""

    start: Point
    mid: Point
    end: Point

    def __post_init__(self) -> None:
        for name in ("start", "mid", "end"):
            object.__setattr__(self, name, _pt(getattr(self, name), f"arc {name}"))
        self.circle()  # raises on collinear points

    def circle(self) -> tuple[np.ndarray, float]:
        """Centre and radius of the circle through the three points."""
        (ax, ay), (bx, by), (cx, cy) = self.start, self.mid, self.end
        d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
        scale = max(abs(ax - cx), abs(ay - cy), abs(bx - ax), abs(by - ay), 1e-300)
        if d == 0.0 or abs(d) < 1e-12 * scale * scale:  # (the product underflows for tiny arcs)
            raise ValidationError(f"arc points are collinear: {self.start}, {self.mid}, {self.end}")
        a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
        ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
        uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
        centre = np.array([ux, uy])
        radius = float(np.hypot(ax - ux, ay - uy))
        if not (math.isfinite(ux) and math.isfinite(uy) and math.isfinite(radius) and radius > 0):
            raise ValidationError(f"arc points give no finite circle: {self.start}, {self.mid}, {self.end}")
        return centre, radius

    def sweep(self) -> tuple[float, float]:
        """(start angle, signed sweep): positive is counter-clockwise."""
        c, _ = self.circle()
        a0, am, a1 = (math.atan2(p[1] - c[1], p[0] - c[0]) for p in (self.start, self.mid, self.end))
        ccw = (a1 - a0) % (2 * math.pi)
        if (am - a0) % (2 * math.pi) <= ccw:
            return a0, ccw
        return a0, ccw - 2 * math.pi

    def points(self) -> np.ndarray:
        """Polyline from start to end on the angle grid, end excluded (the next curve starts there)."""
        c, r = self.circle()
        a0, sweep = self.sweep()
        angles = _grid_angles(a0, sweep, _grid_size(r, sweep))
        return np.vstack([[self.start], c + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)])

    def reversed(self) -> "Arc":
        return Arc(self.end, self.mid, self.start)

    def to_dict(self) -> dict:
        return {"type": "arc", "points": [list(self.start), list(self.mid), list(self.end)]}


@dataclass(frozen=True)
class Circle:
    center: Point
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _pt(self.center, "circle center"))
        r = finite_float(self.radius)
        if r is None or r <= 0:
            raise ValidationError(f"circle radius must be a positive number, got {self.radius!r:.30}")
        object.__setattr__(self, "radius", r)

    def points(self) -> np.ndarray:
        """The vertices of the angle grid, counter-clockwise from the frame's x axis."""
        n = _grid_size(self.radius)
        angles = np.arange(n) * (2.0 * math.pi / n)
        return np.asarray(self.center) + self.radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)

    def to_dict(self) -> dict:
        return {"type": "circle", "center": list(self.center), "radius": self.radius}


Curve = Union[Line, Arc, Circle]


_POINTS = {"line": 2, "arc": 3}


def curve_from_dict(data: dict) -> Curve:
    if not isinstance(data, dict) or "type" not in data:
        raise ValidationError(f"a curve must be an object with a type, got {data!r:.80}")
    kind = data["type"]
    if kind == "circle":
        if not {"center", "radius"} <= data.keys():
            raise ValidationError(f"a circle needs a center and a radius, got {data!r:.80}")
        return Circle(data["center"], data["radius"])
    if not isinstance(kind, str) or kind not in _POINTS:
        raise ValidationError(f"unknown curve type {kind!r:.40} (expected line, arc or circle)")
    points = data.get("points")
    if not isinstance(points, list) or len(points) != _POINTS[kind]:
        raise ValidationError(f"{kind} curve needs a list of {_POINTS[kind]} points, got {points!r:.80}")
    return (Line if kind == "line" else Arc)(*points)


@dataclass(frozen=True)
class Loop:
    """A closed chain of curves (each starts where the previous ends), or one circle."""

    curves: tuple[Curve, ...]

    def __post_init__(self) -> None:
        curves = tuple(self.curves)
        object.__setattr__(self, "curves", curves)
        if not curves:
            raise ValidationError("a loop needs at least one curve")
        if any(isinstance(c, Circle) for c in curves):
            if len(curves) != 1:
                raise ValidationError("a circle must be a loop of its own")
            return
        ends = [c.end for c in curves]
        starts = [c.start for c in curves[1:]] + [curves[0].start]
        tolerance = JOIN_TOLERANCE * max(1.0, self._span())  # once: loops of real parts have thousands of curves
        for i, (e, s) in enumerate(zip(ends, starts)):
            if math.dist(e, s) > tolerance:
                raise ValidationError(f"loop is not closed: curve {i} ends at {e}, the next starts at {s}")

    def _span(self) -> float:
        pts = np.array([c.start for c in self.curves])
        return float(np.ptp(pts, axis=0).max()) if len(pts) > 1 else 1.0

    def polygon(self) -> np.ndarray:
        """(N, 2) vertices of the polygonized loop, not repeating the first at the end
        (read-only: made once, since a sketch checks its frame with them and builds from them)."""
        return self._polygon

    @cached_property
    def _polygon(self) -> np.ndarray:
        vertices = np.concatenate([c.points() for c in self.curves], axis=0)
        vertices.flags.writeable = False
        return vertices

    def to_list(self) -> list[dict]:
        return [c.to_dict() for c in self.curves]

    @classmethod
    def from_list(cls, data) -> "Loop":
        if not isinstance(data, list):
            raise ValidationError(f"a loop must be a list of curves, got {type(data).__name__}")
        return cls(tuple(curve_from_dict(c) for c in data))

    def transformed(self, scale: tuple[float, float], offset: tuple[float, float]) -> "Loop":
        """The loop under p -> p * scale + offset; a uniform scale keeps arcs as arcs."""
        if not math.isclose(scale[0], scale[1], rel_tol=1e-12):
            raise ValidationError("vector loops only take uniform scales (arcs stay circular)")
        s, (ox, oy) = scale[0], offset
        return self.mapped(lambda p: (p[0] * s + ox, p[1] * s + oy), abs(s))

    def mapped(self, f: Callable[[Point], Point], radius_scale: float = 1.0) -> "Loop":
        """The loop under a similarity `f` (a map that keeps circles circles, such as a mirror)
        whose scale is `radius_scale`: lines and three-point arcs through their mapped points."""
        out = []
        for c in self.curves:
            if isinstance(c, Line):
                out.append(Line(f(c.start), f(c.end)))
            elif isinstance(c, Arc):
                out.append(Arc(f(c.start), f(c.mid), f(c.end)))
            else:
                out.append(Circle(f(c.center), c.radius * radius_scale))
        return Loop(tuple(out))


@dataclass(frozen=True)
class Profile:
    """One connected region: an outer loop and the holes inside it."""

    outer: Loop
    holes: tuple[Loop, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "holes", tuple(self.holes))

    def loops(self) -> tuple[Loop, ...]:
        return (self.outer, *self.holes)

    def polygons(self) -> list[np.ndarray]:
        return [loop.polygon() for loop in self.loops()]

    def to_dict(self) -> dict:
        return {"outer": self.outer.to_list(), "holes": [h.to_list() for h in self.holes]}

    @classmethod
    def from_dict(cls, data: dict) -> "Profile":
        if not isinstance(data, dict) or "outer" not in data:
            raise ValidationError(f"a profile must be an object with an outer loop, got {data!r}")
        holes = data.get("holes", [])
        if not isinstance(holes, list):
            raise ValidationError("profile holes must be a list of loops")
        return cls(Loop.from_list(data["outer"]), tuple(Loop.from_list(h) for h in holes))

    def transformed(self, scale: tuple[float, float], offset: tuple[float, float]) -> "Profile":
        return Profile(self.outer.transformed(scale, offset),
                       tuple(h.transformed(scale, offset) for h in self.holes))


def profiles_bounds(profiles: tuple[Profile, ...] | list[Profile]) -> tuple[np.ndarray, np.ndarray]:
    """Exact (min, max) corners of the profiles' outer loops (holes lie inside them)."""
    pts = np.concatenate([p.outer.polygon() for p in profiles], axis=0)
    return pts.min(axis=0), pts.max(axis=0)
