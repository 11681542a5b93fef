"""Rasters: the pixel convention, rasterizing regions, resampling, compact text."""

import base64
import json
import math
import zlib

import numpy as np
import pytest

from recad_core.part import raster as rasters
from recad_core.errors import ValidationError

N = 32


def rect(u0, v0, u1, v1):
    return np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]], float)


def disc(cx, cy, r, n=720):
    t = np.arange(n) * (2 * math.pi / n)
    return np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1)


def centre_sampled(polys, resolution, sub=8):
    """Slow reference: even-odd point-in-polygon test of sub x sub sample points per pixel
    (at the centres of a sub-grid), averaged."""
    m = resolution * sub
    centres = (np.arange(m) + 0.5) / m
    uu, vv = np.meshgrid(centres, 1.0 - centres)  # row 0 at the top (v = 1)
    inside = np.zeros((m, m), bool)
    for p in polys:
        for (x0, y0), (x1, y1) in zip(p, np.roll(p, -1, axis=0)):
            crosses = (y0 <= vv) != (y1 <= vv)
            with np.errstate(divide="ignore", invalid="ignore"):
                x = x0 + (vv - y0) * (x1 - x0) / (y1 - y0)
            inside ^= crosses & (uu < x)
    return inside.reshape(resolution, sub, resolution, sub).mean(axis=(1, 3))


# --- encode / decode ---------------------------------------------------------------------

@pytest.mark.parametrize("shape", [(32, 32), (256, 256), (33, 33), (5, 7), (1, 1)])
@pytest.mark.parametrize("density", [0.0, 0.03, 0.5, 1.0])
def test_encode_decode_round_trip(rng, shape, density):
    r = rng.random(shape) < density
    enc = rasters.encode(r)
    assert enc["shape"] == list(shape)
    json.dumps(enc)  # plain JSON text
    back = rasters.decode(json.loads(json.dumps(enc)))
    assert back.dtype == bool and back.shape == shape
    np.testing.assert_array_equal(back, r)


def test_encode_is_compact():
    r = np.zeros((256, 256), bool)
    r[40:200, 60:180] = True
    assert len(rasters.encode(r)["bits"]) < 200


def _bits(raw: bytes) -> str:
    return base64.b64encode(zlib.compress(raw)).decode()


@pytest.mark.parametrize("data, words", [
    ({"shape": [32, 32]}, "malformed"),
    ({"bits": _bits(bytes(128))}, "malformed"),
    ("not a dict", "malformed"),
    (None, "malformed"),
    ({"shape": [32, 32], "bits": "@@not base64@@"}, "malformed"),
    ({"shape": [32, 32], "bits": base64.b64encode(b"not zlib").decode()}, "malformed"),
    ({"shape": ["a", 32], "bits": _bits(bytes(128))}, "two positive sizes"),
    ({"shape": 32, "bits": _bits(bytes(128))}, "two positive sizes"),
    ({"shape": [32.0, 32], "bits": _bits(bytes(128))}, "two positive sizes"),
    ({"shape": [True, 32], "bits": _bits(bytes(4))}, "two positive sizes"),
    ({"shape": [32, 32], "bits": 7}, "malformed"),
    ({"shape": [10 ** 9, 10 ** 9], "bits": _bits(bytes(128))}, "needs 1000000000000000000"),
    ({"shape": [10 ** 300, 32], "bits": _bits(bytes(128))}, "holds 1024 bits"),
    ({"shape": [32, 32], "bits": _bits(bytes(127))}, "needs 1024"),
    ({"shape": [32, 32], "bits": _bits(bytes(129))}, "needs 1024"),
    ({"shape": [32], "bits": _bits(bytes(4))}, "two positive sizes"),
    ({"shape": [32, 32, 1], "bits": _bits(bytes(128))}, "two positive sizes"),
    ({"shape": [0, 32], "bits": _bits(b"")}, "two positive sizes"),
    ({"shape": [-32, -32], "bits": _bits(bytes(128))}, "two positive sizes"),
])
def test_malformed_raster_text_raises(data, words):
    with pytest.raises(ValidationError, match=words):
        rasters.decode(data)


def test_raster_text_that_inflates_far_past_its_shape_is_refused_without_unpacking_it():
    bomb = {"shape": [32, 32], "bits": _bits(bytes(10_000_000))}  # 10 MB of zeros, 10 KB packed
    with pytest.raises(ValidationError, match="holds more bits"):
        rasters.decode(bomb)


# --- pixel convention --------------------------------------------------------------------

def test_unit_to_pixel_puts_u0_v1_at_the_top_left_corner():
    pts = np.array([[0.0, 1.0], [1.0, 0.0], [0.25, 0.75]])
    px = rasters.unit_to_pixel(pts, 32)
    np.testing.assert_allclose(px, [[0, 0], [32, 32], [8, 8]])  # x right, y down, pixel edges at integers


def test_rasterize_known_rectangle_exact_pixels():
    # u in [0.25, 0.5) -> columns 8..15; v in [0.5, 0.75) -> rows 32*(1-0.75)=8 .. 15
    r = rasters.rasterize([[rect(0.25, 0.5, 0.5, 0.75)]], N)
    expected = np.zeros((N, N), bool)
    expected[8:16, 8:16] = True
    np.testing.assert_array_equal(r, expected)


def test_rasterize_top_strip_is_row_zero():
    r = rasters.rasterize([[rect(0.0, 1 - 2 / N, 1.0, 1.0)]], N)
    assert r[:2].all() and not r[2:].any()
    r = rasters.rasterize([[rect(0.0, 0.0, 1 / N, 1.0)]], N)
    assert r[:, 0].all() and not r[:, 1:].any()


def test_coverage_of_aligned_rectangle_has_no_halo():
    cov = rasters.coverage([[rect(0.25, 0.5, 0.5, 0.75)]], N)
    assert set(np.unique(cov)) == {0.0, 1.0}
    assert cov.sum() == 64


@pytest.mark.parametrize("frac, material", [(0.3, False), (0.4, False), (0.6, True), (0.7, True)])
@pytest.mark.parametrize("side", ["left", "right", "top", "bottom"])
def test_rasterize_half_coverage_threshold(frac, material, side):
    """A pixel is material when at least half of it is covered, on every side of a shape."""
    a, b = 8.0, 16.0 + frac  # the rectangle covers `frac` of the pixels just past column/row 16
    if side == "right":
        r, probe = rect(a / N, 0.25, b / N, 0.75), (slice(10, 20), 16)
    elif side == "left":
        r, probe = rect((N - b) / N, 0.25, (N - a) / N, 0.75), (slice(10, 20), N - 17)
    elif side == "bottom":  # rows grow downwards: the shape reaches below v = 1 - 16/N
        r, probe = rect(0.25, 1 - b / N, 0.75, 1 - a / N), (16, slice(10, 20))
    else:
        r, probe = rect(0.25, a / N, 0.75, b / N), (N - 17, slice(10, 20))
    out = rasters.rasterize([[r]], N)
    assert (out[probe] == material).all()


def test_coverage_matches_centre_sampling_reference(rng):
    for _ in range(8):
        k = rng.integers(3, 9)
        ang = np.sort(rng.uniform(0, 2 * math.pi, k))
        rad = rng.uniform(0.1, 0.6, k)
        c = rng.uniform(0.2, 0.8, 2)
        poly = np.stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)], axis=1)
        hole = c + 0.3 * (poly - c)
        for polys in ([poly], [poly, hole]):
            np.testing.assert_allclose(rasters.coverage([polys], 16), centre_sampled(polys, 16))


def test_coverage_of_a_centred_disc_is_symmetric():
    cov = rasters.coverage([[disc(0.5, 0.5, 0.3)]], N)
    np.testing.assert_array_equal(cov, cov[:, ::-1])
    np.testing.assert_array_equal(cov, cov[::-1, :])
    np.testing.assert_array_equal(cov, cov.T)
    assert cov.sum() / N**2 == pytest.approx(math.pi * 0.09, rel=5e-3)


def test_rasterize_ring_cuts_the_hole_in_either_orientation():
    outer, inner = disc(0.5, 0.5, 0.4), disc(0.5, 0.5, 0.2)
    for hole in (inner, inner[::-1]):
        r = rasters.rasterize([[outer, hole]], N)
        assert not r[14:18, 14:18].any()  # the hole
        assert r[16, 16 + 9] and r[16, 16 - 10]  # the ring
        assert not r[0].any() and not r[:, 0].any()
        assert r.sum() == pytest.approx(math.pi * (0.16 - 0.04) * N * N, rel=0.05)


def test_regions_are_unioned_not_xored():
    a, b = rect(0.0, 0.0, 0.5, 0.5), rect(0.25, 0.25, 0.75, 0.75)
    r = rasters.rasterize([[a], [b]], N)
    assert r[N - 12, 12]  # in both
    assert r.sum() == 16 * 16 * 2 - 8 * 8


def test_rasterize_clips_to_the_unit_square():
    big = rect(-0.5, -0.5, 1.5, 1.5)
    assert rasters.rasterize([[big]], N).all()
    half = rect(0.5, -1.0, 3.0, 3.0)
    r = rasters.rasterize([[half]], N)
    assert r[:, 16:].all() and not r[:, :16].any()


def test_rasterize_nothing_is_empty():
    assert not rasters.rasterize([], N).any()
    assert rasters.rasterize([], N).shape == (N, N)


# --- resample ----------------------------------------------------------------------------

def test_resample_down_by_blocks(rng):
    fine = np.zeros((256, 256), bool)
    fine[64:128, 0:32] = True
    coarse = rasters.resample(fine, 32)
    expected = np.zeros((32, 32), bool)
    expected[8:16, 0:4] = True
    np.testing.assert_array_equal(coarse, expected)


def test_resample_threshold_is_half():
    fine = np.zeros((64, 64), bool)
    fine[0, 0] = fine[0, 1] = True           # block (0, 0): 2 of 4 -> material
    fine[0, 2] = True                          # block (0, 1): 1 of 4 -> empty
    fine[2:4, 2:4] = True                      # block (1, 1): full
    fine[2, 4] = fine[2, 5] = fine[3, 4] = True  # block (1, 2): 3 of 4
    coarse = rasters.resample(fine, 32)
    assert coarse[0, 0] and not coarse[0, 1] and coarse[1, 1] and coarse[1, 2]
    assert coarse.sum() == 3


def test_resample_up_is_nearest(rng):
    coarse = rng.random((32, 32)) < 0.5
    fine = rasters.resample(coarse, 64)
    np.testing.assert_array_equal(fine, np.repeat(np.repeat(coarse, 2, 0), 2, 1))
    np.testing.assert_array_equal(rasters.resample(fine, 32), coarse)


def test_resample_same_size_and_odd_ratio():
    r = np.zeros((32, 32), bool)
    r[3:9, 20:30] = True
    np.testing.assert_array_equal(rasters.resample(r, 32), r)
    assert rasters.resample(np.ones((100, 100), bool), 32).all()
    assert not rasters.resample(np.zeros((100, 100), bool), 32).any()
