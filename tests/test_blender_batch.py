"""The batch command (`blender --background [layout.blend] --command recad generate ...`).
Blender's `-c` dispatch is C code the bpy module cannot reach, so these call the registered
handler itself, and `python -m recad_blender` the way a server would."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import subprocess
import sys

import numpy as np
import trimesh
from recad_core import defaults
from bpy_session import (PKG, ROOT, USER, add_table, blender, bpy, clear_scene, extension_zip, installed,  # noqa: F401
                         package, results)


def test_twenty_models_with_meshes_a_blend_a_summary_and_a_preview(blender, tmp_path):
    out = tmp_path / "batch"
    assert package().cli_main(["generate", "--count", "20", "--out", str(out), "--seed", "7"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["made"] == 20 and len(summary["files"]) == 20 and summary["allow_pieces"] is False
    for name in summary["files"]:
        mesh = trimesh.load(name, force="mesh")
        mesh.merge_vertices()
        assert mesh.is_watertight and mesh.body_count == 1  # the preference's default: one piece each
    preview = bpy.data.images.load(summary["preview"])
    assert tuple(preview.size) == (512, 512)
    px = np.empty(len(preview.pixels), np.float32)
    preview.pixels.foreach_get(px)
    assert px.reshape(-1, 4)[:, :3].std() > 0.05  # shaded parts on a plain background, not a blank frame
    assert (out / "results.blend").stat().st_size > 0
    assert len(results()) == 20


def test_the_preview_render_prints_no_egl_errors_on_a_machine_without_a_display(blender, tmp_path, capfd):
    out = tmp_path / "quiet"
    capfd.readouterr()
    assert package().cli_main(["generate", "--count", "1", "--out", str(out)]) == 0
    err = capfd.readouterr().err
    assert (out / "preview.png").stat().st_size > 0 and "EGL Error" not in err


def test_from_boxes_in_a_saved_layout(blender, tmp_path):
    add_table()
    layout = tmp_path / "table.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(layout))
    clear_scene()
    out = tmp_path / "tables"
    argv = ["generate", "--from-boxes", "--blend", str(layout), "--count", "2", "--format", "glb",
            "--out", str(out), "--no-preview"]
    assert package().cli_main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["made"] == 2 and summary["from_boxes"] and summary["preview"] is None
    assert all(name.endswith(".glb") for name in summary["files"])


def test_a_json_box_layout_becomes_box_empties_and_fills_them(blender, tmp_path):
    out = tmp_path / "json"
    layout = ROOT / "examples" / "table_boxes.json"
    assert package().cli_main(["generate", "--boxes", str(layout), "--out", str(out), "--no-preview"]) == 0
    boxes = [o for o in bpy.data.objects if o.recad.role == "BOX"]
    assert len(boxes) == 5 and json.loads((out / "summary.json").read_text())["from_boxes"]
    mesh = trimesh.load(out / "0.stl", force="mesh")
    np.testing.assert_allclose(mesh.bounds, [[0.0, 0.0, 0.0], [120.0, 80.0, 75.0]], atol=0.5)  # top and legs
    blend_only = tmp_path / "blend_only"
    assert package().cli_main(["generate", "--from-boxes", "--format", "blend", "--out", str(blend_only),
                               "--no-preview"]) == 0
    assert sorted(p.name for p in blend_only.iterdir()) == ["results.blend", "summary.json"]
    bad = tmp_path / "bad.json"
    bad.write_text('[{"min": [0, 0, 0], "max": [1, 1, 1], "direction": "w", "op": "union"}]')
    assert package().cli_main(["generate", "--boxes", str(bad), "--out", str(out)]) == 2  # a user error, as in recad


def test_shards_of_the_batch_command_share_a_folder_and_make_the_single_run_s_files(blender, tmp_path):
    main, single, shards = package().cli_main, tmp_path / "single", tmp_path / "shards"
    run = ["generate", "--count", "6", "--seed", "5", "--batch-size", "2", "--format", "obj", "--no-preview"]
    assert main([*run, "--out", str(single)]) == 0
    for k in (1, 2, 3):
        clear_scene()
        assert main([*run, "--shard", f"{k}/3", "--out", str(shards)]) == 0
    summaries = [json.loads((shards / f"summary.{k}-of-3.json").read_text()) for k in (1, 2, 3)]
    assert [s["made"] for s in summaries] == [2, 2, 2] and [s["shard"] for s in summaries] == ["1/3", "2/3", "3/3"]
    assert sorted(p.name for p in shards.glob("*.obj")) == sorted(p.name for p in single.glob("*.obj"))
    for mesh in single.glob("*.obj"):  # each part under its index in the run, as the single run wrote it
        assert (shards / mesh.name).read_bytes() == mesh.read_bytes(), mesh.name
    assert all((shards / f"results.{k}-of-3.blend").is_file() for k in (1, 2, 3))
    assert main([*run, "--shard", "4/3", "--out", str(shards)]) == 2
    assert main([*run, "--shard", "4/4", "--out", str(shards)]) == 2  # 6 models in 3 batches: no 4th


def test_user_errors_are_exit_status_2_and_a_message_as_in_recad(blender, tmp_path, capsys):
    main = package().cli_main
    assert main(["generate", "--count", "2"]) == 2  # no --out
    assert main(["generate", "--out", str(tmp_path), "--guidance", "z:subtract"]) == 2
    assert "needs at least one union" in capsys.readouterr().err
    assert main(["generate", "--out", str(tmp_path), "--from-boxes", "--extrusions", "2"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert main(["generate", "--out", str(tmp_path), "--blend", str(tmp_path / "none.blend")]) == 2
    assert "no such .blend" in capsys.readouterr().err
    assert main(["generate", "--from-boxes", "--out", str(tmp_path)]) == 2
    assert "no RECAD boxes" in capsys.readouterr().err
    assert not (tmp_path / "summary.json").exists()


def test_the_options_are_recad_generates_with_its_defaults_but_the_preferences_own(blender):
    """Same names and defaults as `recad generate`, except the options the preferences hold
    (None here: the preferences fill them in) and the formats the table gives the batch command."""
    from recad_core.cli import build_parser
    from recad_core.geometry.formats import Front, names

    command = importlib.import_module(f"{PKG}.recad_blender.command")
    argv = ["generate", "--out", "x"]
    batch, core = vars(command._parser().parse_args(argv)), vars(build_parser().parse_args(argv))
    shared = batch.keys() & core.keys()
    assert shared >= {"count", "seed", "out", "format", "steps", "sampler", "mode", "batch_size", "allow_pieces",
                      "max_candidates", "connect", "guidance", "boxes", "extrusions", "model", "weights", "device"}
    assert {k: batch[k] for k in shared if k not in command.PREFERRED} == \
        {k: core[k] for k in shared if k not in command.PREFERRED}
    assert all(batch[k] is None for k in command.PREFERRED)
    for fmt in ("stl", "blend"):
        assert command._parser().parse_args([*argv, "--format", fmt]).format == fmt
    assert names(Front.BLENDER_BATCH) == ("stl", "obj", "glb", "blend")


def test_the_options_given_replace_the_preferences(blender):
    command = importlib.import_module(f"{PKG}.recad_blender.command")
    preferences = importlib.import_module(f"{PKG}.recad_blender.preferences")
    prefs = preferences.Settings(model="procedural", weights="/some/folder", steps=25, allow_pieces=True)
    kept = command.settings_of(command._parser().parse_args(["generate", "--out", "x"]), prefs)
    assert kept == dataclasses.replace(prefs, batch_size=defaults.BATCH_SIZE)  # recad generate's, not an action's
    given = command._parser().parse_args(["generate", "--out", "x", "--steps", "3", "--model", "fusion360",
                                          "--connect", "0"])
    assert command.settings_of(given, prefs) == dataclasses.replace(prefs, steps=3, model="fusion360", weights="",
                                                                    connect=0.0, batch_size=defaults.BATCH_SIZE)


def test_a_bundled_model_named_on_the_command_line_is_the_one_used(blender, tmp_path, capsys):
    main = package().cli_main
    assert main(["generate", "--model", "procedural", "--count", "1", "--out", str(tmp_path), "--no-preview"]) == 0
    assert json.loads((tmp_path / "summary.json").read_text())["weights"] == "bundled:procedural"
    assert main(["generate", "--model", "deepcad", "--out", str(tmp_path / "bad")]) == 2
    assert "invalid choice: 'deepcad'" in capsys.readouterr().err


def test_python_dash_m_recad_blender_runs_the_same_command(installed, tmp_path):
    env = {**os.environ, "BLENDER_USER_RESOURCES": USER, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-m", "recad_blender", "generate", "--count", "2", "--out",
                           str(tmp_path), "--no-preview"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((tmp_path / "summary.json").read_text())["made"] == 2


def test_a_recad_bug_is_logged_with_its_traceback_and_exit_status_1(blender, tmp_path, monkeypatch, caplog, capsys):
    import importlib
    import logging

    generation = importlib.import_module(f"{PKG}.recad_blender.generation")

    def broken(*args, **kwargs):
        raise TypeError("a bug")

    monkeypatch.setattr(generation, "generate_random", broken)
    with caplog.at_level(logging.ERROR, logger="recad"):
        assert package().cli_main(["generate", "--out", str(tmp_path)]) == 1
    assert "RECAD internal error (TypeError: a bug)" in capsys.readouterr().err
    (record,) = [r for r in caplog.records if r.name == "recad"]
    assert record.exc_info is not None
    assert not (tmp_path / "summary.json").exists()
