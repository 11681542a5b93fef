"""The samplers (PNDM, DDPM, DDIM, DPM-Solver++): each is built from the saved training
schedule, is deterministic per seed, gives valid parts from the bundled model, keeps the given
extrusions of a completion, and `recad bench samplers` compares them against reference parts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from recad_core.evaluation.bench import BASELINE, within_spread
from recad_core.cli import main
from recad_core.generation.sampling import sample, steer
from recad_core.generation.schedulers import TRAIN_CONFIG, DPMSolverPP, Schedule, make, read_schedule, write_schedule
from recad_core.options import Conditioning, Sampler, Sampling
from recad_core.generation.pipeline import RecadPipeline
from recad_core.part.recad_json import dumps, save
from recad_core.data.synth.generate import synth_model
from recad_core.geometry.validity import check_part

from helpers import perfect_denoiser

pytestmark = pytest.mark.usefixtures("one_torch_thread")

EVERY = list(Sampler)
#: Few steps: these tests check behaviour, the benchmark measures quality.
STEPS = 5


@pytest.fixture(scope="module")
def bundled() -> RecadPipeline:
    return RecadPipeline.from_pretrained()


def generators(n: int, seed: int) -> list[np.random.Generator]:
    return [np.random.default_rng(seed + i) for i in range(n)]


def train_schedule() -> Schedule:
    return Schedule.from_config(TRAIN_CONFIG)


@pytest.mark.parametrize("kind", EVERY)
@pytest.mark.parametrize("steps", [1, STEPS, 25])
def test_every_sampler_visits_the_steps_asked_for_on_the_given_schedule(kind: Sampler, steps: int):
    schedule = train_schedule()
    short = Schedule.from_config({**TRAIN_CONFIG, "num_train_timesteps": 400})  # a schedule saved by another run
    for given in (schedule, short):
        timesteps = [int(t) for t in make(kind, steps, given).timesteps]
        assert len(set(timesteps)) == steps  # PNDM's warm-up evaluates one of them twice
        assert all(0 <= t < given.num_train_timesteps for t in timesteps)
        assert timesteps == sorted(timesteps, reverse=True)


@pytest.mark.parametrize("kind", EVERY)
def test_a_schedule_gives_the_same_steps_before_and_after_it_is_saved(kind: Sampler, tmp_path):
    schedule = train_schedule()
    write_schedule(schedule, tmp_path)
    loaded = read_schedule(tmp_path)
    assert np.array_equal(make(kind, STEPS, schedule).timesteps, make(kind, STEPS, loaded).timesteps)
    assert np.array_equal(schedule.alphas_cumprod, loaded.alphas_cumprod)


def test_dpmsolver_is_the_multistep_data_prediction_solver():
    assert isinstance(make(Sampler.DPMSOLVER, STEPS, train_schedule()), DPMSolverPP)


def last_noise(schedule) -> float:
    """Four standard deviations of the noise the schedule's first step leaves: PNDM ends there,
    the others at the data itself."""
    return 4 * float(np.sqrt(1 - schedule.alphas_cumprod[0]))


@pytest.mark.parametrize("kind", EVERY)
def test_every_sampler_lands_on_the_data_a_perfect_denoiser_describes(kind: Sampler):
    schedule = train_schedule()
    x0 = np.linspace(-1, 1, 2 * 3 * 6, dtype=np.float32).reshape(2, 3, 6)
    out = sample(perfect_denoiser(x0, schedule), x0.shape, generators(2, 0), kind=kind, steps=STEPS,
                 schedule=schedule)
    np.testing.assert_allclose(out, x0, rtol=0, atol=last_noise(schedule))


@pytest.mark.parametrize("kind", EVERY)
def test_every_sampler_steered_to_other_data_lands_on_them(kind: Sampler):
    """`steer` replaces each step's predicted clean sample, whatever the denoiser thinks."""
    schedule = train_schedule()
    x0 = np.linspace(-1, 1, 2 * 3 * 6, dtype=np.float32).reshape(2, 3, 6)
    believed = perfect_denoiser(x0, schedule)

    def steered(x, t):
        return steer(believed(x, t), x, t, schedule, lambda predicted: predicted[..., ::-1])

    out = sample(steered, x0.shape, generators(2, 0), kind=kind, steps=STEPS, schedule=schedule)
    np.testing.assert_allclose(out, x0[..., ::-1], rtol=0, atol=last_noise(schedule))


@pytest.mark.parametrize("kind", EVERY)
def test_every_sampler_completes_with_the_given_slots_exactly_as_given(kind: Sampler):
    schedule = train_schedule()
    x0 = np.linspace(-1, 1, 2 * 3 * 6, dtype=np.float32).reshape(2, 3, 6)
    known = np.random.default_rng(9).standard_normal((2, 3, 6)).astype(np.float32)
    mask = np.array([True, False, True]).reshape(1, 3, 1)
    out = sample(perfect_denoiser(x0, schedule), x0.shape, generators(2, 0), kind=kind, steps=STEPS,
                 schedule=schedule, known=known, known_mask=mask)
    assert np.array_equal(out[:, [0, 2]], known[:, [0, 2]])
    np.testing.assert_allclose(out[:, 1], x0[:, 1], rtol=0, atol=last_noise(schedule))


@pytest.mark.parametrize("kind", EVERY)
def test_every_sampler_gives_the_same_sample_for_the_same_generators(kind: Sampler):
    schedule = train_schedule()

    def denoiser(x, t):  # not the data's noise, so the samplers' paths are not trivial
        return 0.5 * x

    def run(seed: int) -> np.ndarray:
        return sample(denoiser, (3, 4, 6), generators(3, seed), kind=kind, steps=STEPS, schedule=schedule)

    assert np.array_equal(run(1), run(1))
    assert not np.allclose(run(1), run(2))


def texts(generated) -> list[str]:
    return [dumps(g.model) if g.model is not None else g.candidate.reason for g in generated]


@pytest.mark.parametrize("kind", EVERY)
def test_the_bundled_model_gives_the_same_valid_parts_for_a_seed_with_every_sampler(bundled, kind: Sampler):
    sampling = Sampling(steps=STEPS, sampler=kind, batch_size=8)
    first = bundled.generate(count=8, seed=3, sampling=sampling)
    assert texts(first) == texts(bundled.generate(count=8, seed=3, sampling=sampling))
    assert texts(first) != texts(bundled.generate(count=8, seed=4, sampling=sampling))
    valid = sum(g.model is not None and check_part(g.model).valid for g in first)
    assert valid >= 6, [g.candidate.reason for g in first]


@pytest.mark.parametrize("kind", EVERY)
def test_every_sampler_completes_a_part_keeping_its_extrusions(bundled, kind: Sampler):
    whole = next(m for m in (synth_model(0, i) for i in range(50)) if len(m) >= 3)
    partial = type(whole)(whole.extrusions[:2], whole.normalization)
    sampling = Sampling(steps=STEPS, sampler=kind, batch_size=4)
    made = [g.model for g in bundled.generate(count=4, seed=1, sampling=sampling,
                                              conditioning=Conditioning(complete=partial))]
    assert any(m is not None for m in made)
    for model in filter(None, made):
        assert len(model) > len(partial)
        assert dumps(type(model)(model.extrusions[:2], model.normalization)) == dumps(partial)


def test_a_setting_is_within_the_baseline_spread_when_no_worse_than_one_deviation():
    baseline = {"COV": 50.0, "COV_sd": 2.0, "MMD": 4.0, "MMD_sd": 0.5}
    assert within_spread({"COV": 48.5, "MMD": 4.4}, baseline)
    assert within_spread({"COV": 60.0, "MMD": 3.0}, baseline)  # better is a match
    assert not within_spread({"COV": 47.0, "MMD": 4.0}, baseline)
    assert not within_spread({"COV": 50.0, "MMD": 4.6}, baseline)


# --- recad bench samplers --------------------------------------------------------------

def bench(capsys, *argv) -> tuple[int, str, str]:
    rc = main(["bench", "samplers", *map(str, argv)])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("reference")
    for i in range(6):
        save(synth_model(1, i), folder / f"{i:06d}.recad.json")
    return folder


@pytest.mark.slow
def test_bench_samplers_prints_one_row_per_setting_and_writes_json_and_markdown(capsys, reference, tmp_path):
    out_json, out_md = tmp_path / "samplers.json", tmp_path / "samplers.md"
    rc, out, err = bench(capsys, "--reference", reference, "--count", 3, "--samplers", "pndm,dpmsolver++",
                         "--steps-list", f"{STEPS},{BASELINE[1]}", "--runs", 2, "--points", 200,
                         "--json", out_json, "--markdown", out_md)
    assert rc == 0, err
    result = json.loads(out_json.read_text())
    settings = [(r["sampler"], r["steps"]) for r in result["table"]]
    assert settings == [("pndm", STEPS), ("pndm", 25), ("dpmsolver++", STEPS), ("dpmsolver++", 25)]
    for row in result["table"]:
        assert len(row["runs"]) == 2 and row["models_per_s"] > 0 and 0 <= row["COV"] <= 100
        assert f"| {row['sampler']} | {row['steps']} | " in out
    baseline = result["table"][1]
    assert baseline["within_spread"] and result["baseline"] == {"sampler": "pndm", "steps": 25}
    recommended = next(r for r in result["table"]
                       if (r["sampler"], r["steps"]) == (result["recommended"]["sampler"],
                                                         result["recommended"]["steps"]))
    assert recommended["within_spread"]
    assert all(r["steps"] >= recommended["steps"] for r in result["table"] if r["within_spread"])
    assert out_md.read_text() in out
    assert result["reference"]["valid"] == 6


@pytest.mark.parametrize("argv, says", [
    (("--steps-list", "5,10"), "baseline pndm at 25"),
    (("--samplers", "pndm,euler"), "expected samplers"),
    (("--samplers", "ddim"), "baseline pndm at 25"),
])
def test_bench_samplers_refuses_a_grid_without_the_baseline_in_one_line(capsys, reference, argv, says):
    rc, _, err = bench(capsys, "--reference", reference, "--count", 2, *argv)
    assert rc == 2 and says in err and len(err.strip().splitlines()) == 1, err


def test_bench_samplers_refuses_a_missing_reference(capsys, tmp_path):
    rc, _, err = bench(capsys, "--reference", tmp_path / "nowhere")
    assert rc == 2 and "no such directory" in err
