"""Assembly patterns: how mechanical parts stack their extrusions.

Each pattern is `f(rng, max_extrusions) -> (extrusions, families)`, drawing in a canonical
frame with z up (world units, a part about 10..100 units across). The generator then turns
the whole part onto a random axis by a cyclic relabelling of x, y, z, which keeps every
(u, v) sketch frame as it is (see boxes.py), so profiles never need redrawing.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...part.boxes import Direction, Op
from ...part.curves import Profile
from ..normalize import SourceExtrusion
from . import families as fam
from .shapes import polygon_loop

Pattern = Callable[[np.random.Generator, int], tuple[list[SourceExtrusion], list[str]]]
U, S = Op.UNION, Op.SUBTRACT
X, Y, Z = Direction.X, Direction.Y, Direction.Z


class _Part:
    """Collects extrusions and the family names that drew them."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.extrusions: list[SourceExtrusion] = []
        self.families: list[str] = []

    def add(self, direction: Direction, op: Op, table_or_name, face: tuple[float, float, float, float],
            height: tuple[float, float]) -> list[Profile]:
        """Draw a family into face (u0, u1, v0, v1) and extrude it over height."""
        u0, u1, v0, v1 = face
        if isinstance(table_or_name, str):
            name, family = table_or_name, fam.ALL[table_or_name][0]
        else:
            name, family = fam.pick(self.rng, table_or_name)
        profiles = [p.transformed((1.0, 1.0), (u0, v0)) for p in family(self.rng, u1 - u0, v1 - v0)]
        self.extrusions.append(SourceExtrusion(direction, op, tuple(profiles), (min(height), max(height))))
        self.families.append(name)
        return profiles

    def append(self, ext: SourceExtrusion, name: str) -> None:
        """An extrusion drawn by the pattern itself (slots, gussets)."""
        self.extrusions.append(ext)
        self.families.append(name)

    def result(self):
        return self.extrusions, self.families


def _family_or_block(rng, table, share: float):
    """A family of `table` with probability `share`, else a plain or rounded block."""
    return table if rng.random() < share else ["rectangle", "rounded_rectangle"][int(rng.integers(2))]


def _size(rng, lo=10.0, hi=100.0) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _aspect(rng) -> float:
    """Face aspect (short / long side) of a plate sketch, spread like the real sample's:
    squares, near-squares, and a long tail of bars and strips."""
    bins = [(1.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 24.0)]
    lo, hi = bins[int(rng.choice(5, p=[0.05, 0.4, 0.2, 0.15, 0.2]))]
    return 1.0 / float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def prism(rng, n_max):
    """One extrusion: a plate, disc, bar or profile (most real parts are one sketch)."""
    part = _Part(rng)
    w = _size(rng)
    round_ = rng.random() < 0.18
    h = w if round_ else w * _aspect(rng)
    t = w * float(np.exp(rng.uniform(np.log(0.04), np.log(1.2))))
    part.add(Z, U, fam.ROUND if round_ else fam.PLATE, (0, w, 0, h), (0, t))
    return part.result()


def plate_boss(rng, n_max):
    """A plate with bosses standing on it, some bored through."""
    part = _Part(rng)
    w, h = _size(rng, 30), _size(rng, 20)
    t = min(w, h) * rng.uniform(0.05, 0.25)
    part.add(Z, U, _family_or_block(rng, fam.PLATE, 0.7), (0, w, 0, h), (0, t))
    for _ in range(int(rng.integers(1, min(3, n_max - 1) + 1))):
        if len(part.extrusions) >= n_max:  # a bore may have used the last slot
            break
        d = min(w, h) * rng.uniform(0.2, 0.6)
        x, y = rng.uniform(0, w - d), rng.uniform(0, h - d)
        top = t + d * rng.uniform(0.3, 1.5)
        if rng.random() < 0.4:  # a block or a rib-like pad rather than a round boss
            e = d * rng.uniform(0.2, 0.8)
            part.add(Z, U, ["rectangle", "rounded_rectangle", "slot"][int(rng.integers(3))], (x, x + d, y, y + e), (t, top))
            continue
        part.add(Z, U, fam.ROUND, (x, x + d, y, y + d), (t, top))
        if len(part.extrusions) < n_max and rng.random() < 0.35:
            b = d * rng.uniform(0.25, 0.5)
            c = (d - b) / 2
            part.add(Z, S, "circle", (x + c, x + c + b, y + c, y + c + b), (top, top - (top - t) * rng.uniform(0.4, 1.0)))
    return part.result()


def stepped_shaft(rng, n_max):
    """Coaxial round sections stacked along the axis (shafts, pins, knobs)."""
    part = _Part(rng)
    r = _size(rng, 5, 40)
    z = 0.0
    for i in range(int(rng.integers(2, min(4, n_max) + 1))):
        length = r * rng.uniform(0.3, 3.0)
        part.add(Z, U, "circle" if rng.random() < 0.75 else fam.ROUND, (-r, r, -r, r), (z, z + length))
        z += length
        r *= rng.uniform(0.4, 0.9) if rng.random() < 0.8 else rng.uniform(1.1, 1.6)
    return part.result()


def pocket_cut(rng, n_max):
    """A block with pockets or through-holes cut from its top face."""
    part = _Part(rng)
    w, h = _size(rng, 20), _size(rng, 20)
    t = min(w, h) * rng.uniform(0.1, 0.6)
    part.add(Z, U, ["rectangle", "rounded_rectangle", "circle"][int(rng.choice(3, p=[0.6, 0.25, 0.15]))],
             (0, w, 0, h), (0, t))
    for _ in range(int(rng.integers(1, min(2, n_max - 1) + 1))):
        pw, ph = w * rng.uniform(0.2, 0.7), h * rng.uniform(0.2, 0.7)
        x, y = rng.uniform(0.1 * w, 0.9 * w - pw), rng.uniform(0.1 * h, 0.9 * h - ph)
        depth = t * (1.0 if rng.random() < 0.4 else rng.uniform(0.2, 0.8))
        kind = int(rng.choice(3, p=[0.45, 0.3, 0.25]))  # a row of holes in one cut, a pocket, a bore
        table = ("multi_region", fam.PLATE, fam.ROUND)[kind]
        part.add(Z, S, table, (x, x + pw, y, y + ph), (t, t - depth))
    return part.result()


def l_bracket(rng, n_max):
    """Two plates at a right angle, often with mounting holes."""
    part = _Part(rng)
    w, d, hgt = _size(rng, 20), _size(rng, 15), _size(rng, 15)
    t = min(w, d, hgt) * rng.uniform(0.08, 0.25)
    part.add(Z, U, "rectangle" if rng.random() < 0.6 else "hole_grid_plate", (0, w, 0, d), (0, t))
    # the upright stands on the back edge: a y-extrusion, face (u = z, v = x)
    part.add(Y, U, "rectangle" if rng.random() < 0.6 else "hole_grid_plate", (0, hgt, 0, w), (d - t, d))
    if len(part.extrusions) < n_max and rng.random() < 0.5:
        g = min(hgt, d) * rng.uniform(0.3, 0.6)  # a gusset between the two
        k = g * rng.uniform(0.5, 1.6)
        x = rng.uniform(0, w - t)
        # an x-extrusion, face (u = y, v = z): a right triangle in the inner corner
        corner = polygon_loop([(d - t - g, t), (d - t, t), (d - t, t + k)])
        part.append(SourceExtrusion(X, U, (Profile(corner),), (x, x + t)), "gusset")
    return part.result()


def t_slot(rng, n_max):
    """A block with a T-slot (or a keyway) running through it."""
    part = _Part(rng)
    w, d = _size(rng, 20), _size(rng, 20)
    t = min(w, d) * rng.uniform(0.3, 0.8)
    part.add(Z, U, "rectangle", (0, w, 0, d), (0, t))
    # the slot runs along x: its face is (u = y, v = z), open at the top
    sw = d * rng.uniform(0.3, 0.6)
    sd = t * rng.uniform(0.4, 0.8)
    y0 = (d - sw) / 2
    neck = sw * rng.uniform(0.35, 0.6)
    top = t + t * 0.01  # breaks the top face so the slot is open
    if rng.random() < 0.6:
        a, b = y0 + (sw - neck) / 2, y0 + (sw + neck) / 2
        mid = t - sd * rng.uniform(0.3, 0.6)
        pts = [(y0, t - sd), (y0 + sw, t - sd), (y0 + sw, mid), (b, mid), (b, top), (a, top), (a, mid), (y0, mid)]
        name = "t_slot"
    else:
        pts = [(y0, t - sd), (y0 + sw, t - sd), (y0 + sw, top), (y0, top)]
        name = "keyway"
    part.append(SourceExtrusion(X, S, (Profile(polygon_loop(pts)),), (-1.0, w + 1.0)), name)
    return part.result()


def flange_hub(rng, n_max):
    """A flange plate with a hub on it and a bore through both."""
    part = _Part(rng)
    r = _size(rng, 10, 60)
    t = r * rng.uniform(0.08, 0.3)
    part.add(Z, U, "flange" if rng.random() < 0.7 else "circle", (-r, r, -r, r), (0, t))
    if n_max >= 2:
        rh = r * rng.uniform(0.3, 0.6)
        top = t + r * rng.uniform(0.2, 1.0)
        part.add(Z, U, "circle" if rng.random() < 0.7 else "ring", (-rh, rh, -rh, rh), (t, top))
        if n_max >= 3 and rng.random() < 0.6:
            rb = rh * rng.uniform(0.3, 0.7)
            part.add(Z, S, "circle" if rng.random() < 0.8 else "d_shape", (-rb, rb, -rb, rb), (top, -0.0))
    return part.result()


def table_frame(rng, n_max):
    """A top plate on legs (tables, stools, frames, stands)."""
    part = _Part(rng)
    w, d = _size(rng, 30), _size(rng, 30)
    t = min(w, d) * rng.uniform(0.04, 0.15)
    leg_h = min(w, d) * rng.uniform(0.4, 1.5)
    part.add(Z, U, fam.PLATE if rng.random() < 0.4 else "rectangle", (0, w, 0, d), (leg_h, leg_h + t))
    legs = min(4, n_max - 1)
    s = min(w, d) * rng.uniform(0.06, 0.15)
    leg_family = "circle" if rng.random() < 0.4 else "rectangle"
    r = s if leg_family == "circle" else s * rng.uniform(0.4, 1.0)  # round or flat legs
    corners = [(0, 0), (w - s, 0), (w - s, d - r), (0, d - r)]
    if legs < 4:
        corners = [(0, 0), (w - s, d - r)] if legs == 2 else [(w / 2 - s / 2, d / 2 - r / 2)]
    for x, y in corners[:legs]:
        part.add(Z, U, leg_family, (x, x + s, y, y + r), (0, leg_h + t * 0.5))
    return part.result()


def ribbed_plate(rng, n_max):
    """A plate stiffened by parallel ribs."""
    part = _Part(rng)
    w, d = _size(rng, 30), _size(rng, 30)
    t = min(w, d) * rng.uniform(0.04, 0.12)
    part.add(Z, U, "rectangle" if rng.random() < 0.7 else "hole_grid_plate", (0, w, 0, d), (0, t))
    n = int(rng.integers(1, min(4, n_max - 1) + 1))
    rib_t = t * rng.uniform(0.6, 1.5)
    rib_h = t * rng.uniform(1.5, 5.0)
    for i in range(n):
        y = (i + 1) * d / (n + 1) - rib_t / 2
        # a rib along x: an x-extrusion with face (u = y, v = z)
        part.add(X, U, "rectangle" if rng.random() < 0.7 else "letter_profile",
                 (y, y + rib_t, t, t + rib_h), (0, w))
    return part.result()


def cross_hole(rng, n_max):
    """A bar or block drilled across (pins, clevises, handles)."""
    part = _Part(rng)
    w, d = _size(rng, 10), _size(rng, 10)
    length = max(w, d) * rng.uniform(1.0, 4.0)
    part.add(Z, U, _family_or_block(rng, fam.ROUND, 0.5), (0, w, 0, d), (0, length))
    for _ in range(int(rng.integers(1, min(2, n_max - 1) + 1))):
        r = min(w, d, length) * rng.uniform(0.1, 0.3)
        z = rng.uniform(r * 1.5, length - r * 1.5)
        # a y-direction hole: face (u = z, v = x), through the whole depth
        part.add(Y, S, "circle" if rng.random() < 0.8 else "slot", (z - r, z + r, w / 2 - r, w / 2 + r), (-1.0, d + 1.0))
    return part.result()


#: Patterns with their weights; tuned so the marginals follow the real sample (README).
PATTERNS: dict[str, tuple[Pattern, float]] = {
    "prism": (prism, 8.5),
    "plate_boss": (plate_boss, 0.8),
    "stepped_shaft": (stepped_shaft, 0.6),
    "pocket_cut": (pocket_cut, 0.7),
    "l_bracket": (l_bracket, 0.5),
    "t_slot": (t_slot, 0.3),
    "flange_hub": (flange_hub, 0.4),
    "table_frame": (table_frame, 0.3),
    "ribbed_plate": (ribbed_plate, 0.3),
    "cross_hole": (cross_hole, 0.4),
}
