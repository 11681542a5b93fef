"""Where the networks' DDPM training noise happens: epsilon prediction with an L2 loss on
x_t = sqrt(abar_t) x_0 + sqrt(1 - abar_t) eps, on diffusers' DDPMScheduler (torch; training
only). Sampling is numpy code, the same for every network implementation (`sampling`,
`schedulers`).

The noise schedule is data, not code: a trained pipeline keeps the one its denoisers were
trained on as a diffusers scheduler config (`save_schedule` / `load_schedule`), and sampling
reads the same file (`schedulers.read_schedule`). `schedulers.TRAIN_CONFIG` only sets the
schedule of new training runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import torch
from diffusers import DDPMScheduler

from ..errors import RecadFileError
from ..part.recad_json import read_json
from .schedulers import SCHEDULE_FILE, TRAIN_CONFIG

Denoiser = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (x_t, timesteps (B,)) -> eps


def train_scheduler() -> DDPMScheduler:
    """The noise schedule of a new training run."""
    return DDPMScheduler.from_config(TRAIN_CONFIG)


def save_schedule(schedule: DDPMScheduler, folder: str | Path) -> None:
    schedule.save_config(str(folder))


def load_schedule(folder: str | Path) -> DDPMScheduler:
    """The training schedule saved in `folder`; a missing, foreign or broken config is a
    RecadFileError that names it."""
    path = Path(folder) / SCHEDULE_FILE
    config = read_json(path, "noise schedule ")
    if not isinstance(config, dict) or config.get("_class_name") != DDPMScheduler.__name__:
        raise RecadFileError(f"noise schedule {path}: not a DDPMScheduler config")
    try:
        return DDPMScheduler.from_config(config)
    except (ValueError, TypeError, NotImplementedError) as exc:  # what the schedulers' __init__ raise on bad values
        raise RecadFileError(f"noise schedule {path}: {exc}") from None


def ddpm_loss(denoiser: Denoiser, x0: torch.Tensor, scheduler: DDPMScheduler,
              generator: torch.Generator | None = None) -> torch.Tensor:
    """L2 between the true and the predicted noise at a uniformly drawn step per sample."""
    noise = torch.randn(x0.shape, generator=generator, dtype=x0.dtype)
    t = torch.randint(0, scheduler.config.num_train_timesteps, (x0.shape[0],), generator=generator)
    return torch.mean((denoiser(scheduler.add_noise(x0, noise, t), t) - noise) ** 2)
