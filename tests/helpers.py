"""Shared builders for the recad_core tests: `from helpers import box, model_of, ...`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from recad_core.part.boxes import ExtrusionBox
from recad_core.part.curves import Circle, Line, Loop, Profile
from recad_core.part.model import CADModel, Extrusion
from recad_core.part.sketch import MODEL_RESOLUTION, Sketch

if TYPE_CHECKING:  # for the annotations only: the helpers load without torch
    import torch

N = MODEL_RESOLUTION


def polygon_loop(points) -> Loop:
    """Closed loop of straight lines through the points, in order."""
    pts = [tuple(map(float, p)) for p in points]
    return Loop(tuple(Line(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))))


def rect_loop(x0: float, y0: float, x1: float, y1: float) -> Loop:
    return polygon_loop([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


def circle_loop(cx: float, cy: float, r: float) -> Loop:
    return Loop((Circle((cx, cy), r),))


def square_profile(w: float = 1.0, h: float = 1.0) -> Profile:
    """The whole frame (0, 0)..(w, h) as one profile."""
    return Profile(rect_loop(0.0, 0.0, w, h))


def full_raster(n: int = N) -> np.ndarray:
    return np.ones((n, n), bool)


def box(lo=(-1.0, -1.0, -1.0), hi=(1.0, 1.0, 1.0), direction="z", op="union") -> ExtrusionBox:
    return ExtrusionBox(lo, hi, direction, op)


def model_of(*pairs, **kw) -> CADModel:
    """CADModel from (box, sketch) pairs."""
    return CADModel(tuple(Extrusion(b, s) for b, s in pairs), **kw)


def full_sketch() -> Sketch:
    return Sketch(full_raster())


def shoelace(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def perfect_denoiser(x0: np.ndarray, schedule):
    """The exact noise prediction when every sample is x0: eps = (x_t - sqrt(abar_t) x0) / sqrt(1 - abar_t)."""
    abar = schedule.alphas_cumprod

    def eps(x: np.ndarray, t: np.ndarray) -> np.ndarray:
        a = abar[np.asarray(t)].reshape(-1, *([1] * (x.ndim - 1)))
        return ((x - np.sqrt(a) * x0) / np.sqrt(1 - a)).astype(np.float32)

    return eps
