"""`recad generate`, `recad interpolate` and `recad bench generate` on a tiny random-weight
pipeline built here (random weights make poor shapes: these tests check behaviour, files
and bookkeeping, not quality)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
torch = pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")
import trimesh

from recad_core import CADModel, Extrusion, ExtrusionBox, Normalization, defaults
from recad_core.batch.generate import run_generate
from recad_core.cli import main
from recad_core.generation.networks.box_denoiser import BoxDenoiser
from recad_core.generation.networks.sketch_denoiser import SketchDenoiser
from recad_core.generation.networks.sketch_vae import build_sketch_vae, encode_mean
from recad_core.generation.networks.torch_networks import TorchNetworks
from recad_core.generation.pipeline import RecadPipeline
from recad_core.part.recad_json import dumps, load, save
from recad_core.generation.retrieval import SketchRetrieval
from recad_core.options import Conditioning, Sampling
from recad_core.geometry.pieces import fills_face, one_piece
from recad_core.generation.judge import Verdict
from recad_core.data.synth.generate import synth_model
from recad_core.geometry.validity import check_part, read_back

from helpers import full_sketch

HISTOGRAM = [[3, [["z", "union"]]], [2, [["z", "union"], ["x", "subtract"]]]]
#: Fast settings for every run: two sampling steps, several batches.
FAST = ("--steps", "2", "--box-steps", "2", "--batch-size", "4")


def run(capsys: pytest.CaptureFixture, *argv: str | Path) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def assert_usage_error(rc: int, err: str) -> None:
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("recad: error: "), err
    assert "Traceback" not in err


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def weights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny random-weight pipeline saved with save_pretrained."""
    torch.manual_seed(0)
    vae = build_sketch_vae(channels=(8, 8, 8, 8), groups=4)
    boxes = BoxDenoiser(width=32, layers=1, heads=2, feedforward=32, guidance_histogram=HISTOGRAM)
    sketches = SketchDenoiser(cond_dim=32, own_box_channels=4, block_channels=(8, 16), head_dim=8, groups=4)
    found, index = [], 0
    while len(found) < 20:
        found += [e.sketch for e in synth_model(0, index).extrusions]
        index += 1
    found = found[:20]
    rasters = torch.as_tensor(np.stack([s.raster for s in found]).astype(np.float32))[:, None]
    latents = encode_mean(vae, rasters).reshape(len(found), -1)
    root = tmp_path_factory.mktemp("tiny") / "pipeline"
    RecadPipeline(TorchNetworks(vae, boxes, sketches),
                  SketchRetrieval(latents, [s.to_dict() for s in found])).save_pretrained(root)
    return root


def generate(capsys, weights: Path, out: Path, *extra: str | Path, count: int = 12, seed: int = 1) -> dict:
    rc, stdout, err = run(capsys, "generate", "--count", count, "--seed", seed, "--out", out, "--weights", weights,
                          *FAST, *extra)
    assert rc == 0, err
    assert f"of {count} models" in stdout
    return json.loads((out / "summary.json").read_text())


def run_facts(out: Path) -> dict:
    """What differs between two runs of the same options (seconds, what was resumed): run.json."""
    return json.loads((out / "run.json").read_text())


def valid_indices(summary: dict) -> list[int]:
    failed = {f["index"] for f in summary["failures"]}
    return [i for i in range(summary["total"]) if i not in failed]


def files_of(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.name[0].isdigit()}


# --- recad generate --------------------------------------------------------------------

def test_generate_writes_valid_models_meshes_and_summary(capsys, weights: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    for i in range(12):  # stale files from an earlier run must not stand for invalid models
        (out / f"{i}.recad.json").write_text("stale")
    # one candidate each: some models of seed 11 get no part
    summary = generate(capsys, weights, out, "--max-candidates", "1", seed=11)
    assert summary["total"] == 12
    assert summary["valid"] + sum(summary["invalid"].values()) == summary["total"]
    assert summary["draw_limit_reached"] == sum(summary["invalid"].values())
    seconds = run_facts(out)["seconds"]
    assert set(seconds) == {"boxes", "sketches", "decode", "geometry"} and "seconds" not in summary
    assert all(s >= 0 for s in seconds.values()) and seconds["sketches"] > 0
    assert summary["options"]["steps"] == 2 and summary["options"]["format"] == "stl"
    valid = valid_indices(summary)
    assert 0 < len(valid) < 12  # random weights: some of each, so both paths are exercised
    assert sorted(files_of(out)) == sorted([f"{i}.recad.json" for i in valid] + [f"{i}.stl" for i in valid])
    for i in valid:
        model = load(out / f"{i}.recad.json")
        assert model.id == str(i) and model.provenance["index"] == i
        assert check_part(model).valid
        assert read_back((out / f"{i}.stl").read_bytes(), "stl")[1] is None
    # a model kept at its first candidate is the one RecadPipeline.generate makes for the whole count
    pipeline = RecadPipeline.from_pretrained(weights)
    direct = pipeline.generate(count=12, seed=11, sampling=Sampling(steps=2, box_steps=2, batch_size=4))
    first = [i for i in valid if load(out / f"{i}.recad.json").provenance["candidate"] == 0]
    assert first
    for i in first:
        assert (out / f"{i}.recad.json").read_text() == dumps(direct[i].model)


def test_a_rejected_candidate_of_any_reason_is_drawn_again_so_count_parts_are_made(capsys, weights: Path,
                                                                                    tmp_path: Path) -> None:
    once = generate(capsys, weights, tmp_path / "once", "--max-candidates", "1", seed=11)
    unmade = {f["index"] for f in once["failures"]}
    assert unmade and set(once["invalid"]) - {"pieces"}  # random weights: some first candidates are not valid parts
    summary = generate(capsys, weights, tmp_path / "again", seed=11)
    assert summary["valid"] == summary["total"] == 12 and summary["draw_limit_reached"] == 0
    c = summary["candidates"]
    assert c["drawn"] == 12 + sum(c["dropped"].values())
    assert c["invalid"] == sum(n for reason, n in c["dropped"].items() if reason != "pieces") > 0
    for i in range(12):
        model = load(tmp_path / "again" / f"{i}.recad.json")
        assert (model.provenance["candidate"] > 0) == (i in unmade)
        if i not in unmade:  # a model whose first candidate was kept is that candidate in both runs
            assert (tmp_path / "again" / f"{i}.recad.json").read_bytes() == (
                tmp_path / "once" / f"{i}.recad.json").read_bytes()


def test_format_json_writes_models_only(capsys, weights: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    summary = generate(capsys, weights, out, "--format", "json", count=4)
    valid = valid_indices(summary)
    assert sorted(files_of(out)) == sorted(f"{i}.recad.json" for i in valid)


def test_same_seed_same_bytes(capsys, weights: Path, tmp_path: Path) -> None:
    generate(capsys, weights, tmp_path / "a")
    generate(capsys, weights, tmp_path / "b")
    first = files_of(tmp_path / "a")
    assert first and first == files_of(tmp_path / "b")
    generate(capsys, weights, tmp_path / "c", seed=2)
    assert files_of(tmp_path / "c") != first


def test_resume_regenerates_exactly_the_missing(capsys, weights: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = generate(capsys, weights, out)
    before = files_of(out)
    valid = valid_indices(first)
    assert len(valid) >= 2
    # both files of one model, only the mesh of another
    gone = [f"{valid[0]}.recad.json", f"{valid[0]}.stl", f"{valid[-1]}.stl"]
    for name in gone:
        (out / name).unlink()
    touched_batches = {valid[0] // 4, valid[-1] // 4}
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name in before}
    again = generate(capsys, weights, out, "--resume")
    assert files_of(out) == before  # byte-identical to the first run
    for name, mtime in mtimes.items():
        if not name.startswith(f"{valid[-1]}."):  # that model was rewritten whole
            assert (out / name).stat().st_mtime_ns == mtime, name
    assert run_facts(out)["batches_sampled"] == len(touched_batches)
    assert run_facts(out)["skipped"] == 12 - 2
    assert (again["total"], again["valid"], again["invalid"]) == (first["total"], first["valid"], first["invalid"])
    # everything done: nothing is sampled, the summary still covers all models
    done = generate(capsys, weights, out, "--resume")
    assert run_facts(out)["batches_sampled"] == 0 and done["valid"] == first["valid"]
    assert done == first  # the summary holds what the run made, not how long it took
    # without the progress file, the files alone say what is done (invalid ones are redone)
    (out / ".progress.json").unlink()
    by_files = generate(capsys, weights, out, "--resume")
    assert files_of(out) == before and by_files["invalid"] == first["invalid"]
    # resuming with other options would mix two runs' models
    rc, _, err = run(capsys, "generate", "--count", 12, "--seed", 5, "--out", out, "--weights", weights, *FAST,
                     "--resume")
    assert_usage_error(rc, err)
    assert "seed" in err


def test_boxes_are_kept_in_user_units(capsys, weights: Path, tmp_path: Path) -> None:
    user = [{"min": [0, 0, 0], "max": [10, 20, 5], "direction": "z", "op": "union"},
            {"min": [2, 3, 5], "max": [8, 9, 12], "direction": "y", "op": "union"},
            {"min": [4, 12, -1], "max": [6, 15, 4], "direction": "z", "op": "subtract"}]
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps(user))
    out = tmp_path / "out"
    summary = generate(capsys, weights, out, "--boxes", boxes, count=6)
    valid = valid_indices(summary)
    assert valid
    unions = [(np.array(b["min"], float), np.array(b["max"], float)) for b in user if b["op"] == "union"]
    for i in valid:
        model = load(out / f"{i}.recad.json")
        got = sorted((tuple(np.round(model.normalization.to_source(e.box.min), 9)),
                      tuple(np.round(model.normalization.to_source(e.box.max), 9)),
                      e.box.direction.value, e.box.op.value) for e in model.extrusions)
        assert len(got) == len(user)
        for g, u in zip(got, sorted((tuple(map(float, b["min"])), tuple(map(float, b["max"])), b["direction"], b["op"])
                                    for b in user)):
            np.testing.assert_allclose(g[0], u[0], atol=1e-6)
            np.testing.assert_allclose(g[1], u[1], atol=1e-6)
            assert g[2:] == u[2:]
        mesh = trimesh.load(out / f"{i}.stl", force="mesh")
        v = np.asarray(mesh.vertices)
        inside = np.zeros(len(v), bool)
        for lo, hi in unions:  # STL is float32: a little slack
            inside |= ((v >= lo - 1e-4) & (v <= hi + 1e-4)).all(axis=1)
        assert inside.all()
        assert mesh.bounds[1].max() > 1.5  # in the user's units, not normalized


def test_complete_keeps_the_given_extrusions(capsys, weights: Path, tmp_path: Path) -> None:
    source = synth_model(0, 3)
    partial = CADModel(source.extrusions[:1], Normalization(2.5, (1.0, -2.0, 3.0)), {"source": "test"}, "partial")
    path = save(partial, tmp_path / "partial.recad.json")
    out = tmp_path / "out"
    summary = generate(capsys, weights, out, "--complete", path, count=8)
    valid = valid_indices(summary)
    assert valid
    given = partial.extrusions[0]
    for i in valid:
        model = load(out / f"{i}.recad.json")
        assert len(model) > len(partial)
        assert model.normalization == partial.normalization
        same = [e for e in model.extrusions if e.box == given.box and np.array_equal(e.sketch.raster, given.sketch.raster)
                and e.sketch.to_dict() == given.sketch.to_dict()]
        assert len(same) == 1


def test_guidance_count_and_kinds(capsys, weights: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    summary = generate(capsys, weights, out, "--guidance", "z:union, x:subtract", count=8)
    assert summary["options"]["guidance"] == "z:union,x:subtract"
    valid = valid_indices(summary)
    assert valid
    for i in valid:
        model = load(out / f"{i}.recad.json")
        assert len(model) <= 2
        assert {(e.box.direction.value, e.box.op.value) for e in model.extrusions} <= {("z", "union"), ("x", "subtract")}


def test_run_generate_rejects_a_bad_format(weights: Path, tmp_path: Path) -> None:
    from recad_core.errors import ValidationError

    with pytest.raises(ValidationError, match="format"):
        run_generate(RecadPipeline.from_pretrained(weights), tmp_path / "out", count=2, fmt="dxf", progress=False)
    assert not (tmp_path / "out").exists()


def _corrupt(weights: Path, tmp_path: Path, part: str) -> Path:
    copy = tmp_path / "corrupt"
    shutil.copytree(weights, copy)
    target = next((copy / part).glob("*.safetensors"))
    target.write_bytes(target.read_bytes()[: target.stat().st_size // 2])
    return copy


@pytest.mark.parametrize("case", ["missing weights", "corrupt vae", "corrupt retrieval", "boxes not json",
                                  "boxes inverted", "boxes missing", "guidance garbage", "guidance no union",
                                  "exclusive", "complete missing", "cuda"])
def test_bad_inputs_are_one_line_errors(capsys, weights: Path, tmp_path: Path, case: str) -> None:
    out = tmp_path / "out"
    boxes = tmp_path / "boxes.json"
    args: list = ["generate", "--count", 2, "--out", out, "--weights", weights, *FAST]
    if case == "missing weights":
        args[args.index(weights)] = tmp_path / "nowhere"
    elif case.startswith("corrupt"):
        args[args.index(weights)] = _corrupt(weights, tmp_path, case.split()[1])
    elif case == "boxes not json":
        boxes.write_text('[{"min": [0, 0, 0], ')
        args += ["--boxes", boxes]
    elif case == "boxes inverted":
        boxes.write_text(json.dumps([{"min": [0, 0, 0], "max": [1, -1, 1], "direction": "z", "op": "union"}]))
        args += ["--boxes", boxes]
    elif case == "boxes missing":
        args += ["--boxes", boxes]
    elif case == "guidance garbage":
        args += ["--guidance", "up:glue"]
    elif case == "guidance no union":
        args += ["--guidance", "z:subtract"]
    elif case == "exclusive":
        boxes.write_text("[]")
        args += ["--guidance", "z:union", "--boxes", boxes]
    elif case == "complete missing":
        args += ["--complete", tmp_path / "none.recad.json"]
    elif case == "cuda":
        if torch.cuda.is_available():
            pytest.skip("CUDA is available here")
        args += ["--device", "cuda"]
    rc, _, err = run(capsys, *args)
    assert_usage_error(rc, err)
    assert not out.exists()
    if case == "cuda":
        assert "CUDA" in err


# --- recad interpolate -----------------------------------------------------------------

def test_interpolate_writes_frames_and_buildable_models(capsys, weights: Path, tmp_path: Path) -> None:
    cut = ExtrusionBox((-0.2, -0.2, 0.0), (0.2, 0.2, 0.5), "z", "subtract")
    a = CADModel((Extrusion(ExtrusionBox((-1, -1, -1), (1, 1, 0.5), "z", "union"), full_sketch()),
                  Extrusion(cut, synth_model(0, 1).extrusions[0].sketch)), id="a")
    pa, pb = save(a, tmp_path / "a.recad.json"), save(synth_model(0, 2), tmp_path / "b.recad.json")
    out = tmp_path / "frames"
    rc, stdout, err = run(capsys, "interpolate", pa, pb, "--out", out, "--steps", 5, "--mode", "retrieval",
                          "--weights", weights)
    assert rc == 0, err
    assert "5 frames" in stdout
    for k in range(5):
        image = cv2.imread(str(out / f"{k}.png"), cv2.IMREAD_UNCHANGED)
        assert image.shape[:2] == (256, 256)
        model = load(out / f"{k}.recad.json")
        assert check_part(model).valid
        assert model.extrusions[0].box == a.extrusions[0].box
        other = model.extrusions[1]
        assert other.box == cut and other.sketch.to_dict() == a.extrusions[1].sketch.to_dict()
    strip = cv2.imread(str(out / "strip.png"))
    assert strip.shape[:2] == (256, 5 * 256 + 4 * 4)
    assert not (out / "5.png").exists()


def test_interpolate_contour_mode_and_bad_extrusion(capsys, weights: Path, tmp_path: Path) -> None:
    pa, pb = save(synth_model(0, 4), tmp_path / "a.recad.json"), save(synth_model(0, 5), tmp_path / "b.recad.json")
    out = tmp_path / "frames"
    rc, _, err = run(capsys, "interpolate", pa, pb, "--out", out, "--steps", 3, "--weights", weights)
    assert rc == 0, err
    assert sorted(p.name for p in out.glob("*.png")) == ["0.png", "1.png", "2.png", "strip.png"]
    for k in range(3):  # a frame whose decoded raster is empty has no model; the others are A's otherwise
        if (out / f"{k}.recad.json").exists():
            assert len(load(out / f"{k}.recad.json")) == len(synth_model(0, 4))
    rc, _, err = run(capsys, "interpolate", pa, pb, "--out", tmp_path / "bad", "--extrusion", 0, 99,
                     "--weights", weights)
    assert_usage_error(rc, err)


# --- recad bench generate --------------------------------------------------------------

def test_bench_generate_prints_a_table(capsys, weights: Path, tmp_path: Path) -> None:
    report = tmp_path / "bench.json"
    rc, stdout, err = run(capsys, "bench", "generate", "--count", 8, "--steps", 2, "--steps-list", "1,2",
                          "--batch-size", 4, "--weights", weights, "--json", report)
    assert rc == 0, err
    for label in ("box sampling", "sketch sampling", "retrieval/decoding", "geometry", "end to end", "hardware:"):
        assert label in stdout
    result = json.loads(report.read_text())
    assert [row["steps"] for row in result["table"]] == [1, 2]
    assert result["table"][1] == result["default"]  # the run at --steps is reused
    for row in result["table"]:
        assert 0.0 <= row["valid_share"] <= 1.0 and row["models_per_s"] > 0
    assert result["hardware"]["cpu_count"] >= 1
    rc, _, err = run(capsys, "bench", "generate", "--steps-list", "10,x", "--weights", weights)
    assert_usage_error(rc, err)


def test_resume_compares_the_stored_options(capsys, weights: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = generate(capsys, weights, out, "--guidance", "z:union", count=4)
    stored = json.loads((out / ".progress.json").read_text())["options"]
    # the model and what ran it are recorded beside the options, not compared on resume
    assert stored == {k: v for k, v in first["options"].items() if k not in ("weights", "backend")}
    assert (stored["steps"], stored["sampler"], stored["guidance"], stored["boxes"]) == (2, "pndm", "z:union", None)
    rc, _, err = run(capsys, "generate", "--count", 4, "--seed", 1, "--out", out, "--weights", weights,
                     "--steps", 3, "--batch-size", 4, "--guidance", "z:union", "--resume")
    assert_usage_error(rc, err)
    assert "steps 2 -> 3" in err
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps([{"min": [0, 0, 0], "max": [1, 1, 1], "direction": "z", "op": "union"}]))
    rc, _, err = run(capsys, "generate", "--count", 4, "--seed", 1, "--out", out, "--weights", weights, *FAST,
                     "--boxes", boxes, "--resume")
    assert_usage_error(rc, err)
    assert "other boxes" in err and "guidance 'z:union' -> None" in err
    (out / ".progress.json").write_text(json.dumps({"options": {**stored, "sampler": "euler"}, "failed": {}}))
    rc, _, err = run(capsys, "generate", "--count", 4, "--seed", 1, "--out", out, "--weights", weights, *FAST,
                     "--guidance", "z:union", "--resume")
    assert_usage_error(rc, err)
    assert "cannot resume" in err and "sampler" in err and "delete" in err
    # a run from before --box-steps sampled its boxes with its steps: resuming it needs those
    (out / ".progress.json").write_text(json.dumps({"options": {k: v for k, v in stored.items() if k != "box_steps"},
                                                    "failed": {}}))
    rc, _, err = run(capsys, "generate", "--count", 4, "--seed", 1, "--out", out, "--weights", weights,
                     "--steps", 2, "--batch-size", 4, "--guidance", "z:union", "--resume")
    assert_usage_error(rc, err)
    assert f"box_steps 2 -> {defaults.BOX_STEPS}" in err
    assert run(capsys, "generate", "--count", 4, "--seed", 1, "--out", out, "--weights", weights, *FAST,
               "--guidance", "z:union", "--resume")[0] == 0


def test_a_number_of_extrusions_only(capsys, weights: Path, tmp_path: Path) -> None:
    summary = generate(capsys, weights, tmp_path / "out", "--extrusions", 2, count=6)
    assert summary["options"]["extrusions"] == 2
    for i in valid_indices(summary):
        assert len(load(tmp_path / "out" / f"{i}.recad.json")) <= 2
    rc, _, err = run(capsys, "generate", "--count", 2, "--out", tmp_path / "bad", "--weights", weights, *FAST,
                     "--extrusions", 5)
    assert_usage_error(rc, err)
    assert "never saw a part with exactly 5" in err or "1 to" in err


# --- one piece -------------------------------------------------------------------------

def progress_of(out: Path) -> dict:
    return json.loads((out / ".progress.json").read_text())


def test_the_rule_keeps_one_piece_parts_drawn_again_from_each_models_own_stream(capsys, weights: Path,
                                                                                  tmp_path: Path) -> None:
    ruled = generate(capsys, weights, tmp_path / "rule", count=16)
    allowed = generate(capsys, weights, tmp_path / "allow", "--allow-pieces", count=16)
    assert ruled["one_piece_rule"] == {"one_piece": True, "fill_boxes": 0, "pieces_allowed_because": None}
    assert allowed["one_piece_rule"]["one_piece"] is False
    candidates = progress_of(tmp_path / "rule")["candidates"]
    assert sorted(map(int, candidates)) == list(range(16))
    for i in valid_indices(ruled):
        model = load(tmp_path / "rule" / f"{i}.recad.json")
        assert one_piece(model) and model.provenance["candidate"] == candidates[str(i)]["drawn"] - 1
    c = ruled["candidates"]
    assert c["drawn"] == sum(v["drawn"] for v in candidates.values()) and c["models"] == 16 and c["unrecorded"] == 0
    assert c["dropped"].get("pieces", 0) == sum(v["dropped"].get("pieces", 0) for v in candidates.values())
    assert c["per_kept_model"] == pytest.approx(c["drawn"] / ruled["valid"])
    assert sum(c["kept_at"].values()) == ruled["valid"]
    # pieces allowed, no candidate is turned away for pieces (only ones that are not valid parts);
    # the rule keeps the same one when it is one piece
    dropped = allowed["candidates"]["dropped"]
    assert "pieces" not in dropped and allowed["candidates"]["drawn"] == 16 + sum(dropped.values())
    assert allowed["candidates"]["invalid"] == sum(dropped.values())
    compared = 0
    for i in valid_indices(allowed):
        text = (tmp_path / "allow" / f"{i}.recad.json").read_text()
        if one_piece(load(tmp_path / "allow" / f"{i}.recad.json")) and i in valid_indices(ruled):
            assert (tmp_path / "rule" / f"{i}.recad.json").read_text() == text
            compared += 1
    assert compared > 0
    # a model that runs out of candidates is invalid with its last reason
    for i, value in candidates.items():
        if value["dropped"].get("pieces", 0) == value["drawn"]:
            assert value["drawn"] == Sampling().max_candidates
            assert {"index": int(i), "reason": "pieces"} .items() <= next(
                f for f in ruled["failures"] if f["index"] == int(i)).items()


def test_one_candidate_per_model_when_the_bound_is_one(capsys, weights: Path, tmp_path: Path) -> None:
    summary = generate(capsys, weights, tmp_path / "out", "--max-candidates", 1, count=12, seed=11)
    assert summary["candidates"]["drawn"] == 12 and set(summary["candidates"]["kept_at"]) <= {"1"}
    assert summary["options"]["max_candidates"] == 1 and summary["options"]["allow_pieces"] is False
    # each model drew one candidate: a model with no part is its one rejected candidate, by the same reason
    assert summary["invalid"] and summary["invalid"] == summary["candidates"]["dropped"]
    assert summary["valid"] == 12 - sum(summary["invalid"].values()) == summary["candidates"]["kept_at"]["1"]


def test_resume_with_the_rule_is_byte_identical_and_compares_allow_pieces(capsys, weights: Path,
                                                                         tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = generate(capsys, weights, out, count=8)
    before = files_of(out)
    for name in list(before)[:3]:
        (out / name).unlink()
    again = generate(capsys, weights, out, "--resume", count=8)
    assert files_of(out) == before and again["candidates"] == first["candidates"]
    rc, _, err = run(capsys, "generate", "--count", 8, "--seed", 1, "--out", out, "--weights", weights, *FAST,
                     "--allow-pieces", "--resume")
    assert_usage_error(rc, err)
    assert "allow_pieces False -> True" in err


def test_sampled_boxes_are_fitted_to_their_sketches(capsys, weights: Path, tmp_path: Path) -> None:
    for mode in ("retrieval", "contour"):
        out = tmp_path / mode
        summary = generate(capsys, weights, out, "--mode", mode, "--allow-pieces", count=8)
        assert valid_indices(summary)
        for i in valid_indices(summary):
            assert all(fills_face(e.sketch) for e in load(out / f"{i}.recad.json").extrusions), (mode, i)


LAYOUT_TOGETHER = [{"min": [0, 0, 8], "max": [10, 10, 10], "direction": "z", "op": "union"},
                   {"min": [0, 0, 0], "max": [2, 2, 8], "direction": "z", "op": "union"},
                   {"min": [8, 8, 0], "max": [10, 10, 8], "direction": "z", "op": "union"}]
#: the second leg stands 1 below the top
LAYOUT_APART = [*LAYOUT_TOGETHER[:2], {"min": [8, 8, 0], "max": [10, 10, 7], "direction": "z", "op": "union"}]


def test_a_connected_layout_gives_one_piece_parts_whose_sketches_fill_their_boxes(capsys, weights: Path,
                                                                                  tmp_path: Path) -> None:
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps(LAYOUT_TOGETHER))
    summary = generate(capsys, weights, tmp_path / "out", "--boxes", boxes, count=8)
    assert summary["one_piece_rule"] == {"one_piece": True, "fill_boxes": 3, "pieces_allowed_because": None}
    assert set(summary["candidates"]["dropped"]) <= {"pieces", "does not fill its box"}
    for i in valid_indices(summary):
        model = load(tmp_path / "out" / f"{i}.recad.json")
        assert one_piece(model) and all(fills_face(e.sketch) for e in model.extrusions)
    for failure in summary["failures"]:
        if failure["reason"] == "does not fill its box":
            assert failure["detail"].startswith("extrusion ")


def test_a_layout_of_separate_groups_may_give_pieces_and_says_why(capsys, weights: Path, tmp_path: Path) -> None:
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps(LAYOUT_APART))
    out = tmp_path / "out"
    rc, stdout, err = run(capsys, "generate", "--count", 8, "--seed", 1, "--out", out, "--weights", weights, *FAST,
                          "--boxes", boxes)
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    why = "the union boxes form 2 separate groups (boxes 0, 1; boxes 2)"
    assert summary["one_piece_rule"] == {"one_piece": False, "fill_boxes": 3, "pieces_allowed_because": why}
    assert f"pieces allowed: {why}" in stdout
    assert "pieces" not in summary["candidates"]["dropped"]
    valid = valid_indices(summary)
    assert valid
    for i in valid:
        model = load(out / f"{i}.recad.json")
        assert one_piece(model) is False and all(fills_face(e.sketch) for e in model.extrusions)


def test_generate_gives_each_candidate_its_own_noise_and_the_same_outcome_again(weights: Path) -> None:
    pipeline = RecadPipeline.from_pretrained(weights)
    sampling = Sampling(steps=2, box_steps=2, batch_size=4, max_candidates=3)
    seen: list[str] = []

    def judge(generated):  # every candidate is turned away, so every round is the whole batch, in order
        seen.append(dumps(generated.model) if generated.model else generated.reason)
        return Verdict(reason="pieces")

    drawn = pipeline.generate(count=4, seed=1, sampling=sampling, judge=judge)
    assert [(d.index, d.candidates, d.dropped["pieces"]) for d in drawn] == [(i, 3, 3) for i in range(4)]
    assert all(d.verdict.reason == "pieces" and d.model is None for d in drawn)
    first = list(seen)
    assert len(first) == 12 and len(set(first)) > 4  # candidates differ from each other
    direct = pipeline.generate(count=4, seed=1, sampling=sampling)
    assert first[:4] == [dumps(d.model) if d.model else d.candidate.reason for d in direct]
    seen.clear()
    pipeline.generate(count=4, seed=1, sampling=sampling, judge=judge)
    assert seen == first
