"""Every benchmark behind `recad bench`: geometry throughput, the synthetic-data generator,
generation per stage and per step count, the samplers' speed and quality, and the evaluation
protocol; `bench_all` runs each with its defaults. Each result records the hardware it ran on
(`hardware.py`).

Geometry: two paths are timed because they cost differently and the learned pipeline uses
both: vector profiles (LoopSource.AUTO on models that have them) and contour extraction of
the rasters (LoopSource.CONTOUR). Each is timed for build_solid alone and for
`validity.check_part` (build + STL bytes + strict read-back), the check `recad mesh` runs.
Without a dataset the models are the synthetic generator's (`recad data synth`), drawn per
(seed, index), so no data is needed. torch loads only for the torch backend and the CUDA
device.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .. import defaults
from ..errors import ValidationError
from ..geometry.pieces import piece_count
from ..geometry.solid import LoopSource, build_solid
from ..geometry.validity import check_part
from ..hardware import describe, device_hardware, hardware
from ..options import Conditioning, Sampler, Sampling
from ..part.model import CADModel

# --- geometry --------------------------------------------------------------------------

def _timed(models: Sequence[CADModel], source: LoopSource, export: bool) -> dict:
    valid = 0
    start = time.perf_counter()
    for model in models:
        valid += (check_part(model, source=source) if export else build_solid(model, source)).valid
    seconds = time.perf_counter() - start
    return {"seconds": seconds, "models_per_s": len(models) / seconds if models else None, "valid": valid}


def bench_geometry(models: Sequence[CADModel]) -> dict:
    """Time both loop sources, each as build alone and as build + STL export + read-back.
    The vector path only takes models whose every sketch has profiles."""
    vector = [m for m in models if all(e.sketch.profiles for e in m.extrusions)]
    paths = {}
    for name, subset, source in (("vector", vector, LoopSource.AUTO), ("contour", list(models), LoopSource.CONTOUR)):
        paths[name] = {"models": len(subset),
                       "build": _timed(subset, source, export=False),
                       "build_export_readback": _timed(subset, source, export=True)}
    return {"hardware": hardware(), "paths": paths}


def synthetic_models(count: int = defaults.BENCH_GEOMETRY_COUNT, seed: int = defaults.SEED) -> list[CADModel]:
    """The procedural benchmark set: models (seed, 0..count-1) of `recad data synth`."""
    from ..data.synth.generate import synth_model

    return [synth_model(seed, i) for i in range(count)]


def _rate(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def format_bench(result: dict) -> str:
    """The geometry result as a small table, hardware last."""
    lines = [f"{'path':<9}{'models':>7}{'valid':>7}{'build/s':>10}{'build+export+read-back/s':>27}"]
    for name, p in result["paths"].items():
        lines.append(f"{name:<9}{p['models']:>7}{p['build_export_readback']['valid']:>7}"
                     f"{_rate(p['build']['models_per_s']):>10}{_rate(p['build_export_readback']['models_per_s']):>27}")
    lines.append(describe(result["hardware"]))
    return "\n".join(lines) + "\n"


# --- recad data synth ------------------------------------------------------------------

def bench_synth(count: int = defaults.BENCH_SYNTH_COUNT, seed: int = defaults.SEED,
                workers: int = os.cpu_count() or 1) -> dict:
    """Models per second of `recad data synth` (written to a temporary folder)."""
    from ..data.synth.generate import synthesize

    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        report = synthesize(count, seed, out, workers=workers, progress=False)
        seconds = time.perf_counter() - start
    return {"hardware": hardware(), "count": count, "seed": seed, "workers": workers,
            "seconds": seconds, "models_per_s": count / seconds, "drawn": report["drawn"],
            "duplicates_dropped": report["duplicates_dropped"]}


def format_bench_synth(result: dict) -> str:
    hw = result["hardware"]
    return (f"recad data synth: {result['count']} models in {result['seconds']:.1f} s = "
            f"{result['models_per_s']:.1f} models/s with {result['workers']} worker(s) "
            f"({hw['cpu_count']} CPUs, {hw['platform']})\n")


# --- recad generate --------------------------------------------------------------------

_STAGE_NAMES = {"boxes": "box sampling", "sketches": "sketch sampling", "decode": "retrieval/decoding",
                "geometry": "geometry"}


def _timed_draw(pipeline, count: int, seed: int, sampling: Sampling) -> tuple[dict, list]:
    """One `recad generate` run in memory: candidates drawn and judged as `recad generate
    --format json` judges them (so redraws are part of the cost), valid parts counted; the
    figures and the accepted verdicts."""
    from ..generation.judge import Judge, invalid_candidates
    from ..generation.pipeline import STAGES

    before = Counter(pipeline.timings)
    clock, cpu = time.perf_counter(), time.process_time()
    drawn = pipeline.generate(count=count, seed=seed, sampling=sampling, judge=Judge.of(sampling, Conditioning()))
    wall, cpu = time.perf_counter() - clock, time.process_time() - cpu
    candidates = sum(d.candidates for d in drawn)
    valid = candidates - invalid_candidates(sum((d.dropped for d in drawn), Counter()))
    seconds = {stage: pipeline.timings[stage] - before[stage] for stage in STAGES}

    def rate(s: float) -> float | None:
        return count / s if s > 0 else None

    row = {"steps": sampling.steps, "box_steps": sampling.box_steps, "count": count,
           "made": sum(d.verdict.accepted for d in drawn),
           "raw": (valid, candidates), "valid_share": valid / candidates, "candidates_per_model": candidates / count,
           "seconds": seconds, "wall_seconds": wall, "models_per_s": rate(wall),
           "cpu_seconds": cpu, "models_per_cpu_s": rate(cpu),  # what a busy machine's wall clock hides
           "stage_models_per_s": {k: rate(v) for k, v in seconds.items()}}
    return row, [d.verdict for d in drawn if d.verdict.accepted]


def bench_generate(pipeline, *, count: int = defaults.BENCH_GENERATE_COUNT, seed: int = defaults.SEED,
                   sampling: Sampling | None = None, steps_list: Sequence[int] = defaults.BENCH_STEPS) -> dict:
    """Per-stage models/s with `sampling` (default: the defaults on the pipeline's device),
    and end-to-end models/s and valid share for each of `steps_list` (the run at
    sampling.steps is reused when it is in the list). Nothing is written."""
    sampling = sampling or Sampling(device=pipeline.device)
    default = _timed_draw(pipeline, count, seed, sampling)[0]
    table = [default if k == sampling.steps else _timed_draw(pipeline, count, seed, replace(sampling, steps=k))[0]
             for k in steps_list]
    return {"hardware": {**hardware(), **pipeline.networks.runtime()}, "count": count, "seed": seed,
            "sampler": sampling.sampler.value, "mode": sampling.mode.value, "batch_size": sampling.batch_size,
            "allow_pieces": sampling.allow_pieces, "default": default, "table": table}


def format_bench_generate(result: dict) -> str:
    d = result["default"]
    lines = [f"recad generate: {result['count']} models, {result['sampler'].upper()} {d['steps']} steps "
             f"({d['box_steps']} for the boxes), "
             f"{result['mode']}, batch {result['batch_size']}, "
             f"{'pieces allowed' if result['allow_pieces'] else 'one-piece rule'}",
             f"{'stage':<20}{'seconds':>9}{'models/s':>11}"]
    for stage, name in _STAGE_NAMES.items():
        lines.append(f"{name:<20}{d['seconds'][stage]:>9.2f}{_rate(d['stage_models_per_s'][stage]):>11}")
    lines.append(f"{'end to end':<20}{d['wall_seconds']:>9.2f}{_rate(d['models_per_s']):>11}")
    lines.append("")
    lines.append(f"{result['sampler'].upper() + ' steps':<12}{'models/s':>10}{'made':>9}{'of':>7}{'valid':>8}"
                 f"{'candidates/model':>18}")
    for row in result["table"]:
        lines.append(f"{row['steps']:<12}{_rate(row['models_per_s']):>10}{row['made']:>9}{row['count']:>7}"
                     f"{100 * row['valid_share']:>7.1f}%{row['candidates_per_model']:>18.3f}")
    lines.append(describe(result["hardware"]))
    return "\n".join(lines) + "\n"


# --- the samplers -----------------------------------------------------------------------

#: The samplers and step counts `recad bench samplers` compares, and the quality bar: a
#: faster setting must match PNDM at 25 steps within PNDM-25's run-to-run spread.
BENCH_SAMPLERS = (Sampler.PNDM, Sampler.DPMSOLVER, Sampler.DDIM)
BENCH_SAMPLER_STEPS = (5, 10, 15, 25)
BASELINE = (Sampler.PNDM, 25)
_METRICS = ("COV", "MMD", "JSD")
_FIGURES = ("models_per_s", "models_per_cpu_s", "valid_share", "candidates_per_model") + _METRICS


def _mean_sd(values: list[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values))


def within_spread(row: dict, baseline: dict) -> bool:
    """Whether a setting matches the baseline's quality: COV at least the baseline's mean
    less one run-to-run standard deviation, MMD at most its mean plus one."""
    return row["COV"] >= baseline["COV"] - baseline["COV_sd"] and row["MMD"] <= baseline["MMD"] + baseline["MMD_sd"]


def sampler_grid(samplers: Sequence[Sampler], steps_list: Sequence[int]) -> list[tuple[Sampler, int]]:
    """Every (sampler, steps) of the benchmark; a grid without the baseline is a ValidationError."""
    grid = [(Sampler(s), k) for s in samplers for k in steps_list]
    if BASELINE not in grid:
        raise ValidationError(f"the grid must hold the baseline {BASELINE[0].value} at {BASELINE[1]} steps")
    return grid


def bench_samplers(pipeline, reference, protocol, *, count: int = defaults.BENCH_GENERATE_COUNT,
                   seed: int = defaults.SEED, runs: int = defaults.EVAL_RUNS,
                   samplers: Sequence[Sampler] = BENCH_SAMPLERS, steps_list: Sequence[int] = BENCH_SAMPLER_STEPS,
                   sampling: Sampling | None = None, progress=None) -> dict:
    """Each (sampler, steps) of the grid, `runs` times: `count` models from noise drawn as
    `bench generate` draws them (models/s, strictly valid share, candidates per model), then
    COV / MMD / JSD of the kept ones against the `reference` EvalSet. Run r generates from
    seed + r and evaluates with the protocol's seed + r, every setting against the same
    reference clouds, so the settings of a run differ only by their sampler. The rows give the
    runs' mean and standard deviation, and whether each is within the baseline's spread
    (`within_spread`); `recommended` is the fewest steps that are (best MMD among equals)."""
    from .evaluate import EvalSet, evaluate

    sampling = sampling or Sampling(device=pipeline.device)
    grid = sampler_grid(samplers, steps_list)
    say = progress or (lambda _: None)
    per_run: dict[tuple[Sampler, int], list[dict]] = {g: [] for g in grid}
    for run in range(runs):
        sets = []
        for sampler, steps in grid:
            row, kept = _timed_draw(pipeline, count, seed + run, replace(sampling, sampler=sampler, steps=steps))
            per_run[sampler, steps].append(row)
            # the judge's checked parts, as evaluate.models_set would make them (no B-rep check)
            sets.append(EvalSet(name=f"{sampler.value} {steps}", meshes=[v.checked.mesh for v in kept],
                                models=[v.model for v in kept], total=count,
                                pieces=[piece_count(v.checked.solid.manifold) for v in kept],
                                extrusions=[len(v.model) for v in kept], raw=row["raw"]))
            say(f"run {run + 1}/{runs} {sampler.value} {steps} steps: {row['made']} made of {count}, "
                f"{row['models_per_s']:.1f} models/s")
        if any(s.valid == 0 for s in sets):
            raise ValidationError(f"run {run + 1}: {', '.join(s.name for s in sets if s.valid == 0)} made no valid "
                                  f"part to evaluate")
        table = evaluate(sets, [reference], replace(protocol, runs=1, seed=protocol.seed + run))["tables"][0]
        for g, row in zip(grid, table["rows"]):
            per_run[g][-1].update({m: row[m] for m in _METRICS})
    rows = []
    for (sampler, steps), results in per_run.items():
        row = {"sampler": sampler.value, "steps": steps, "runs": results}
        for figure in _FIGURES:
            row[figure], row[figure + "_sd"] = _mean_sd([r[figure] for r in results])
        rows.append(row)
    baseline = rows[grid.index(BASELINE)]
    for row in rows:
        row["within_spread"] = within_spread(row, baseline)
    matching = [r for r in rows if r["within_spread"]]  # the baseline always is
    recommended = min(matching, key=lambda r: (r["steps"], r["MMD"]))
    return {"hardware": {**hardware(), **pipeline.networks.runtime()}, "count": count, "seed": seed, "runs": runs,
            "mode": sampling.mode.value, "batch_size": sampling.batch_size, "allow_pieces": sampling.allow_pieces,
            "reference": {"name": reference.name, "models": reference.total, "valid": reference.valid},
            "protocol": protocol.describe(), "baseline": {"sampler": BASELINE[0].value, "steps": BASELINE[1]},
            "rule": "COV >= baseline mean - sd and MMD <= baseline mean + sd (sd over the baseline's runs)",
            "table": rows, "recommended": {"sampler": recommended["sampler"], "steps": recommended["steps"]}}


def format_bench_samplers(result: dict) -> str:
    """The result as a Markdown table (mean ± sd over the runs), the recommendation after it."""
    base = result["baseline"]
    name = f"{base['sampler']} {base['steps']}"
    lines = [f"recad bench samplers: {result['count']} models from noise per setting and run, {result['runs']} runs "
             f"(seeds {result['seed']}..{result['seed'] + result['runs'] - 1}), {result['mode']}, batch "
             f"{result['batch_size']}, {'pieces allowed' if result['allow_pieces'] else 'one-piece rule'}; against "
             f"{result['reference']['name']} ({result['reference']['valid']} valid references)",
             "",
             f"| sampler | steps | models/s | models/CPU-s | valid % | candidates/model | COV % | MMD x100 | "
             f"JSD x100 | within {name}'s spread |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in result["table"]:
        lines.append(f"| {r['sampler']} | {r['steps']} | {r['models_per_s']:.1f} ± {r['models_per_s_sd']:.1f} | "
                     f"{r['models_per_cpu_s']:.1f} ± {r['models_per_cpu_s_sd']:.1f} | "
                     f"{100 * r['valid_share']:.1f} | {r['candidates_per_model']:.3f} | "
                     f"{r['COV']:.2f} ± {r['COV_sd']:.2f} | {r['MMD']:.3f} ± {r['MMD_sd']:.3f} | "
                     f"{r['JSD']:.3f} ± {r['JSD_sd']:.3f} | {'yes' if r['within_spread'] else 'no'} |")
    rec = result["recommended"]
    lines += ["", f"fewest steps within {name}'s spread ({result['rule']}): {rec['sampler']} {rec['steps']}",
              describe(result["hardware"])]
    return "\n".join(lines) + "\n"


# --- recad evaluate --------------------------------------------------------------------

def bench_evaluate(protocol, *, count: int = defaults.BENCH_EVALUATE_COUNT, seed: int = defaults.SEED) -> dict:
    """Seconds of the evaluation protocol on procedural parts (`count` 'generated' ones of
    seed+2 against `protocol.n_ref` references of seed+1), so it runs with no data: building
    the meshes, then per run the sampling, the distance fields and estimates, and the exact pairs."""
    from .evaluate import evaluate, models_set

    clock = time.perf_counter()
    generated = models_set("generated", synthetic_models(count, seed + 2))
    reference = models_set("reference", synthetic_models(protocol.n_ref, seed + 1))
    meshes = time.perf_counter() - clock
    result = evaluate([generated], [reference], protocol)
    runs = result["tables"][0]["rows"][0]["runs"]
    return {"hardware": device_hardware(protocol.device), "protocol": result["protocol"],
            "seconds_reference_clouds": result["tables"][0]["reference"]["seconds_clouds"],
            "generated": generated.valid, "reference": reference.valid, "seconds_meshes": meshes,
            "runs": [{"exact_pairs": r["exact_pairs"], "all_pairs": r["all_pairs"], **r["seconds"]} for r in runs],
            "seconds_protocol": sum(r["seconds"]["total"] for r in runs),
            "seconds_total": time.perf_counter() - clock}


def format_bench_evaluate(result: dict) -> str:
    lines = [f"evaluation protocol: {result['generated']} generated vs {result['reference']} references, "
             f"{result['protocol']['points']} points, {len(result['runs'])} runs, {result['protocol']['cov_mmd_search']}",
             f"meshes built and checked: {result['seconds_meshes']:.1f} s",
             f"{'run':<5}{'sampling':>10}{'fields':>9}{'estimates':>11}{'exact':>9}{'total':>9}{'exact pairs':>14}"]
    for k, r in enumerate(result["runs"], 1):
        lines.append(f"{k:<5}{r['sampling']:>10.1f}{r['fields']:>9.1f}{r['estimates']:>11.1f}{r['exact']:>9.1f}"
                     f"{r['total']:>9.1f}{r['exact_pairs']:>14,}")
    lines.append(f"reference clouds and fields: {result['seconds_reference_clouds']:.1f} s over the runs")
    lines.append(f"protocol {result['seconds_protocol']:.0f} s, with the meshes {result['seconds_total']:.0f} s; "
                 + describe(result["hardware"]))
    return "\n".join(lines) + "\n"


# --- all of them -----------------------------------------------------------------------

def bench_all(pipeline, protocol, *, eval_count: int = defaults.BENCH_EVALUATE_COUNT, seed: int = defaults.SEED,
              report=print) -> dict:
    """Every benchmark with its defaults (the evaluation at `eval_count`), one result;
    `report` gets each one's table as it finishes."""
    models = synthetic_models()
    result = {"geometry": {"models": {"synthetic": True, "seed": defaults.SEED, "count": len(models)},
                           **bench_geometry(models)}}
    report(f"geometry throughput: {len(models)} models (synthetic, seed {defaults.SEED})\n"
           + format_bench(result["geometry"]), end="")
    result["synth"] = bench_synth()
    report(format_bench_synth(result["synth"]), end="")
    result["generate"] = bench_generate(pipeline)
    report(format_bench_generate(result["generate"]), end="")
    result["evaluate"] = bench_evaluate(protocol, count=eval_count, seed=seed)
    report(format_bench_evaluate(result["evaluate"]), end="")
    return result
