"""The four training stages, in the order they must run: the sketch VAE, then the box
denoiser and the sketch denoiser (both DDPM, epsilon prediction, the paper's L2 loss), then
the retrieval database. The sketch denoiser and the database need the trained VAE, since
they live in its latent space.

Every stage writes into one output directory: OUT/vae, OUT/box_denoiser, OUT/sketch_denoiser
(diffusers save_pretrained: config JSON + safetensors), OUT/scheduler (the noise schedule
both denoisers train on: the one already there, else a new run's) and OUT/retrieval; once
all of them are there, every stage that ends with the set complete writes the index that
makes OUT a pipeline folder (`pipeline.write_index`) and the networks' ONNX graphs in
OUT/onnx (`onnx_export`), so a retrained network never leaves stale graphs behind. Training stages also leave
OUT/checkpoints/<stage>/ and OUT/logs/<stage>.jsonl (see `loop`). `network`
overrides the constructor arguments of a stage's network (tests use tiny ones); the defaults
are the models' own.

ddpm_loss draws its noise on the CPU from the step's generator, so the diffusion targets x0
stay on the CPU and only the network runs on the device: the noise is the same on any device.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from diffusers import AutoencoderKL

from .. import defaults
from ..generation import encoding as enc
from ..generation.diffusion import ddpm_loss, load_schedule, save_schedule, train_scheduler
from ..generation.networks.box_denoiser import BoxDenoiser
from ..generation.networks.onnx_export import export_onnx
from ..generation.networks.sketch_denoiser import SketchDenoiser
from ..generation.networks.sketch_vae import build_sketch_vae, encode_mean, vae_loss
from ..generation.pipeline import COMPONENTS, write_index
from ..generation.retrieval import SketchRetrieval
from ..part.recad_json import read_json
from . import TrainingError
from .data import RasterDataset, box_set_batches, guidance_histogram, load_training_data, raster_batches
from .loop import RunConfig, process_rank, resolve_device, train

#: Rasters per forward pass when encoding with the trained VAE (no gradients).
ENCODE_BATCH = 512
VAE_DIR, BOX_DIR, SKETCH_DIR, RETRIEVAL_DIR, SCHEDULE_DIR = (COMPONENTS[k] for k in (
    "vae", "box_denoiser", "sketch_denoiser", "retrieval", "scheduler"))


def _schedule(out_dir: Path):
    """The noise schedule of this output folder's denoisers: the saved one, else a new
    run's (saved by `_finish` once a denoiser is trained, so the other trains on the same)."""
    folder = out_dir / SCHEDULE_DIR
    return load_schedule(folder) if folder.is_dir() else train_scheduler()


def _finish(out_dir: Path, schedule=None) -> None:
    """On the main process: save the schedule a denoiser trained on (when the folder has
    none yet), then, once every component is in the folder, write the pipeline index and
    export the networks' ONNX graphs into it."""
    if process_rank()[0] != 0:
        return
    if schedule is not None and not (out_dir / SCHEDULE_DIR).is_dir():
        save_schedule(schedule, out_dir / SCHEDULE_DIR)
    if all((out_dir / folder).is_dir() for folder in COMPONENTS.values()):
        write_index(out_dir, read_json(out_dir / BOX_DIR / "config.json")["n_max"])
        export_onnx(out_dir)


def _load_vae(out_dir: Path, device: torch.device) -> AutoencoderKL:
    path = out_dir / VAE_DIR
    if not (path / "config.json").is_file():
        raise TrainingError(f"{path}: no trained sketch VAE there; run `recad train vae --out {out_dir}` first")
    return AutoencoderKL.from_pretrained(path, low_cpu_mem_usage=False).to(device).eval()


def _encode_all(vae: AutoencoderKL, rasters: RasterDataset, device: torch.device) -> torch.Tensor:
    """Posterior means (U, 3, 4, 4) of all rasters, on the CPU."""
    chunks = [encode_mean(vae, rasters[np.arange(i, min(i + ENCODE_BATCH, len(rasters)))].to(device)).cpu()
              for i in range(0, len(rasters), ENCODE_BATCH)]
    return torch.cat(chunks)


def train_vae(data_dir: str | Path, out_dir: str | Path, *, steps: int = defaults.TRAIN_STEPS["vae"],
              batch_size: int = defaults.TRAIN_BATCH["vae"], lr: float = defaults.TRAIN_LR, seed: int = defaults.SEED, device: str = defaults.DEVICE,
              n_max: int = defaults.N_MAX, checkpoint_every: int = defaults.CHECKPOINT_EVERY,
              kl_weight: float = defaults.TRAIN_KL_WEIGHT, network: Mapping[str, Any] | None = None,
              progress: bool = True, augment: bool = False, one_piece_only: bool = False,
              ema: bool = defaults.TRAIN_EMA["vae"]) -> dict:
    """The sketch VAE on the dataset's unique rasters (MSE + kl_weight * KL); saved to OUT/vae."""
    out, data, dev = Path(out_dir), load_training_data(data_dir, n_max, augment=augment, one_piece_only=one_piece_only), resolve_device(device)
    rasters = RasterDataset(data.rasters)

    def loss_fn(vae, batch, generator):  # the posterior sample draws from torch's step-seeded RNG
        return vae_loss(vae, rasters[batch["index"]].to(dev), kl_weight)

    summary = train(RunConfig("vae", out, steps, batch_size, lr, seed, device, checkpoint_every, progress, ema),
                    lambda: build_sketch_vae(**(network or {})), loss_fn, raster_batches(data, batch_size, seed),
                    lambda vae: vae.save_pretrained(out / VAE_DIR))
    _finish(out)
    return {**summary, **data.counts(), "model": str(out / VAE_DIR)}


def train_boxes(data_dir: str | Path, out_dir: str | Path, *, steps: int = defaults.TRAIN_STEPS["boxes"],
                batch_size: int = defaults.TRAIN_BATCH["boxes"], lr: float = defaults.TRAIN_LR, seed: int = defaults.SEED, device: str = defaults.DEVICE,
                n_max: int = defaults.N_MAX, checkpoint_every: int = defaults.CHECKPOINT_EVERY,
                network: Mapping[str, Any] | None = None, progress: bool = True, augment: bool = False,
                one_piece_only: bool = False, ema: bool = defaults.TRAIN_EMA["boxes"],
                box_space: str = defaults.TRAIN_BOX_SPACE, local_frames: bool = defaults.TRAIN_LOCAL_FRAMES) -> dict:
    """Stage 1, the box denoiser: noise on E_c (B, n_max, 6) in the coordinate space
    `box_space` (`encoding.BOX_SPACES`; in each box's sketch frame with `local_frames`),
    given E_g (B, n_max, 5). The dataset's guidance histogram and the space, fitted to its
    boxes, go into its config. Saved to OUT/box_denoiser."""
    out, data, dev = Path(out_dir), load_training_data(data_dir, n_max, augment=augment, one_piece_only=one_piece_only), resolve_device(device)
    histogram, scheduler = guidance_histogram(data.models), _schedule(out)
    space = enc.box_space_of(box_space, np.array([enc.box_coords(e.box) for m in data.models for e in m.extrusions]),
                             local=local_frames)

    def loss_fn(model, batch, generator):
        guide = batch["guide"].to(dev)
        denoise = lambda x, t: model(x.to(dev), guide, t.to(dev)).to(x.device)  # noqa: E731
        x0 = torch.from_numpy(enc.to_box_space(batch["coords"].numpy(), batch["guide"].numpy(), space))
        return ddpm_loss(denoise, x0, scheduler, generator), {}

    summary = train(RunConfig("boxes", out, steps, batch_size, lr, seed, device, checkpoint_every, progress, ema),
                    lambda: BoxDenoiser(n_max=n_max, guidance_histogram=histogram, box_space=space, **(network or {})), loss_fn,
                    box_set_batches(data, batch_size, seed), lambda model: model.save_pretrained(out / BOX_DIR))
    _finish(out, scheduler)
    return {**summary, **data.counts(), "model": str(out / BOX_DIR)}


def train_sketches(data_dir: str | Path, out_dir: str | Path, *, steps: int = defaults.TRAIN_STEPS["sketches"],
                   batch_size: int = defaults.TRAIN_BATCH["sketches"], lr: float = defaults.TRAIN_LR, seed: int = defaults.SEED,
                   device: str = defaults.DEVICE, n_max: int = defaults.N_MAX, checkpoint_every: int = defaults.CHECKPOINT_EVERY,
                   network: Mapping[str, Any] | None = None, progress: bool = True, augment: bool = False,
                   one_piece_only: bool = False, ema: bool = defaults.TRAIN_EMA["sketches"]) -> dict:
    """Stage 2, the sketch denoiser: noise on the slots' VAE latents / latent_scale
    (B, n_max, 3, 4, 4) given the boxes E = E_c || E_g (B, n_max, 11); with item_frames (the
    default), on one frame per extrusion (`encoding.first_slots`), the rows of each extrusion
    count a pass of their own. latent_scale, the std of all unique rasters' latents, goes
    into its config. Saved to OUT/sketch_denoiser."""
    out, data, dev = Path(out_dir), load_training_data(data_dir, n_max, augment=augment, one_piece_only=one_piece_only), resolve_device(device)
    latents = _encode_all(_load_vae(out, dev), RasterDataset(data.rasters), dev)
    latent_scale = float(latents.std())
    latents = latents / latent_scale
    scheduler = _schedule(out)
    config = {"latent_scale": latent_scale, "contact_maps": defaults.TRAIN_CONTACT_MAPS,
              "item_frames": defaults.TRAIN_ITEM_FRAMES, **(network or {})}

    def set_loss(model, boxes: torch.Tensor, raster: torch.Tensor, generator) -> torch.Tensor:
        boxes = boxes.to(dev)
        denoise = lambda x, t: model(x.to(dev), boxes, t.to(dev)).to(x.device)  # noqa: E731
        return ddpm_loss(denoise, latents[raster], scheduler, generator)

    def loss_fn(model, batch, generator):
        boxes = torch.cat([batch["coords"], batch["guide"]], dim=-1)
        if not config["item_frames"]:
            return set_loss(model, boxes, batch["raster"], generator), {}
        frames = [enc.first_slots(source) for source in batch["source"].numpy()]
        loss = torch.zeros(())
        for count in sorted({len(f) for f in frames}):
            rows = np.array([b for b, f in enumerate(frames) if len(f) == count])
            slots = np.stack([frames[b] for b in rows])
            framed = [torch.as_tensor(enc.take_frames(a.numpy(), rows, slots)) for a in (boxes, batch["raster"])]
            loss = loss + set_loss(model, *framed, generator) * (len(rows) / len(frames))
        return loss, {}

    summary = train(RunConfig("sketches", out, steps, batch_size, lr, seed, device, checkpoint_every, progress, ema),
                    lambda: SketchDenoiser(**config), loss_fn,
                    box_set_batches(data, batch_size, seed), lambda model: model.save_pretrained(out / SKETCH_DIR))
    _finish(out, scheduler)
    return {**summary, **data.counts(), "latent_scale": latent_scale, "model": str(out / SKETCH_DIR)}


def retrieval_choice(with_profiles: np.ndarray, max_entries: int, seed: int) -> np.ndarray:
    """Indices (ascending) of at most `max_entries` sketches, drawn by `seed`, those with
    vector profiles (`with_profiles[i]`) first: retrieval exists to hand out clean curves."""
    rng = np.random.default_rng(seed)
    vector, raster_only = np.flatnonzero(with_profiles), np.flatnonzero(~np.asarray(with_profiles, bool))
    order = np.concatenate([rng.permutation(vector), rng.permutation(raster_only)])
    return np.sort(order[:max_entries])


def train_retrieval(data_dir: str | Path, out_dir: str | Path, *, seed: int = defaults.SEED, device: str = defaults.DEVICE,
                    n_max: int = defaults.N_MAX, max_entries: int = defaults.RETRIEVAL_MAX_ENTRIES,
                    augment: bool = False, one_piece_only: bool = False) -> dict:
    """The retrieval database: VAE posterior means of the training sketches, flattened to 48
    floats, in OUT/retrieval/latents.safetensors ("latents", float32 (M, 48)), and the same
    sketches' Sketch.to_dict() (vector profiles and frame) in OUT/retrieval/sketches.jsonl.gz (one a line),
    in the same order. No training steps, and nothing pickled."""
    if max_entries < 1:
        raise TrainingError("--max-entries must be at least 1")
    began = time.perf_counter()
    out, data, dev = Path(out_dir), load_training_data(data_dir, n_max, augment=augment, one_piece_only=one_piece_only), resolve_device(device)
    chosen = retrieval_choice(data.with_profiles(), max_entries, seed)
    sketches = [data.sketch(int(i)) for i in chosen]
    latents = _encode_all(_load_vae(out, dev), RasterDataset(data.rasters[chosen]), dev)
    latents = latents.reshape(len(chosen), -1).float().contiguous()
    folder = out / RETRIEVAL_DIR
    if process_rank()[0] == 0:
        SketchRetrieval(latents, [s.to_dict() for s in sketches]).save(folder)
    _finish(out)
    return {"stage": "retrieval", "entries": len(chosen),
            "with_profiles": sum(bool(s.profiles) for s in sketches),
            "seconds": time.perf_counter() - began, **data.counts(), "model": str(folder)}
