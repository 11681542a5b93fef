"""Raster -> vector profiles by contour extraction (the paper's Teh-Chin chain
approximation + Douglas-Peucker), with holes.

OpenCV traces contours through the centres of boundary pixels, half a pixel inside the
region's true edge. We trace a 2x nearest-upsampled image (so one-pixel-wide strokes keep
an area) and grow the result back by that half (sub)pixel with mitred corners: a full
raster then gives exactly the unit square, and any axis-aligned pixel edge lands exactly
where it is in the image. Holes are traced the same way, as regions of their own (from the
material's side their corners would be cut), and every outline is grown as its own region.

Material is 8-connected: two pixels that touch only at a corner belong together. Traced
outlines meet there in a single point, and so can two outlines that Douglas-Peucker
simplified; an extrusion turns such a point into an edge shared by four faces (a pinch no
mesh tool accepts), so every point that the outlines pass through twice is joined by a
small square turned 45 degrees: a neck of a third of a pixel.
"""

from __future__ import annotations

import cv2
import numpy as np
from manifold3d import CrossSection, FillRule, JoinType

from ..part.curves import Line, Loop, Profile

#: Douglas-Peucker tolerance, in pixels of the input raster.
DEFAULT_EPSILON_PX = 0.75
#: Material islands and holes smaller than this (pixels at 32x32, scaled with resolution) are specks.
DEFAULT_MIN_AREA_PX_32 = 2.0
#: Half-diagonal (pixels) of the turned square that joins outlines touching at a point: the
#: neck is sqrt(2) times as wide (0.35 px), and it adds at most 1/8 pixel of area.
_NECK_PX = 0.25


def remove_specks(raster: np.ndarray, min_area_px: float) -> np.ndarray:
    """Drop material islands (8-connected) and fill holes (4-connected, not touching the
    border) smaller than min_area_px pixels."""
    img = raster.astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(img, connectivity=8)
    small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] < min_area_px)
    img[np.isin(labels, small[small > 0])] = 0
    padded = np.pad(1 - img, 1, constant_values=1)  # background touching the border joins label 1
    n, labels, stats, _ = cv2.connectedComponentsWithStats(padded, connectivity=4)
    border = labels[0, 0]
    small = [k for k in range(1, n) if k != border and stats[k, cv2.CC_STAT_AREA] < min_area_px]
    img[np.isin(labels[1:-1, 1:-1], small)] = 1
    return img.astype(bool)


def join_pinches(section: CrossSection, half_diagonal: float) -> CrossSection:
    """The section with a square turned 45 degrees (of this half-diagonal) added at every
    point that two of its outlines, or one outline twice, pass through."""
    polys = section.to_polygons()
    if not polys:
        return section
    points, counts = np.unique(np.concatenate(polys), axis=0, return_counts=True)
    pinches = points[counts > 1]
    if not len(pinches):
        return section
    diamond = half_diagonal * np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    return section + CrossSection([p + diamond for p in pinches])


def _polygon_to_profile_loop(poly: np.ndarray) -> Loop:
    pts = [tuple(map(float, p)) for p in poly]
    return Loop(tuple(Line(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))))


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _outer_outlines(img: np.ndarray, epsilon: float) -> list[np.ndarray]:
    """The outer borders of img's 8-connected components, at every depth (islands in holes
    too), through the centres of their edge pixels, simplified by TC89 + Douglas-Peucker."""
    contours, hierarchy = cv2.findContours(img, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_TC89_L1)
    if hierarchy is None:
        return []
    # the same borders unsimplified (findContours visits them in the same order)
    traced, _ = cv2.findContours(img, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for i, (_, _, _, parent) in enumerate(hierarchy[0]):
        if parent != -1:
            continue
        simple = cv2.approxPolyDP(contours[i], epsilon, True)
        # a border through pixel centres is half a pixel narrower on each side than its
        # region, so a one-pixel stroke is traced as a sliver that TC89 or Douglas-Peucker
        # collapse: keep such a border as traced
        if len(simple) < 3 or abs(cv2.contourArea(simple)) < 0.5 * cv2.contourArea(traced[i]):
            simple = traced[i]
        out.append(simple)
    return out


def extract_cross_section(raster: np.ndarray, epsilon_px: float = DEFAULT_EPSILON_PX,
                          min_area_px: float | None = None) -> CrossSection:
    """The raster's material as a CrossSection in unit-square coordinates (v up)."""
    n = raster.shape[0]
    if min_area_px is None:
        min_area_px = DEFAULT_MIN_AREA_PX_32 * (n / 32.0) ** 2
    clean = remove_specks(np.asarray(raster, bool), min_area_px)
    up = np.pad(np.repeat(np.repeat(clean.astype(np.uint8), 2, axis=0), 2, axis=1), 1)
    # Holes are traced as regions of their own (the 4-connected background components that do
    # not reach the border): traced from the material's side, a hole's border cuts its
    # corners diagonally and the hole comes back too small. Each is traced alone, so two holes
    # that touch at a corner stay two (traced together, findContours would bridge them).
    count, labels, stats, _ = cv2.connectedComponentsWithStats(1 - up, connectivity=4)
    hole_outlines = []
    for k in range(1, count):  # label 0 is the material
        if k == labels[0, 0]:
            continue
        x, y, w, h = stats[k, :4]
        hole = np.pad((labels[y:y + h, x:x + w] == k).astype(np.uint8), 1)
        hole_outlines += [c + (x - 1, y - 1) for c in _outer_outlines(hole, 2.0 * epsilon_px)]

    def to_unit(c: np.ndarray) -> np.ndarray:
        # upsampled pixel-centre index k (after the 1-pixel pad) -> raster coordinate (k - 1 + 0.5) / 2
        xy = (c.reshape(-1, 2).astype(np.float64) - 0.5) / 2.0
        return np.stack([xy[:, 0] / n, 1.0 - xy[:, 1] / n], axis=1)

    # Each outline (material or hole, at any depth), grown back by half a subpixel, is its
    # region filled; they nest, so the even-odd fill of all of them is the material.
    grown = []
    for outline in _outer_outlines(up, 2.0 * epsilon_px) + hole_outlines:
        filled = CrossSection([to_unit(outline)], FillRule.EvenOdd).offset(0.25 / n, JoinType.Miter, 2.0)
        grown += filled.to_polygons()
    if not grown:
        return CrossSection()
    material = join_pinches(CrossSection(grown, FillRule.EvenOdd), _NECK_PX / n)
    return material ^ CrossSection.square((1.0, 1.0))


def polygon_profiles(region: CrossSection) -> list[Profile]:
    """A CrossSection's connected parts as profiles of straight lines (outer + holes)."""
    profiles = []
    for part in region.decompose():
        polys = [np.asarray(p, float) for p in part.to_polygons()]
        outers = [p for p in polys if _signed_area(p) > 0]
        holes = [p for p in polys if _signed_area(p) < 0]
        if len(outers) != 1:
            continue
        profiles.append(Profile(_polygon_to_profile_loop(outers[0]),
                                tuple(_polygon_to_profile_loop(h) for h in holes)))
    return profiles


def extract_profiles(raster: np.ndarray, epsilon_px: float = DEFAULT_EPSILON_PX,
                     min_area_px: float | None = None) -> list[Profile]:
    """Profiles (outer loop + holes, straight lines) of a raster, in unit-square coordinates."""
    return polygon_profiles(extract_cross_section(raster, epsilon_px, min_area_px))
