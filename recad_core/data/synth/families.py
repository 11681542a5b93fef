"""Sketch families: mechanical-part profiles drawn into a w x h face rectangle.

Each family is `f(rng, w, h) -> list[Profile]`, with every profile inside [0, w] x [0, h].
Line-only families fill the rectangle exactly; families with arcs keep them circular, so a
round family centres itself in the largest square it can. The assembly patterns choose a
family by role: `PLATE` families suit any rectangle, `ROUND` families want a square face.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from manifold3d import CrossSection, OpType

from ...part.curves import Circle, Profile
from .shapes import (
    circle_loop,
    d_shape_loop,
    polygon_loop,
    profiles_of,
    rect_loop,
    rounded_rect_loop,
    slot_loop,
    star_polygon,
)

Family = Callable[[np.random.Generator, float, float], list[Profile]]


def _fit(points: np.ndarray, w: float, h: float) -> np.ndarray:
    """Stretch a point set's bounding box onto [0, w] x [0, h] (lines only: stays exact)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return (points - lo) / (hi - lo) * (w, h)


def _square(w: float, h: float) -> tuple[float, float, float]:
    """Centre and radius of the largest circle in the rectangle."""
    return w / 2, h / 2, min(w, h) / 2


def rectangle(rng, w, h):
    return [Profile(rect_loop(0, 0, w, h))]


def rounded_rectangle(rng, w, h):
    return [Profile(rounded_rect_loop(0, 0, w, h, rng.uniform(0.08, 0.5) * min(w, h)))]


def circle(rng, w, h):
    cx, cy, r = _square(w, h)
    return [Profile(circle_loop(cx, cy, r))]


def ring(rng, w, h):
    cx, cy, r = _square(w, h)
    return [Profile(circle_loop(cx, cy, r), (circle_loop(cx, cy, r * rng.uniform(0.3, 0.85)),))]


def slot(rng, w, h):
    outer = slot_loop(0, 0, w, h)
    if rng.random() < 0.4:  # a slotted link: the same obround, smaller, as a hole
        m = 0.25 * min(w, h)
        return [Profile(outer, (slot_loop(m, m, w - m, h - m),))]
    return [Profile(outer)]


def regular_polygon(rng, w, h):
    n = int(rng.choice([3, 5, 6, 6, 8]))
    a = np.arange(n) * 2 * math.pi / n + math.pi / 2
    pts = np.stack([np.cos(a), np.sin(a)], axis=1)
    if rng.random() < 0.5:  # a nut: keep it regular and give it a bore
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        s = min(w / (hi - lo)[0], h / (hi - lo)[1])
        pts = (pts - lo) * s
        c = (hi - lo) * s / 2
        bore = circle_loop(c[0], c[1], 0.3 * s * min(hi - lo) / 2 * rng.uniform(0.8, 1.6))
        return [Profile(polygon_loop(pts), (bore,))]
    return [Profile(polygon_loop(_fit(pts, w, h)))]


def letter_profile(rng, w, h):
    """L, T, U, H or C cross-sections (structural sections), wall thickness t of the size."""
    t = rng.uniform(0.15, 0.35)
    s = 1 - t
    shapes = {
        "L": [(0, 0), (1, 0), (1, t), (t, t), (t, 1), (0, 1)],
        "T": [(0, s), (0.5 - t / 2, s), (0.5 - t / 2, 0), (0.5 + t / 2, 0), (0.5 + t / 2, s), (1, s), (1, 1), (0, 1)],
        "U": [(0, 0), (1, 0), (1, 1), (s, 1), (s, t), (t, t), (t, 1), (0, 1)],
        "H": [(0, 0), (t, 0), (t, 0.5 - t / 2), (s, 0.5 - t / 2), (s, 0), (1, 0), (1, 1), (s, 1),
              (s, 0.5 + t / 2), (t, 0.5 + t / 2), (t, 1), (0, 1)],
        "C": [(0, 0), (1, 0), (1, t), (t, t), (t, s), (1, s), (1, 1), (0, 1)],
    }
    pts = np.array(shapes[str(rng.choice(list(shapes)))], float)
    if rng.random() < 0.5:
        pts = pts[::-1] * (-1, 1)  # mirrored section, still counter-clockwise
    return [Profile(polygon_loop(_fit(pts, w, h)))]


def hole_grid_plate(rng, w, h):
    """A plate with a grid of equal holes (mounting plate, perforated cover)."""
    # most real plates have one to four holes; perforated ones are rarer
    nx, ny = [(1, 1), (2, 1), (3, 1), (2, 2), (4, 1), (3, 2), (4, 3)][
        int(rng.choice(7, p=[0.34, 0.26, 0.08, 0.18, 0.04, 0.06, 0.04]))]
    if w < h:
        nx, ny = ny, nx
    px, py = w / nx, h / ny
    r = min(px, py) * rng.uniform(0.12, 0.3)
    centres = [((i + 0.5) * px, (j + 0.5) * py) for i in range(nx) for j in range(ny)]
    if rng.random() < 0.25:  # slotted or square holes instead of drilled ones
        e = r * rng.uniform(1.0, 1.5)
        shape = slot_loop if rng.random() < 0.5 else rect_loop
        holes = tuple(shape(x - e, y - r, x + e, y + r) for x, y in centres)
    else:
        holes = tuple(circle_loop(x, y, r) for x, y in centres)
    if rng.random() < 0.5 and all(isinstance(h.curves[0], Circle) for h in holes):
        # a round corner only around drilled holes: a square hole's corner could poke out
        outer = rounded_rect_loop(0, 0, w, h, min(px, py) * rng.uniform(0.1, 0.45))
    else:
        outer = rect_loop(0, 0, w, h)
    return [Profile(outer, holes)]


def flange(rng, w, h):
    """A round flange: outer circle, bore, and a bolt circle of holes."""
    cx, cy, r = _square(w, h)
    bore = r * rng.uniform(0.2, 0.45)
    k = int(rng.choice([3, 4, 4, 6, 6, 8]))
    pitch = (bore + r) / 2 * rng.uniform(0.95, 1.1)
    hole = min((r - bore) * 0.3, pitch * math.sin(math.pi / k) * 0.6) * rng.uniform(0.6, 1.0)
    phase = rng.uniform(0, 2 * math.pi / k)
    holes = [circle_loop(cx, cy, bore)] + [
        circle_loop(cx + pitch * math.cos(phase + 2 * math.pi * i / k), cy + pitch * math.sin(phase + 2 * math.pi * i / k), hole)
        for i in range(k)]
    return [Profile(circle_loop(cx, cy, r), tuple(holes))]


def gear(rng, w, h):
    """A spur gear or spline as a toothed polygon, with a bore."""
    cx, cy, r = _square(w, h)
    n = int(rng.integers(8, 25))
    root = r * rng.uniform(0.75, 0.9)
    pts = []
    for i in range(n):
        a = 2 * math.pi * i / n
        for frac, rad in ((0.0, root), (0.15, r), (0.35, r), (0.5, root)):
            b = a + frac * 2 * math.pi / n
            pts.append((cx + rad * math.cos(b), cy + rad * math.sin(b)))
    # the tips at 0.15 and 0.35 of a pitch may miss the exact extreme: snap the polygon's box
    pts = np.array(pts)
    pts = _fit(pts, 2 * r, 2 * r) + (cx - r, cy - r)
    bore = circle_loop(cx, cy, root * rng.uniform(0.2, 0.5))
    return [Profile(polygon_loop(pts), (bore,))]


def concave_polygon(rng, w, h):
    pts = star_polygon(rng, int(rng.integers(5, 13)), rng.uniform(0.2, 0.6))
    return [Profile(polygon_loop(_fit(pts, w, h)))]


def boolean_combination(rng, w, h):
    """Union or difference of a few rectangles and circles (2D Booleans), filling the face."""
    s = 100.0  # draw on a fixed canvas, then stretch: the result is straight lines
    parts = []
    for _ in range(int(rng.integers(2, 4))):
        if rng.random() < 0.5:
            x0, y0 = rng.uniform(0, 0.5, 2) * s
            x1, y1 = x0 + rng.uniform(0.3, 0.5) * s, y0 + rng.uniform(0.3, 0.5) * s
            parts.append(CrossSection.square((x1 - x0, y1 - y0)).translate((x0, y0)))
        else:
            r = rng.uniform(0.15, 0.3) * s
            parts.append(CrossSection.circle(r, 48).translate(tuple(rng.uniform(r, s - r, 2))))
    base = CrossSection.batch_boolean(parts, OpType.Add)
    if rng.random() < 0.4:
        r = rng.uniform(0.06, 0.12) * s
        lo = np.array(base.bounds()[:2])
        hi = np.array(base.bounds()[2:])
        bite = CrossSection.circle(r, 48).translate(tuple(rng.uniform(lo, hi)))
        cut = base - bite
        if len(cut.decompose()) == 1 and cut.area() > 0.5 * base.area():
            base = cut
    profiles = profiles_of(base)
    if len(profiles) != 1:  # disjoint parts: keep the largest so the sketch is one region
        profiles = [max(profiles, key=lambda p: abs(float(np.ptp(p.outer.polygon(), axis=0).prod())))]
    bounds = np.concatenate([p.outer.polygon() for p in profiles])
    lo, hi = bounds.min(axis=0), bounds.max(axis=0)
    scale = ((w / (hi - lo)[0]), (h / (hi - lo)[1]))
    return [Profile(polygon_loop((p.outer.polygon() - lo) * scale),
                    tuple(polygon_loop((q.polygon() - lo) * scale) for q in p.holes)) for p in profiles]


def d_shape(rng, w, h):
    """A keyed shaft or D-hole: a circle with one flat."""
    cx, cy, r = _square(w, h)
    return [Profile(d_shape_loop(cx, cy, r, r * rng.uniform(0.5, 0.9)))]


def multi_region(rng, w, h):
    """Several equal separate regions in a row (boss arrays, hole rows as one cut)."""
    n = int(rng.integers(2, 5))
    along_x = w >= h
    length, width = (w, h) if along_x else (h, w)
    pitch = length / n
    size = min(width, pitch * rng.uniform(0.5, 0.85))
    round_ = rng.random() < 0.5
    out = []
    for i in range(n):
        c = (i + 0.5) * pitch
        x0, y0 = (c - size / 2, (width - size) / 2) if along_x else ((width - size) / 2, c - size / 2)
        loop = circle_loop(x0 + size / 2, y0 + size / 2, size / 2) if round_ else rect_loop(x0, y0, x0 + size, y0 + size)
        out.append(Profile(loop))
    return out


#: Families for any rectangle, with their weights (see README: synthetic data).
PLATE: dict[str, tuple[Family, float]] = {
    "rectangle": (rectangle, 3.2),
    "rounded_rectangle": (rounded_rectangle, 1.5),
    "slot": (slot, 0.8),
    "regular_polygon": (regular_polygon, 0.5),
    "letter_profile": (letter_profile, 1.2),
    "hole_grid_plate": (hole_grid_plate, 3.5),
    "concave_polygon": (concave_polygon, 0.8),
    "boolean_combination": (boolean_combination, 1.0),
    "multi_region": (multi_region, 0.8),
}
#: Families that want a square face (round parts).
ROUND: dict[str, tuple[Family, float]] = {
    "circle": (circle, 1.6),
    "ring": (ring, 2.2),
    "flange": (flange, 0.5),
    "gear": (gear, 0.6),
    "d_shape": (d_shape, 0.4),
    "regular_polygon": (regular_polygon, 0.4),
}
ALL = {**PLATE, **ROUND}


def pick(rng: np.random.Generator, table: dict[str, tuple[Callable, float]]) -> tuple[str, Callable]:
    """A (name, entry) of a weighted table: sketch families here, assembly patterns too."""
    names = list(table)
    weights = np.array([table[n][1] for n in names])
    name = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    return name, table[name][0]
