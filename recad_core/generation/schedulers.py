"""The reverse process on numpy arrays: the training noise schedule read from its diffusers
config, and the PNDM (PLMS), DDIM, DPM-Solver++ and DDPM samplers, with the maths of
diffusers' (0.43) schedulers step for step, so that sampling is the same code whichever
network implementation runs, and runs where torch cannot be installed.

diffusers stays the reference: tests/test_numpy_schedulers.py runs both on the same inputs
and compares every step. Each sampler is diffusers' scheduler built from the training config
as RECAD built it when it sampled with diffusers: PNDM with skip_prk_steps, DDIM with eta 0, DPM-Solver++
multistep with diffusers' defaults (order 2, first order at the first and the last step), DDPM
with the "fixed_small" variance; all with the training config's timestep spacing.

Like diffusers, the samples stay in their own dtype (float32 from the networks) and the
coefficients are float32 scalars. They are computed from float32 operands only: numpy 1.x
would turn a float32 scalar and a Python float into float64, numpy 2 would not.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RecadFileError, ValidationError
from ..fileio import write_atomic
from ..options import Sampler
from ..part.recad_json import read_json

#: The config file diffusers' save_config writes into a scheduler folder.
SCHEDULE_FILE = "scheduler_config.json"
#: The noise schedule of a new training run (a DDPMScheduler config; `diffusion.train_scheduler`).
TRAIN_CONFIG = {"_class_name": "DDPMScheduler", "num_train_timesteps": 1000, "beta_schedule": "squaredcos_cap_v2",
                "prediction_type": "epsilon", "clip_sample": False}

F32 = np.float32
ONE = F32(1)


def _linspace(start: float, end: float, n: int) -> np.ndarray:
    """torch's float32 linspace rounds in steps that depend on the CPU's vector width; numpy's
    float64 one rounded once is within one float32 ulp of it."""
    return np.linspace(start, end, n).astype(F32)


def _cosine_betas(n: int) -> np.ndarray:
    """diffusers' betas_for_alpha_bar (Nichol and Dhariwal's cosine schedule): float64 maths,
    kept as float32."""
    t = np.arange(n + 1) / n
    alpha_bar = np.cos((t + 0.008) / 1.008 * np.pi / 2) ** 2
    return np.minimum(1 - alpha_bar[1:] / alpha_bar[:-1], 0.999).astype(F32)


#: The beta schedules that DDPMScheduler and all four samplers implement, by config name.
_BETAS = {"linear": lambda start, end, n: _linspace(start, end, n),
          "scaled_linear": lambda start, end, n: _linspace(start ** 0.5, end ** 0.5, n) ** 2,
          "squaredcos_cap_v2": lambda start, end, n: _cosine_betas(n)}
#: DDPMScheduler's defaults, for the fields a config leaves out.
_DEFAULTS = {"num_train_timesteps": 1000, "beta_start": 0.0001, "beta_end": 0.02, "beta_schedule": "linear",
             "timestep_spacing": "leading", "steps_offset": 0, "clip_sample": True, "clip_sample_range": 1.0,
             "set_alpha_to_one": None, "prediction_type": "epsilon", "trained_betas": None, "thresholding": False,
             "rescale_betas_zero_snr": False, "variance_type": "fixed_small"}
#: The values implemented here of the fields that change the maths; diffusers knows more.
_SUPPORTED = {"beta_schedule": tuple(_BETAS), "timestep_spacing": ("linspace", "leading", "trailing"),
              "prediction_type": ("epsilon",), "trained_betas": (None,), "thresholding": (False,),
              "rescale_betas_zero_snr": (False,), "variance_type": ("fixed_small",)}


@dataclass(frozen=True, eq=False)
class Schedule:
    """The training noise schedule, as every sampler reads it from the training config."""

    alphas_cumprod: np.ndarray  # float32, one per training timestep
    config: Mapping = field(default_factory=dict)  # the config it was read from, written back by `write_schedule`
    timestep_spacing: str = "leading"
    steps_offset: int = 0
    clip_sample: bool = True  # DDIM and DDPM clip their predicted clean sample to ±clip_sample_range
    clip_sample_range: float = 1.0
    set_alpha_to_one: bool | None = None  # abar past the last step: 1 or abar[0]; None: each sampler's default

    @classmethod
    def from_config(cls, config: Mapping) -> Schedule:
        """The schedule a diffusers DDPMScheduler config describes (a scheduler_config.json's
        data); a field whose value is not implemented here is a ValueError that names it."""
        c = {**_DEFAULTS, **{key: value for key, value in config.items() if key in _DEFAULTS}}
        for name, values in _SUPPORTED.items():
            if c[name] not in values:
                raise ValueError(f"{name} {c[name]!r} is not supported; "
                                 f"supported: {', '.join(map(repr, values))}")
        betas = _BETAS[c["beta_schedule"]](c["beta_start"], c["beta_end"], c["num_train_timesteps"])
        # torch's cumprod on the CPU carries a float32 product in float64
        alphas_cumprod = np.cumprod((1.0 - betas).astype(np.float64)).astype(F32)
        return cls(alphas_cumprod, dict(config), timestep_spacing=c["timestep_spacing"], steps_offset=c["steps_offset"],
                   clip_sample=c["clip_sample"], clip_sample_range=c["clip_sample_range"],
                   set_alpha_to_one=c["set_alpha_to_one"])

    @property
    def num_train_timesteps(self) -> int:
        return len(self.alphas_cumprod)

    def add_noise(self, x0: np.ndarray, noise: np.ndarray, t: int | np.ndarray) -> np.ndarray:
        """x0 diffused to step t (one for all, or one per row): sqrt(abar) x0 + sqrt(1 - abar)
        noise, as DDPMScheduler.add_noise computes it in x0's dtype; for training and for the
        known parts of a completion."""
        abar = self.alphas_cumprod.astype(x0.dtype)[np.asarray(t)].reshape((-1,) + (1,) * (x0.ndim - 1))
        return np.sqrt(abar) * x0 + np.sqrt(1 - abar) * noise


def read_schedule(folder: str | Path) -> Schedule:
    """The training schedule saved in `folder`; a missing, foreign or unsupported config is
    a RecadFileError that names it."""
    path = Path(folder) / SCHEDULE_FILE
    config = read_json(path, "noise schedule ")
    if not isinstance(config, dict) or config.get("_class_name") != "DDPMScheduler":
        raise RecadFileError(f"noise schedule {path}: not a DDPMScheduler config")
    try:
        return Schedule.from_config(config)
    except (ValueError, TypeError) as exc:  # what a wrong value or type gives
        raise RecadFileError(f"noise schedule {path}: {exc}") from None


def write_schedule(schedule: Schedule, folder: str | Path) -> None:
    """The schedule's config into `folder`, where `read_schedule` (and diffusers) read it."""
    write_atomic(Path(folder) / SCHEDULE_FILE, json.dumps(dict(schedule.config), indent=2, sort_keys=True) + "\n")


def _spaced(schedule: Schedule, steps: int, *, extra: bool = False) -> np.ndarray:
    """set_timesteps' spacing, from the noisiest step down. DPM-Solver spaces one point more
    (`extra`) and leaves out the last one (t = 0) where the others space `steps` points."""
    n_train, points = schedule.num_train_timesteps, steps + extra
    if schedule.timestep_spacing == "trailing":
        return (np.round(np.arange(n_train, 0, -n_train / steps)) - 1).astype(np.int64)
    if schedule.timestep_spacing == "linspace":
        t = np.linspace(0, n_train - 1, points).round()
    else:  # leading
        t = (np.arange(points) * (n_train // points)).round() + schedule.steps_offset
    return t[::-1][:steps].astype(np.int64)


def _final_alpha(schedule: Schedule, *, to_one: bool) -> np.float32:
    """abar past the last step, where set_alpha_to_one says (`to_one`: the sampler's default)."""
    one = to_one if schedule.set_alpha_to_one is None else schedule.set_alpha_to_one
    return ONE if one else schedule.alphas_cumprod[0]


class NumpySampler:
    """One run of a sampler: the `timesteps` to visit, and `step` to call once per timestep, in
    their order (the multistep samplers remember the steps before, so a run is not reused)."""

    def __init__(self, schedule: Schedule, timesteps: np.ndarray, *, final_alpha: np.float32 = ONE) -> None:
        if timesteps.max() >= schedule.num_train_timesteps:  # where diffusers would index past the schedule
            raise ValidationError(f"timestep {timesteps.max()} (steps_offset {schedule.steps_offset}) is past the "
                                  f"training schedule's {schedule.num_train_timesteps} timesteps")
        self.schedule = schedule
        self.timesteps = timesteps
        self._final_alpha = final_alpha
        self._index = 0  # of the next step

    def needs_noise(self, t: int) -> bool:
        """Whether the step at t takes Gaussian noise from the caller (only DDPM's do)."""
        return False

    def step(self, eps: np.ndarray, t: int, x: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """x one step less noisy, from the network's noise prediction `eps` at (x, t); `noise`
        (standard Gaussian, x's shape) where needs_noise(t), so the caller decides where noise
        comes from."""
        if self._index >= len(self.timesteps) or int(t) != self.timesteps[self._index]:
            expected = self.timesteps[self._index] if self._index < len(self.timesteps) else "none (the run is over)"
            raise ValueError(f"step at t={t}: this run's next timestep is {expected}")
        if (noise is not None) != self.needs_noise(t):
            raise ValueError(f"the step at t={t} takes {'noise' if self.needs_noise(t) else 'no noise'}")
        x = self._step(eps, int(t), x, noise)
        self._index += 1
        return x

    def _step(self, eps: np.ndarray, t: int, x: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        raise NotImplementedError

    def _abar(self, t: int) -> np.float32:
        return self.schedule.alphas_cumprod[t] if t >= 0 else self._final_alpha

    def _x0(self, eps: np.ndarray, x: np.ndarray, abar: np.float32) -> np.ndarray:
        """The clean sample eps predicts, clipped where the config asks (DDIM's and DDPM's)."""
        x0 = (x - np.sqrt(ONE - abar) * eps) / np.sqrt(abar)
        if self.schedule.clip_sample:
            x0 = np.clip(x0, -self.schedule.clip_sample_range, self.schedule.clip_sample_range)
        return x0


class PNDM(NumpySampler):
    """PNDMScheduler with skip_prk_steps: pseudo linear multistep (PLMS). Its warm-up steps
    from the first timestep with that noise alone, then takes the same step again with the
    mean of that noise and the next; so the second timestep is visited twice."""

    def __init__(self, schedule: Schedule, steps: int) -> None:
        up = _spaced(schedule, steps)[::-1]
        super().__init__(schedule, np.concatenate([up[:-1], up[-2:-1], up[-1:]])[::-1],
                         final_alpha=_final_alpha(schedule, to_one=False))
        self._stride = schedule.num_train_timesteps // steps
        self._eps: list[np.ndarray] = []  # the last four noise predictions
        self._first: np.ndarray | None = None  # the warm-up's starting sample

    def _step(self, eps, t, x, noise):
        prev = t - self._stride
        if self._index == 1:
            prev, t = t, t + self._stride
            eps = (eps + self._eps[-1]) / 2
            x, self._first = self._first, None
        else:
            self._eps = [*self._eps[-3:], eps]
            e = self._eps
            if len(e) == 1:
                self._first = x
            elif len(e) == 2:
                eps = (3 * e[-1] - e[-2]) / 2
            elif len(e) == 3:
                eps = (23 * e[-1] - 16 * e[-2] + 5 * e[-3]) / 12
            else:
                eps = (1 / 24) * (55 * e[-1] - 59 * e[-2] + 37 * e[-3] - 9 * e[-4])
        a, a_prev = self._abar(t), self._abar(prev)
        denom = a * np.sqrt(ONE - a_prev) + np.sqrt(a * (ONE - a) * a_prev)  # formula (9) of the PNDM paper
        return np.sqrt(a_prev / a) * x - (a_prev - a) * eps / denom


class DDIM(NumpySampler):
    """DDIMScheduler with eta 0: the deterministic step through the predicted clean sample."""

    def __init__(self, schedule: Schedule, steps: int) -> None:
        super().__init__(schedule, _spaced(schedule, steps), final_alpha=_final_alpha(schedule, to_one=True))
        self._stride = schedule.num_train_timesteps // steps

    def _step(self, eps, t, x, noise):
        a, a_prev = self._abar(t), self._abar(t - self._stride)
        return np.sqrt(a_prev) * self._x0(eps, x, a) + np.sqrt(ONE - a_prev) * eps


class DDPM(NumpySampler):
    """DDPMScheduler: the ancestral step, the posterior mean plus noise of the "fixed_small"
    variance at every step but t = 0."""

    def __init__(self, schedule: Schedule, steps: int) -> None:
        super().__init__(schedule, _spaced(schedule, steps))

    def needs_noise(self, t: int) -> bool:
        return int(t) > 0

    def _step(self, eps, t, x, noise):
        later = self._index + 1
        a = self._abar(t)
        a_prev = self._abar(self.timesteps[later] if later < len(self.timesteps) else -1)
        b, b_prev = ONE - a, ONE - a_prev
        alpha = a / a_prev
        beta = ONE - alpha
        mean = (np.sqrt(a_prev) * beta / b) * self._x0(eps, x, a) + (np.sqrt(alpha) * b_prev / b) * x
        if noise is None:
            return mean
        return mean + np.sqrt(np.maximum(b_prev / b * beta, F32(1e-20))) * noise


def _alpha_sigma_lambda(sigma: np.float32) -> tuple[np.float32, np.float32, np.float32]:
    """alpha_t, sigma_t and lambda_t = log(alpha_t / sigma_t) at noise level sigma = sigma_t /
    alpha_t, derived as diffusers derives them; sigma 0 (the end) gives lambda inf."""
    alpha = ONE / np.sqrt(sigma * sigma + ONE)
    sigma_t = sigma * alpha
    with np.errstate(divide="ignore"):
        return alpha, sigma_t, np.log(alpha) - np.log(sigma_t)


class DPMSolverPP(NumpySampler):
    """DPMSolverMultistepScheduler, algorithm dpmsolver++ (data prediction), order 2 with the
    midpoint update; first order at the first step (no history yet) and at the last, which
    ends at sigma 0 (the predicted clean sample itself)."""

    def __init__(self, schedule: Schedule, steps: int) -> None:
        super().__init__(schedule, _spaced(schedule, steps, extra=True))
        abar = schedule.alphas_cumprod
        self._sigmas = np.append(np.sqrt((1 - abar) / abar)[self.timesteps], F32(0))  # then 0: the data
        self._x0: list[np.ndarray] = []  # the data predictions of this step and the one before

    def _step(self, eps, t, x, noise):
        i = self._index
        alpha_t, sigma_t, lambda_t = _alpha_sigma_lambda(self._sigmas[i + 1])
        alpha_s, sigma_s, lambda_s = _alpha_sigma_lambda(self._sigmas[i])
        self._x0 = [*self._x0[-1:], (x - sigma_s * eps) / alpha_s]
        h = lambda_t - lambda_s
        c = alpha_t * (np.exp(-h) - ONE)
        out = (sigma_t / sigma_s) * x - c * self._x0[-1]
        if len(self._x0) == 1 or i == len(self.timesteps) - 1:
            return out
        r = (lambda_s - _alpha_sigma_lambda(self._sigmas[i - 1])[2]) / h
        return out - (F32(0.5) * c) * ((ONE / r) * (self._x0[-1] - self._x0[-2]))


_KINDS = {Sampler.PNDM: PNDM, Sampler.DDPM: DDPM, Sampler.DDIM: DDIM, Sampler.DPMSOLVER: DPMSolverPP}


def make(kind: Sampler | str, steps: int, schedule: Schedule) -> NumpySampler:
    """A fresh run of the sampler `kind` with `steps` steps on the training `schedule`."""
    try:
        kind = Sampler(kind)
    except ValueError:
        raise ValidationError(f"unknown sampler {kind!r}; choose one of {', '.join(s.value for s in Sampler)}") from None
    if not 1 <= steps <= schedule.num_train_timesteps:
        raise ValidationError(f"the number of sampling steps must be 1 to {schedule.num_train_timesteps}, "
                              f"got {steps}")
    return _KINDS[kind](schedule, steps)
