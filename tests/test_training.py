"""Training stages on a tiny synthetic set with tiny networks: losses go down, runs are
reproducible bit for bit (same seed, and stopped + resumed), files load without pickle,
and the same command trains under torchrun with two CPU processes."""

from __future__ import annotations

import argparse
import gzip
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
torch = pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")
from safetensors.torch import load_file

from helpers import box, full_sketch, model_of, rect_loop
from recad_core.part.curves import Profile
from recad_core.generation.encoding import GUIDES
from recad_core.generation.networks.box_denoiser import BoxDenoiser
from recad_core.generation.networks.sketch_vae import encode_mean
from recad_core.generation.retrieval import SKETCHES_FILE
from recad_core.part.recad_json import save
from recad_core.part.sketch import Sketch
from recad_core.data.synth.generate import synthesize
from recad_core.training import TrainingError
from recad_core.commands import train as train_command
from recad_core.training.data import (RasterDataset, box_set_batches, guidance_histogram, load_training_data,
                                      raster_batches)
from recad_core.training.stages import train_boxes, train_retrieval, train_sketches, train_vae

VAE_NET = {"channels": (8, 8, 8, 8), "groups": 4}
BOX_NET = {"width": 32, "layers": 1, "heads": 2, "feedforward": 64}
SKETCH_NET = {"cond_dim": 16, "own_box_channels": 4, "block_channels": (8, 16), "head_dim": 8, "groups": 4}
REPO = Path(__file__).resolve().parents[1]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synth")
    synthesize(count=24, seed=1, out=out, progress=False)
    return out


@pytest.fixture(scope="module")
def vae_out(data_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An output directory holding a (barely) trained tiny VAE."""
    out = tmp_path_factory.mktemp("vae_out")
    train_vae(data_dir, out, steps=40, batch_size=16, network=VAE_NET, progress=False)
    return out


def with_vae(vae_out: Path, out: Path) -> Path:
    shutil.copytree(vae_out / "vae", out / "vae")
    return out


def log(out: Path, stage: str) -> list[dict]:
    return [json.loads(line) for line in (out / "logs" / f"{stage}.jsonl").read_text().splitlines()]


def weights(folder: Path) -> dict[str, torch.Tensor]:
    return load_file(folder / "diffusion_pytorch_model.safetensors")


def identical(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


# --- data --------------------------------------------------------------------------------

def test_load_dedups_rasters_and_skips_bad_and_long_models(data_dir: Path, tmp_path: Path) -> None:
    root = tmp_path / "data"
    shutil.copytree(data_dir, root)
    (root / "broken.recad.json").write_text("{")
    full = load_training_data(data_dir, n_max=6)
    data = load_training_data(root, n_max=2)
    long = sum(len(m) > 2 for m in full.models)
    assert 0 < long < len(full.models)
    assert (data.unreadable, data.too_many_extrusions, len(data.models)) == (1, long, len(full.models) - long)
    assert len({r.tobytes() for r in full.rasters}) == len(full.rasters) == len(full.sketches)
    assert len(full.rasters) < sum(len(m) for m in full.models)  # the synthetic set repeats sketches
    for m, index in zip(full.models, full.raster_index):
        for ext, u in zip(m.extrusions, index):
            assert np.array_equal(full.rasters[u], ext.sketch.raster)
            assert np.array_equal(full.sketches[u].raster, ext.sketch.raster)
    with pytest.raises(TrainingError, match="no usable models"):
        load_training_data(root / "broken.recad.json", n_max=6)


def test_source_sketch_prefers_vector_profiles(tmp_path: Path) -> None:
    vector = Sketch.from_profiles([Profile(rect_loop(0, 0, 1, 1))], (1, 1))
    assert np.array_equal(vector.raster, full_sketch().raster)
    save(model_of((box(), full_sketch())), tmp_path / "a.recad.json")
    save(model_of((box(), vector)), tmp_path / "b.recad.json")
    data = load_training_data(tmp_path, n_max=6)
    assert len(data.rasters) == 1 and data.sketches[0].profiles


def test_guidance_histogram_counts_sorted_multisets() -> None:
    s = full_sketch()
    models = [model_of((box(direction="z"), s)),
              model_of((box(direction="z"), s), (box(direction="x", op="subtract"), s)),
              model_of((box(direction="x"), s), (box(direction="z", op="subtract"), s)),
              model_of((box(direction="z"), s), (box(direction="x", op="subtract"), s)),
              model_of((box(direction="y"), s))]
    assert guidance_histogram(models) == [
        [2, [["x", "subtract"], ["z", "union"]]],
        [1, [["x", "union"], ["z", "subtract"]]],
        [1, [["y", "union"]]],
        [1, [["z", "union"]]]]


def test_raster_batches_are_permutations_per_epoch(data_dir: Path) -> None:
    data = load_training_data(data_dir, n_max=6)
    u = len(data.rasters)
    batches = raster_batches(data, batch_size=u + 3, seed=5)  # every batch crosses an epoch's end
    stream = np.concatenate([batches(s)["index"] for s in range(3)])
    assert all(sorted(stream[e * u:(e + 1) * u]) == list(range(u)) for e in range(3))
    assert not np.array_equal(stream[:u], stream[u:2 * u])
    assert np.array_equal(raster_batches(data, batch_size=u + 3, seed=5)(2)["index"], batches(2)["index"])
    assert RasterDataset(data.rasters)[np.arange(4)].shape == (4, 1, 32, 32)


def test_box_set_batches_repad_each_epoch_from_the_models_own_extrusions(data_dir: Path) -> None:
    data = load_training_data(data_dir, n_max=6)
    m = len(data.models)
    batches = box_set_batches(data, batch_size=m, seed=3)
    first, second = batches(0), batches(1)
    assert first["coords"].shape == (m, 6, 6) and first["guide"].shape == (m, 6, GUIDES)
    assert first["raster"].shape == (m, 6)
    assert not np.array_equal(first["raster"], second["raster"])
    assert np.array_equal(box_set_batches(data, batch_size=m, seed=3)(1)["coords"], second["coords"])
    # every slot is a real extrusion of one model: coords and rasters of the same extrusion
    pairs = {(tuple(np.float32([*e.box.min, *e.box.max])), data.raster_index[i][j])
             for i, mo in enumerate(data.models) for j, e in enumerate(mo.extrusions)}
    for coords, rasters in zip(first["coords"], first["raster"]):
        assert all((tuple(c), r) in pairs for c, r in zip(coords, rasters))


# --- stages --------------------------------------------------------------------------------

def early_late(out: Path, stage: str, k: int = 5) -> tuple[float, float]:
    losses = [e["loss"] for e in log(out, stage)]
    return float(np.mean(losses[:k])), float(np.mean(losses[-k:]))


def test_vae_loss_goes_down_and_model_is_saved(vae_out: Path) -> None:
    early, late = early_late(vae_out, "vae")
    assert late < 0.7 * early
    assert {"mse", "kl", "seconds"} <= log(vae_out, "vae")[-1].keys()
    assert (vae_out / "vae" / "diffusion_pytorch_model.safetensors").is_file()


def test_box_loss_goes_down_and_config_carries_histogram(data_dir: Path, tmp_path: Path) -> None:
    summary = train_boxes(data_dir, tmp_path, steps=80, batch_size=32, network=BOX_NET, progress=False)
    early, late = early_late(tmp_path, "boxes")
    assert late < 0.7 * early
    assert summary["steps"] == 80 and summary["final_loss"] == log(tmp_path, "boxes")[-1]["loss"]
    config = json.loads((tmp_path / "box_denoiser" / "config.json").read_text())
    models = load_training_data(data_dir, 6).models
    assert config["n_max"] == 6 and config["guidance_histogram"] == guidance_histogram(models)


def test_sketch_loss_goes_down_and_config_carries_latent_scale(data_dir: Path, vae_out: Path, tmp_path: Path) -> None:
    out = with_vae(vae_out, tmp_path)
    summary = train_sketches(data_dir, out, steps=40, batch_size=8, network=SKETCH_NET, progress=False)
    early, late = early_late(out, "sketches")
    assert late < 0.85 * early
    config = json.loads((out / "sketch_denoiser" / "config.json").read_text())
    assert config["latent_scale"] == pytest.approx(summary["latent_scale"]) and summary["latent_scale"] > 0


def test_an_item_frames_sketch_denoiser_trains_on_one_frame_per_extrusion(data_dir: Path, vae_out: Path,
                                                                          tmp_path: Path, monkeypatch) -> None:
    from recad_core.generation.networks.sketch_denoiser import SketchDenoiser
    from recad_core.training.data import load_training_data

    frames = set()
    forward = SketchDenoiser.forward
    monkeypatch.setattr(SketchDenoiser, "forward", lambda self, x, b, t: frames.add(x.shape[1]) or forward(self, x, b, t))
    sizes = {len(m) for m in load_training_data(data_dir, 6).models}
    for item_frames, seen in ((True, sizes), (False, {6})):
        frames.clear()
        out = with_vae(vae_out, tmp_path / str(item_frames))
        train_sketches(data_dir, out, steps=6, batch_size=8, network={**SKETCH_NET, "item_frames": item_frames},
                       progress=False)
        assert json.loads((out / "sketch_denoiser" / "config.json").read_text())["item_frames"] is item_frames
        assert frames <= seen and len(frames) >= min(2, len(seen))


def test_sketches_and_retrieval_need_a_trained_vae(data_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(TrainingError, match="no trained sketch VAE.*recad train vae"):
        train_sketches(data_dir, tmp_path, steps=1, batch_size=2, network=SKETCH_NET, progress=False)
    with pytest.raises(TrainingError, match="no trained sketch VAE"):
        train_retrieval(data_dir, tmp_path)


STAGES = {
    "vae": lambda data, out, **kw: train_vae(data, out, batch_size=8, network=VAE_NET, **kw),
    "boxes": lambda data, out, **kw: train_boxes(data, out, batch_size=8, network=BOX_NET, **kw),
    "sketches": lambda data, out, **kw: train_sketches(data, out, batch_size=4, network=SKETCH_NET, **kw),
}
FOLDERS = {"vae": "vae", "boxes": "box_denoiser", "sketches": "sketch_denoiser"}


@pytest.mark.parametrize("stage", list(STAGES))
def test_same_seed_same_weights_and_resume_is_exact(stage: str, data_dir: Path, vae_out: Path, tmp_path: Path) -> None:
    run, folder = STAGES[stage], FOLDERS[stage]
    outs = {name: with_vae(vae_out, tmp_path / name) for name in ("a", "b", "resumed", "other_seed")}
    for name in ("a", "b"):
        run(data_dir, outs[name], steps=6, checkpoint_every=4, progress=False)
    run(data_dir, outs["other_seed"], steps=6, seed=1, progress=False)
    first = run(data_dir, outs["resumed"], steps=4, checkpoint_every=2, progress=False)  # "stopped" at step 4
    second = run(data_dir, outs["resumed"], steps=6, checkpoint_every=2, progress=False)
    a = weights(outs["a"] / folder)
    assert identical(a, weights(outs["b"] / folder))
    assert identical(a, weights(outs["resumed"] / folder))
    assert not identical(a, weights(outs["other_seed"] / folder))
    assert (first["resumed_from"], second["resumed_from"]) == (0, 4)
    assert [e["step"] for e in log(outs["resumed"], stage)] == [1, 2, 3, 4, 5, 6]
    assert [e["loss"] for e in log(outs["resumed"], stage)] == [e["loss"] for e in log(outs["a"], stage)]


def test_ema_saves_the_moving_average_of_the_same_training_path(data_dir: Path, tmp_path: Path) -> None:
    outs = {name: tmp_path / name for name in ("raw", "ema", "ema_resumed")}
    train_boxes(data_dir, outs["raw"], steps=6, batch_size=8, network=BOX_NET, progress=False, ema=False)
    train_boxes(data_dir, outs["ema"], steps=6, batch_size=8, network=BOX_NET, progress=False, ema=True)
    for steps in (4, 6):  # stopped at step 4, then resumed
        train_boxes(data_dir, outs["ema_resumed"], steps=steps, batch_size=8, checkpoint_every=2, network=BOX_NET,
                    progress=False, ema=True)
    last = {name: torch.load(out / "checkpoints" / "boxes" / "step-00000006.pt", weights_only=True)
            for name, out in outs.items()}
    assert identical(last["raw"]["model"], last["ema"]["model"])  # the average does not steer training
    assert "ema" not in last["raw"] and last["ema"]["ema"]["optimization_step"] == 6
    saved = {name: weights(out / "box_denoiser") for name, out in outs.items()}
    assert identical(saved["raw"], last["raw"]["model"])
    assert not identical(saved["ema"], saved["raw"])
    assert identical(saved["ema"], saved["ema_resumed"])
    names = [name for name, _ in BoxDenoiser(**BOX_NET).named_parameters()]
    averaged = dict(zip(names, last["ema"]["ema"]["shadow_params"], strict=True))
    assert all(torch.equal(saved["ema"][k], v) for k, v in averaged.items())
    with pytest.raises(TrainingError, match="same settings"):  # a raw run's checkpoint does not resume with ema
        train_boxes(data_dir, outs["raw"], steps=8, batch_size=8, network=BOX_NET, progress=False, ema=True)


def test_checkpoints_load_weights_only_and_refuse_other_settings(data_dir: Path, tmp_path: Path) -> None:
    train_boxes(data_dir, tmp_path, steps=5, batch_size=8, checkpoint_every=1, network=BOX_NET, progress=False)
    found = sorted((tmp_path / "checkpoints" / "boxes").glob("step-*.pt"))
    assert [p.name for p in found] == ["step-00000004.pt", "step-00000005.pt"]  # older ones pruned
    state = torch.load(found[-1], weights_only=True)
    assert state["step"] == 5 and {"model", "optimizer", "rng", "settings"} <= state.keys()
    assert {"shared", "torch", "numpy", "python"} == state["rng"].keys()
    with pytest.raises(TrainingError, match="same settings"):
        train_boxes(data_dir, tmp_path, steps=6, batch_size=8, seed=2, network=BOX_NET, progress=False)
    with pytest.raises(TrainingError, match="past --steps"):
        train_boxes(data_dir, tmp_path, steps=3, batch_size=8, network=BOX_NET, progress=False)


def test_retrieval_database_loads_without_pickle(data_dir: Path, vae_out: Path, tmp_path: Path) -> None:
    out = with_vae(vae_out, tmp_path)
    data = load_training_data(data_dir, 6)
    summary = train_retrieval(data_dir, out, max_entries=10, seed=4)
    latents = load_file(out / "retrieval" / "latents.safetensors")["latents"]
    lines = gzip.decompress((out / "retrieval" / SKETCHES_FILE).read_bytes()).splitlines()
    entries = [json.loads(line) for line in lines]
    assert latents.dtype == torch.float32 and latents.shape == (10, 48) and len(entries) == 10
    assert summary["entries"] == summary["with_profiles"] == 10
    sketches = [Sketch.from_dict(e) for e in entries]
    assert all(s.profiles for s in sketches)
    # each row is the VAE's posterior mean of the sketch stored beside it
    from diffusers import AutoencoderKL
    vae = AutoencoderKL.from_pretrained(out / "vae", low_cpu_mem_usage=False)
    raster = torch.from_numpy(np.stack([s.raster for s in sketches])).float()[:, None]
    assert torch.allclose(encode_mean(vae, raster).reshape(10, -1), latents, atol=1e-5)
    known = {r.tobytes() for r in data.rasters}
    assert all(s.raster.tobytes() in known for s in sketches)
    train_retrieval(data_dir, out, max_entries=1000, seed=4)
    assert len(load_file(out / "retrieval" / "latents.safetensors")["latents"]) == len(data.rasters)


# --- command line --------------------------------------------------------------------------

def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="recad")
    train_command.add_parser(p.add_subparsers(dest="command", required=True))
    return p


def test_cli_trains_a_stage(data_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    args = parser().parse_args(["train", "boxes", "--data", str(data_dir), "--out", str(tmp_path),
                                "--steps", "2", "--batch-size", "4", "--seed", "3"])
    assert args.run(args) == 0
    out = capsys.readouterr().out
    assert out.startswith("boxes: 2 steps") and "24 models" in out
    assert (tmp_path / "box_denoiser" / "config.json").is_file()
    with pytest.raises(SystemExit):
        parser().parse_args(["train", "boxes", "--data", "d", "--out", "o", "--seed", "-1"])


def test_the_cli_trains_boxes_in_the_space_it_is_given_fitted_to_the_training_boxes(data_dir: Path,
                                                                                      tmp_path: Path) -> None:
    from recad_core.generation import encoding as enc

    args = parser().parse_args(["train", "boxes", "--data", str(data_dir), "--out", str(tmp_path), "--steps", "2",
                                "--batch-size", "4", "--box-space", "centre_log_size", "--local-frames"])
    assert args.run(args) == 0
    coords = np.array([enc.box_coords(e.box) for m in load_training_data(data_dir, 6).models for e in m.extrusions])
    saved = json.loads((tmp_path / "box_denoiser" / "config.json").read_text())["box_space"]
    assert saved == enc.box_space_of(enc.CENTRE_LOG_SIZE, coords, local=True)
    assert saved["local"] and saved["size_std"] > 0


TORCHRUN_SCRIPT = """
import argparse, sys
from recad_core.commands import train
p = argparse.ArgumentParser(prog="recad")
train.add_parser(p.add_subparsers(dest="command", required=True))
args = p.parse_args()
sys.exit(args.run(args))
"""


def test_torchrun_two_cpu_processes(data_dir: Path, tmp_path: Path) -> None:
    torchrun = Path(sys.executable).parent / "torchrun"
    script = tmp_path / "train.py"
    script.write_text(TORCHRUN_SCRIPT)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
           "PYTHONFAULTHANDLER": "1"}
    run = subprocess.Popen([str(torchrun), "--standalone", "--nproc_per_node=2", str(script), "train", "boxes",
                            "--data", str(data_dir), "--out", str(out), "--steps", "4", "--batch-size", "8",
                            "--checkpoint-every", "2"], env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = run.communicate(timeout=180)
    except subprocess.TimeoutExpired:
        # A worker that hangs (twice in 2026-12-25's CI runs, after training had finished) is
        # aborted, so that faulthandler prints where each of its threads stood.
        subprocess.run(["pkill", "-ABRT", "-f", str(script)])
        stdout, stderr = run.communicate(timeout=60)
        pytest.fail(f"torchrun hung; its workers' stacks when aborted:\n{stderr[-12000:]}\n{stdout[-2000:]}")
    assert run.returncode == 0, stderr[-3000:]
    assert stdout.count("boxes: 4 steps") == 1 and "on 2 process(es)" in stdout
    assert [e["step"] for e in log(out, "boxes")] == [1, 2, 3, 4]
    assert (out / "box_denoiser" / "diffusion_pytorch_model.safetensors").is_file()
    assert torch.load(out / "checkpoints" / "boxes" / "step-00000004.pt", weights_only=True)["step"] == 4


def test_the_stages_together_make_a_pipeline_folder_that_loads(data_dir: Path, vae_out: Path, tmp_path: Path) -> None:
    from recad_core.generation.diffusion import train_scheduler
    from recad_core.options import Sampling
    from recad_core.generation.pipeline import INDEX_FILE, RecadPipeline

    out = with_vae(vae_out, tmp_path)
    train_boxes(data_dir, out, steps=2, batch_size=8, network=BOX_NET, progress=False)
    assert (out / "scheduler" / "scheduler_config.json").is_file()  # the schedule the boxes trained on
    assert not (out / INDEX_FILE).exists()  # not a pipeline yet: no sketch denoiser, no retrieval
    train_sketches(data_dir, out, steps=2, batch_size=4, network=SKETCH_NET, progress=False)
    train_retrieval(data_dir, out, max_entries=10)
    index = json.loads((out / INDEX_FILE).read_text())
    assert index["n_max"] == 6 and set(index["components"]) == {"vae", "box_denoiser", "sketch_denoiser",
                                                                  "scheduler", "retrieval"}
    # and the networks' ONNX graphs, from the weights the stages saved
    assert set(index["onnx"]) == {"box_denoiser", "sketch_denoiser", "vae_decoder", "vae_encoder"}
    assert all((out / entry["file"]).is_file() for entry in index["onnx"].values())
    for backend in ("onnx", "torch"):
        pipeline = RecadPipeline.from_pretrained(out, backend=backend)
        assert np.array_equal(pipeline.schedule.alphas_cumprod, train_scheduler().alphas_cumprod.numpy())
        assert len(pipeline.generate(count=2, sampling=Sampling(steps=2, box_steps=2))) == 2


def test_the_bundled_recipe_is_recad_train_s_defaults() -> None:
    """scripts/train_bundled.sh states no step counts, batch sizes or learning rate: it runs
    the defaults, so the recipe is written once (defaults.TRAIN_*)."""
    script = (REPO / "scripts" / "train_bundled.sh").read_text()
    runs = [line.strip() for line in script.splitlines() if line.strip().startswith("$recad train")]
    assert [line.split()[2] for line in runs] == ["vae", "boxes", "sketches", "retrieval"]
    for line in runs:
        assert "--batch-size" not in line and "--lr" not in line and "--n-max" not in line
        assert "--steps" not in line or "${" in line  # only an explicit override
    args = parser().parse_args(["train", "boxes", "--data", "d", "--out", "o"])
    assert args.steps is None and args.batch_size is None  # the stage functions' defaults apply
    from recad_core import defaults
    import inspect

    assert inspect.signature(train_boxes).parameters["steps"].default == defaults.TRAIN_STEPS["boxes"]
    assert inspect.signature(train_vae).parameters["batch_size"].default == defaults.TRAIN_BATCH["vae"]
