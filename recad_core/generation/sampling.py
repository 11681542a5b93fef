"""Where the reverse process runs: Gaussian noise from each model's own numpy stream, the
sampler's steps (`schedulers`), steering a step's predicted clean sample, and the
RePaint-style completion the paper uses (known tokens are diffused to the current step and
put back in place of the sample's at every step, and come out exactly as given).

All on numpy arrays, whichever implementation runs the networks: the denoiser is a function
(x_t, timesteps (B,)) -> predicted noise. Row b's noise comes from rngs[b] alone (numpy's
PCG64), so a model's sample depends on its seed stream, not on the batch it shares, the
backend or the platform.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..options import Sampler
from .schedulers import Schedule, make

Denoiser = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (x_t, timesteps (B,)) -> eps


def noise(shape: tuple[int, ...], rngs: Sequence[np.random.Generator]) -> np.ndarray:
    """Standard normal float32 noise of `shape`, row b drawn from rngs[b]."""
    return np.stack([rng.standard_normal(shape[1:], dtype=np.float32) for rng in rngs])


def steer(eps: np.ndarray, x: np.ndarray, timesteps: np.ndarray, schedule: Schedule,
          correct: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """The noise that makes a step's predicted clean sample x0 = (x - sqrt(1 - abar) eps) /
    sqrt(abar) come out as `correct(x0)`: how a sampler is steered without its scheduler
    knowing."""
    abar = schedule.alphas_cumprod[np.asarray(timesteps)].astype(x.dtype).reshape((-1,) + (1,) * (x.ndim - 1))
    a, s = np.sqrt(abar), np.sqrt(1 - abar)
    return ((x - a * correct((x - s * eps) / a)) / s).astype(x.dtype)


def sample(denoiser: Denoiser, shape: tuple[int, ...], rngs: Sequence[np.random.Generator], *,
           kind: Sampler | str, steps: int, schedule: Schedule, known: np.ndarray | None = None,
           known_mask: np.ndarray | None = None) -> np.ndarray:
    """Denoise Gaussian noise of `shape` (one stream per row) on the training `schedule`.
    Where `known_mask` (broadcastable to shape) is true, the sample is replaced by `known`
    diffused to each step (and by `known` itself at the end): the input of every step is x_t
    on the training schedule, as each sampler expects, whatever it remembers of the steps
    before."""
    run = make(kind, steps, schedule)
    x = noise(shape, rngs)
    for t in run.timesteps:
        t = int(t)
        if known is not None:
            x = np.where(known_mask, schedule.add_noise(known, noise(shape, rngs), t), x)
        eps = denoiser(x, np.full(shape[0], t, np.int64))
        x = run.step(eps, t, x, noise(shape, rngs) if run.needs_noise(t) else None)
    if known is not None:
        x = np.where(known_mask, known, x)
    return x
