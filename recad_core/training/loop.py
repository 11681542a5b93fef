"""The one training loop every stage runs: AdamW at a fixed learning rate (5e-4, the paper's)
for a fixed number of steps, checkpoints that a rerun resumes from by itself, a JSONL loss
log and a progress bar, and the same code on one CPU or under `torchrun` with DDP.

With `ema`, the loop also keeps an exponential moving average of the weights (diffusers'
EMAModel, with its warm-up, so the average forgets the first, poor steps) and saves that
average instead of the last step's weights: the usual answer for diffusion models trained
at a fixed learning rate, whose last weights are one noisy point of a still-moving walk.
The raw weights' path is the same with or without it.

Reproducibility is the contract: the same settings give bit-identical weights (on the same
machine, thread count and world size), and a run stopped after a checkpoint and resumed
gives the same weights as one that never stopped. That holds because
  * batches are a pure function of (seed, step) (`data.EpochBatches`), so there is no
    loader state to restore;
  * all randomness of a step (diffusion noise and timesteps through the generator handed to
    the loss, torch's global RNG for anything else, e.g. the VAE's posterior sample) is seeded
    from one `shared` torch.Generator that every rank advances identically: each step draws
    one seed per rank from it, so ranks get different noise but rank 0's checkpoint restores
    every rank. Data do not depend on the number of ranks; noise draws do (statistically
    the same);
  * a checkpoint holds model, optimizer, step and every RNG state (the shared generator and
    the global ones of torch, numpy and python, seeded at start), and only plain containers,
    numbers, strings and tensors: it is written with torch.save and read back with
    torch.load(weights_only=True), which runs no pickled code.

Distributed: under torchrun (WORLD_SIZE > 1) the process group is gloo on CPU or nccl with
--device cuda; each rank trains on its equal slice of every global batch (the global batch
size is the setting, so the data seen do not depend on the rank count), DDP averages the
gradients, and only rank 0 writes checkpoints, the log and the final model.
"""

from __future__ import annotations

import json
import os
import random
import re
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from diffusers.training_utils import EMAModel
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

from .. import defaults
from ..fileio import write_atomic
from ..hardware import DEVICES
from . import TrainingError

#: Checkpoints kept per stage (older ones are deleted once a newer one is written).
KEEP_CHECKPOINTS = 2

Batch = dict[str, torch.Tensor]
#: (model, this rank's slice of the batch on the CPU, generator) -> (loss, extra metrics).
LossFn = Callable[[nn.Module, Batch, torch.Generator], tuple[torch.Tensor, dict[str, float]]]
#: Global batch `step` (from 0) as numpy arrays with the batch on the first axis.
BatchFn = Callable[[int], dict[str, np.ndarray]]


@dataclass(frozen=True)
class RunConfig:
    stage: str
    out_dir: Path
    steps: int
    batch_size: int
    lr: float = defaults.TRAIN_LR
    seed: int = defaults.SEED
    device: str = defaults.DEVICE
    checkpoint_every: int = defaults.CHECKPOINT_EVERY
    progress: bool = True
    ema: bool = False

    def checkpoint_dir(self) -> Path:
        return Path(self.out_dir) / "checkpoints" / self.stage

    def log_path(self) -> Path:
        return Path(self.out_dir) / "logs" / f"{self.stage}.jsonl"


def process_rank() -> tuple[int, int]:
    """(rank, world size) as torchrun sets them; (0, 1) in a plain run."""
    return int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))


def resolve_device(device: str) -> torch.device:
    """The torch device of `--device` for this process (under torchrun, cuda is LOCAL_RANK's GPU)."""
    if device not in DEVICES:
        raise TrainingError(f"--device {device!r}: choose one of {', '.join(DEVICES)}")
    if device == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise TrainingError("--device cuda: this torch sees no CUDA device")
    # deterministic cuBLAS needs this before its first use
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed)
    random.seed(seed)


@contextmanager
def _deterministic() -> Iterator[None]:
    """Deterministic kernels where torch has them (a warning, not an error, where not)."""
    before = torch.are_deterministic_algorithms_enabled(), torch.is_deterministic_algorithms_warn_only_enabled()
    torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(before[0], warn_only=before[1])


@contextmanager
def _process_group(device: torch.device) -> Iterator[tuple[int, int]]:
    """Joins torchrun's process group when there is one; yields (rank, world size)."""
    rank, world = process_rank()
    if world == 1 or dist.is_initialized():
        yield (dist.get_rank(), dist.get_world_size()) if dist.is_initialized() else (0, 1)
        return
    if device.type == "cuda":
        torch.cuda.set_device(device)
    dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    try:
        yield dist.get_rank(), dist.get_world_size()
    finally:
        dist.destroy_process_group()


class _Objective(nn.Module):
    """The loss as a module's forward, so DDP sees the model's whole use (the VAE's loss
    calls encode and decode, not forward) and synchronizes its gradients."""

    def __init__(self, model: nn.Module, loss_fn: LossFn):
        super().__init__()
        self.model = model
        self.loss_fn = loss_fn

    def forward(self, batch: Batch, generator: torch.Generator) -> tuple[torch.Tensor, dict[str, float]]:
        return self.loss_fn(self.model, batch, generator)


# --- checkpoints -------------------------------------------------------------------------

_CHECKPOINT = re.compile(r"step-(\d+)\.pt")


def _checkpoints(directory: Path) -> list[tuple[int, Path]]:
    """(step, path) of the checkpoints in `directory`, oldest first."""
    if not directory.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in directory.iterdir() if (m := _CHECKPOINT.fullmatch(p.name))]
    return sorted(found)


def _rng_state(shared: torch.Generator) -> dict:
    _, keys, pos, has_gauss, cached = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    return {"shared": shared.get_state(), "torch": torch.get_rng_state(),
            "numpy": {"keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                      "has_gauss": int(has_gauss), "cached_gaussian": float(cached)},
            "python": {"version": version, "internal": list(internal), "gauss_next": gauss_next}}


def _set_rng_state(state: dict, shared: torch.Generator) -> None:
    shared.set_state(state["shared"])
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state(("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],
                         n["cached_gaussian"]))
    p = state["python"]
    random.setstate((p["version"], tuple(p["internal"]), p["gauss_next"]))


def _settings(config: RunConfig) -> dict:
    """What a checkpoint must agree on with the run that resumes it."""
    settings = {"stage": config.stage, "seed": config.seed, "batch_size": config.batch_size, "lr": config.lr}
    # only when on, so checkpoints written before the option still resume without it
    return {**settings, "ema": True} if config.ema else settings


def _save_checkpoint(config: RunConfig, state: dict) -> None:
    directory = config.checkpoint_dir()
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"step-{state['step']:08d}.pt"
    tmp = directory / f".{path.name}.tmp"
    torch.save(state, tmp)
    os.replace(tmp, path)  # a killed run never leaves a half checkpoint that looks like the latest
    for _, old in _checkpoints(directory)[:-KEEP_CHECKPOINTS]:
        old.unlink(missing_ok=True)


def _load_latest(config: RunConfig) -> dict | None:
    found = _checkpoints(config.checkpoint_dir())
    if not found:
        return None
    step, path = found[-1]
    state = torch.load(path, map_location="cpu", weights_only=True)
    if state["settings"] != _settings(config):
        raise TrainingError(f"{path} was written with {state['settings']}, this run has {_settings(config)}: "
                            f"run with the same settings to resume, or remove {config.checkpoint_dir()}")
    if step > config.steps:
        raise TrainingError(f"{path} is at step {step}, past --steps {config.steps}")
    return state


def _moving_average(model: nn.Module) -> EMAModel:
    return EMAModel(model.parameters(), decay=defaults.TRAIN_EMA_MAX_DECAY, use_ema_warmup=True,
                    power=defaults.TRAIN_EMA_POWER)


def _resume(config: RunConfig, model: nn.Module, optimizer: torch.optim.Optimizer, ema: EMAModel | None,
            shared: torch.Generator) -> tuple[int, float, float]:
    """Load the latest checkpoint, if any, into model, optimizer, moving average and RNGs;
    (step, seconds, loss) it was at, or (0, 0.0, nan)."""
    state = _load_latest(config)
    if state is None:
        return 0, 0.0, float("nan")
    try:
        model.load_state_dict(state["model"])
    except RuntimeError as exc:
        raise TrainingError(f"the checkpoint in {config.checkpoint_dir()} does not fit this model "
                            f"(another network size or --n-max?): {exc}") from None
    optimizer.load_state_dict(state["optimizer"])
    if ema is not None:
        ema.load_state_dict(state["ema"])
    _set_rng_state(state["rng"], shared)
    return state["step"], state["seconds"], state["loss"]


def _restart_log(path: Path, resume_step: int) -> None:
    """Keep the log lines of steps the resumed checkpoint covers (a killed run may have
    logged steps after its last checkpoint; they are trained again)."""
    kept = []
    if resume_step and path.is_file():
        kept = [line for line in path.read_text(encoding="utf-8").splitlines()
                if line.strip() and json.loads(line)["step"] <= resume_step]
    write_atomic(path, "".join(line + "\n" for line in kept))


# --- the loop ----------------------------------------------------------------------------

def train(config: RunConfig, build_model: Callable[[], nn.Module], loss_fn: LossFn, batches: BatchFn,
          save_model: Callable[[nn.Module], None]) -> dict:
    """Train `build_model()` (built after seeding, so its initial weights follow the seed)
    for `config.steps` steps of `loss_fn` on `batches`, resuming from the latest checkpoint
    when there is one; rank 0 then calls `save_model` on the trained model (its moving
    average, with `config.ema`). Returns a summary:
    stage, steps, resumed_from, final_loss, seconds (all runs of this training together),
    world_size."""
    if config.steps < 1 or config.batch_size < 1 or config.checkpoint_every < 1:
        raise TrainingError("steps, batch size and checkpoint interval must be at least 1")
    device = resolve_device(config.device)
    with _deterministic(), _process_group(device) as (rank, world):
        if config.batch_size % world:
            raise TrainingError(f"--batch-size {config.batch_size} does not split evenly over {world} processes")
        shard = config.batch_size // world
        seed_everything(config.seed)
        shared = torch.Generator().manual_seed(config.seed)
        model = build_model().to(device)
        optimizer = torch.optim.AdamW(model.parameters(), lr=config.lr)
        ema = _moving_average(model) if config.ema else None
        start, seconds, loss_value = _resume(config, model, optimizer, ema, shared)
        objective: nn.Module = _Objective(model, loss_fn)
        if world > 1:
            # broadcasts rank 0's weights: no rank is still reading the checkpoint after this
            objective = DistributedDataParallel(objective, device_ids=[device.index] if device.type == "cuda" else None)
        main = rank == 0
        log = None
        if main:
            _restart_log(config.log_path(), start)
            log = config.log_path().open("a", encoding="utf-8")
        forked = [device.index or 0] if device.type == "cuda" else []
        bar = tqdm(total=config.steps, initial=start, desc=config.stage, unit="step", file=sys.stderr,
                   disable=not (config.progress and main), dynamic_ncols=True)
        began = time.perf_counter() - seconds
        try:
            for step in range(start, config.steps):
                batch = {k: torch.from_numpy(np.ascontiguousarray(v[rank * shard:(rank + 1) * shard]))
                         for k, v in batches(step).items()}
                step_seed = int(torch.randint(0, 2**62, (world,), generator=shared)[rank])
                generator = torch.Generator().manual_seed(step_seed)
                with torch.random.fork_rng(devices=forked):
                    torch.manual_seed(step_seed)
                    loss, extras = objective(batch, generator)
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                optimizer.step()
                if ema is not None:
                    ema.step(model.parameters())
                values = torch.tensor([loss.item(), *extras.values()], dtype=torch.float64)
                if world > 1:  # the log shows the global batch's loss (nccl reduces on the GPU)
                    on_device = values.to(device)
                    dist.all_reduce(on_device)
                    values = on_device.cpu() / world
                loss_value, seconds = float(values[0]), time.perf_counter() - began
                done = step + 1
                if main:
                    entry = {"step": done, "loss": loss_value,
                             **{k: float(v) for k, v in zip(extras, values[1:].tolist())}, "seconds": round(seconds, 3)}
                    log.write(json.dumps(entry) + "\n")
                    log.flush()
                    if done % config.checkpoint_every == 0 or done == config.steps:
                        _save_checkpoint(config, {
                            "settings": _settings(config), "step": done, "seconds": seconds, "loss": loss_value,
                            "model": model.state_dict(), "optimizer": optimizer.state_dict(),
                            **({"ema": ema.state_dict()} if ema is not None else {}),
                            "rng": _rng_state(shared)})
                bar.set_postfix(loss=f"{loss_value:.4f}", refresh=False)
                bar.update()
        finally:
            bar.close()
            if log is not None:
                log.close()
        model.eval()
        if ema is not None:
            ema.copy_to(model.parameters())
        if main:
            save_model(model)
        if world > 1:
            dist.barrier()  # the others return only once the model is written
    return {"stage": config.stage, "steps": config.steps, "resumed_from": start, "final_loss": loss_value,
            "seconds": seconds, "world_size": world}
