"""Dataset discovery, fault-tolerant loading and statistics, on tiny datasets built here."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from recad_core import CADModel, Extrusion, RecadFileError, Sketch
from recad_core.data import dataset
from recad_core.part.curves import Profile
from recad_core.data.dataset import compare_stats, dataset_stats, format_stats, iter_model_paths, load_models
from recad_core.part.recad_json import model_to_dict, save

from helpers import box, circle_loop, full_sketch, rect_loop


CUBE = box((-1, -1, -1), (1, 1, 1))


def write(path: Path, *extrusions: Extrusion) -> Path:
    return save(CADModel(extrusions), path)


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    """Three readable models (one vector square, one ring + circular cut, one raster-only
    square with a square hole), two unreadable files and a file that is not a model."""
    root = tmp_path / "set"
    write(root / "a.recad.json", Extrusion(CUBE, Sketch.from_profiles([Profile(rect_loop(0, 0, 1, 1))], (1, 1))))
    ring = Profile(circle_loop(0.5, 0.25, 0.25), (circle_loop(0.5, 0.25, 0.1),))
    write(root / "sub" / "b.recad.json",
          Extrusion(box((-1, -1, -1), (1, 1, 0), "x"), Sketch.from_profiles([ring], (1.0, 0.5))),
          Extrusion(box((-0.2, -0.2, -1), (0.2, 0.2, 0), "z", "subtract"),
                    Sketch.from_profiles([Profile(circle_loop(0.5, 0.5, 0.5))], (1, 1))))
    img = np.zeros((32, 32), bool)
    img[4:28, 4:28] = True
    img[12:20, 12:20] = False
    write(root / "sub" / "deeper" / "c.recad.json",
          Extrusion(box((-1, -1, -1), (1, 1, -0.6), "y"), Sketch.from_raster(img)))
    (root / "broken.recad.json").write_text("{not json")
    data = model_to_dict(CADModel((Extrusion(CUBE, full_sketch()),)))
    data["normalization"]["scale"] = "large"
    (root / "sub" / "bad-scale.recad.json").write_text(json.dumps(data))
    (root / "notes.txt").write_text("not a model")
    return root


def test_iter_model_paths_is_sorted_recursive_and_takes_one_file(tiny: Path) -> None:
    paths = list(iter_model_paths(tiny))
    assert [p.relative_to(tiny).as_posix() for p in paths] == [
        "a.recad.json", "broken.recad.json", "sub/b.recad.json", "sub/bad-scale.recad.json",
        "sub/deeper/c.recad.json"]
    assert list(iter_model_paths(tiny / "a.recad.json")) == [tiny / "a.recad.json"]


def test_iter_model_paths_missing_root_is_a_file_error(tmp_path: Path) -> None:
    with pytest.raises(RecadFileError, match="no such file"):
        iter_model_paths(tmp_path / "missing")
    assert list(iter_model_paths(tmp_path)) == []


def test_load_models_reports_malformed_files_and_goes_on(tiny: Path) -> None:
    results = list(load_models(iter_model_paths(tiny)))
    assert len(results) == 5
    errors = {p.name: item for p, item in results if isinstance(item, RecadFileError)}
    assert set(errors) == {"broken.recad.json", "bad-scale.recad.json"}
    assert "not readable JSON" in str(errors["broken.recad.json"])
    assert "bad-scale.recad.json" in str(errors["bad-scale.recad.json"])
    models = [item for _, item in results if isinstance(item, CADModel)]
    assert [m.id for m in models] == ["a", "b", "c"]


def test_a_bug_in_the_loader_surfaces_instead_of_counting_the_file_unreadable(tiny: Path, monkeypatch) -> None:
    def load(path):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(dataset, "load", load)
    with pytest.raises(ZeroDivisionError):
        list(load_models(iter_model_paths(tiny)))


def test_stats_on_a_tiny_dataset_gives_exact_counts(tiny: Path) -> None:
    stats = dataset_stats(tiny)
    assert stats["models"] == 3
    assert sorted(Path(u["path"]).name for u in stats["unreadable"]) == ["bad-scale.recad.json",
                                                                       "broken.recad.json"]
    assert stats["extrusions"] == 4
    assert stats["extrusions_per_model"] == {"1": 2, "2": 1}
    assert stats["ops"] == {"counts": {"union": 3, "subtract": 1}, "shares": {"union": 0.75, "subtract": 0.25}}
    assert stats["axes"] == {"counts": {"x": 1, "y": 1, "z": 2}, "shares": {"x": 0.25, "y": 0.25, "z": 0.5}}
    # a: 1 loop; b: ring (2) and circle (1); c: contour-extracted square with a hole (2)
    assert stats["loops_per_sketch"] == {"1": 2, "2": 2}
    assert stats["sketches_with_holes"] == {"count": 2, "share": 0.5}
    assert stats["circular_loops"] == {"circle": 3, "other": 1, "unknown": 2, "share": 0.75}
    # faces: a 2x2, b 2x1 (aspect 2 closes the 1-2 bin) and 0.4x0.4, c 0.4x2
    assert stats["box_aspect"] == {"1": 2, "1-2": 1, "2-4": 0, "4-8": 1, ">8": 0}
    assert sum(stats["sketch_complexity"].values()) == 4
    assert json.loads(json.dumps(stats)) == stats


def test_sketch_complexity_counts_polygon_vertices_of_the_32px_contours(tmp_path: Path) -> None:
    frame = (1, 1)
    shapes = [
        Profile(rect_loop(0.25, 0.25, 0.75, 0.75)),                                             # 4
        Profile(rect_loop(0, 0, 1, 1), (rect_loop(0.25, 0.25, 0.75, 0.75),)),                        # 8
        Profile(rect_loop(0, 0, 1, 1), (rect_loop(0.125, 0.25, 0.375, 0.75), rect_loop(0.625, 0.25, 0.875, 0.75))),  # 12
    ]
    for i, profile in enumerate(shapes):
        write(tmp_path / f"m{i}.recad.json", Extrusion(CUBE, Sketch.from_profiles([profile], frame)))
    assert dataset_stats(tmp_path)["sketch_complexity"] == {
        "0": 0, "1-4": 1, "5-8": 1, "9-16": 1, "17-32": 0, "33-64": 0, ">64": 0}


@pytest.mark.parametrize(("hi", "label"), [
    ((1.0, 1.0, 1.0), "1"),
    ((-0.4, -0.7, 1.0), "1-2"),   # 0.6 x 0.3: aspect 2 up to rounding
    ((1.0, -0.4, 1.0), "2-4"),    # 2 x 0.6
    ((1.0, -0.6, 1.0), "4-8"),    # 2 x 0.4
    ((1.0, -0.8, 1.0), ">8"),     # 2 x 0.2
])
def test_box_aspect_bins(tmp_path: Path, hi: tuple[float, float, float], label: str) -> None:
    write(tmp_path / "m.recad.json", Extrusion(box((-1, -1, -1), hi), full_sketch()))
    aspects = dataset_stats(tmp_path)["box_aspect"]
    assert {k: v for k, v in aspects.items() if v} == {label: 1}


@pytest.fixture
def pieces(tmp_path: Path) -> Path:
    """One cube; two overlapping boxes (one piece); two boxes apart (two pieces); a cube cut
    away whole (does not build)."""
    write(tmp_path / "cube.recad.json", Extrusion(CUBE, full_sketch()))
    write(tmp_path / "overlap.recad.json", Extrusion(box((-1, -1, -1), (0.2, 1, 1)), full_sketch()),
          Extrusion(box((-0.2, -1, -1), (1, 1, 1)), full_sketch()))
    write(tmp_path / "apart.recad.json", Extrusion(box((-1, -1, -1), (-0.2, 1, 1)), full_sketch()),
          Extrusion(box((0.2, -1, -1), (1, 1, 1)), full_sketch()))
    write(tmp_path / "gone.recad.json", Extrusion(CUBE, full_sketch()),
          Extrusion(box((-1, -1, -1), (1, 1, 1), "z", "subtract"), full_sketch()))
    return tmp_path


def test_one_piece_share_counts_connected_solids_overall_and_for_multi_extrusion_models(pieces: Path) -> None:
    stats = dataset_stats(pieces)
    assert stats["one_piece"] == {"solids": 3, "one_piece": 2, "share": 2 / 3, "not_built": 1,
                                  "multi_extrusion": {"solids": 2, "one_piece": 1, "share": 0.5}}
    assert "one-piece solids: 2 of 3 (66.7%); multi-extrusion 1 of 2 (50.0%); 1 models do not build" \
        in format_stats(stats)


def test_comparison_sets_the_one_piece_shares_beside_each_other(pieces: Path, tmp_path_factory) -> None:
    single = tmp_path_factory.mktemp("single")
    write(single / "cube.recad.json", Extrusion(CUBE, full_sketch()))
    rows = {(r["quantity"], r["bin"]): r for r in compare_stats(dataset_stats(pieces), dataset_stats(single))["rows"]}
    assert rows["one-piece solids", "all"]["reference"] == 2 / 3
    assert rows["one-piece solids", "all"]["difference"] == pytest.approx(1 / 3)
    assert rows["one-piece solids", "multi-ext."]["other"] is None
    assert rows["one-piece solids", "multi-ext."]["difference"] is None


def test_format_stats_is_a_readable_report(tiny: Path) -> None:
    text = format_stats(dataset_stats(tiny))
    assert "models: 3 readable, 2 unreadable" in text
    assert "sketches with holes: 2 (50.0%)" in text
    assert "circular loops: 3 of 4 vector loops (75.0%); 2 contour-extracted loops unknown" in text
    union = next(line for line in text.splitlines() if line.strip().startswith("union"))
    assert union.split() == ["union", "3", "75.0%"]
    assert "broken.recad.json: not readable JSON" in text


def test_stats_of_an_empty_directory_have_no_shares(tmp_path: Path) -> None:
    stats = dataset_stats(tmp_path)
    assert stats["models"] == 0 and stats["ops"]["shares"] == {"union": None, "subtract": None}
    assert "models: 0 readable, 0 unreadable" in format_stats(stats)
