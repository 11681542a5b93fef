"""The `recad` command line, run in-process through `main` on tiny datasets built here."""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import cv2
import pytest
import trimesh

from recad_core import CADModel, Extrusion, ExtrusionBox, Normalization, Sketch
from recad_core.cli import build_parser, main
from recad_core.part.curves import Circle, Line, Loop, Profile
from recad_core.geometry.brep import ocp_problem
from recad_core.commands.shared import UsageError
from recad_core.geometry.formats import TABLE, Front, offered_by
from recad_core.geometry.step import read_step
from recad_core.part.recad_json import load, save
from recad_core.geometry.validity import read_back


def square_sketch() -> Sketch:
    pts = [(0, 0), (1, 0), (1, 1), (0, 1)]
    return Sketch.from_profiles([Profile(Loop(tuple(Line(pts[i], pts[(i + 1) % 4]) for i in range(4))))], (1, 1))


def disc_sketch() -> Sketch:
    return Sketch.from_profiles([Profile(Loop((Circle((0.5, 0.5), 0.5),)))], (1, 1))


def model(*extrusions: tuple[ExtrusionBox, Sketch], normalization: Normalization = Normalization(),
          model_id: str = "") -> CADModel:
    return CADModel(tuple(Extrusion(b, s) for b, s in extrusions), normalization, id=model_id)


CUBE = ExtrusionBox((-1, -1, -1), (1, 1, 1), "z", "union")
CUT_ALL = ExtrusionBox((-1, -1, -1), (1, 1, 1), "x", "subtract")


def run(capsys: pytest.CaptureFixture, *argv: str | Path) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    """Two buildable models, one whose cut removes everything, one unreadable file."""
    root = tmp_path / "data"
    save(model((CUBE, square_sketch())), root / "cube.recad.json")
    save(model((ExtrusionBox((-0.5, -0.5, -1), (0.5, 0.5, 0.2), "z", "union"), disc_sketch())),
         root / "sub" / "disc.recad.json")
    save(model((CUBE, square_sketch()), (CUT_ALL, square_sketch())), root / "emptied.recad.json")
    (root / "broken.recad.json").write_text('{"format": "recad"')
    return root


def test_mesh_dataset_writes_meshes_and_summary(capsys, dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "emptied.stl").write_bytes(b"stale mesh of an earlier run")
    rc, stdout, _ = run(capsys, "mesh", dataset, "--out", out, "--format", "stl")
    assert rc == 0
    assert "meshed 2 of 4 models" in stdout
    assert sorted(p.name for p in out.iterdir()) == ["cube.stl", "disc.stl", "summary.json"]
    for name in ("cube.stl", "disc.stl"):
        assert read_back((out / name).read_bytes(), "stl")[1] is None
    summary = json.loads((out / "summary.json").read_text())
    assert summary["total"] == 4 and summary["valid"] == 2
    assert summary["invalid"] == {"empty solid": 1, "unreadable file": 1}
    assert {(f["id"], f["reason"]) for f in summary["failures"]} == {("emptied", "empty solid"),
                                                                     ("broken", "unreadable file")}
    assert all(f["detail"] for f in summary["failures"])


def test_mesh_and_generate_take_the_formats_the_table_offers_them() -> None:
    parser = build_parser()
    for command, front, given in (("mesh", Front.MESH, ["in.recad.json"]), ("generate", Front.GENERATE, [])):
        for fmt in TABLE:
            argv = [command, *given, "--out", "x", "--format", fmt.name]
            if front in fmt.fronts:
                assert parser.parse_args(argv).format == fmt.name
            else:
                with pytest.raises(UsageError, match="invalid choice"):
                    parser.parse_args(argv)


@pytest.mark.parametrize("fmt", offered_by(Front.MESH), ids=lambda f: f.name)
def test_mesh_writes_one_file_in_every_format_it_offers(capsys, tmp_path: Path, fmt) -> None:
    if fmt.needs_step and ocp_problem():
        pytest.skip(ocp_problem())
    src = save(model((CUBE, disc_sketch()), model_id="part"), tmp_path / "part.recad.json")
    rc, _, stderr = run(capsys, "mesh", src, "--out", tmp_path / "out", "--format", fmt.name)
    assert rc == 0 and stderr == ""  # no progress bar for a single file
    data = (tmp_path / "out" / f"part.{fmt.name}").read_bytes()
    assert read_back(data, fmt.name)[1] is None if fmt.mesh else read_step(data) is not None
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["valid"] == 1


def test_denormalize_scales_mesh_bounds_by_the_stored_normalization(capsys, tmp_path: Path) -> None:
    norm = Normalization(10.0, (1.0, 2.0, 3.0))
    half = ExtrusionBox((-1, -1, -1), (1, 1, 0.5), "z", "union")
    src = save(model((half, square_sketch()), normalization=norm, model_id="m"), tmp_path / "m.recad.json")
    assert run(capsys, "mesh", src, "--out", tmp_path / "norm", "--format", "stl")[0] == 0
    assert run(capsys, "mesh", src, "--out", tmp_path / "src", "--format", "stl", "--denormalize")[0] == 0
    normalized = trimesh.load(tmp_path / "norm" / "m.stl").bounds
    source = trimesh.load(tmp_path / "src" / "m.stl").bounds
    np.testing.assert_allclose(normalized, [[-1, -1, -1], [1, 1, 0.5]], atol=1e-6)
    np.testing.assert_allclose(source, normalized * 10.0 + [1.0, 2.0, 3.0], atol=1e-5)


def test_mesh_from_contours_of_a_raster_only_model(capsys, tmp_path: Path) -> None:
    img = np.zeros((32, 32), bool)
    img[8:24, 8:24] = True
    src = save(model((CUBE, Sketch.from_raster(img)), model_id="r"), tmp_path / "r.recad.json")
    rc, _, _ = run(capsys, "mesh", src, "--out", tmp_path / "out", "--format", "obj", "--source", "contour")
    assert rc == 0
    bounds = trimesh.load(tmp_path / "out" / "r.obj", force="mesh").bounds
    np.testing.assert_allclose(bounds, [[-0.5, -0.5, -1], [0.5, 0.5, 1]], atol=1e-6)


def test_mesh_refuses_duplicate_and_unsafe_ids(capsys, tmp_path: Path) -> None:
    root = tmp_path / "data"
    save(model((CUBE, square_sketch()), model_id="same"), root / "a" / "one.recad.json")
    save(model((CUBE, square_sketch()), model_id="same"), root / "b" / "two.recad.json")
    save(model((CUBE, square_sketch()), model_id="../escape"), root / "c.recad.json")
    rc, _, _ = run(capsys, "mesh", root, "--out", tmp_path / "out", "--format", "ply")
    assert rc == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["valid"] == 1 and summary["invalid"] == {"duplicate id": 1, "unsafe id": 1}
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["same.ply", "summary.json"]
    assert not (tmp_path / "escape.ply").exists()


def test_data_stats_prints_a_table_or_json(capsys, dataset: Path) -> None:
    rc, text, _ = run(capsys, "data", "stats", dataset)
    assert rc == 0 and "models: 3 readable, 1 unreadable" in text
    rc, out, _ = run(capsys, "data", "stats", dataset, "--json")
    stats = json.loads(out)
    assert rc == 0 and stats["models"] == 3 and stats["extrusions_per_model"] == {"1": 2, "2": 1}


def test_data_synth_writes_the_same_files_for_the_same_seed_with_splits(capsys, tmp_path: Path) -> None:
    for name in ("a", "b"):
        rc, out, _ = run(capsys, "data", "synth", "--count", "6", "--seed", "7", "--out", tmp_path / name,
                         "--split", "0.5/0.25/0.25")
        assert rc == 0 and "splits: train 3, val 1, test 2" in out
    files_a = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*.recad.json"))
    files_b = sorted(p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*.recad.json"))
    assert files_a == files_b and len(files_a) == 6
    assert {f.parts[0] for f in files_a} <= {"train", "val", "test"}
    for f in files_a:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
        assert load(tmp_path / "a" / f).provenance["source"] == "synth"


def test_data_compare_sets_two_datasets_side_by_side(capsys, dataset: Path) -> None:
    rc, out, _ = run(capsys, "data", "compare", dataset, dataset, "--json")
    comparison = json.loads(out)
    assert rc == 0 and comparison["all_within"]
    assert all(r["difference"] in (0.0, None) for r in comparison["rows"])
    rc, text, _ = run(capsys, "data", "compare", dataset, dataset)
    assert "every bin within 10 points" in text


def test_bench_geometry_writes_json_with_the_expected_keys(capsys, tmp_path: Path) -> None:
    rc, out, _ = run(capsys, "bench", "geometry", "--count", "3", "--json", tmp_path / "bench.json")
    assert rc == 0 and "vector" in out and "contour" in out and "hardware:" in out
    result = json.loads((tmp_path / "bench.json").read_text())
    assert result["models"] == {"synthetic": True, "seed": 0, "count": 3}
    assert set(result["hardware"]) == {"cpu_count", "platform", "python"}
    assert set(result["paths"]) == {"vector", "contour"}
    for path in result["paths"].values():
        assert path["models"] == 3
        for stage in ("build", "build_export_readback"):
            assert set(path[stage]) == {"seconds", "models_per_s", "valid"}
            assert path[stage]["models_per_s"] > 0


def test_bench_geometry_on_a_dataset_skips_unreadable_files(capsys, dataset: Path, tmp_path: Path) -> None:
    rc, _, _ = run(capsys, "bench", "geometry", "--data", dataset, "--json", tmp_path / "bench.json")
    result = json.loads((tmp_path / "bench.json").read_text())
    assert rc == 0 and result["models"] == {"data": str(dataset), "unreadable": 1, "count": 3}
    assert result["paths"]["vector"]["build"]["valid"] == 2  # the emptied model is timed but not valid


def test_import_deepcad_calls_the_importer_and_summarizes(capsys, monkeypatch, tmp_path: Path) -> None:
    calls = []

    def import_deepcad(src, out, split=None):
        calls.append((src, out, split))
        return {"total": 5, "imported": 3, "skipped": {"unsupported curve": 2}}

    monkeypatch.setitem(sys.modules, "recad_core.data.deepcad",
                        types.SimpleNamespace(import_deepcad=import_deepcad))
    (tmp_path / "json").mkdir()
    (tmp_path / "split.json").write_text("{}")
    rc, out, _ = run(capsys, "data", "import-deepcad", tmp_path / "json", "--out", tmp_path / "out",
                     "--split", tmp_path / "split.json")
    assert rc == 0
    assert calls == [(tmp_path / "json", tmp_path / "out", tmp_path / "split.json")]
    assert "imported 3 of 5 models" in out and "unsupported curve" in out


def test_preview_renders_the_valid_models_in_a_grid(capsys, dataset: Path, tmp_path: Path) -> None:
    png = tmp_path / "preview.png"
    rc, out, _ = run(capsys, "preview", dataset, "--out", png, "--count", "4", "--columns", "2", "--size", "40")
    assert rc == 0 and "preview of 2 models" in out  # the emptied model and the broken file are left out
    image = cv2.imread(str(png))
    assert image.shape == (4 + 1 * (40 + 4), 4 + 2 * (40 + 4), 3)
    assert (image[4:44, 4:44] != 250).any()  # something was drawn over the background


@pytest.fixture
def error_paths(tmp_path: Path, dataset: Path) -> dict[str, Path]:
    (tmp_path / "empty").mkdir()
    (tmp_path / "file").write_text("")
    (tmp_path / "split.json").write_text('["train"]')
    return {"data": dataset, "model": dataset / "cube.recad.json", "empty": tmp_path / "empty",
            "file": tmp_path / "file", "missing": tmp_path / "missing", "out": tmp_path / "o",
            "split": tmp_path / "split.json"}


@pytest.mark.parametrize(("argv", "message"), [
    ([], "required: COMMAND"),
    (["frobnicate"], "invalid choice"),
    (["mesh", "{missing}", "--out", "{out}", "--format", "stl"], "no such file"),
    (["mesh", "{empty}", "--out", "{out}", "--format", "stl"], "no *.recad.json files"),
    (["mesh", "{model}", "--out", "{file}", "--format", "stl"], "not a directory"),
    (["mesh", "{model}", "--out", "{out}", "--format", "dwg"], "invalid choice: 'dwg'"),
    (["mesh", "{model}", "--format", "stl"], "required: --out"),
    (["data", "stats", "{missing}"], "no such file"),
    (["data", "stats", "{empty}"], "no *.recad.json files"),
    (["data", "import-deepcad", "{missing}", "--out", "{out}"], "no such file"),
    (["data", "import-deepcad", "{data}", "--out", "{out}", "--split", "{missing}"], "no such file"),
    (["data", "import-deepcad", "{data}", "--out", "{out}", "--split", "{file}"], "not readable JSON"),
    (["data", "import-deepcad", "{data}", "--out", "{out}", "--split", "{split}"], "object of id lists"),
    (["bench", "geometry", "--count", "0"], "positive integer"),
    (["bench", "geometry", "--data", "{data}", "--seed", "1"], "not allowed with"),
    (["bench", "geometry", "--data", "{empty}"], "no *.recad.json files"),
])
def test_user_errors_are_one_line_and_exit_2(capsys, error_paths, argv: list[str], message: str) -> None:
    rc, out, err = run(capsys, *(a.format(**error_paths) for a in argv))
    assert rc == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("recad: error: ") and message in lines[0]


def test_python_m_recad_core_is_the_cli(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "recad_core", "data", "stats", str(tmp_path / "missing")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == f"recad: error: {tmp_path / 'missing'}: no such file or directory"


def test_an_unexpected_error_is_logged_with_its_traceback_and_exits_1(capsys, monkeypatch, dataset: Path) -> None:
    import recad_core.commands.stats as stats

    def broken(path):
        raise TypeError("a bug in RECAD")

    monkeypatch.setattr(stats, "dataset_stats", broken)
    rc, out, err = run(capsys, "data", "stats", dataset)
    assert rc == 1 and out == ""
    assert err.startswith("recad: ERROR: unexpected error")
    assert "Traceback (most recent call last)" in err and "TypeError: a bug in RECAD" in err
    assert logging.getLogger("recad").handlers == []  # the command's handler is gone afterwards


def test_every_command_is_a_module_with_add_parser_and_run() -> None:
    from recad_core import commands

    modules = (*commands.DATA, *commands.TOP, *commands.EXPORT, *commands.BENCH)
    assert len({m.__name__ for m in modules}) == len(modules)
    parser = build_parser()
    for module in modules:
        assert callable(module.add_parser) and callable(module.run), module.__name__
    leaves = {("data", "import-deepcad"), ("data", "import-fusion360"), ("data", "stats"), ("data", "compare"),
              ("data", "synth"), ("mesh",), ("preview",), ("generate",), ("merge-shards",), ("interpolate",), ("evaluate",), ("train",),
              ("models",), ("export", "onnx"), ("bench", "geometry"), ("bench", "synth"), ("bench", "generate"), ("bench", "evaluate"),
              ("bench", "samplers"), ("bench", "all")}
    found = set()

    def walk(p: argparse.ArgumentParser, path: tuple[str, ...]) -> None:
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            found.add(path)
            assert p.get_default("run").__module__.startswith("recad_core.commands."), path
        for action in subs:
            for name, child in action.choices.items():
                walk(child, (*path, name))

    walk(parser, ())
    assert found == leaves


def test_help_texts_state_the_defaults_they_use(capsys) -> None:
    from recad_core import defaults

    texts = {}
    for argv in (["generate"], ["evaluate"], ["train"], ["bench", "generate"], ["interpolate"], ["preview"]):
        assert main([*argv, "--help"]) == 0
        texts[" ".join(argv)] = " ".join(capsys.readouterr().out.split())
    assert f"sketch sampling steps ({defaults.STEPS})" in texts["generate"]
    assert f"box sampling steps (none for --boxes: the boxes are given) ({defaults.BOX_STEPS})" in texts["generate"]
    assert f"models per batch ({defaults.BATCH_SIZE})" in texts["generate"]
    assert f"({defaults.SAMPLER})" in texts["generate"] and f"({defaults.MODE})" in texts["generate"]
    assert f"torch on CUDA ({defaults.BACKEND})" in texts["generate"]
    assert f"--generate: sketch sampling steps ({defaults.STEPS})" in texts["evaluate"]
    assert f"references per run ({defaults.EVAL_N_REF})" in texts["evaluate"]
    assert "vae " + str(defaults.TRAIN_STEPS["vae"]) in texts["train"]
    assert f"({','.join(map(str, defaults.BENCH_STEPS))})" in texts["bench generate"]
    assert f"frames, ends included ({defaults.INTERPOLATE_FRAMES})" in texts["interpolate"]
    assert f"pixels per model ({defaults.PREVIEW_SIZE})" in texts["preview"]
