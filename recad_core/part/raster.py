"""Binary sketch rasters: drawing vector profiles, resampling, and compact text.

A raster covers the unit square of its box face: pixel (row i, column j) of an N x N
raster is the square u in [j/N, (j+1)/N], v in [1-(i+1)/N, 1-i/N]. Row 0 is the top
(v = 1), as in any image editor. True (1, white) is material, False (0, black) is empty.
"""

from __future__ import annotations

import base64
import sys
import zlib

import cv2
import numpy as np

from ..errors import ValidationError

_SUPERSAMPLE = 8


def unit_to_pixel(points: np.ndarray, resolution: int) -> np.ndarray:
    """Unit-square (u, v) to continuous pixel coordinates (x right, y down, edges at integers)."""
    return np.stack([points[:, 0] * resolution, (1.0 - points[:, 1]) * resolution], axis=1)


def _spans(polys: list[np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Even-odd fill of polygons in continuous pixel coordinates of an n x n grid, as
    horizontal spans (row, first column, end column): the pixels whose centre
    (x + 0.5, y + 0.5) lies inside. Exact centre sampling: cv2.fillPoly also paints every
    pixel the outline touches, which grows shapes by about half a pixel on each side."""
    rows, xs = [], []
    for p in polys:
        p = np.asarray(p, np.float64)
        if len(p) < 3:
            continue
        (x0, y0), (x1, y1) = p.T, np.roll(p, -1, axis=0).T
        # row r (centre y = r + 0.5) crosses an edge when min(y0, y1) <= r + 0.5 < max(y0, y1)
        r0 = np.clip(np.ceil(np.minimum(y0, y1) - 0.5), 0, n).astype(np.int64)
        r1 = np.clip(np.ceil(np.maximum(y0, y1) - 0.5), 0, n).astype(np.int64)
        count = r1 - r0
        edge = np.repeat(np.arange(len(p)), count)
        row = np.repeat(r0, count) + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        t = (row + 0.5 - y0[edge]) / (y1[edge] - y0[edge])
        rows.append(row)
        xs.append(x0[edge] + t * (x1[edge] - x0[edge]))
    if not rows:
        empty = np.zeros(0, np.int64)
        return empty, empty, empty
    row, x = np.concatenate(rows), np.concatenate(xs)
    # first column whose centre is right of the crossing; a closed polygon crosses each row
    # an even number of times, so sorted crossings pair up as (enter, leave)
    col = np.clip(np.ceil(x - 0.5), 0, n).astype(np.int64)
    order = np.lexsort((col, row))
    row, col = row[order], col[order]
    return row[0::2], col[0::2], col[1::2]


def _union_spans(row: np.ndarray, start: np.ndarray, end: np.ndarray, n: int):
    """Merge overlapping spans of the same row."""
    if len(row) == 0:
        return row, start, end
    order = np.lexsort((start, row))
    row, start, end = row[order], start[order], end[order]
    key = row * (n + 2)  # spans of different rows never merge (columns are at most n)
    reach = np.maximum.accumulate(key + end)
    first = np.ones(len(row), bool)
    first[1:] = key[1:] + start[1:] > reach[:-1]
    idx = np.flatnonzero(first)
    last = np.append(idx[1:] - 1, len(row) - 1)
    return row[idx], start[idx], reach[last] - key[idx]


def coverage(polygon_sets: list[list[np.ndarray]], resolution: int) -> np.ndarray:
    """Fraction of each pixel covered by the regions (sampled at _SUPERSAMPLE^2 points per
    pixel). Each entry of polygon_sets is one region (outer polygon, then its holes) in
    unit-square coordinates; regions are unioned."""
    n = resolution * _SUPERSAMPLE
    # even-odd within one region: the outer fills, its holes cut out
    spans = [_spans([unit_to_pixel(np.asarray(p, np.float64), n) for p in polys], n)
             for polys in polygon_sets]
    if not spans:
        return np.zeros((resolution, resolution))
    row, start, end = _union_spans(*(np.concatenate(parts) for parts in zip(*spans)), n)
    # per pixel row, how many of its sample rows cover each sample column
    prow = row // _SUPERSAMPLE
    diff = (np.bincount(prow * (n + 1) + start, minlength=resolution * (n + 1))
            - np.bincount(prow * (n + 1) + end, minlength=resolution * (n + 1)))
    depth = np.cumsum(diff.reshape(resolution, n + 1)[:, :n], axis=1)
    return depth.reshape(resolution, resolution, _SUPERSAMPLE).sum(axis=2) / _SUPERSAMPLE ** 2


def rasterize(polygon_sets: list[list[np.ndarray]], resolution: int) -> np.ndarray:
    """Boolean raster of regions in unit-square coordinates (see `coverage`).
    A pixel is material when at least half of it is covered."""
    return coverage(polygon_sets, resolution) >= 0.5


def resample(raster: np.ndarray, resolution: int) -> np.ndarray:
    """Area-average a square boolean raster to another resolution, threshold at half."""
    src = raster.astype(np.float32)
    out = cv2.resize(src, (resolution, resolution), interpolation=cv2.INTER_AREA
                     if resolution < raster.shape[0] else cv2.INTER_NEAREST)
    return out >= 0.5


def encode(raster: np.ndarray) -> dict:
    """Raster as compact text: bits packed row-major, zlib, base64."""
    packed = np.packbits(raster.astype(bool), axis=None)
    return {"shape": list(raster.shape),
            "bits": base64.b64encode(zlib.compress(packed.tobytes(), 9)).decode("ascii")}


def decode(data: dict) -> np.ndarray:
    """The raster of `encode`'s text; ValidationError for anything else. Inflating stops at
    the size the shape needs, so a small file cannot unpack into gigabytes."""
    if not isinstance(data, dict) or not {"shape", "bits"} <= data.keys():
        raise ValidationError(f"raster text is malformed: expected an object with shape and bits, got {data!r:.60}")
    shape = data["shape"]
    if (not isinstance(shape, (list, tuple)) or len(shape) != 2
            or not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s > 0 for s in shape)):
        raise ValidationError(f"raster shape must be two positive sizes, got {shape!r:.60}")
    count = shape[0] * shape[1]
    needed = (count + 7) // 8
    try:
        inflate = zlib.decompressobj()
        raw = inflate.decompress(base64.b64decode(data["bits"], validate=True), min(needed + 1, sys.maxsize))
    except (TypeError, ValueError, zlib.error) as exc:  # not text, not base64, not zlib
        raise ValidationError(f"raster text is malformed: {exc}") from None
    if len(raw) != needed or inflate.unconsumed_tail or not inflate.eof:
        held = "more" if len(raw) > needed or inflate.unconsumed_tail else f"{8 * len(raw)}"
        raise ValidationError(f"raster data holds {held} bits, shape {shape} needs {count}")
    return np.unpackbits(np.frombuffer(raw, np.uint8))[:count].reshape(shape).astype(bool)
