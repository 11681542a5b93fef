"""Sketch (model raster, optional finer raster, optional vector profiles) and CADModel rules."""

import math

import numpy as np
import pytest

from recad_core.part import raster as rasters
from recad_core.part.curves import Circle, Loop, Profile
from recad_core.data.normalize import SourceExtrusion, normalized_boxes, normalized_model
from recad_core.errors import ValidationError
from recad_core.options import Conditioning
from recad_core.part.model import CADModel, Normalization
from recad_core.part.sketch import FRAME_TOLERANCE, MODEL_RESOLUTION, Sketch

from helpers import box, full_sketch, model_of, rect_loop

N = MODEL_RESOLUTION


def blob(n=N):
    r = np.zeros((n, n), bool)
    r[n // 4: n // 2, n // 8: n // 2] = True
    return r


# --- the model raster --------------------------------------------------------------------

def test_model_resolution_is_the_papers():
    assert MODEL_RESOLUTION == 32


@pytest.mark.parametrize("shape, words", [
    ((16, 16), "must be 32x32, got 16x16"),
    ((64, 64), "must be 32x32, got 64x64"),
    ((32, 31), "square 2D image"),
    ((31, 32), "square 2D image"),
    ((32,), "square 2D image"),
    ((32, 32, 1), "square 2D image"),
    ((), "square 2D image"),
])
def test_model_raster_shape(shape, words):
    with pytest.raises(ValidationError, match=words):
        Sketch(np.ones(shape, bool))


@pytest.mark.parametrize("value", [2, -1, 0.5, math.nan, "a", None])
def test_model_raster_must_be_binary(value):
    r = blob().astype(object if value is None or isinstance(value, str) else float)
    r[0, 0] = value
    with pytest.raises(ValidationError, match="binary"):
        Sketch(r)


def test_numeric_zero_one_raster_becomes_bool():
    s = Sketch(blob().astype(np.uint8))
    assert s.raster.dtype == bool
    np.testing.assert_array_equal(s.raster, blob())
    assert Sketch(blob().astype(float).tolist()).raster.dtype == bool


def test_empty_sketch_raises():
    with pytest.raises(ValidationError, match="empty sketch"):
        Sketch(np.zeros((N, N), bool))
    with pytest.raises(ValidationError, match="empty sketch"):
        Sketch(np.zeros((N, N), bool), raster_hi=np.zeros((64, 64), bool))


def test_material_only_in_the_fine_raster_is_not_empty():
    hi = np.zeros((256, 256), bool)
    hi[0, 0] = True
    s = Sketch(np.zeros((N, N), bool), raster_hi=hi)
    assert s.finest_raster is s.raster_hi


# --- the finer raster --------------------------------------------------------------------

@pytest.mark.parametrize("shape, words", [
    ((32, 32), "finer than 32x32"),
    ((16, 16), "finer than 32x32"),
    ((64, 63), "square"),
])
def test_hi_raster_must_be_square_and_finer(shape, words):
    with pytest.raises(ValidationError, match=words):
        Sketch(blob(), raster_hi=np.ones(shape, bool))


def test_hi_raster_must_be_binary():
    hi = np.zeros((64, 64))
    hi[3, 3] = 0.5
    with pytest.raises(ValidationError, match="high-resolution raster must be binary"):
        Sketch(blob(), raster_hi=hi)


# --- frame and profiles ------------------------------------------------------------------

@pytest.mark.parametrize("frame", [(0, 1), (1, -1), (math.nan, 1), (1, math.inf), (1, 2, 3), (1,),
                                   ("a", 1), 5, None])
def test_bad_frame_raises(frame):
    with pytest.raises(ValidationError, match="frame"):
        Sketch(blob(), (), frame)


@pytest.mark.parametrize("loop, frame", [
    (rect_loop(-0.01, 0, 0.5, 0.5), (1, 1)),
    (rect_loop(0.5, 0.5, 1.01, 0.9), (1, 1)),
    (rect_loop(0.1, 0.1, 0.9, 0.6), (1, 0.5)),
    (Loop((Circle((0.5, 0.5), 0.51),)), (1, 1)),
    (Loop((Circle((0.5, 0.25), 0.3),)), (1, 0.5)),
])
def test_profiles_leaving_their_frame_raise(loop, frame):
    with pytest.raises(ValidationError, match="leave their frame"):
        Sketch(blob(), (Profile(loop),), frame)


def test_profiles_within_frame_tolerance_are_accepted():
    eps = FRAME_TOLERANCE / 2
    s = Sketch(blob(), (Profile(rect_loop(-eps, -eps, 1 + eps, 0.5 + eps)),), (1, 0.5))
    assert s.frame == (1.0, 0.5)


def test_from_profiles_rasterizes_through_the_frame():
    # a (1, 0.5) frame: the left half of the frame is the left half of the face
    s = Sketch.from_profiles([Profile(rect_loop(0, 0, 0.5, 0.5))], (1.0, 0.5), hi_resolution=64)
    expected = np.zeros((N, N), bool)
    expected[:, :16] = True
    np.testing.assert_array_equal(s.raster, expected)
    assert s.raster_hi.shape == (64, 64)
    np.testing.assert_array_equal(s.raster_hi, np.repeat(np.repeat(expected, 2, 0), 2, 1))
    assert s.finest_raster is s.raster_hi
    assert len(s.unit_polygons()) == 1
    np.testing.assert_allclose(s.unit_polygons()[0][0].max(axis=0), (0.5, 1.0))


def test_from_profiles_needs_profiles():
    with pytest.raises(ValidationError, match="empty sketch"):
        Sketch.from_profiles([], (1, 1))


def test_tiny_profile_with_empty_raster_is_a_sketch():
    s = Sketch.from_profiles([Profile(Loop((Circle((0.5, 0.5), 0.004),)))], (1, 1))
    assert not s.raster.any() and len(s.profiles) == 1


# --- from_raster and dict form -----------------------------------------------------------

def test_from_raster_model_resolution_keeps_it():
    s = Sketch.from_raster(blob())
    assert s.raster_hi is None
    np.testing.assert_array_equal(s.raster, blob())


def test_from_raster_fine_image_keeps_it_and_resamples():
    fine = blob(256)
    s = Sketch.from_raster(fine)
    np.testing.assert_array_equal(s.raster_hi, fine)
    np.testing.assert_array_equal(s.raster, rasters.resample(fine, N))
    np.testing.assert_array_equal(s.raster, blob())


def test_sketch_dict_round_trip():
    prof = Profile(rect_loop(0.1, 0.1, 0.9, 0.4), (Loop((Circle((0.3, 0.25), 0.1),)),))
    s = Sketch.from_profiles([prof], (1.0, 0.5), hi_resolution=128)
    back = Sketch.from_dict(s.to_dict())
    np.testing.assert_array_equal(back.raster, s.raster)
    np.testing.assert_array_equal(back.raster_hi, s.raster_hi)
    assert back.profiles == s.profiles and back.frame == s.frame
    plain = Sketch(blob())
    d = plain.to_dict()
    assert set(d) == {"raster"}
    assert Sketch.from_dict(d).frame == (1.0, 1.0)


@pytest.mark.parametrize("data, words", [
    ({}, "must be an object with a raster"),
    ([], "must be an object with a raster"),
    ({"raster": rasters.encode(blob()), "profiles": "x"}, "profiles must be a list"),
])
def test_bad_sketch_dicts_raise(data, words):
    with pytest.raises(ValidationError, match=words):
        Sketch.from_dict(data)


# --- CADModel and Normalization ----------------------------------------------------------

def test_first_extrusion_must_be_a_union():
    with pytest.raises(ValidationError, match="first extrusion must be a union"):
        model_of((box(op="subtract"), full_sketch()))
    m = model_of((box(), full_sketch()), (box(op="subtract"), full_sketch()))
    assert len(m) == 2 and [e.box.op.value for e in m.extrusions] == ["union", "subtract"]


def test_every_ordered_list_of_extrusions_or_boxes_follows_the_same_first_union_rule():
    """A model, its source-unit extrusions, a user's box layout and box conditioning: a cut
    first is refused with the same words, a union first is taken (a cut may still come
    before a later union)."""
    cut, union = box((-1, -1, -1), (1, 1, 0), op="subtract"), box((-1, -1, -1), (1, 1, 1))
    square = Profile(rect_loop(0.0, 0.0, 2.0, 2.0))

    def ordered(boxes):
        return {"model": lambda: model_of(*((b, full_sketch()) for b in boxes)),
                "source extrusions": lambda: normalized_model([SourceExtrusion(b.direction, b.op, (square,), (0.0, 1.0))
                                                               for b in boxes]),
                "box layout": lambda: normalized_boxes([b.to_dict() for b in boxes]),
                "box conditioning": lambda: Conditioning(boxes=tuple(boxes))}

    for make in ordered([cut, union, union]).values():
        with pytest.raises(ValidationError, match="must be a union: there is no material to subtract from yet"):
            make()
    for what, make in ordered([union, cut, union]).items():
        assert make() is not None, what


def test_model_needs_extrusions():
    with pytest.raises(ValidationError, match="at least one extrusion"):
        CADModel(())


def test_with_sketch_replaces_one_sketch_on_the_same_box_and_keeps_the_rest():
    first, second, new = full_sketch(), Sketch(blob()), Sketch(blob()[::-1])
    m = model_of((box(), first), (box((-0.5, -0.5, -1), (0.5, 0.5, 1), op="subtract"), second),
                 normalization=Normalization(2.0), provenance={"source": "test"}, id="m")
    edited = m.with_sketch(1, new)
    assert edited.extrusions[1].sketch is new and edited.extrusions[1].box == m.extrusions[1].box
    assert edited.extrusions[0] is m.extrusions[0]
    assert (edited.normalization, edited.provenance, edited.id) == (m.normalization, m.provenance, m.id)
    assert m.extrusions[1].sketch is second  # a new model: the old one is unchanged
    for index in (2, -1):
        with pytest.raises(ValidationError, match=f"extrusion {index} does not exist"):
            m.with_sketch(index, new)


def test_model_items_must_be_extrusions():
    with pytest.raises(ValidationError, match="extrusion 0 is a tuple"):
        CADModel(((box(), full_sketch()),))


def test_normalization_fitting_and_inverse():
    n = Normalization.fitting((10, 0, -4), (30, 4, 0))
    assert n.scale == 10.0 and n.offset == (20.0, 2.0, -2.0)
    pts = np.array([[10.0, 0.0, -4.0], [30.0, 4.0, 0.0]])
    norm = n.to_normalized(pts)
    np.testing.assert_allclose(norm, [[-1, -0.2, -0.2], [1, 0.2, 0.2]])
    np.testing.assert_allclose(n.to_source(norm), pts)
    assert n.to_dict() == {"scale": 10.0, "offset": [20.0, 2.0, -2.0]}


@pytest.mark.parametrize("scale, offset, words", [
    (0, (0, 0, 0), "scale"), (-1, (0, 0, 0), "scale"), (math.nan, (0, 0, 0), "scale"),
    ("abc", (0, 0, 0), "scale"), (None, (0, 0, 0), "scale"),
    (1, (0, 0), "offset"), (1, (0, math.inf, 0), "offset"), (1, 5, "offset"), (1, ("a", 0, 0), "offset"),
])
def test_bad_normalization_raises(scale, offset, words):
    with pytest.raises(ValidationError, match=words):
        Normalization(scale, offset)


def test_degenerate_extent_cannot_be_normalized():
    with pytest.raises(ValidationError, match="degenerate"):
        Normalization.fitting((1, 1, 1), (1, 1, 1))


def test_extent_beyond_the_float_range_cannot_be_normalized():
    with pytest.raises(ValidationError, match="float range"):
        Normalization.fitting((-1e308, 0, 0), (1e308, 1, 1))


def test_holes_leaving_the_frame_raise():
    stray = Profile(rect_loop(0, 0, 1, 1), (Loop((Circle((0.0, 0.5), 0.1),)),))
    with pytest.raises(ValidationError, match="leave their frame"):
        Sketch(blob(), (stray,), (1, 1))
