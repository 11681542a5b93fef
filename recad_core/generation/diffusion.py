"""Where DDPM training noise and sampling (PNDM, DDPM, DDIM or DPM-Solver++) happen, for
both stages.

Training is the paper's: epsilon prediction with an L2 loss on x_t = sqrt(abar_t) x_0 +
sqrt(1 - abar_t) eps. Sampling uses diffusers' schedulers; `sample` also implements the
RePaint-style completion the paper uses: known tokens are diffused to the current step and
put back in place of the sample's at every step, and come out exactly as given.

The noise schedule is data, not code: a trained pipeline keeps the one its denoisers were
trained on as a diffusers scheduler config (`save_schedule` / `load_schedule`), and every
sampler is built from it. The constants here only set the schedule of new training runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import torch
from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler, PNDMScheduler

from ..errors import RecadFileError, ValidationError
from ..options import Sampler
from ..part.recad_json import read_json

TRAIN_TIMESTEPS = 1000
BETA_SCHEDULE = "squaredcos_cap_v2"
#: The config file diffusers' save_config writes into a scheduler folder.
SCHEDULE_FILE = "scheduler_config.json"

Denoiser = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (x_t, timesteps (B,)) -> eps


def train_scheduler() -> DDPMScheduler:
    """The noise schedule of a new training run."""
    return DDPMScheduler(num_train_timesteps=TRAIN_TIMESTEPS, beta_schedule=BETA_SCHEDULE,
                         prediction_type="epsilon", clip_sample=False)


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


#: Each sampler's diffusers class and the options it is built with on top of the training schedule.
_SAMPLERS = {Sampler.PNDM: (PNDMScheduler, {"skip_prk_steps": True}),
             Sampler.DDPM: (DDPMScheduler, {}),
             Sampler.DDIM: (DDIMScheduler, {}),  # step() with its default eta 0: no noise
             Sampler.DPMSOLVER: (DPMSolverMultistepScheduler, {"algorithm_type": "dpmsolver++"})}
#: The samplers whose step() draws noise: diffusers draws row b's from generators[b] of the list `sample` passes.
_STOCHASTIC = frozenset({Sampler.DDPM})


def make_sampler(kind: Sampler | str, steps: int, schedule: DDPMScheduler):
    """A fresh sampling scheduler (multistep solvers keep state) with `steps` steps on the
    training noise `schedule`."""
    try:
        kind = Sampler(kind)
    except ValueError:
        raise ValidationError(f"unknown sampler {kind!r}; choose one of {', '.join(s.value for s in Sampler)}") from None
    if steps < 1:
        raise ValidationError("the number of sampling steps must be at least 1")
    cls, options = _SAMPLERS[kind]
    # from_config leaves out the values a schedule built in code took by default, so the
    # spacing is given: else DPM-Solver++ would space its steps its own way until saved
    sampler = cls.from_config(schedule.config, timestep_spacing=schedule.config.timestep_spacing, **options)
    sampler.set_timesteps(steps)
    return sampler


def steer(eps: torch.Tensor, x: torch.Tensor, timesteps: torch.Tensor, schedule: DDPMScheduler,
          correct: Callable[[torch.Tensor], torch.Tensor]) -> torch.Tensor:
    """The noise that makes a step's predicted clean sample x0 = (x - sqrt(1 - abar) eps) /
    sqrt(abar) come out as `correct(x0)`: how a sampler is steered without its scheduler
    knowing."""
    abar = schedule.alphas_cumprod[timesteps].to(x.dtype).reshape(-1, *[1] * (x.dim() - 1))
    a, s = abar.sqrt(), (1 - abar).sqrt()
    return (x - a * correct((x - s * eps) / a)) / s


def _noise(shape: tuple[int, ...], generators: list[torch.Generator]) -> torch.Tensor:
    """Gaussian noise whose row b comes from generators[b] alone, so a model's sample does
    not depend on which batch it shares."""
    return torch.stack([torch.randn(shape[1:], generator=g) for g in generators])


@torch.no_grad()
def sample(denoiser: Denoiser, shape: tuple[int, ...], generators: list[torch.Generator], *, kind: Sampler | str,
           steps: int, schedule: DDPMScheduler, known: torch.Tensor | None = None,
           known_mask: torch.Tensor | None = None) -> torch.Tensor:
    """Denoise Gaussian noise of `shape` (one generator per row) on the training `schedule`.
    Where `known_mask` (broadcastable to shape) is true, the sample is replaced by `known`
    diffused to each step (and by `known` itself at the end): the input of every step is
    x_t on the training schedule, as each sampler expects, whatever it remembers of the
    steps before."""
    sampler = make_sampler(kind, steps, schedule)
    extra = {"generator": generators} if Sampler(kind) in _STOCHASTIC else {}
    x = _noise(shape, generators)
    for t in sampler.timesteps:
        if known is not None:
            noised = schedule.add_noise(known, _noise(shape, generators), t.reshape(1).long())
            x = torch.where(known_mask, noised, x)
        eps = denoiser(x, torch.full((shape[0],), int(t), dtype=torch.long))
        x = sampler.step(eps, t, x, **extra).prev_sample
    if known is not None:
        x = torch.where(known_mask, known, x)
    return x
