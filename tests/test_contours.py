"""Contour extraction: raster -> straight-line profiles with holes (TC89 + Douglas-Peucker)."""

import math

import numpy as np
import pytest

from recad_core.geometry.contours import extract_cross_section, extract_profiles, remove_specks
from recad_core.part.curves import Line, Loop, Profile
from recad_core.part.raster import rasterize
from recad_core.part.sketch import unit_polygons

from helpers import circle_loop, polygon_loop, rect_loop, shoelace

# Known shapes in the unit square, with their true (analytic) areas.
SHAPES = {
    "disc r=0.4": ([Profile(circle_loop(0.5, 0.5, 0.4))], math.pi * 0.4**2),
    "ring 0.4/0.2": ([Profile(circle_loop(0.5, 0.5, 0.4), (circle_loop(0.5, 0.5, 0.2),))],
                     math.pi * (0.4**2 - 0.2**2)),
    "rect with rect hole": ([Profile(rect_loop(0.1, 0.2, 0.9, 0.8), (rect_loop(0.3, 0.4, 0.7, 0.6),))],
                            0.8 * 0.6 - 0.4 * 0.2),
    "L shape": ([Profile(polygon_loop([(0.1, 0.1), (0.9, 0.1), (0.9, 0.4), (0.4, 0.4), (0.4, 0.9), (0.1, 0.9)]))],
                0.8 * 0.3 + 0.3 * 0.5),
}

# Relative area error bounds, (shape, resolution) -> (vs the true area, vs the raster's
# pixel count), from measured errors (extracted - reference) / reference, given in the
# comments; the bounds leave room for small changes in OpenCV's tracing. At 32x32 the error
# against the true shape is mostly the raster's own quantization (the rectangles' edges lie
# 0.2 px off the pixel grid), which the pixel-count column leaves out.
AREA_BOUNDS = {
    ("disc r=0.4", 32): (0.045, 0.02),            # measured: +0.0291 true, +0.0109 pixels
    ("disc r=0.4", 256): (0.003, 0.003),          # measured: -0.0005 true, +0.0007 pixels
    ("ring 0.4/0.2", 32): (0.09, 0.04),           # measured: +0.0633 true, +0.0261 pixels
    ("ring 0.4/0.2", 256): (0.002, 0.002),        # measured: -0.0002 true, +0.0003 pixels
    ("rect with rect hole", 32): (0.12, 0.01),    # measured: +0.0873 true, +0.0031 pixels
    ("rect with rect hole", 256): (0.006, 0.002), # measured: -0.0039 true, +0.0000 pixels
    ("L shape", 32): (0.09, 0.02),                # measured: +0.0614 true, +0.0092 pixels
    ("L shape", 256): (0.02, 0.002),              # measured: -0.0128 true, -0.0000 pixels
}


def raster_of(profiles, n):
    return rasterize(unit_polygons(profiles, (1.0, 1.0)), n)


def blank(n=32):
    return np.zeros((n, n), bool)


@pytest.mark.parametrize("shape, n", list(AREA_BOUNDS))
def test_extracted_area_within_stated_error(shape, n):
    profiles, true_area = SHAPES[shape]
    r = raster_of(profiles, n)
    pixel_area = r.sum() / n**2
    area = extract_cross_section(r).area()
    bound_true, bound_pixels = AREA_BOUNDS[(shape, n)]
    assert abs(area - true_area) / true_area <= bound_true
    assert abs(area - pixel_area) / pixel_area <= bound_pixels
    # and the profiles carry the same area as the cross-section
    profs = extract_profiles(r)
    prof_area = sum(shoelace(p.outer.polygon()) + sum(shoelace(h.polygon()) for h in p.holes) for p in profs)
    assert prof_area == pytest.approx(area, rel=1e-9)


@pytest.mark.parametrize("shape", list(SHAPES))
def test_topology_of_known_shapes(shape):
    profiles, _ = SHAPES[shape]
    for n in (32, 256):
        out = extract_profiles(raster_of(profiles, n))
        assert [len(p.holes) for p in out] == [len(p.holes) for p in profiles]


def test_full_raster_is_exactly_the_unit_square():
    for n in (32, 256):
        cs = extract_cross_section(np.ones((n, n), bool))
        assert cs.area() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(cs.bounds(), (0, 0, 1, 1), atol=1e-12)


def test_pixel_aligned_rectangle_lands_on_its_pixel_edges():
    r = blank()
    r[8:16, 4:20] = True  # rows 8..15 -> v in [0.5, 0.75]; columns 4..19 -> u in [0.125, 0.625]
    (p,) = extract_profiles(r)
    poly = p.outer.polygon()
    np.testing.assert_allclose(poly.min(axis=0), (4 / 32, 0.5), atol=1e-12)
    np.testing.assert_allclose(poly.max(axis=0), (20 / 32, 0.75), atol=1e-12)
    assert shoelace(poly) == pytest.approx(16 * 8 / 1024, abs=1e-12)
    assert not p.holes


@pytest.mark.parametrize("k", [2, 3, 4, 8, 16])
def test_square_hole_lands_on_its_pixel_edges(k):
    r = blank()
    r[2:30, 2:30] = True
    r[8:8 + k, 8:8 + k] = False  # columns/rows 8..8+k-1 -> u in [0.25, (8+k)/32], v in [1-(8+k)/32, 0.75]
    (p,) = extract_profiles(r)
    (hole,) = p.holes
    poly = hole.polygon()
    np.testing.assert_allclose(poly.min(axis=0), (8 / 32, 1 - (8 + k) / 32), atol=1e-12)
    np.testing.assert_allclose(poly.max(axis=0), ((8 + k) / 32, 0.75), atol=1e-12)
    assert -shoelace(poly) == pytest.approx(k * k / 1024, abs=1e-12)
    assert extract_cross_section(r).area() == pytest.approx((28 * 28 - k * k) / 1024, abs=1e-12)


def test_profiles_are_closed_line_loops_oriented_outer_ccw_holes_cw():
    profiles, _ = SHAPES["rect with rect hole"]
    (p,) = extract_profiles(raster_of(profiles, 32))
    for loop in p.loops():
        assert isinstance(loop, Loop) and all(isinstance(c, Line) for c in loop.curves)
    assert shoelace(p.outer.polygon()) > 0
    assert shoelace(p.holes[0].polygon()) < 0
    pts = np.concatenate(p.polygons())
    assert pts.min() >= 0.0 and pts.max() <= 1.0


def test_ring_is_one_profile_with_one_hole():
    profiles, _ = SHAPES["ring 0.4/0.2"]
    out = extract_profiles(raster_of(profiles, 32))
    assert len(out) == 1 and len(out[0].holes) == 1
    hole = out[0].holes[0].polygon()
    np.testing.assert_allclose(hole.mean(axis=0), (0.5, 0.5), atol=0.02)


def test_island_inside_a_hole_is_a_second_profile():
    r = blank()
    r[2:30, 2:30] = True
    r[8:24, 8:24] = False
    r[13:19, 13:19] = True  # island
    out = extract_profiles(r)
    assert len(out) == 2
    out.sort(key=lambda p: -shoelace(p.outer.polygon()))
    assert len(out[0].holes) == 1 and len(out[1].holes) == 0
    assert shoelace(out[1].outer.polygon()) == pytest.approx(36 / 1024)
    assert extract_cross_section(r).area() == pytest.approx((28**2 - 16**2 + 36) / 1024)


def test_separate_blobs_are_separate_profiles():
    r = blank()
    r[2:6, 2:6] = True
    r[20:30, 20:25] = True
    r[2:4, 25:31] = True
    assert len(extract_profiles(r)) == 3


def test_single_isolated_pixel_is_removed():
    r = blank()
    r[5, 5] = True
    r[10:20, 10:20] = True
    cleaned = remove_specks(r, 2.0)
    assert not cleaned[5, 5] and cleaned[10:20, 10:20].all() and cleaned.sum() == 100
    (p,) = extract_profiles(r)
    assert shoelace(p.outer.polygon()) == pytest.approx(100 / 1024)


def test_single_pixel_hole_is_filled():
    r = blank()
    r[10:20, 10:20] = True
    r[14, 14] = False
    cleaned = remove_specks(r, 2.0)
    assert cleaned[14, 14] and cleaned.sum() == 100
    (p,) = extract_profiles(r)
    assert not p.holes


def test_two_pixel_features_survive_at_32():
    r = blank()
    r[5, 5:7] = True             # 2-pixel island
    r[10:20, 10:20] = True
    r[14, 14:16] = False         # 2-pixel hole
    assert remove_specks(r, 2.0).sum() == r.sum()
    out = extract_profiles(r)
    assert len(out) == 2 and sum(len(p.holes) for p in out) == 1


def test_background_touching_the_border_is_not_a_hole():
    r = blank()
    r[:, 1:] = True  # the empty first column is one pixel wide but touches the border
    r[0, 0] = True
    assert not remove_specks(r, 2.0)[1:, 0].any()


def test_speck_size_scales_with_resolution():
    r = np.zeros((256, 256), bool)
    r[20:28, 20:28] = True       # one 32x32 pixel's worth: a speck at 256 as well
    r[100:200, 100:200] = True
    assert len(extract_profiles(r)) == 1
    assert len(extract_profiles(r, min_area_px=1)) == 2


def test_empty_raster_gives_no_profiles():
    assert extract_profiles(blank()) == []
    assert extract_cross_section(blank()).is_empty()
    only_specks = blank()
    only_specks[3, 3] = only_specks[20, 9] = True
    assert extract_profiles(only_specks) == []


def test_one_pixel_wide_stroke_keeps_its_area():
    r = blank()
    r[16, 4:28] = True
    (p,) = extract_profiles(r)
    assert shoelace(p.outer.polygon()) == pytest.approx(24 / 1024, rel=1e-9)


def test_larger_epsilon_gives_fewer_vertices():
    profiles, _ = SHAPES["disc r=0.4"]
    r = raster_of(profiles, 256)
    fine = len(extract_profiles(r, epsilon_px=0.5)[0].outer.curves)
    coarse = len(extract_profiles(r, epsilon_px=3.0)[0].outer.curves)
    assert coarse < fine


def test_one_pixel_wall_and_one_pixel_slot_are_kept_exactly():
    wall = blank()
    wall[4:28, 4:28] = True
    wall[5:27, 5:27] = False
    (p,) = extract_profiles(wall)
    assert len(p.holes) == 1
    assert extract_cross_section(wall).area() == pytest.approx((24**2 - 22**2) / 1024, abs=1e-12)
    slot = blank()
    slot[2:30, 2:30] = True
    slot[10, 5:25] = False
    (p,) = extract_profiles(slot)
    assert len(p.holes) == 1
    assert extract_cross_section(slot).area() == pytest.approx((28**2 - 20) / 1024, abs=1e-12)


# --- outlines that touch at a point -------------------------------------------------------

def outline_points(section):
    return np.concatenate(section.to_polygons())


def test_pixels_touching_at_a_corner_are_joined_by_a_neck():
    # 8-connected material: one region, not two squares meeting in a point (a pinch)
    r = blank()
    r[10, 10] = r[11, 11] = True
    section = extract_cross_section(r)
    assert len(section.decompose()) == 1
    _, counts = np.unique(outline_points(section), axis=0, return_counts=True)
    assert (counts == 1).all()
    # the neck is a square turned 45 degrees, half-diagonal 1/4 px, half of it on empty pixels
    assert section.area() * 32**2 == pytest.approx(2 + 1 / 16)


def test_holes_touching_at_a_corner_stay_two_holes_with_material_between():
    r = blank()
    r[8:24, 8:24] = True
    r[12:16, 12:16] = False
    r[16:20, 16:20] = False
    (profile,) = extract_profiles(r)
    assert len(profile.holes) == 2
    assert extract_cross_section(r).area() * 32**2 == pytest.approx(16 * 16 - 2 * 16 + 1 / 16)


@pytest.mark.parametrize("seed", range(40))
def test_noise_never_leaves_outlines_through_one_point_twice(seed):
    rng = np.random.default_rng(seed)
    r = rng.random((32, 32)) < rng.uniform(0.05, 0.95)
    section = extract_cross_section(r)
    if not section.is_empty():
        _, counts = np.unique(outline_points(section), axis=0, return_counts=True)
        assert (counts == 1).all()
