"""Specifications of the procedural generator (`recad_core.data.synth`, `recad data synth`):
determinism, the sketch families' and assembly patterns' contracts, the validity of every
generated part, realism against the DeepCAD sample, duplicate detection, splits and errors.

"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from manifold3d import CrossSection, FillRule, OpType

from recad_core.part import recad_json
from recad_core.part.boxes import Direction, ExtrusionBox, Op
from recad_core.part.curves import Circle
from recad_core.data.dataset import compare_stats, dataset_stats, format_comparison
from recad_core.part.dedup import QUANT_BITS, model_key
from recad_core.errors import ValidationError
from recad_core.part.model import CADModel, Extrusion, Normalization
from recad_core.data.normalize import normalized_model
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import build_solid, extrusion_solid, unit_cross_section
from recad_core.data.synth import families as fam
from recad_core.data.synth.generate import _split_names, synth_model, synthesize
from recad_core.data.synth.patterns import PATTERNS
from recad_core.geometry.validity import check_part

from helpers import box, full_sketch, shoelace

SUFFIX = recad_json.SUFFIX
SAMPLES = Path(__file__).resolve().parents[2] / "shared" / "data" / "deepcad_samples"
HYPOTHESIS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
#: Extrusions the patterns draw themselves (not from a sketch family).
PATTERN_OWN_SKETCHES = {"gusset", "t_slot", "keyway"}
#: A cut must remove at least this share of its own prism (the generator's own threshold).
MIN_CUT_SHARE = 1e-3


# --- helpers ------------------------------------------------------------------------------

def _files(root: Path) -> dict[str, bytes]:
    """Every file under root (relative posix path -> bytes)."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _model_files(root: Path) -> dict[str, bytes]:
    return {k: v for k, v in _files(root).items() if k.endswith(SUFFIX)}


def _differing(a: dict[str, bytes], b: dict[str, bytes]) -> list[str]:
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


def _index(name: str) -> int:
    return int(Path(name).name[: -len(SUFFIX)])


def _pieces(solid) -> int:
    return len(solid.decompose())


def _prism(ext: Extrusion):
    return extrusion_solid(ext.box, unit_cross_section(ext.sketch))


def _without(model: CADModel, j: int) -> CADModel:
    return CADModel(model.extrusions[:j] + model.extrusions[j + 1:], model.normalization)


def _floating_unions(model: CADModel) -> list[int]:
    """Unions (after the first extrusion) that touch none of the material built before them."""
    solid, floating = None, []
    for j, ext in enumerate(model.extrusions):
        prism = _prism(ext)
        if solid is None:
            solid = prism
            continue
        if ext.box.op is Op.UNION:
            merged = solid + prism
            if _pieces(merged) == _pieces(solid) + _pieces(prism):
                floating.append(j)
            solid = merged
        else:
            solid = solid - prism
    return floating


def _ineffective_cuts(model: CADModel, full_volume: float) -> list[tuple[int, float]]:
    """Cuts whose removal from the finished model changes its volume by less than
    MIN_CUT_SHARE of the cut's prism: (index, share removed)."""
    out = []
    for j, ext in enumerate(model.extrusions):
        if ext.box.op is not Op.SUBTRACT:
            continue
        without = build_solid(_without(model, j))
        assert without.valid, (model.id, j, without.reason)
        share = (without.volume - full_volume) / _prism(ext).volume()
        if share < MIN_CUT_SHARE:
            out.append((j, share))
    return out


@pytest.fixture(scope="module")
def seed0_models() -> list[CADModel]:
    """synth_model(0, i) for the first 400 indices (shared by several tests)."""
    return [synth_model(0, i) for i in range(400)]


# --- 1. determinism -----------------------------------------------------------------------

COUNT = 30


def test_synthesize_twice_with_the_same_seed_gives_byte_identical_files(tmp_path: Path) -> None:
    a = synthesize(COUNT, 5, tmp_path / "a", progress=False)
    b = synthesize(COUNT, 5, tmp_path / "b", progress=False)
    files_a, files_b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert len(_model_files(tmp_path / "a")) == COUNT
    assert "synth_report.json" in files_a
    assert _differing(files_a, files_b) == []
    assert a == b


def test_synthesize_with_one_or_two_workers_gives_byte_identical_files(tmp_path: Path) -> None:
    # with a split, the order results arrive in decides which split each model lands in
    for name, split in (("plain", None), ("split", (0.6, 0.2, 0.2))):
        one = synthesize(COUNT, 11, tmp_path / name / "one", workers=1, split=split, progress=False)
        two = synthesize(COUNT, 11, tmp_path / name / "two", workers=2, split=split, progress=False)
        assert len(_model_files(tmp_path / name / "two")) == COUNT
        assert _differing(_files(tmp_path / name / "one"), _files(tmp_path / name / "two")) == [], name
        assert one == two


def test_a_different_seed_gives_different_models(tmp_path: Path) -> None:
    synthesize(COUNT, 5, tmp_path / "a", progress=False)
    synthesize(COUNT, 6, tmp_path / "b", progress=False)
    keys_a = {model_key(recad_json.load(tmp_path / "a" / f)) for f in _model_files(tmp_path / "a")}
    keys_b = {model_key(recad_json.load(tmp_path / "b" / f)) for f in _model_files(tmp_path / "b")}
    assert len(keys_a) == len(keys_b) == COUNT
    # plain rectangular plates of one aspect bin can coincide across seeds, but not most parts
    assert len(keys_a & keys_b) <= COUNT // 3, f"{len(keys_a & keys_b)} of {COUNT} parts shared"


def test_model_index_is_the_same_whatever_the_count(tmp_path: Path) -> None:
    synthesize(8, 21, tmp_path / "few", progress=False)
    synthesize(COUNT, 21, tmp_path / "many", progress=False)
    few, many = _model_files(tmp_path / "few"), _model_files(tmp_path / "many")
    assert len(few) == 8 and set(few) <= set(many)
    assert [k for k in few if few[k] != many[k]] == []
    for name, data in many.items():
        i = _index(name)
        model = synth_model(21, i)
        assert recad_json.dumps(model).encode() == data, name
        assert model.id == f"{i:07d}"
        assert model.provenance["seed"] == 21 and model.provenance["index"] == i


def test_synth_model_is_deterministic_per_seed_and_index() -> None:
    for i in range(10):
        assert recad_json.dumps(synth_model(3, i)) == recad_json.dumps(synth_model(3, i))
    assert recad_json.dumps(synth_model(3, 0)) != recad_json.dumps(synth_model(3, 1))


# --- 2. sketch families -------------------------------------------------------------------

FAMILY_NAMES = sorted(fam.ALL)
#: Up to this face aspect (long / short) a family's 32x32 raster must show some material.
RASTER_ASPECT = 8.0


def test_the_family_tables() -> None:
    assert len(fam.ALL) == 14
    assert set(fam.ALL) == set(fam.PLATE) | set(fam.ROUND)
    for table in (fam.PLATE, fam.ROUND):
        assert all(weight > 0 and callable(f) for f, weight in table.values())


@st.composite
def faces(draw) -> tuple[float, float]:
    """A face w x h: the long side in 0.2..50, the aspect from square to 1:20."""
    long = draw(st.floats(0.2, 50.0))
    aspect = draw(st.one_of(st.just(1.0), st.floats(1.0, RASTER_ASPECT), st.floats(RASTER_ASPECT, 20.0),
                            st.just(20.0)))
    w, h = long, long / aspect
    return (h, w) if draw(st.booleans()) else (w, h)


@pytest.mark.parametrize("name", FAMILY_NAMES)
@settings(max_examples=40, **HYPOTHESIS)
@given(seed=st.integers(0, 2**32 - 1), face=faces())
def test_family_profiles_lie_in_their_face_and_make_a_sketch(name: str, seed: int, face) -> None:
    w, h = face
    family = fam.ALL[name][0]
    profiles = family(np.random.default_rng(seed), w, h)
    assert profiles, "no profiles"
    again = family(np.random.default_rng(seed), w, h)
    assert [p.to_dict() for p in again] == [p.to_dict() for p in profiles], "not deterministic per rng"
    tol = 1e-9 * max(w, h)
    pts = np.concatenate([poly for p in profiles for poly in p.polygons()])
    assert pts.min() >= -tol and pts[:, 0].max() <= w + tol and pts[:, 1].max() <= h + tol, \
        f"profiles span {pts.min(axis=0)}..{pts.max(axis=0)}, face {w} x {h}"
    for loop in (loop for p in profiles for loop in p.loops()):
        if isinstance(loop.curves[0], Circle):  # a circle's true extent, not its polygon's
            (cx, cy), r = loop.curves[0].center, loop.curves[0].radius
            assert cx - r >= -tol and cy - r >= -tol and cx + r <= w + tol and cy + r <= h + tol
    side = max(w, h)
    local = [p.transformed((1.0 / side, 1.0 / side), (0.0, 0.0)) for p in profiles]
    sketch = Sketch.from_profiles(local, (w / side, h / side))
    area = unit_cross_section(sketch).area()
    assert 0.0 < area <= 1.0 + 1e-9
    if side / min(w, h) <= RASTER_ASPECT:
        assert sketch.raster.any(), "empty 32x32 raster"


def _region_problems(profiles, w: float, h: float) -> list[str]:
    """Holes must lie inside their outer loop, holes and regions must not overlap: then the
    even-odd area is exactly outer minus holes, summed over the regions."""
    problems = []
    eps = 1e-9 * w * h
    for k, p in enumerate(profiles):
        outer = CrossSection([p.outer.polygon()])
        for m, hole in enumerate(p.holes):
            outside = (CrossSection([hole.polygon()]) - outer).area()
            if outside > eps:
                problems.append(f"profile {k} hole {m}: {outside:g} of its area is outside the outer loop")
    expected = sum(abs(shoelace(p.outer.polygon())) - sum(abs(shoelace(q.polygon())) for q in p.holes)
                   for p in profiles)
    got = CrossSection.batch_boolean([CrossSection(p.polygons(), FillRule.EvenOdd) for p in profiles],
                                     OpType.Add).area()
    if abs(got - expected) > 1e-6 * w * h:
        problems.append(f"even-odd area {got:g} != outer minus holes {expected:g}")
    return problems


@pytest.mark.parametrize("name", FAMILY_NAMES)
def test_family_holes_lie_inside_their_outer_loop_and_do_not_overlap(name: str) -> None:
    family = fam.ALL[name][0]
    draws = np.random.default_rng([7, FAMILY_NAMES.index(name)])
    for trial in range(60):
        w = float(np.exp(draws.uniform(np.log(0.2), np.log(50))))
        h = w if trial % 3 == 0 else w / float(np.exp(draws.uniform(0, np.log(8))))
        seed = int(draws.integers(2**32))
        problems = _region_problems(family(np.random.default_rng(seed), w, h), w, h)
        assert problems == [], (seed, w, h)


def test_hole_grid_plate_square_holes_stay_inside_a_rounded_outline() -> None:
    # a 1 x 1 grid, square hole of half-extents 4.44 x 2.97, corner radius 4.40 on a 10 x 10 face
    profiles = fam.hole_grid_plate(np.random.default_rng(146872), 10.0, 10.0)
    assert _region_problems(profiles, 10.0, 10.0) == []


# --- 3. assembly patterns and generated parts --------------------------------------------

MAX_EXTRUSIONS = (1, 2, 3, 6)


def _pattern_cases():
    """Every pattern at every tested max_extrusions; only `prism` makes one-extrusion parts
    (synth_model never asks the others for fewer than two)."""
    for name in PATTERNS:
        for n in MAX_EXTRUSIONS:
            if n > 1 or name == "prism":
                yield pytest.param(name, n, id=f"{name}-{n}")


@pytest.mark.parametrize("name,n_max", list(_pattern_cases()))
def test_pattern_normalizes_to_at_most_max_extrusions(name: str, n_max: int) -> None:
    pattern = PATTERNS[name][0]
    normalized = 0
    for seed in range(40):
        extrusions, families = pattern(np.random.default_rng(seed), n_max)
        assert len(families) == len(extrusions) >= 1
        assert set(families) <= set(fam.ALL) | PATTERN_OWN_SKETCHES
        try:
            model = normalized_model(extrusions, {}, "x")
        except ValidationError:
            continue
        normalized += 1
        assert len(model) <= n_max, f"seed {seed}: {len(model)} extrusions"
    assert normalized >= 30, f"only {normalized} of 40 draws normalize"


def test_pattern_table() -> None:
    assert len(PATTERNS) == 10
    assert all(weight > 0 and callable(f) for f, weight in PATTERNS.values())


def test_generated_parts_are_valid_watertight_and_normalized(seed0_models) -> None:
    ops, axes = set(), set()
    for model in seed0_models[:60]:
        checked = check_part(model)
        assert checked.valid, (model.id, checked.reason, checked.detail)
        solid = checked.solid
        if "multi_region" not in model.provenance["families"]:
            assert _pieces(solid.manifold) == 1, model.id
        for ext in model.extrusions:
            ops.add(ext.box.op)
            axes.add(ext.box.direction)
            assert min(ext.box.min) >= -1.0 and max(ext.box.max) <= 1.0, (model.id, ext.box)
            assert ext.sketch.profiles, "a generated sketch keeps its vector profiles"
            fw, fh = ext.sketch.frame  # isotropic: the face's aspect, longer side 1
            u0, u1, v0, v1 = ext.box.face_bounds
            assert max(fw, fh) == pytest.approx(1.0) and fw / fh == pytest.approx((u1 - u0) / (v1 - v0))
        # the normalization fits the union boxes: centred, the longest side onto [-1, 1]
        unions = [e.box for e in model.extrusions if e.box.op is Op.UNION]
        lo, hi = np.min([b.min for b in unions], axis=0), np.max([b.max for b in unions], axis=0)
        assert (hi - lo).max() == pytest.approx(2.0) and np.allclose((lo + hi) / 2, 0.0, atol=1e-9)
    assert ops == set(Op) and axes == set(Direction)


def test_every_cut_removes_volume_and_every_union_touches_the_part(seed0_models) -> None:
    cuts = 0
    for model in seed0_models[:120]:
        full = build_solid(model)
        assert full.valid, model.id
        cuts += sum(e.box.op is Op.SUBTRACT for e in model.extrusions)
        assert _ineffective_cuts(model, full.volume) == [], model.id
        assert _floating_unions(model) == [], model.id
    assert cuts >= 10  # the check saw cuts at all


def test_no_cut_is_swallowed_by_a_later_cut() -> None:
    # seed 0 parts found by scanning 3000 indices (pocket_cut, cross_hole x 3)
    for i in (2293, 2566, 2820, 2935):
        model = synth_model(0, i)
        assert _ineffective_cuts(model, build_solid(model).volume) == [], (i, model.provenance["pattern"])


def test_unions_touch_the_part_even_when_a_sketch_is_several_regions() -> None:
    # seed 0 parts with a multi_region table top / plate (found by scanning 4000 indices)
    for i in (908, 978, 1185, 1259, 2275, 2477, 3924):
        model = synth_model(0, i)
        assert _floating_unions(model) == [], (i, model.provenance["pattern"], model.provenance["families"])


def test_provenance_names_every_pattern_and_most_families(seed0_models) -> None:
    patterns, families = set(), set()
    for i, model in enumerate(seed0_models):
        prov = model.provenance
        assert prov["source"] == "synth" and prov["seed"] == 0 and prov["index"] == i
        assert model.id == f"{i:07d}"
        assert prov["pattern"] in PATTERNS
        # one family name per drawn extrusion; cuts left outside the cube are dropped and counted
        assert len(prov["families"]) == len(model) + prov.get("dropped_cuts_outside", 0)
        patterns.add(prov["pattern"])
        families.update(prov["families"])
    assert patterns == set(PATTERNS)
    assert len(families & set(fam.ALL)) >= 12, sorted(families)
    assert families <= set(fam.ALL) | PATTERN_OWN_SKETCHES


@pytest.mark.parametrize("n_max", [1, 2, 3, 6])
def test_synth_model_respects_max_extrusions(n_max: int) -> None:
    lengths = set()
    for i in range(60):
        model = synth_model(1, i, n_max)
        assert 1 <= len(model) <= n_max, (i, len(model))
        lengths.add(len(model))
    assert max(lengths) == n_max or n_max > 3  # the cap is reached, not just never approached


def test_synthesize_with_single_extrusion_parts(tmp_path: Path) -> None:
    report = synthesize(COUNT, 0, tmp_path, max_extrusions=1, progress=False)
    assert report["count"] == COUNT
    assert all(len(recad_json.load(tmp_path / f)) == 1 for f in _model_files(tmp_path))


# --- 4. statistics against the DeepCAD sample ---------------------------------------------

@pytest.fixture(scope="module")
def real_and_synth_stats(tmp_path_factory) -> tuple[dict, dict, float]:
    if not SAMPLES.is_dir():
        pytest.skip(f"the DeepCAD samples are not at {SAMPLES}")
    root = tmp_path_factory.mktemp("stats")
    start = time.perf_counter()
    from recad_core.data.deepcad import import_deepcad
    import_deepcad(SAMPLES, root / "real", check_bbox=False)
    report = synthesize(1000, 0, root / "synth", workers=2, progress=False)
    assert report["count"] == 1000
    real, synth = dataset_stats(root / "real"), dataset_stats(root / "synth")
    return real, synth, time.perf_counter() - start


#: Synthetic parts are built to hold together (the training data for one-piece generation), so
#: their one-piece shares are held to "at least the real share", not to the 10-point band.
ONE_PIECE = "one-piece solids"


def test_synthetic_statistics_are_within_ten_points_of_the_real_sample(real_and_synth_stats) -> None:
    real, synth, seconds = real_and_synth_stats
    print(f"import + synthesize 1000 + two dataset_stats: {seconds:.1f} s")
    assert real["models"] > 0 and synth["models"] == 1000 and not synth["unreadable"]
    comparison = compare_stats(real, synth, 0.10)
    compared = [r for r in comparison["rows"] if r["difference"] is not None and r["quantity"] != ONE_PIECE]
    assert len(compared) >= 20
    failing = [r for r in compared if not r["within"]]
    assert not failing, \
        "bins off by more than 10 points:\n" + "\n".join(
            f"  {r['quantity']} / {r['bin']}: real {r['reference']:.3f}, synth {r['other']:.3f}" for r in failing) \
        + "\n" + format_comparison(comparison)


def test_synthetic_parts_are_one_piece_at_least_as_often_as_real_ones(real_and_synth_stats) -> None:
    real, synth, _ = real_and_synth_stats
    for shares in (lambda s: s["one_piece"], lambda s: s["one_piece"]["multi_extrusion"]):
        assert shares(synth)["share"] >= shares(real)["share"]


# --- 5. duplicate detection ---------------------------------------------------------------

STEP = 2.0 / ((1 << QUANT_BITS) - 1)  # one quantization level, in normalized units


def _level(k: int) -> float:
    """The centre of quantization level k (farthest from both rounding edges)."""
    return -1.0 + k * STEP


def _raster_sketch(flip: tuple[int, int] | None = None) -> Sketch:
    image = np.zeros((32, 32), bool)
    image[8:24, 4:20] = True
    if flip:
        image[flip] = ~image[flip]
    return Sketch(image)


def _two_step_model(lo=(10, 12, 14), hi=(50, 52, 54), *, direction="z", second_op="subtract",
                    flip=None, jitter=(0.0,) * 6, **kw) -> CADModel:
    """A full-sketch union box at quantization-level centres, then a raster-sketch second step."""
    lo_v = [_level(k) + d for k, d in zip(lo, jitter[:3])]
    hi_v = [_level(k) + d for k, d in zip(hi, jitter[3:])]
    first = Extrusion(ExtrusionBox(lo_v, hi_v, direction, "union"), full_sketch())
    second = Extrusion(box((_level(20), _level(20), _level(20)), (_level(40), _level(40), _level(60)),
                           "z", second_op), _raster_sketch(flip))
    return CADModel((first, second), **kw)


def test_model_key_survives_a_json_round_trip(seed0_models) -> None:
    for model in seed0_models[:60]:
        back = recad_json.model_from_dict(json.loads(recad_json.dumps(model)))
        assert model_key(back) == model_key(model), model.id


def test_model_key_ignores_differences_below_the_quantization() -> None:
    base = model_key(_two_step_model())
    rng = np.random.default_rng(0)
    for _ in range(20):
        jitter = tuple(rng.uniform(-0.45, 0.45, 6) * STEP)
        assert model_key(_two_step_model(jitter=jitter)) == base, jitter
    # and the key is the part's identity, not where it came from or how big it was
    other = _two_step_model(normalization=Normalization(3.5, (1.0, 2.0, 3.0)), provenance={"source": "x"},
                            id="another")
    assert model_key(other) == base


def test_model_key_changes_when_a_box_moves_by_more_than_one_step() -> None:
    base = model_key(_two_step_model())
    for coordinate in range(6):
        for sign in (-1.0, 1.0):
            jitter = [0.0] * 6
            jitter[coordinate] = sign * 1.05 * STEP
            assert model_key(_two_step_model(jitter=tuple(jitter))) != base, (coordinate, sign)


def test_model_key_changes_with_op_direction_raster_or_order() -> None:
    base = model_key(_two_step_model())
    assert model_key(_two_step_model(second_op="union")) != base
    for direction in ("x", "y"):
        assert model_key(_two_step_model(direction=direction)) != base, direction
    for pixel in ((0, 0), (31, 31), (16, 10), (8, 4), (23, 19)):
        assert model_key(_two_step_model(flip=pixel)) != base, pixel
    a, b = _two_step_model(second_op="union").extrusions
    assert model_key(CADModel((a, b))) != model_key(CADModel((b, a)))


def test_synthesize_drops_duplicates_in_index_order(tmp_path: Path, seed0_models) -> None:
    report = synthesize(300, 0, tmp_path, progress=False)
    assert json.loads((tmp_path / "synth_report.json").read_text()) == report
    assert report["count"] == 300 and report["seed"] == 0 and report["max_extrusions"] == 6
    assert report["drawn"] == report["count"] + report["duplicates_dropped"]
    files = _model_files(tmp_path)
    keys = [model_key(recad_json.load(tmp_path / f)) for f in files]
    assert len(files) == 300 and len(set(keys)) == 300
    # exactly the first occurrence of every key among the drawn indices is written
    assert report["drawn"] <= len(seed0_models)
    first, seen = [], set()
    for model in seed0_models[: report["drawn"]]:
        key = model_key(model)
        if key not in seen:
            seen.add(key)
            first.append(model.provenance["index"])
    assert sorted(_index(f) for f in files) == first


# --- 6. splits ----------------------------------------------------------------------------

@pytest.mark.parametrize("fractions,expected", [
    ((0.5, 0.25, 0.25), {"train": 10, "val": 5, "test": 5}),
    ((0.8, 0.2, 0.0), {"train": 16, "val": 4, "test": 0}),
    ((0.0, 0.0, 1.0), {"train": 0, "val": 0, "test": 20}),
])
def test_split_writes_train_val_test_folders_with_the_right_counts(tmp_path: Path, fractions, expected) -> None:
    report = synthesize(20, 4, tmp_path, split=fractions, progress=False)
    assert report["splits"] == expected
    if fractions == (0.5, 0.25, 0.25):  # a seeded shuffle cut by the fractions, not index order
        train = sorted(_index(p.name) for p in (tmp_path / "train").glob(f"*{SUFFIX}"))
        assert train != sorted(_index(p.name) for p in tmp_path.rglob(f"*{SUFFIX}"))[:10]
    files = _model_files(tmp_path)
    assert len(files) == 20
    assert {f.split("/")[0] for f in files} <= {"train", "val", "test"}  # nothing at the top level
    counts = {name: sum(f.startswith(name + "/") for f in files) for name in expected}
    assert counts == expected
    owner: dict[str, str] = {}
    for f, data in files.items():
        key = model_key(recad_json.load(tmp_path / f))
        assert key not in owner, f"{f} duplicates {owner[key]}"
        owner[key] = f
        # splitting does not change what model an index is
        assert data == recad_json.dumps(synth_model(4, _index(f))).encode(), f


@pytest.mark.parametrize("fractions", [(0.5, 0.5), (0.6, 0.6, -0.2), (0.3, 0.3, 0.3), (0.5, 0.25, 0.25, 0.0),
                                       (math.nan, 0.5, 0.5), (0.9, 0.1, 0.1)])
def test_bad_split_fractions_raise_before_writing(tmp_path: Path, fractions) -> None:
    with pytest.raises(ValueError):
        synthesize(5, 0, tmp_path / "out", split=fractions, progress=False)
    assert not (tmp_path / "out").exists()


def test_accepted_split_fractions_place_every_model() -> None:
    try:
        names = _split_names((0.5, 0.25, 0.24999), 100_000, 0)
    except ValueError:
        return  # rejecting such fractions would be a fix as well
    assert None not in names, f"{names.count(None)} models without a split"


# --- 7. errors ----------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs", [{"count": 0}, {"count": -3}, {"max_extrusions": 0}, {"max_extrusions": -1}])
def test_count_and_max_extrusions_below_one_raise(tmp_path: Path, kwargs) -> None:
    args = {"count": 5, "seed": 0, "out": tmp_path / "out", "progress": False, **kwargs}
    with pytest.raises(ValueError):
        synthesize(**args)
    assert not (tmp_path / "out").exists()
