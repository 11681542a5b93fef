"""Property-based tests (hypothesis): construction only ever raises ValidationError, and
build_solid and check_part never raise, always giving either a valid part or a reason."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from recad_core.part import raster as rasters
from recad_core.part import recad_json
from recad_core.part.boxes import LIMIT, MIN_SIZE, RANGE_TOLERANCE, ExtrusionBox
from recad_core.part.curves import CHORD_TOLERANCE, Arc, Circle, Line, Loop, Profile
from recad_core.errors import RecadFileError, ValidationError
from recad_core.part.model import CADModel, Extrusion, Normalization
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import GRID, LoopSource, build_solid
from recad_core.geometry.validity import check_part

from helpers import rect_loop

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

weird_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1.2, 1.2),
    st.integers(-3, 3),
    st.sampled_from([None, "0.5", "abc", "", [1], {}, True]),
)
in_range = st.floats(-1.0, 1.0, allow_nan=False)
weird_vec = st.one_of(st.lists(weird_numbers, min_size=0, max_size=4), weird_numbers,
                      st.lists(in_range, min_size=3, max_size=3))
weird_direction = st.sampled_from(["x", "y", "z", "X", "w", "", None, 0, 1.5, ["x"], "xyz"])
weird_op = st.sampled_from(["union", "subtract", "add", "Union", "", None, 0, ("union",)])


# --- construction raises ValidationError or succeeds -------------------------------------

@settings(max_examples=300, **SETTINGS)
@given(weird_vec, weird_vec, weird_direction, weird_op)
def test_box_construction_raises_only_validation_error(lo, hi, direction, op):
    try:
        b = ExtrusionBox(lo, hi, direction, op)
    except ValidationError as exc:
        assert str(exc)
        return
    bound = LIMIT + RANGE_TOLERANCE
    assert all(math.isfinite(x) for x in b.min + b.max)
    assert (b.size >= MIN_SIZE).all()
    assert min(b.min) >= -bound and max(b.max) <= bound
    assert ExtrusionBox.from_dict(json.loads(json.dumps(b.to_dict()))) == b


@settings(max_examples=200, **SETTINGS)
@given(weird_vec, weird_vec, weird_vec, weird_numbers)
def test_curve_construction_raises_only_validation_error(p, q, r, radius):
    for make in (lambda: Line(p, q), lambda: Arc(p, q, r), lambda: Circle(p, radius),
                 lambda: Loop((Line(p, q), Line(q, p)))):
        try:
            curve = make()
        except ValidationError as exc:
            assert str(exc)
            continue
        pts = curve.polygon() if isinstance(curve, Loop) else curve.points()
        assert np.isfinite(pts).all()


@settings(max_examples=150, **SETTINGS)
@given(weird_numbers, weird_vec)
def test_normalization_raises_only_validation_error(scale, offset):
    try:
        n = Normalization(scale, offset)
    except ValidationError:
        return
    assert n.scale > 0 and len(n.offset) == 3


@settings(max_examples=150, **SETTINGS)
@given(st.sampled_from([(32, 32), (16, 16), (32, 31), (64, 64), (32,), (2, 32, 32)]),
       st.sampled_from([bool, np.uint8, np.int64, np.float64, object]),
       st.integers(0, 2**32 - 1), st.sampled_from([0, 1, 2, -1, 0.5, math.nan, None]),
       st.one_of(st.none(), st.tuples(weird_numbers, weird_numbers), weird_numbers))
def test_sketch_construction_raises_only_validation_error(shape, dtype, seed, odd, frame):
    arr = (np.random.default_rng(seed).random(shape) < 0.5).astype(dtype)
    if odd is not None or dtype is object:
        arr = arr.astype(object)
        arr.flat[0] = odd
    try:
        s = Sketch(arr) if frame is None else Sketch(arr, (), frame)
    except ValidationError:
        return
    assert s.raster.shape == (32, 32) and s.raster.dtype == bool and s.raster.any()


@settings(max_examples=60, **SETTINGS)
@given(st.integers(1, 300), st.integers(1, 300), st.floats(0, 1), st.integers(0, 2**32 - 1))
def test_raster_text_round_trip(h, w, density, seed):
    r = np.random.default_rng(seed).random((h, w)) < density
    np.testing.assert_array_equal(rasters.decode(json.loads(json.dumps(rasters.encode(r)))), r)


# --- arcs --------------------------------------------------------------------------------

@settings(max_examples=300, **SETTINGS)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(1e-3, 1e3), st.floats(-10, 10),
       st.floats(0.01, 0.99), st.booleans())
def test_arc_polygon_bounds_and_chord_error(cx, cy, r, a0, frac, ccw):
    # sweeps up to nearly a full turn, but never a chord longer than 1.5 (a frame's diagonal)
    max_sweep = 2 * math.pi if r <= 0.75 else 2 * math.asin(0.75 / r)
    sweep = frac * max_sweep * (1 if ccw else -1)
    assume(abs(sweep) * r > 1e-3)
    pts3 = [(cx + r * math.cos(a0 + t * sweep), cy + r * math.sin(a0 + t * sweep)) for t in (0, 0.5, 1)]
    try:
        arc = Arc(*pts3)
    except ValidationError:
        assume(False)  # numerically collinear
    c, rad = arc.circle()
    _, sw = arc.sweep()
    assume(abs(sw - sweep) < 1e-6)
    chain = np.vstack([arc.points(), [arc.end]])
    mids = (chain[:-1] + chain[1:]) / 2
    assert float(np.max(rad - np.linalg.norm(mids - c, axis=1))) <= CHORD_TOLERANCE * (1 + 1e-6) + 1e-12
    angles = [a0, a0 + sweep] + [k * math.pi / 2 for k in range(math.ceil(min(a0, a0 + sweep) / (math.pi / 2)),
                                                                  math.floor(max(a0, a0 + sweep) / (math.pi / 2)) + 1)]
    true = np.array([(cx + r * math.cos(a), cy + r * math.sin(a)) for a in angles])
    tol = 1e-9 * max(1.0, r)
    np.testing.assert_allclose(chain.min(axis=0), true.min(axis=0), atol=tol)
    np.testing.assert_allclose(chain.max(axis=0), true.max(axis=0), atol=tol)


# --- random models: build_solid never raises -----------------------------------------------

@st.composite
def box_numbers(draw, broken_one_in: int = 4):
    """Box corners, mostly valid; about one box in `broken_one_in` has an axis that is
    flat, too thin, inverted or out of range."""
    lo, hi = [], []
    # (sampled_from: hypothesis favours small integers, and would break the first axis often)
    broken_axis = draw(st.sampled_from([None] * (3 * broken_one_in - 3) + [0, 1, 2]))
    for axis in range(3):
        a, b = sorted((draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))))
        if b - a < 0.01:
            b = min(a + 0.1, 1.0)
            a = b - 0.1
        if axis == broken_axis:
            kind = draw(st.sampled_from(["flat", "thin", "thin enough", "inverted", "out", "just in"]))
            if kind == "flat":
                b = a
            elif kind == "thin":
                b = a + MIN_SIZE / 2
            elif kind == "thin enough":
                b = a + MIN_SIZE * 1.01
            elif kind == "inverted":
                a, b = b, a
            elif kind == "out":
                b = b + draw(st.floats(1e-5, 0.5))
            else:
                a, b = -1.0 - RANGE_TOLERANCE / 2, 1.0 + RANGE_TOLERANCE / 2
        lo.append(a)
        hi.append(b)
    return lo, hi


@st.composite
def raster_32(draw):
    kind = draw(st.sampled_from(["noise", "noise", "sparse noise", "rects", "rects", "empty", "full", "speck"]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    r = np.zeros((32, 32), bool)
    if kind == "noise":
        r = rng.random((32, 32)) < draw(st.floats(0.05, 0.95))
    elif kind == "sparse noise":
        r = rng.random((32, 32)) < 0.02
    elif kind == "rects":
        for _ in range(draw(st.integers(1, 4))):
            i0, j0 = draw(st.integers(0, 31)), draw(st.integers(0, 31))
            r[i0:i0 + draw(st.integers(1, 32)), j0:j0 + draw(st.integers(1, 32))] ^= True
    elif kind == "full":
        r[:] = True
    elif kind == "speck":
        r[draw(st.integers(0, 31)), draw(st.integers(0, 31))] = True
    return r


@st.composite
def sketches(draw):
    """A Sketch, or the ValidationError constructing it raised (an empty raster)."""
    kind = draw(st.sampled_from(["raster", "raster", "fine raster", "circle", "rects"]))
    try:
        if kind == "raster":
            return Sketch(draw(raster_32()))
        if kind == "fine raster":
            r = draw(raster_32())
            return Sketch.from_raster(np.repeat(np.repeat(r, 2, 0), 2, 1))
        if kind == "circle":
            rad = draw(st.floats(1e-3, 0.5))
            cx = draw(st.floats(rad, 1 - rad))
            cy = draw(st.floats(rad, 1 - rad))
            return Sketch.from_profiles([Profile(Loop((Circle((cx, cy), rad),)))], (1.0, 1.0))
        w, h = draw(st.sampled_from([(1.0, 1.0), (1.0, 0.25), (0.5, 1.0)]))
        profiles = []
        for _ in range(draw(st.integers(1, 3))):
            x0 = draw(st.floats(0, w * 0.99))
            x1 = draw(st.floats(x0 + w * 0.005, w))
            y0 = draw(st.floats(0, h * 0.99))
            y1 = draw(st.floats(y0 + h * 0.005, h))
            profiles.append(Profile(rect_loop(x0, y0, x1, y1)))
        return Sketch.from_profiles(profiles, (w, h), hi_resolution=draw(st.sampled_from([None, 64])))
    except ValidationError as exc:
        return exc


@st.composite
def models(draw):
    """A CADModel of 1-5 extrusions, or the ValidationError its construction raised."""
    extrusions = []
    for i in range(draw(st.integers(1, 5))):
        lo, hi = draw(box_numbers(broken_one_in=12))
        op = "union" if i == 0 else draw(st.sampled_from(["union", "subtract"]))
        sketch = draw(sketches())
        try:
            b = ExtrusionBox(lo, hi, draw(st.sampled_from("xyz")), op)
        except ValidationError as exc:
            return exc
        if isinstance(sketch, ValidationError):
            if draw(st.sampled_from([True, True, True, True, False])):
                sketch = Sketch(np.ones((32, 32), bool))  # keep most models buildable
            else:
                return sketch
        extrusions.append(Extrusion(b, sketch))
    return CADModel(tuple(extrusions))


def check_solid(model, solid):
    event(f"solid: {solid.reason or 'valid'}")
    if not solid.valid:
        assert isinstance(solid.reason, str) and solid.reason
        assert solid.manifold is None and solid.volume == 0.0
        return
    man = solid.manifold
    assert man.status().name == "NoError"
    assert not man.is_empty() and man.volume() > 0
    bb = np.asarray(man.bounding_box())
    assert (bb[:3] >= -1 - 1e-6).all() and (bb[3:] <= 1 + 1e-6).all()
    # only union boxes add material (their corners moved onto the grid: half a step, after
    # Clipper's rounding of 1e-8)
    unions = [e.box for e in model.extrusions if e.box.op.value == "union"]
    assert (bb[:3] >= np.min([b.min for b in unions], axis=0) - GRID).all()
    assert (bb[3:] <= np.max([b.max for b in unions], axis=0) + GRID).all()


@settings(max_examples=200, **SETTINGS)
@given(box_numbers(), st.sampled_from("xyz"), raster_32(), st.sampled_from(list(LoopSource)))
def test_single_extrusion_of_any_raster(numbers, direction, raster, source):
    try:
        model = CADModel((Extrusion(ExtrusionBox(*numbers, direction, "union"), Sketch(raster)),))
    except ValidationError as exc:
        assert not raster.any() or "box" in str(exc)
        return
    checked = check_part(model, source=source)
    solid = checked.solid
    check_solid(model, solid)
    if solid.valid:
        # pixels that touch only at a corner are joined, so one extrusion is never pinched
        assert checked.valid, (checked.reason, checked.detail)
        assert checked.mesh.is_watertight and checked.mesh.is_winding_consistent
        # a single prism: its volume is the section's area times the height, at most the
        # box's once its corners are on the grid
        b = model.extrusions[0].box
        assert solid.volume <= float(np.prod(b.size + 2 * GRID))


@settings(max_examples=150, **SETTINGS)
@given(models(), st.sampled_from(list(LoopSource)))
def test_random_models_build_or_give_a_reason(model, source):
    if isinstance(model, ValidationError):
        event("construction: ValidationError")
        assert str(model)
        return
    checked = check_part(model, source=source)
    check_solid(model, checked.solid)
    event(f"check: {checked.reason or 'valid'}")
    if checked.valid:
        assert checked.mesh.is_watertight and checked.mesh.is_winding_consistent
    else:
        # boxes drawn with shared coordinates can touch only along an edge (two cubes sharing
        # an edge): an edge of two solids, four faces
        assert checked.reason in {checked.solid.reason, "non-manifold edges"}, checked.reason


@settings(max_examples=40, **SETTINGS)
@given(models())
def test_random_models_survive_the_file_format(model):
    if isinstance(model, ValidationError):
        return
    back = recad_json.model_from_dict(json.loads(recad_json.dumps(model)))
    assert [e.box for e in back.extrusions] == [e.box for e in model.extrusions]
    for a, b in zip(back.extrusions, model.extrusions):
        np.testing.assert_array_equal(a.sketch.raster, b.sketch.raster)
        assert a.sketch.profiles == b.sketch.profiles and a.sketch.frame == b.sketch.frame
    assert build_solid(back).volume == build_solid(model).volume


# --- malformed files: only RecadFileError ----------------------------------------------

json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-5, 40), st.floats(allow_nan=True, allow_infinity=True),
              st.text(max_size=5)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=8,
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


@pytest.fixture(scope="module")
def valid_file_dict():
    outer = Loop((Line((0, 0), (1, 0)), Arc((1, 0), (0.9, 0.25), (1, 0.5)), Line((1, 0.5), (0, 0.5)),
                  Line((0, 0.5), (0, 0))))
    s1 = Sketch.from_profiles([Profile(outer, (Loop((Circle((0.3, 0.25), 0.1),)),))], (1.0, 0.5), 64)
    r = np.zeros((32, 32), bool)
    r[3:9, 4:20] = True
    m = CADModel((Extrusion(ExtrusionBox((-1, -1, -1), (1, 1, 1), "z", "union"), s1),
                  Extrusion(ExtrusionBox((-0.5, -1, 0), (0.5, 0.2, 1), "y", "subtract"), Sketch(r))),
                 Normalization(2.0, (1, 2, 3)), {"source": "test"}, "m")
    return json.loads(recad_json.dumps(m))


@settings(max_examples=150, **SETTINGS)
@given(data=st.data())
def test_mutated_files_load_or_raise_recad_file_error(tmp_path_factory, valid_file_dict, data):
    d = json.loads(json.dumps(valid_file_dict))
    paths = list(_paths(d))
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        value = data.draw(json_values)
        if not path:
            d = value
            break
        node = d
        try:
            for k in path[:-1]:
                node = node[k]
            if data.draw(st.booleans()) and isinstance(node, dict):
                node.pop(path[-1], None)
            else:
                node[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation moved this path
    f = tmp_path_factory.mktemp("fuzz") / "m.recad.json"
    f.write_text(json.dumps(d), encoding="utf-8")
    try:
        model = recad_json.load(f)
    except RecadFileError as exc:
        event("load: RecadFileError")
        assert str(f) in str(exc)
        return
    check_solid(model, build_solid(model))
