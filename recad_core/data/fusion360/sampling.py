"""Rational B-splines and ellipses as polylines within a chord tolerance.

RECAD's vector loops hold lines, circular arcs and circles only, so the scripts' NURBS
edges and ellipses become polylines. A NURBS curve is evaluated exactly: the B-spline of
the weighted control points in homogeneous coordinates (scipy's `BSpline`, de Boor) divided
by the B-spline of the weights. Both curves are refined by bisection until the curve's
midpoint of every segment lies within the tolerance of its chord.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.interpolate import BSpline

from ...errors import ImportSkip

#: The helper clamps each weight to at least this (`max(w, 1e-10)`), so the curve is its curve.
MIN_WEIGHT = 1e-10
#: Even pieces per knot span (or per quarter turn of an ellipse) before any refinement, so a
#: wiggle inside a span is seen by the midpoint test; more only adds vertices where the curve
#: is already straight (and chaining and loop checks grow with the square of the count).
INITIAL_PIECES = 2
#: Bisection rounds; 2**12 pieces per initial piece is far finer than any raster needs.
MAX_ROUNDS = 12


def refine(curve: Callable[[np.ndarray], np.ndarray], breaks: np.ndarray, tolerance: float) -> np.ndarray:
    """(N, 2) points of `curve` (parameters -> points) at increasing parameters from
    breaks[0] to breaks[-1], bisecting each piece whose midpoint strays from its chord
    by more than `tolerance`."""
    params = np.asarray(breaks, dtype=np.float64)
    points = curve(params)
    for _ in range(MAX_ROUNDS):
        mids = (params[:-1] + params[1:]) / 2.0
        at_mid = curve(mids)
        a, b = points[:-1], points[1:]
        chord = b - a
        length = np.hypot(chord[:, 0], chord[:, 1])
        off = at_mid - a
        cross = np.abs(chord[:, 0] * off[:, 1] - chord[:, 1] * off[:, 0])
        # distance to the chord's line, or to its start when the chord has no length
        dist = np.where(length > 0, cross / np.where(length > 0, length, 1.0), np.hypot(off[:, 0], off[:, 1]))
        split = dist > tolerance
        if not split.any():
            break
        params = np.insert(params, np.flatnonzero(split) + 1, mids[split])
        points = np.insert(points, np.flatnonzero(split) + 1, at_mid[split], axis=0)
    return points


def nurbs_polyline(control_points, weights, knots, degree: int, *, tolerance: float) -> np.ndarray:
    """The rational B-spline's points from its start to its end (OpenCASCADE's
    non-periodic `Geom_BSplineCurve` of these poles, weights and full knot vector)."""
    ctrl = np.asarray(control_points, dtype=np.float64)
    w = np.maximum(np.asarray(weights, dtype=np.float64), MIN_WEIGHT)
    t = np.asarray(knots, dtype=np.float64)
    n = len(ctrl)
    if degree < 1 or n < degree + 1 or ctrl.shape != (n, 2) or w.shape != (n,):
        raise ImportSkip("malformed NURBS", f"{n} control points, {w.size} weights, degree {degree}")
    if t.shape != (n + degree + 1,) or (np.diff(t) < 0).any():
        raise ImportSkip("malformed NURBS", f"{t.size} knots for {n} control points of degree {degree} "
                                            f"(needs {n + degree + 1}, non-decreasing)")
    if not (np.isfinite(ctrl).all() and np.isfinite(w).all() and np.isfinite(t).all()):
        raise ImportSkip("malformed NURBS", "non-finite values")
    lo, hi = t[degree], t[n]
    if not hi > lo:
        raise ImportSkip("malformed NURBS", f"empty parameter range {lo}..{hi}")
    homogeneous = BSpline(t, np.column_stack([ctrl * w[:, None], w]), degree, extrapolate=False)

    def curve(u: np.ndarray) -> np.ndarray:
        h = homogeneous(np.clip(u, lo, hi))
        return h[:, :2] / h[:, 2:3]

    spans = np.unique(t[(t >= lo) & (t <= hi)])
    breaks = np.unique(np.concatenate([np.linspace(a, b, INITIAL_PIECES + 1) for a, b in zip(spans[:-1], spans[1:])]))
    return refine(curve, breaks, tolerance)


def ellipse_polyline(center, x_radius: float, y_radius: float, start: float, sweep: float, *,
                     rotation: float = 0.0, tolerance: float) -> np.ndarray:
    """Points of the ellipse arc at parametric angles start .. start + sweep (radians,
    counter-clockwise for a positive sweep), its axes turned by `rotation` radians."""
    if not (x_radius > 0 and y_radius > 0 and math.isfinite(x_radius) and math.isfinite(y_radius)):
        raise ImportSkip("malformed ellipse", f"radii {x_radius}, {y_radius}")
    c, s = math.cos(rotation), math.sin(rotation)
    cx, cy = (float(v) for v in center)

    def curve(u: np.ndarray) -> np.ndarray:
        x, y = x_radius * np.cos(u), y_radius * np.sin(u)
        return np.column_stack([cx + c * x - s * y, cy + s * x + c * y])

    pieces = INITIAL_PIECES * max(1, math.ceil(abs(sweep) / (math.pi / 2)))
    return refine(curve, np.linspace(start, start + sweep, pieces + 1), tolerance)
