"""Loop and profile builders in face (world) coordinates: the vocabulary the sketch
families are written in. Curves stay curves: arcs are three-point arcs, holes circles."""

from __future__ import annotations

import math

import numpy as np
from manifold3d import CrossSection

from ...geometry.contours import polygon_profiles
from ...part.curves import Arc, Circle, Line, Loop, Profile


def polygon_loop(points) -> Loop:
    pts = [(float(x), float(y)) for x, y in points]
    return Loop(tuple(Line(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))))


def rect_loop(x0: float, y0: float, x1: float, y1: float) -> Loop:
    return polygon_loop([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


def circle_loop(cx: float, cy: float, r: float) -> Loop:
    return Loop((Circle((cx, cy), r),))


def _corner_arc(cx: float, cy: float, r: float, a0: float) -> Arc:
    """Quarter arc of radius r about (cx, cy) from angle a0 counter-clockwise."""
    def at(a: float) -> tuple[float, float]:
        return (cx + r * math.cos(a), cy + r * math.sin(a))
    return Arc(at(a0), at(a0 + math.pi / 4), at(a0 + math.pi / 2))


def rounded_rect_loop(x0: float, y0: float, x1: float, y1: float, r: float) -> Loop:
    """Rectangle with corner radius r (at most half the shorter side)."""
    r = min(r, (x1 - x0) / 2, (y1 - y0) / 2)
    curves = []
    corners = [(x1 - r, y0 + r, -math.pi / 2), (x1 - r, y1 - r, 0.0),
               (x0 + r, y1 - r, math.pi / 2), (x0 + r, y0 + r, math.pi)]
    for i, (cx, cy, a0) in enumerate(corners):
        arc = _corner_arc(cx, cy, r, a0)
        if curves and math.dist(curves[-1].end, arc.start) > 1e-12:
            curves.append(Line(curves[-1].end, arc.start))
        curves.append(arc)
    if math.dist(curves[-1].end, curves[0].start) > 1e-12:
        curves.append(Line(curves[-1].end, curves[0].start))
    else:  # a full-radius side leaves no straight line: close the chain exactly
        last = curves[-1]
        curves[-1] = Arc(last.start, last.mid, curves[0].start)
    return Loop(tuple(curves))


def slot_loop(x0: float, y0: float, x1: float, y1: float) -> Loop:
    """Obround along the longer side: two straight sides and two half-circle ends."""
    w, h = x1 - x0, y1 - y0
    if w >= h:
        r = h / 2
        a, b = x0 + r, x1 - r
        ends = [Arc((b, y0), (x1, y0 + r), (b, y1)), Arc((a, y1), (x0, y0 + r), (a, y0))]
        sides = [Line((b, y1), (a, y1)), Line((a, y0), (b, y0))]
        if b - a < 1e-12:
            return circle_loop(x0 + r, y0 + r, r)
        return Loop((ends[0], sides[0], ends[1], sides[1]))
    r = w / 2
    a, b = y0 + r, y1 - r
    if b - a < 1e-12:
        return circle_loop(x0 + r, y0 + r, r)
    return Loop((Arc((x1, b), (x0 + r, y1), (x0, b)), Line((x0, b), (x0, a)),
                 Arc((x0, a), (x0 + r, y0), (x1, a)), Line((x1, a), (x1, b))))


def d_shape_loop(cx: float, cy: float, r: float, flat: float) -> Loop:
    """Circle of radius r with a flat cut at height cy + flat (|flat| < r): a D or a keyed shaft."""
    half = math.sqrt(r * r - flat * flat)
    a, b = (cx + half, cy + flat), (cx - half, cy + flat)
    return Loop((Arc(b, (cx, cy - r), a), Line(a, b)))


def profiles_of(section: CrossSection) -> list[Profile]:
    """Profiles of a 2D Boolean result (straight lines: the Boolean polygonized its arcs)."""
    return polygon_profiles(section)


def star_polygon(rng: np.random.Generator, n: int, jitter: float) -> np.ndarray:
    """A random star-shaped (hence simple, possibly concave) polygon around the origin."""
    angles = np.sort(rng.uniform(0, 2 * math.pi, n))
    angles += np.linspace(0, 2 * math.pi, n, endpoint=False) - angles  # spread evenly ...
    angles += rng.uniform(-0.35, 0.35, n) * (2 * math.pi / n)          # ... then jitter
    radii = 1.0 - jitter * rng.uniform(0, 1, n)
    return np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
