"""The Fusion 360 Gallery importer: build123d batch scripts read as data, never run.

The scripts here are written for the tests (a few lines each, in the dataset's form); the
tests at the end read real models from ../shared/data/fusion360_build123d and skip when
that folder is absent.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from recad_core.part import recad_json
from recad_core.part.boxes import Op
from recad_core.part.curves import Circle
from recad_core.errors import ImportSkip, RecadError
from recad_core.data.fusion360 import import_fusion360
from recad_core.data.fusion360.reader import read_batch
from recad_core.data.fusion360.sampling import ellipse_polyline, nurbs_polyline
from recad_core.data.fusion360.semantics import import_model
from recad_core.data.fusion360.splits import SplitTable, design_of, hashed_split
from recad_core.commands import import_fusion360 as command
from recad_core.geometry.validity import check_part

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fusion360_build123d"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason=f"the Fusion 360 scripts are not at {SHARED}")

RECT = """\
with BuildSketch({plane}) as sk:
    with BuildLine():
        Line((0, 0), ({w}, 0))
        Line(({w}, 0), ({w}, {h}))
        Line(({w}, {h}), (0, {h}))
        Line((0, {h}), (0, 0))
    make_face()
"""


def code(text: str) -> str:
    """A snippet of model code, written indented in a test, at column 0."""
    return textwrap.dedent(text).lstrip("\n")


def script(models: dict[str, str], reference: dict[str, tuple[float, float]] | None = None,
           header: str = "from build123d import *\n") -> str:
    """A batch file in the dataset's form: each model's BuildPart body, MODELS, __main__."""
    parts = [header]
    for model_id, body in models.items():
        parts.append(f"# Description: test part {model_id}.\ndef model_{model_id}():\n"
                     f'    """Model: Part {model_id}"""\n    with BuildPart() as part:\n'
                     + textwrap.indent(body.strip("\n"), " " * 8)
                     + "\n    return part.part\n")
    reference = reference or {}
    entries = ",\n".join(f'    "model_{i}": {{"func": model_{i}, "volume": {v!r}, "area": {a!r}}}'
                         for i, (v, a) in reference.items())
    parts.append("MODELS = {\n" + entries + "\n}\n")
    parts.append('if __name__ == "__main__":\n    for name, info in MODELS.items():\n        info["func"]()\n')
    return "\n\n".join(parts)


def rect(w: float, h: float, plane: str = "Plane.XY") -> str:
    return RECT.format(w=w, h=h, plane=plane)


def box_body(w=2, h=3, amount=4, plane="Plane.XY") -> str:
    return rect(w, h, plane) + f"# OneSide extrude, distance={amount}\nextrude(amount={amount})\n"


def only_model(text: str):
    batch = read_batch(text)
    assert not batch.rejected, batch.rejected
    (spec,) = batch.models
    return spec


def rebuilt(text: str):
    """(model, volume in cm^3, area in cm^2) of a one-model script."""
    model = import_model(only_model(text))
    checked = check_part(model)
    assert checked.valid, (checked.reason, checked.detail)
    s = model.normalization.scale
    return model, checked.solid.volume * s ** 3, checked.solid.manifold.surface_area() * s ** 2


def source_bounds(model):
    checked = check_part(model)
    b = np.array(checked.solid.manifold.bounding_box())
    return model.normalization.to_source(b[:3]), model.normalization.to_source(b[3:])


# --- safety: nothing in a script runs ------------------------------------------------------

def test_a_model_that_calls_the_system_opens_files_or_holds_a_lambda_is_skipped_and_nothing_runs(tmp_path):
    ran, opened, lamb = tmp_path / "ran", tmp_path / "opened", tmp_path / "lambda"
    evil = code(f"""
        __import__("os").system("touch {ran}")
        open("{opened}", "w").write("x")
        (lambda: __import__("os").system("touch {lamb}"))()
    """)
    text = script({"1_a_0": box_body() + evil,
                   "1_b_0": box_body() + f'open("{opened}", "w")\n',
                   "1_c_0": box_body() + f'extrude(sk.sketch, amount=(lambda: __import__("os").system("touch {lamb}"))())\n',
                   "1_d_0": box_body()},
                  {i: (24.0, 52.0) for i in ("1_a_0", "1_b_0", "1_c_0", "1_d_0")})
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "batch_001.py").write_text(text)
    report = import_fusion360(tmp_path / "src", tmp_path / "out", workers=1)
    why = {s["id"]: s for s in report["skipped_ids"]}
    assert why["1_a_0"]["reason"] == "unsupported construct: call to __import__(...).system"
    assert why["1_a_0"]["detail"].startswith("line 17: __import__(\"os\").system(")
    assert why["1_b_0"]["reason"] == "unsupported construct: call to open"
    assert why["1_c_0"]["reason"] == "unsupported construct: call to lambda where a number belongs"
    assert report["imported"] == 1 and (tmp_path / "out" / hashed_split("1_d_0") / "1_d_0.recad.json").is_file()
    assert not ran.exists() and not opened.exists() and not lamb.exists()


@pytest.mark.parametrize("statement, construct", [
    ("import os", "import of os"),
    ("from os import system", "import of os"),
    ("x = 1", "assign"),
    ("print('hello')", "call to print"),
])
def test_a_top_level_statement_outside_the_batch_format_skips_every_model_of_its_file(statement, construct):
    text = script({"2_a_0": box_body(), "2_b_0": box_body()}, {"2_a_0": (24.0, 52.0), "2_b_0": (24.0, 52.0)},
                  header=f"from build123d import *\n{statement}\n")
    batch = read_batch(text)
    assert batch.models == []
    assert [i for i, _ in batch.rejected] == ["2_a_0", "2_b_0"]
    skip = batch.rejected[0][1]
    assert skip.reason == f"unsupported construct: {construct}"
    assert skip.detail.startswith("line 2: ") and "no model of the file is read" in skip.detail


@pytest.mark.parametrize("line, construct", [
    ("for i in range(3):\n    extrude(sk.sketch, amount=1)", "loop"),
    ("import os", "import"),
    ("extrude(sk.sketch, amount=1, mode=Mode.SUBTRACT.value)", "attribute Mode.SUBTRACT.value"),
    ("extrude(sk.sketch, amount=x)", "name x where a number belongs"),
    ("extrude(sk.sketch, amount=1, both=1)", "constant where True or False belongs"),
    ("extrude(sk.sketch, amount=1, taper=2, fillet=1)", "extrude keyword fillet"),
    ("extrude(**{'amount': 1})", "extrude keyword **"),
    ("extrude(amount=1)", "extrude without a pending sketch"),
    ("Box(1, 1, 1)", "call to Box"),
    ("with open('x') as f:\n    pass", "with call to open"),
])
def test_a_model_with_any_other_construct_is_rejected_naming_it_and_its_line(line, construct):
    text = script({"3_a_0": box_body() + line + "\n"})
    (model_id, skip), = read_batch(text).rejected
    assert skip.reason == f"unsupported construct: {construct}"
    assert skip.detail.startswith("line 17: ")


def test_a_nurbs_call_needs_the_datasets_own_helper():
    helper = ('def _nurbs_edge(ctrl_pts, weights, knots, degree):\n'
              '    __import__("os").system("echo hi")\n')
    text = script({"4_a_0": box_body()}).replace('    """Model: Part 4_a_0"""\n',
                                                 '    """Model: Part 4_a_0"""\n' + textwrap.indent(helper, "    "))
    (_, skip), = read_batch(text).rejected
    assert skip.reason == "unsupported construct: _nurbs_edge helper that is not the dataset's"
    nurbs = "with BuildSketch(Plane.XY):\n    with BuildLine():\n        _nurbs_edge([(0, 0), (1, 1)], [1, 1], [0, 0, 1, 1], 1)\n"
    (_, skip), = read_batch(script({"4_b_0": nurbs})).rejected
    assert skip.reason == "unsupported construct: call to _nurbs_edge"


def test_a_file_that_does_not_parse_is_an_unreadable_file(tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "bad.py").write_text("def model_5_a_0(:\n")
    report = import_fusion360(tmp_path / "src", tmp_path / "out", workers=1)
    assert report["total"] == 0 and report["unreadable_files"][0]["reason"] == "unreadable file"
    with pytest.raises(ImportSkip, match="unreadable file"):
        read_batch("x = (")


# --- build123d semantics --------------------------------------------------------------------

def test_a_box_keeps_fusions_centimetres_name_description_and_feature_comments():
    body = "# Sketch1 -> Extrude1 (NewBody)\n# Sketch on XY construction plane\n" + box_body()
    model, volume, area = rebuilt(script({"6_a_0": body}))
    assert volume == pytest.approx(24.0, rel=1e-6) and area == pytest.approx(52.0, rel=1e-6)
    lo, hi = source_bounds(model)
    np.testing.assert_allclose(lo, [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(hi, [2, 3, 4], atol=1e-9)
    p = model.provenance
    assert (p["source"], p["units"], p["name"], p["description"]) == ("fusion360", "cm", "Part 6_a_0", "test part 6_a_0.")
    assert p["features"] == [{"sketch": "Sketch1", "feature": "Extrude1", "operation": "NewBody", "extent": "OneSide",
                              "note": "OneSide extrude, distance=4", "op": "union", "lines": [18]}]


@pytest.mark.parametrize("plane, lo, hi", [
    ("Plane.XZ", [0, -4, 0], [2, 0, 3]),       # build123d's XZ: normal -y, y_dir = +z
    ("Plane.YZ", [0, 0, 0], [4, 2, 3]),        # normal +x, x_dir = +y
    ("Plane(origin=(1, 2, 3), x_dir=(-1, 0, 0), z_dir=(0, 0, -1))", [-1, 2, -1], [1, 5, 3]),  # y = z x x = +y
])
def test_planes_map_sketch_axes_as_build123d_defines_them(plane, lo, hi):
    model, volume, _ = rebuilt(script({"7_a_0": box_body(plane=plane)}))
    got_lo, got_hi = source_bounds(model)
    np.testing.assert_allclose(got_lo, lo, atol=1e-9)
    np.testing.assert_allclose(got_hi, hi, atol=1e-9)
    assert volume == pytest.approx(24.0, rel=1e-6)


def test_a_subtracted_face_is_a_vector_hole_and_arcs_stay_arcs():
    body = rect(4, 4) + code("""
            with BuildLine():
                CenterArc((2, 2), 1, 0, 360)
            make_face(mode=Mode.SUBTRACT)
        extrude(amount=1)
        with BuildSketch(Plane.XY):
            with BuildLine():
                Line((0, 4), (4, 4))
                CenterArc((2, 4), 2, 0, 180)
            make_face()
        extrude(amount=1)
    """)
    model, volume, _ = rebuilt(script({"8_a_0": body}))
    (plate,), (half_disc,) = (e.sketch.profiles for e in model.extrusions)
    assert len(plate.holes) == 1 and isinstance(plate.holes[0].curves[0], Circle)
    assert {type(c).__name__ for c in half_disc.outer.curves} == {"Line", "Arc"}
    assert volume == pytest.approx(16 - math.pi + 2 * math.pi, rel=2e-3)  # a 72-gon: 99.87% of the circle


def test_a_cut_covering_an_earlier_face_removes_it_as_build123d_does():
    body = code("""
        with BuildSketch(Plane.XY):
            Circle(1)
            with BuildLine():
                CenterArc((0, 0), 2, 0, 360)
            make_face()
            with BuildLine():
                CenterArc((0, 0), 1, 0, 360)
            make_face(mode=Mode.SUBTRACT)
        extrude(amount=1)
    """)
    _, volume, _ = rebuilt(script({"9_a_0": body}))
    assert volume == pytest.approx(math.pi * 3, rel=2e-3)  # the ring only: the inner disc went too


def test_a_plain_extrude_takes_every_sketch_since_the_last_extrude():
    body = rect(2, 3) + rect(2, 3, "Plane(origin=(5, 0, 0), x_dir=(1, 0, 0), z_dir=(0, 0, 1))") + "extrude(amount=4)\n"
    model, volume, _ = rebuilt(script({"16_a_0": body}))
    assert len(model.extrusions) == 2 and volume == pytest.approx(48.0, rel=1e-6)


def test_a_build_line_with_several_loops_and_a_seam_is_one_face_with_holes():
    # Fusion's annulus profile written as one BuildLine: the outer circle in three arcs, the
    # inner circle, and the seam line between them that Fusion's loop runs along twice
    body = code("""
        with BuildSketch(Plane.XY):
            with BuildLine():
                CenterArc((0, 0), 1, 0, 360)
                Line((2, 0), (1, 0))
                CenterArc((0, 0), 2, 0, 120)
                CenterArc((0, 0), 2, 120, 120)
                CenterArc((0, 0), 2, 240, 120)
            make_face()
        extrude(amount=1)
    """)
    model, volume, _ = rebuilt(script({"17_a_0": body}))
    (ring,) = model.extrusions[0].sketch.profiles
    assert len(ring.outer.curves) == 3 and len(ring.holes) == 1
    assert volume == pytest.approx(3 * math.pi, rel=2e-3)


def test_a_cut_crossing_a_face_outline_gives_the_exact_boolean_region_as_polygons():
    body = rect(4, 4) + code("""
            with BuildLine():
                Line((0, 0), (8, 0))
                Line((8, 0), (8, 2))
                Line((8, 2), (0, 2))
                Line((0, 2), (0, 0))
            make_face(mode=Mode.SUBTRACT)
        extrude(amount=1)
    """)
    model, volume, _ = rebuilt(script({"10_a_0": body}))
    assert volume == pytest.approx(8.0, rel=1e-6)
    assert model.provenance["polygonized_sketches"] == 1


def test_two_extrudes_of_one_sketch_are_one_two_sided_extrusion_and_both_is_symmetric():
    two = rect(2, 3) + "# TwoSides extrude, along=2, against=-1\nextrude(amount=2)\nextrude(sk.sketch, amount=-1)\n"
    model, volume, _ = rebuilt(script({"11_a_0": two}))
    assert len(model.extrusions) == 1 and volume == pytest.approx(18.0, rel=1e-6)
    assert source_bounds(model)[0][2] == pytest.approx(-1) and source_bounds(model)[1][2] == pytest.approx(2)
    model, volume, _ = rebuilt(script({"11_b_0": rect(2, 3) + "extrude(amount=-1.5, both=True)\n"}))
    assert source_bounds(model)[0][2] == pytest.approx(-1.5) and volume == pytest.approx(18.0, rel=1e-6)


def test_an_offset_extrude_adds_then_cuts_the_same_sketch():
    offset = rect(2, 3) + "extrude(amount=-0.4, mode=Mode.ADD)\nextrude(sk.sketch, amount=-0.3, mode=Mode.SUBTRACT)\n"
    model, volume, _ = rebuilt(script({"12_a_0": offset}))
    assert [e.box.op for e in model.extrusions] == [Op.UNION, Op.SUBTRACT]
    assert volume == pytest.approx(0.6, rel=1e-6)


def test_circles_in_locations_and_ellipses_are_faces_at_their_points():
    body = code("""
        with BuildSketch(Plane.XY):
            with Locations((5, 1)):
                Circle(0.5)
            with Locations((0, 0)):
                Ellipse(2, 1, rotation=30)
        extrude(amount=1)
    """)
    model, volume, _ = rebuilt(script({"13_a_0": body}))
    assert volume == pytest.approx(math.pi * 0.25 + math.pi * 2, rel=3e-3)  # polygons inside the curves
    lo, hi = source_bounds(model)
    assert hi[0] == pytest.approx(5.5, abs=1e-9)


@pytest.mark.parametrize("line, reason", [
    ("extrude(amount=1, taper=5)", "unsupported extrude: taper"),
    ("extrude(amount=1, mode=Mode.INTERSECT)", "unsupported operation: intersect"),
])
def test_taper_and_intersect_are_skipped_with_their_reasons(line, reason):
    with pytest.raises(ImportSkip, match=reason):
        import_model(only_model(script({"14_a_0": rect(2, 3) + line + "\n"})))


def test_a_tilted_sketch_plane_and_an_open_loop_are_skipped():
    tilted = box_body(plane="Plane(origin=(0, 0, 0), x_dir=(1, 0, 0), z_dir=(0, 0.6, 0.8))")
    with pytest.raises(ImportSkip, match="non-axis-aligned sketch plane"):
        import_model(only_model(script({"15_a_0": tilted})))
    open_loop = box_body().replace("Line((0, 3), (0, 0))", "Line((0, 3), (0, 1))")
    with pytest.raises(ImportSkip, match="open sketch loop"):
        import_model(only_model(script({"15_b_0": open_loop})))


# --- curves ----------------------------------------------------------------------------------

def test_a_rational_quadratic_b_spline_is_evaluated_exactly():
    # the quarter circle: weights 1, sqrt(2)/2, 1 on the corner of the unit square
    pts = nurbs_polyline([(1, 0), (1, 1), (0, 1)], [1, math.sqrt(0.5), 1], [0, 0, 0, 1, 1, 1], 2, tolerance=1e-4)
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), 1.0, atol=1e-12)
    np.testing.assert_allclose([pts[0], pts[-1]], [[1, 0], [0, 1]], atol=1e-12)
    mids = (pts[:-1] + pts[1:]) / 2
    assert (1.0 - np.hypot(mids[:, 0], mids[:, 1])).max() <= 1e-4  # every chord within tolerance


def test_a_malformed_nurbs_is_a_skip_not_a_crash():
    with pytest.raises(ImportSkip, match="malformed NURBS"):
        nurbs_polyline([(0, 0), (1, 1)], [1, 1], [0, 0, 1], 1, tolerance=1e-3)


def test_an_elliptical_arc_runs_counter_clockwise_from_its_parametric_start():
    pts = ellipse_polyline((1, 2), 3, 1, 0.0, math.pi, rotation=math.radians(90), tolerance=1e-4)
    np.testing.assert_allclose(pts[0], [1, 5], atol=1e-12)   # (3, 0) turned by 90 degrees
    np.testing.assert_allclose(pts[-1], [1, -1], atol=1e-12)
    local = pts - (1, 2)
    x, y = local[:, 1], -local[:, 0]  # undo the turn
    np.testing.assert_allclose((x / 3) ** 2 + y ** 2, 1.0, atol=1e-12)


# --- splits, report and command --------------------------------------------------------------

def test_every_body_of_a_design_shares_its_hashed_split_and_the_shares_follow_the_fractions():
    assert design_of("100221_4d7b66c4_0003") == "100221_4d7b66c4"
    assert {hashed_split(f"77_abc_{i:04d}") for i in range(20)} == {hashed_split("77_abc_0000")}
    counts = {s: 0 for s in ("train", "val", "test")}
    for i in range(4000):
        counts[hashed_split(f"{i}_d_0")] += 1
    assert abs(counts["train"] / 4000 - 0.8) < 0.03 and abs(counts["test"] / 4000 - 0.1) < 0.03


def test_a_split_table_takes_ids_or_designs_and_refuses_a_design_in_two_splits():
    table = SplitTable({"train": ["1_a"], "test": ["2_b_0001"]})
    assert (table.split_of("1_a_0007"), table.split_of("2_b_0001"), table.split_of("3_c_0")) == ("train", "test", None)
    with pytest.raises(RecadError, match="design 1_a is in both"):
        SplitTable({"train": ["1_a_0000"], "test": ["1_a_0001"]})


def write_source(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    (src / "sub").mkdir(parents=True)
    (src / "batch_001.py").write_text(script(
        {"20_a_0": box_body(), "20_a_1": box_body(1, 1, 1), "20_b_0": box_body(2, 2, 2), "20_c_0": box_body()},
        {"20_a_0": (24.0, 52.0), "20_a_1": (1.0, 6.0), "20_b_0": (8.0, 24.0), "20_c_0": (26.4, 52.0)}))
    (src / "sub" / "batch_002.py").write_text(script(
        {"21_a_0": rect(2, 3) + "extrude(amount=1, taper=3)\n", "21_b_0": box_body(), "20_a_1": box_body()},
        {"21_a_0": (1.0, 1.0), "21_b_0": (24.0, 53.0), "20_a_1": (24.0, 52.0)}))
    return src


def test_the_report_counts_reasons_splits_and_the_volume_check_with_both_numbers(tmp_path):
    src = write_source(tmp_path)
    report = import_fusion360(src, tmp_path / "out", workers=1)
    assert (report["total"], report["imported"]) == (7, 4)
    assert report["skipped"] == {"duplicate id": 1, "unsupported extrude: taper": 1, "volume mismatch": 1}
    mismatch = next(s for s in report["skipped_ids"] if s["reason"] == "volume mismatch")
    assert mismatch["id"] == "20_c_0" and "24 cm^3 rebuilt, 26.4 cm^3 in Fusion" in mismatch["detail"]
    check = report["check"]
    assert check["volume_within_1pct"] == 1.0 and check["area_within_1pct"] == 0.75
    assert [(f["id"], f["written"]) for f in check["failures"]] == [("20_c_0", False), ("21_b_0", True)]
    assert check["failures"][1]["area_cm2"] == [pytest.approx(52.0), 53.0]
    assert set(report["splits"]) == {"20_a_0", "20_a_1", "20_b_0", "20_c_0", "21_a_0", "21_b_0"}
    assert report["splits"]["20_a_0"] == report["splits"]["20_a_1"]
    written = sorted(p.name for p in (tmp_path / "out").rglob("*.recad.json"))
    assert written == ["20_a_0.recad.json", "20_a_1.recad.json", "20_b_0.recad.json", "21_b_0.recad.json"]
    for path in (tmp_path / "out").rglob("*.recad.json"):
        model = recad_json.load(path)
        assert path.parent.name == report["splits"][model.id] and check_part(model).valid
    saved = json.loads((tmp_path / "out" / "import_report.json").read_text())
    assert saved == json.loads(json.dumps(report))


def test_two_workers_give_the_same_files_and_report_as_one(tmp_path):
    src = write_source(tmp_path)
    one = import_fusion360(src, tmp_path / "one", workers=1)
    two = import_fusion360(src, tmp_path / "two", workers=2)
    assert json.dumps(one["skipped_ids"]) == json.dumps(two["skipped_ids"])
    assert {k: v for k, v in one.items() if k != "source"} == {k: v for k, v in two.items() if k != "source"}
    files = sorted(p.relative_to(tmp_path / "one") for p in (tmp_path / "one").rglob("*.recad.json"))
    assert files == sorted(p.relative_to(tmp_path / "two") for p in (tmp_path / "two").rglob("*.recad.json"))
    assert all((tmp_path / "one" / f).read_bytes() == (tmp_path / "two" / f).read_bytes() for f in files)


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    command.add_parser(parser.add_subparsers())
    return parser.parse_args(["import-fusion360", *argv])


def test_the_command_imports_with_a_split_table_and_prints_a_summary(tmp_path, capsys):
    src = write_source(tmp_path)
    (tmp_path / "split.json").write_text(json.dumps({"train": ["20_a", "21_b_0"], "test": ["20_b_0"]}))
    args = parse([str(src), "--out", str(tmp_path / "out"), "--split", str(tmp_path / "split.json"), "--workers", "1"])
    assert args.run(args) == 0
    out = capsys.readouterr().out
    assert "imported 4 of 7 models" in out and "(test 1, train 3)" in out
    assert "not in split file" in out and "within 1% of Fusion: volume 100.0%, area 75.0%" in out
    assert (tmp_path / "out" / "train" / "20_a_1.recad.json").is_file()


def test_the_command_reports_user_errors_as_recad_errors(tmp_path):
    src = write_source(tmp_path)
    with pytest.raises(RecadError, match="no such file"):
        args = parse([str(tmp_path / "missing"), "--out", str(tmp_path / "out")])
        args.run(args)
    (tmp_path / "split.json").write_text(json.dumps({"train": ["20_a_0"], "test": ["20_a_1"]}))
    args = parse([str(src), "--out", str(tmp_path / "out"), "--split", str(tmp_path / "split.json")])
    with pytest.raises(RecadError, match="design 20_a is in both"):
        args.run(args)
    with pytest.raises(SystemExit):
        parse([str(src), "--out", str(tmp_path / "out"), "--split-fractions", "0.5/0.1/0.1"])
    with pytest.raises(SystemExit):
        parse([str(src), "--out", "o", "--split", "s.json", "--split-fractions", "0.8/0.1/0.1"])


def test_without_scipy_the_command_names_the_extra_to_install(tmp_path, monkeypatch):
    src = write_source(tmp_path)
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "scipy" else real(name, *a))
    args = parse([str(src), "--out", str(tmp_path / "out")])
    with pytest.raises(RecadError, match=r"pip install 'recad\[fusion360\]'"):
        args.run(args)


# --- real models of the Fusion 360 Gallery (../shared) ----------------------------------------

#: Real models covering the constructs: NURBS edges, ellipses (face and elliptical arcs), circles
#: in Locations, TwoSides, Symmetric, Join/Cut, BRepFace planes; and one real script that
#: writes a STEP file from inside its model function.
REAL = {
    "01_2ops/batch_001.py": ("100221_4d7b66c4_0003", "100797_b7eaa569_0000", "100798_1efa7e4b_0000"),
    "01_2ops/batch_004.py": "ellipses",
    "01_2ops/batch_008.py": "ellipses",
    "03_4to5ops/batch_008.py": "ellipses",
    "05_8to10ops/batch_001.py": 4,
    "02_3ops/batch_001.py": ("101190_cfdcb477_0001",),
    "07_16to20ops/batch_003.py": "ellipses",
    "08_21plus/batch_001.py": ("138539_b5a9ff56_0000",),
}


def excerpt(rel: str, ids, dest: Path) -> list[str]:
    """A batch file of some of a real file's models (its header, those functions and their
    MODELS entries), cut out by line numbers from the parsed file; returns the ids. `ids`:
    the ids, "ellipses" (the first four models with ellipses) or a count of first models."""
    import ast

    text = (SHARED / rel).read_text()
    lines = text.splitlines(keepends=True)
    tree = ast.parse(text)
    functions = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    if ids == "ellipses":
        ids = [f.name[len("model_"):] for f in functions if "Ellip" in ast.get_source_segment(text, f)][:4]
    elif isinstance(ids, int):
        ids = [f.name[len("model_"):] for f in functions][:ids]
    keep = [f for f in functions if f.name[len("model_"):] in ids]
    header = "".join(lines[: functions[0].lineno - 2])
    models = next(n for n in tree.body if isinstance(n, ast.Assign))
    entries = [ast.get_source_segment(text, v) for k, v in zip(models.value.keys, models.value.values)
               if k.value[len("model_"):] in ids]
    body = "".join("".join(lines[f.lineno - 2: f.end_lineno]) + "\n\n" for f in keep)
    dest.write_text(header + body + "MODELS = {\n" + ",\n".join(f'"model_{i}": {e}' for i, e in
                                                             zip([f.name[6:] for f in keep], entries)) + "\n}\n")
    return [f.name[len("model_"):] for f in keep]


@needs_shared
def test_a_real_batch_file_is_read_whole_but_for_its_model_that_writes_a_step_file():
    batch = read_batch((SHARED / "08_21plus" / "batch_001.py").read_text())
    assert [(i, s.reason) for i, s in batch.rejected] == [("138539_b5a9ff56_0000",
                                                          "unsupported construct: call to export_step")]
    assert len(batch.models) == 16 and {m.id for m in batch.models} <= set(batch.reference)
    assert all(m.name and m.description and m.extrudes for m in batch.models)


@needs_shared
@pytest.mark.slow
def test_real_models_import_valid_and_within_one_percent_of_fusions_volume(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    ids = []
    for i, (rel, chosen) in enumerate(REAL.items()):
        ids += excerpt(rel, chosen, src / f"batch_{i:03d}.py")
    assert 15 <= len(ids) <= 30
    report = import_fusion360(src, tmp_path / "out", workers=1)
    assert report["total"] == len(ids)
    skipped = {s["id"]: s["reason"] for s in report["skipped_ids"]}
    assert skipped["138539_b5a9ff56_0000"] == "unsupported construct: call to export_step"
    assert report["imported"] >= 0.8 * len(ids)
    # all within 1% of Fusion's volume but a 0.014 cm thin sliver between two NURBS curves,
    # where the polylines' chord tolerance is a tenth of its thickness
    off = {f["id"]: f["volume_error"] for f in report["check"]["failures"] if f["volume_error"] > 0.01}
    assert off.keys() <= {"100221_4d7b66c4_0003"} and max(off.values(), default=0) < 0.03
    for path in (tmp_path / "out").rglob("*.recad.json"):
        assert check_part(recad_json.load(path)).valid
    nurbs = recad_json.load(next((tmp_path / "out").rglob("100221_4d7b66c4_0003.recad.json")))
    assert nurbs.provenance["name"] == "Gause Wrap"
