"""The DeepCAD importer: DeepCAD's semantics on small hand-made files, and the
bounding-box agreement on the real files in ../shared (skipped where that folder is absent)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from recad_core.part import recad_json
from recad_core.part.boxes import Direction, Op
from recad_core.part.curves import Arc, Circle, Line
from recad_core.data.deepcad import import_deepcad, import_model
from recad_core.errors import ImportSkip, RecadFileError
from recad_core.geometry.solid import GRID, build_solid
from recad_core.geometry.validity import check_part

SAMPLES = Path(__file__).resolve().parents[2] / "shared" / "data" / "deepcad_samples"


def _p(x, y, z=0.0):
    return {"x": x, "y": y, "z": z}


def _transform(normal=(0, 0, 1), x_axis=(1, 0, 0), y_axis=(0, 1, 0), origin=(0, 0, 0)):
    return {"origin": _p(*origin), "x_axis": _p(*x_axis), "y_axis": _p(*y_axis), "z_axis": _p(*normal)}


def _rect_loop(x0, y0, x1, y1, is_outer=True):
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    curves = [{"type": "Line3D", "start_point": _p(*corners[i]), "end_point": _p(*corners[(i + 1) % 4]),
               "curve": f"L{i}"} for i in range(4)]
    return {"is_outer": is_outer, "profile_curves": curves}


def _circle_loop(cx, cy, r, is_outer=True):
    return {"is_outer": is_outer, "profile_curves": [
        {"type": "Circle3D", "center_point": _p(cx, cy), "radius": r, "normal": _p(0, 0, 1), "curve": "C"}]}


def _extrude(profiles, op="NewBodyFeatureOperation", extent="OneSideFeatureExtentType", d1=1.0, d2=0.0):
    return {"type": "ExtrudeFeature", "name": "Extrude", "operation": op, "extent_type": extent,
            "start_extent": {"type": "ProfilePlaneStartDefinition"},
            "extent_one": {"distance": {"value": d1}}, "extent_two": {"distance": {"value": d2}},
            "profiles": [{"sketch": s, "profile": p} for s, p in profiles]}


def _file(sketches: dict, extrudes: list, bbox=((0, 0, 0), (1, 1, 1))) -> dict:
    entities = {}
    sequence = []
    for name, (transform, profiles) in sketches.items():
        entities[name] = {"type": "Sketch", "name": name, "transform": transform, "reference_plane": {},
                          "profiles": {k: {"loops": loops, "properties": {}} for k, loops in profiles.items()}}
        sequence.append({"type": "Sketch", "entity": name})
    for i, ext in enumerate(extrudes):
        entities[f"E{i}"] = ext
        sequence.append({"type": "ExtrudeFeature", "entity": f"E{i}"})
    return {"entities": entities, "sequence": sequence,
            "properties": {"bounding_box": {"min_point": _p(*bbox[0]), "max_point": _p(*bbox[1])}}}


def _source_bounds(model):
    b = build_solid(model).manifold.bounding_box()
    return model.normalization.to_source(np.array(b[:3])), model.normalization.to_source(np.array(b[3:]))


def test_one_side_extrusion_runs_along_the_plane_normal_in_source_units():
    data = _file({"S": (_transform(), {"P": [_rect_loop(0, 0, 4, 2)]})}, [_extrude([("S", "P")], d1=1.5)])
    model = import_model(data, "m")
    lo, hi = _source_bounds(model)
    np.testing.assert_allclose(lo, [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(hi, [4, 2, 1.5], atol=1e-9)
    # normalized: longest side spans [-1, 1], centred
    np.testing.assert_allclose(model.extrusions[0].box.min, [-1, -0.5, -0.375])
    np.testing.assert_allclose(model.extrusions[0].box.max, [1, 0.5, 0.375])


def test_negative_extent_and_flipped_normal_extrude_the_other_way():
    # the plane's normal is -y at y = 2; a negative distance goes along +y
    plane = _transform(normal=(0, -1, 0), x_axis=(1, 0, 0), y_axis=(0, 0, 1), origin=(0, 2, 0))
    data = _file({"S": (plane, {"P": [_rect_loop(0, 0, 1, 1)]})}, [_extrude([("S", "P")], d1=-0.5)])
    model = import_model(data)
    assert model.extrusions[0].box.direction is Direction.Y
    lo, hi = _source_bounds(model)
    np.testing.assert_allclose(lo, [0, 2, 0], atol=1e-9)
    np.testing.assert_allclose(hi, [1, 2.5, 1], atol=1e-9)


@pytest.mark.parametrize("extent, d1, d2, z_range", [
    ("SymmetricFeatureExtentType", 0.5, 0.0, (-0.5, 0.5)),  # DeepCAD: extent_one to each side
    ("TwoSidesFeatureExtentType", 0.5, 0.25, (-0.25, 0.5)),
])
def test_symmetric_and_two_sided_extents(extent, d1, d2, z_range):
    data = _file({"S": (_transform(), {"P": [_rect_loop(0, 0, 2, 2)]})},
                 [_extrude([("S", "P")], extent=extent, d1=d1, d2=d2)])
    lo, hi = _source_bounds(import_model(data))
    assert (lo[2], hi[2]) == pytest.approx(z_range, abs=1e-9)


def test_cut_becomes_subtract_and_holes_stay_circles():
    sketches = {"S": (_transform(), {"P": [_rect_loop(0, 0, 2, 2)]}),
                "T": (_transform(origin=(0, 0, 1)), {"Q": [_circle_loop(1, 1, 0.5)]})}
    data = _file(sketches, [_extrude([("S", "P")], d1=1.0),
                            _extrude([("T", "Q")], op="CutFeatureOperation", d1=-1.0)])
    model = import_model(data)
    assert [e.box.op for e in model.extrusions] == [Op.UNION, Op.SUBTRACT]
    (curve,) = model.extrusions[1].sketch.profiles[0].outer.curves
    assert isinstance(curve, Circle)
    volume = build_solid(model).volume * model.normalization.scale ** 3
    assert volume == pytest.approx(4.0 - math.pi * 0.25, rel=2e-3)


def test_all_profiles_of_one_sketch_form_one_box_and_arcs_are_kept():
    arc_loop = {"is_outer": True, "profile_curves": [
        {"type": "Line3D", "start_point": _p(3, 0), "end_point": _p(5, 0)},
        {"type": "Arc3D", "start_point": _p(5, 0), "end_point": _p(3, 0), "center_point": _p(4, 0),
         "radius": 1.0, "start_angle": 0.0, "end_angle": math.pi, "reference_vector": _p(1, 0),
         "normal": _p(0, 0, 1)}]}
    data = _file({"S": (_transform(), {"A": [_rect_loop(0, 0, 2, 1)], "B": [arc_loop]})},
                 [_extrude([("S", "A"), ("S", "B")])])
    model = import_model(data)
    assert len(model.extrusions) == 1
    kinds = {type(c) for p in model.extrusions[0].sketch.profiles for c in p.outer.curves}
    assert kinds == {Line, Arc}
    lo, hi = _source_bounds(model)
    # the arc bulges to y = 1 (counter-clockwise), up to the solid's vertex grid in source units
    np.testing.assert_allclose(hi[:2], [5, 1], atol=GRID * model.normalization.scale)


def test_cut_reaching_outside_the_part_is_clipped_to_the_normalized_cube():
    sketches = {"S": (_transform(), {"P": [_rect_loop(0, 0, 2, 2)]}),
                "T": (_transform(origin=(0, 0, 1)), {"Q": [_rect_loop(1, -5, 9, 9)]})}
    data = _file(sketches, [_extrude([("S", "P")], d1=1.0),
                            _extrude([("T", "Q")], op="CutFeatureOperation", d1=-10.0)])
    model = import_model(data)
    box = model.extrusions[1].box
    assert min(box.min) >= -1.0 and max(box.max) <= 1.0
    lo, hi = _source_bounds(model)
    np.testing.assert_allclose(hi, [1, 2, 1], atol=1e-6)


@pytest.mark.parametrize("data, reason", [
    (_file({"S": (_transform(normal=(0, 0.6, 0.8), y_axis=(0, 0.8, -0.6)), {"P": [_rect_loop(0, 0, 1, 1)]})},
           [_extrude([("S", "P")])]), "non-axis-aligned sketch plane"),
    (_file({"S": (_transform(), {"P": [_rect_loop(0, 0, 1, 1)]})},
           [_extrude([("S", "P")]), _extrude([("S", "P")], op="IntersectFeatureOperation")]),
     "unsupported operation: intersect"),
    (_file({"S": (_transform(), {"P": [_rect_loop(0, 0, 1, 1)]})}, []), "no extrusion"),
    ({"entities": {}}, "malformed file"),
])
def test_unrepresentable_models_are_skipped_with_a_reason(data, reason):
    with pytest.raises(ImportSkip) as info:
        import_model(data)
    assert info.value.reason == reason


def _good():
    return _file({"S": (_transform(), {"P": [_rect_loop(0, 0, 1, 1), _circle_loop(0.5, 0.5, 0.2, False)]})},
                 [_extrude([("S", "P")])])


def _with(path: str, value=None, drop: bool = False) -> dict:
    """The good file with one field (a dotted path; numbers index lists) set or dropped."""
    data = _good()
    *head, last = [int(k) if k.isdigit() else k for k in path.split(".")]
    node = data
    for key in head:
        node = node[key]
    if drop:
        del node[last]
    else:
        node[last] = value
    return data


@pytest.mark.parametrize("path, value, drop, words", [
    ("sequence", None, True, "the file: missing 'sequence'"),
    ("sequence", {"a": 1}, False, "sequence: expected a list, got an object"),
    ("sequence.1", 7, False, "sequence[1]: expected an object, got a number 7"),
    ("sequence.1.entity", ["E0"], False, "sequence[1].entity: expected a string"),
    ("sequence.1.entity", "E9", False, "entities: missing 'E9'"),
    ("entities.E0.operation", 3, False, "entities.E0.operation: expected a string, got a number 3"),
    ("entities.E0.profiles.0.profile", "Q", False, "entities.S.profiles: missing 'Q'"),
    ("entities.E0.extent_one.distance.value", float("nan"), False,
     "entities.E0.extent_one.distance.value: expected a finite number, got nan"),
    ("entities.E0.extent_one.distance.value", 10 ** 400, False, "extent_one.distance.value: expected a finite number"),
    ("entities.E0.extent_one", None, True, "entities.E0: missing 'extent_one'"),
    ("entities.E0.start_extent", [], False, "entities.E0.start_extent: expected an object, got a list"),
    ("entities.S.transform.z_axis.z", 0.0, False, "entities.S.transform.z_axis: the plane normal must be a non-zero"),
    ("entities.S.transform.origin.y", "0", False, "entities.S.transform.origin.y: expected a number, got a string"),
    ("entities.S.transform.x_axis.x", True, False, "x_axis.x: expected a number, got true/false"),
    ("entities.S.profiles.P.loops.0.profile_curves.2", "L", False, "loops[0].profile_curves[2]: expected an object"),
    ("entities.S.profiles.P.loops.0.profile_curves.0.type", None, True, "profile_curves[0]: missing 'type'"),
    ("entities.S.profiles.P.loops.0.profile_curves.1.end_point.x", None, False, "end_point.x: expected a number, got null"),
    ("entities.S.profiles.P.loops.1.profile_curves.0.radius", {}, False, "profile_curves[0].radius: expected a number"),
    ("entities.S.profiles.P.loops.1.is_outer", "no", False, "loops[1].is_outer: expected true or false"),
    ("properties.bounding_box.max_point.z", None, True, "properties.bounding_box.max_point: missing 'z'"),
    ("properties", [], False, "properties: expected an object, got a list"),
])
def test_malformed_fields_are_skipped_with_a_reason_naming_the_field(path, value, drop, words):
    with pytest.raises(ImportSkip) as info:
        import_model(_with(path, value, drop))
    assert info.value.reason == "malformed file"
    assert words in info.value.detail


@pytest.mark.parametrize("data", [None, [], "text", 7, {"entities": [], "sequence": [], "properties": {}}])
def test_a_file_that_is_not_an_object_of_the_right_parts_is_malformed(data):
    with pytest.raises(ImportSkip, match="malformed file"):
        import_model(data)


def test_bad_values_of_the_right_type_are_invalid_geometry_with_the_reason():
    with pytest.raises(ImportSkip) as info:
        import_model(_with("entities.S.profiles.P.loops.1.profile_curves.0.radius", -0.2))
    assert (info.value.reason, "radius must be a positive number" in info.value.detail) == ("invalid sketch geometry", True)


def test_a_cut_reaching_beyond_the_clippers_range_is_skipped_not_crashed_on():
    data = _file({"S": (_transform(), {"P": [_rect_loop(0, 0, 1, 1)]}),
                  "C": (_transform(), {"Q": [_rect_loop(-1e12, 0.25, 1e12, 0.75)]})},
                 [_extrude([("S", "P")]), _extrude([("C", "Q")], op="CutFeatureOperation")])
    with pytest.raises(ImportSkip) as info:
        import_model(data)
    assert info.value.reason == "degenerate extrusion" and "clipped" in info.value.detail


def test_a_folder_import_skips_bad_files_naming_file_and_field_and_imports_the_rest(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name, data in (("a", _good()), ("b", _with("sequence.1.entity", 5)), ("c", _good()),
                       ("d", _with("entities.E0.extent_one.distance.value", float("inf")))):
        (src / f"{name}.json").write_text(json.dumps(data))
    (src / "e.json").write_text("[" * 100_000 + "]" * 100_000)
    (src / "f.json").write_bytes(b"\xff\xfe garbage \x00")
    report = import_deepcad(src, tmp_path / "out")
    assert (report["total"], report["imported"]) == (6, 2)
    assert sorted(p.name for p in (tmp_path / "out").glob("*.recad.json")) == ["a.recad.json", "c.recad.json"]
    skipped = {e["file"]: (e["reason"], e["detail"]) for e in report["skipped_files"]}
    assert skipped["b"] == ("malformed file", "sequence[1].entity: expected a string, got a number 5")
    assert skipped["d"][0] == "malformed file" and "extent_one.distance.value" in skipped["d"][1]
    assert skipped["e"][0] == "unreadable file" and "nested too deeply" in skipped["e"][1]
    assert skipped["f"][0] == "unreadable file" and "f.json" in skipped["f"][1]


@pytest.mark.parametrize("table, words", [
    ("[1, 2]", "expected an object of id lists"),
    ('{"train": "00000001"}', "'train' must be a list of id strings"),
    ('{"train": [["00000001"]]}', "'train' must be a list of id strings"),
    ("{not json", "not readable JSON"),
])
def test_a_malformed_split_file_is_a_file_error(tmp_path, table, words):
    (tmp_path / "src").mkdir()
    (tmp_path / "split.json").write_text(table)
    with pytest.raises(RecadFileError, match=words):
        import_deepcad(tmp_path / "src", tmp_path / "out", tmp_path / "split.json")


def test_extrudes_without_profiles_are_dropped_as_deepcad_does():
    data = _file({"S": (_transform(), {"P": [_rect_loop(0, 0, 1, 1)]})},
                 [_extrude([("S", "P")]), _extrude([])])
    model = import_model(data)
    assert len(model) == 1 and model.provenance["dropped_empty_extrudes"] == 1


def test_import_writes_models_report_and_splits(tmp_path):
    src = tmp_path / "src" / "0000"
    src.mkdir(parents=True)
    good = _file({"S": (_transform(), {"P": [_rect_loop(0, 0, 1, 1)]})}, [_extrude([("S", "P")])],
                 bbox=((0, 0, 0), (1, 1, 1)))
    (src / "00000001.json").write_text(json.dumps(good))
    (src / "00000002.json").write_text(json.dumps(good))
    (src / "00000003.json").write_text("{not json")
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"train": ["0000/00000001"], "test": ["0000/00000003"]}))
    report = import_deepcad(tmp_path / "src", tmp_path / "out", split)
    assert report["total"] == 3 and report["imported"] == 1
    assert report["skipped"] == {"not in split file": 1, "unreadable file": 1}
    assert report["splits"] == {"train": 1}
    assert report["bbox_check"]["equal"] == 1
    model = recad_json.load(tmp_path / "out" / "train" / "0000" / "00000001.recad.json")
    assert model.id == "00000001" and model.provenance["source"] == "deepcad"
    assert json.loads((tmp_path / "out" / "import_report.json").read_text()) == report


@pytest.mark.skipif(not SAMPLES.is_dir(), reason="the DeepCAD samples in ../shared/data are not here")
def test_real_deepcad_files_import_and_rebuild_inside_their_stored_boxes(tmp_path):
    report = import_deepcad(SAMPLES, tmp_path)
    assert report["total"] == len(list(SAMPLES.glob("*.json")))
    # the sample's known unrepresentable models: 3 sketch-only files and 1 with an Intersect
    assert report["skipped"] == {"no extrusion": 3, "unsupported operation: intersect": 1}
    check = report["bbox_check"]
    assert check["checked"] == report["imported"]
    assert check["inside_rate"] >= 0.95
    assert check["equal_rate"] >= 0.80
    for path in sorted(tmp_path.glob("*.recad.json"))[:20]:
        assert build_solid(recad_json.load(path)).valid


@pytest.mark.skipif(not (SAMPLES / "00120317.json").is_file(), reason="the DeepCAD samples in ../shared/data are not here")
@pytest.mark.parametrize("denormalize", [False, True], ids=["normalized", "source units"])
def test_a_slot_whose_arc_is_half_an_earlier_holes_circle_is_one_closed_manifold(denormalize):
    # 00120317: the hole's sketch and the slot's map onto their faces at scales 0.84 and
    # 0.16, so the circle and the arc are drawn in frame units five times apart; both are
    # polygonized on one angle grid, and the two cuts share their walls
    model = import_model(json.loads((SAMPLES / "00120317.json").read_text()), "00120317")
    checked = check_part(model, denormalize=denormalize)
    assert checked.valid, (checked.reason, checked.detail)
