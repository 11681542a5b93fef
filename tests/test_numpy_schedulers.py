"""The numpy samplers (generation/schedulers.py) are diffusers' schedulers, step for step: for
every sampler and 5, 10 and 25 steps they visit diffusers' timesteps, and from the same start
with the same denoiser (and, for DDPM, the same noise) every step's sample equals diffusers'
to float32 rounding. The noise schedule equals diffusers' for every beta schedule a config can
name, add_noise equals DDPMScheduler.add_noise, and a config they do not implement is a clear
error. diffusers is the reference, each scheduler built from the training config as RECAD
sampled with it before (PNDM without PRK steps, DDIM with eta 0, DPM-Solver++)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
torch = pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")
pytest.importorskip("diffusers", reason="needs the torch extra (pip install 'recad[torch]')")
from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler, PNDMScheduler
from diffusers.schedulers import scheduling_ddpm

from recad_core.errors import RecadFileError, ValidationError
from recad_core.generation.schedulers import Schedule, make, read_schedule
from recad_core.options import Sampler

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SCHEDULE_FOLDER = Path(__file__).resolve().parents[1] / "recad_core" / "weights" / "fusion360" / "scheduler"
#: The schedule of a new training run (diffusion.train_scheduler), as a config leaves it.
TRAINING = {"num_train_timesteps": 1000, "beta_schedule": "squaredcos_cap_v2", "prediction_type": "epsilon",
            "clip_sample": False}
#: The training configs to sample on: a new run's, the bundled model's saved one (every field
#: written out), and others that take the branches the training ones do not.
CONFIGS = {"training": TRAINING,
           "fusion360": json.loads((SCHEDULE_FOLDER / "scheduler_config.json").read_text()),
           "linear-trailing-clipped": {"beta_schedule": "linear", "timestep_spacing": "trailing", "clip_sample": True},
           "scaled-linspace-offset": {"beta_schedule": "scaled_linear", "beta_start": 0.00085, "beta_end": 0.012,
                                      "timestep_spacing": "linspace", "steps_offset": 1, "clip_sample": False,
                                      "set_alpha_to_one": True}}
#: Each sampler as diffusers runs it: the class and the options on top of the training config.
REFERENCE = {Sampler.PNDM: (PNDMScheduler, {"skip_prk_steps": True}),
             Sampler.DDPM: (DDPMScheduler, {}),
             Sampler.DDIM: (DDIMScheduler, {}),  # step()'s default eta 0
             Sampler.DPMSOLVER: (DPMSolverMultistepScheduler, {"algorithm_type": "dpmsolver++"})}
STEPS = [5, 10, 25]
#: float32 rounding of samples of size about 1, compounded over 25 steps. Not bit for bit:
#: torch's float32 sqrt is not correctly rounded on every CPU (a fifth of them one ulp off on
#: the project's machine), numpy's is; the largest differences seen are about 1e-6, 1.4e-5
#: for PNDM on the linear schedule (whose betas torch also rounds its own way).
TOLERANCE = {"rtol": 1e-5, "atol": 1e-5}


def reference(kind: Sampler, steps: int, config: dict):
    """diffusers' scheduler for `kind` with `steps` steps on the training `config`."""
    training = DDPMScheduler.from_config(config)
    cls, options = REFERENCE[kind]
    scheduler = cls.from_config(training.config, timestep_spacing=training.config.timestep_spacing, **options)
    scheduler.set_timesteps(steps)
    return scheduler


def fake_network(config: dict):
    """A fixed fake noise prediction for the schedule `config`: the noise that leads to a fixed
    target, off by a bounded nonlinear term, so the samples stay near the data as a trained
    network's do. Both loops call this same numpy function on their own sample, so only the
    samplers' maths can differ."""
    abar = DDPMScheduler.from_config(config).alphas_cumprod.numpy()
    target = np.linspace(-1, 1, 8, dtype=np.float32)
    mix = np.random.default_rng(7).normal(0, 0.5, (8, 8)).astype(np.float32)

    def eps(x: np.ndarray, t: int) -> np.ndarray:
        a = abar[t]
        wrong = np.float32(0.1) * np.tanh(x @ mix + np.float32(0.001 * t))
        return (x - np.sqrt(a) * target) / np.sqrt(np.float32(1) - a) + wrong

    return eps


def start(shape=(4, 3, 8)) -> np.ndarray:
    return np.random.default_rng(0).standard_normal(shape, dtype=np.float32)


@pytest.fixture
def diffusers_noise(monkeypatch):
    """Makes DDPMScheduler.step add the noise put in the returned list (one array per step)
    instead of drawing its own, and fails a step that draws with none given."""
    given: list[np.ndarray] = []

    def randn_tensor(shape, generator=None, device=None, dtype=None):
        assert given, "diffusers drew noise where the numpy sampler takes none"
        noise = given.pop()
        assert tuple(shape) == noise.shape and dtype == torch.float32
        return torch.from_numpy(noise)

    monkeypatch.setattr(scheduling_ddpm, "randn_tensor", randn_tensor)
    return given


@pytest.mark.parametrize("name", CONFIGS)
@pytest.mark.parametrize("steps", STEPS)
@pytest.mark.parametrize("kind", list(Sampler))
def test_every_step_equals_diffusers(kind: Sampler, steps: int, name: str, diffusers_noise):
    config = CONFIGS[name]
    ours, theirs = make(kind, steps, Schedule.from_config(config)), reference(kind, steps, config)
    denoiser = fake_network(config)
    np.testing.assert_array_equal(ours.timesteps, theirs.timesteps.numpy())
    x = start()
    ours_x, theirs_x = x, torch.from_numpy(x.copy())
    rng = np.random.default_rng(1)
    for i, t in enumerate(ours.timesteps):
        noise = rng.standard_normal(x.shape, dtype=np.float32) if ours.needs_noise(t) else None
        if noise is not None:
            diffusers_noise.append(noise.copy())
        theirs_x = theirs.step(torch.from_numpy(denoiser(theirs_x.numpy(), t)), torch.tensor(t), theirs_x).prev_sample
        ours_x = ours.step(denoiser(ours_x, t), t, ours_x, noise=noise)
        assert ours_x.dtype == np.float32
        np.testing.assert_allclose(ours_x, theirs_x.numpy(), **TOLERANCE, err_msg=f"step {i} (t={t})")
        assert not diffusers_noise  # diffusers added the noise the numpy sampler took, and only that


@pytest.mark.parametrize("steps", [1, 2, 3, 7, 50, 999])
@pytest.mark.parametrize("offset", [0, 1])
@pytest.mark.parametrize("spacing", ["leading", "linspace", "trailing"])
@pytest.mark.parametrize("kind", list(Sampler))
def test_the_timesteps_are_diffusers_for_every_spacing(kind: Sampler, spacing: str, offset: int, steps: int):
    config = {**TRAINING, "timestep_spacing": spacing, "steps_offset": offset}
    theirs = reference(kind, steps, config).timesteps.numpy()
    if theirs.max() >= TRAINING["num_train_timesteps"]:  # diffusers would index past the schedule
        with pytest.raises(ValidationError, match="is past the training schedule"):
            make(kind, steps, Schedule.from_config(config))
        return
    ours = make(kind, steps, Schedule.from_config(config)).timesteps
    np.testing.assert_array_equal(ours, theirs)
    assert ours.dtype == np.int64


@pytest.mark.parametrize("name", CONFIGS)
def test_the_noise_schedule_is_diffusers(name: str):
    """Exactly for the cosine schedule; torch's float32 linspace rounds the linear ones by the
    CPU's vector width, so they agree to a float32 ulp."""
    ours = Schedule.from_config(CONFIGS[name]).alphas_cumprod
    diffusers = DDPMScheduler.from_config(CONFIGS[name])
    theirs = diffusers.alphas_cumprod.numpy()
    assert ours.dtype == np.float32 and ours.shape == theirs.shape
    if diffusers.config.beta_schedule == "squaredcos_cap_v2":
        np.testing.assert_array_equal(ours, theirs)
    else:
        np.testing.assert_allclose(ours, theirs, rtol=1e-6, atol=0)


def test_a_saved_schedule_is_read_from_its_folder():
    np.testing.assert_array_equal(read_schedule(SCHEDULE_FOLDER).alphas_cumprod,
                                  DDPMScheduler.from_pretrained(SCHEDULE_FOLDER).alphas_cumprod.numpy())


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("t", [0, 499, 999, np.array([0, 10, 500, 999])])
def test_add_noise_is_diffusers(t, dtype):
    x0 = start().astype(dtype)
    noise = np.random.default_rng(2).standard_normal(x0.shape).astype(dtype)
    ours = Schedule.from_config(TRAINING).add_noise(x0, noise, t)
    theirs = DDPMScheduler.from_config(TRAINING).add_noise(torch.from_numpy(x0), torch.from_numpy(noise),
                                                           torch.tensor(t).reshape(-1))
    assert ours.dtype == dtype
    np.testing.assert_allclose(ours, theirs.numpy(), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("field, value", [("beta_schedule", "sigmoid"), ("beta_schedule", "laplace"),
                                          ("prediction_type", "v_prediction"), ("prediction_type", "sample"),
                                          ("timestep_spacing", "karras"), ("thresholding", True),
                                          ("variance_type", "fixed_large"), ("trained_betas", [0.1, 0.2])])
def test_a_config_not_implemented_is_an_error_that_names_the_field(field: str, value):
    with pytest.raises(ValueError, match="^" + re.escape(f"{field} {value!r} is not supported")):
        Schedule.from_config({**TRAINING, field: value})


def test_a_foreign_or_unsupported_saved_config_names_its_file(tmp_path):
    path = tmp_path / "scheduler_config.json"
    path.write_text(json.dumps({"_class_name": "PNDMScheduler"}))
    with pytest.raises(RecadFileError, match="not a DDPMScheduler config"):
        read_schedule(tmp_path)
    path.write_text(json.dumps({"_class_name": "DDPMScheduler", "prediction_type": "v_prediction"}))
    with pytest.raises(RecadFileError, match=re.escape(f"{path}: prediction_type 'v_prediction' is not supported")):
        read_schedule(tmp_path)


def test_a_run_takes_its_steps_in_order_and_noise_only_where_it_adds_noise():
    schedule, denoiser = Schedule.from_config(TRAINING), fake_network(TRAINING)
    x = start()
    ddim = make("ddim", 5, schedule)
    with pytest.raises(ValueError, match="next timestep is 800"):
        ddim.step(denoiser(x, 600), 600, x)
    with pytest.raises(ValueError, match="takes no noise"):
        ddim.step(denoiser(x, 800), 800, x, noise=x)
    ddpm = make(Sampler.DDPM, 5, schedule)
    with pytest.raises(ValueError, match="takes noise"):
        ddpm.step(denoiser(x, 800), 800, x)
    for t in ddpm.timesteps:
        x = ddpm.step(denoiser(x, t), t, x, noise=x if ddpm.needs_noise(t) else None)
    assert not ddpm.needs_noise(ddpm.timesteps[-1])  # t = 0: diffusers adds none there
    with pytest.raises(ValueError, match="the run is over"):
        ddpm.step(denoiser(x, 0), 0, x)


@pytest.mark.parametrize("kind, steps", [("euler", 5), ("pndm", 0), ("ddim", 1001)])
def test_an_unknown_sampler_or_a_number_of_steps_out_of_range_is_a_validation_error(kind: str, steps: int):
    with pytest.raises(ValidationError):
        make(kind, steps, Schedule.from_config(TRAINING))
