"""Batch generation behind `recad generate`: files, resume and summary.

`run_generate` writes, for each model index n in 0..count-1 that comes out valid,
`OUT/<n>.recad.json` (the normalized model, id "<n>") and `OUT/<n>.<format>` (none for
format "json"). Valid means `validity.check_part` accepts it (format "json" is checked
through its STL bytes). Meshes are in the model's source units when the conditioning has a
normalization (box-conditional: the user's units; completion: the partial model's), else
normalized. An invalid model is counted in the summary by reason, never aborts the run, and
leaves no file (a stale one from an earlier run is removed).

Model n draws its noise from (seed, n) alone. Batches are aligned: batch k covers indices
[k * batch_size, min((k + 1) * batch_size, count)), so a resumed run repeats the same
batched forward passes and every model is byte-identical to the one an uninterrupted run
(or `RecadPipeline.generate(count, ...)`) makes. `resume=True` skips the indices whose files
exist (or that `OUT/.progress.json` records as invalid with the same options) and does
not sample a batch at all when every index in it is done; a batch with some indices left
is sampled whole and only the missing indices are written. Every write is atomic.
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from .. import defaults
from ..errors import RecadFileError, ValidationError
from ..fileio import write_atomic
from ..mesh_export import FORMATS
from ..options import Conditioning, Sampling
from ..pipeline import STAGES, RecadPipeline
from ..recad_json import SUFFIX, read_json, save
from ..validity import CHECK_FORMAT, check_part

#: `recad generate --format`: a mesh format, or "json" for the *.recad.json files alone.
JSON_ONLY = "json"
OUTPUT_FORMATS = (*FORMATS, JSON_ONLY)
#: Stages timed in the summary: the pipeline's, then build + export + read-back.
SUMMARY_STAGES = (*STAGES, "geometry")
PROGRESS_FILE, SUMMARY_FILE = ".progress.json", "summary.json"
#: Recorded with the options but free to differ on resume (float rounding aside, the same
#: options make the same models on any device).
_NOT_COMPARED = ("device",)


def output_paths(out: Path, index: int, fmt: str) -> list[Path]:
    paths = [out / f"{index}{SUFFIX}"]
    if fmt != JSON_ONLY:
        paths.append(out / f"{index}.{fmt}")
    return paths


def run_options(*, count: int, seed: int, fmt: str, sampling: Sampling, conditioning: Conditioning) -> dict:
    """What a run is, as plain JSON: what the progress file stores and a resumed run compares."""
    return {"count": count, "seed": seed, "format": fmt, **sampling.to_dict(), **conditioning.to_dict()}


def _stored_options(path: Path, stored) -> dict:
    """The options a progress file stores, rebuilt through the option objects (so a value
    they would refuse is caught here)."""
    if not isinstance(stored, dict):
        raise RecadFileError(f"{path}: \"options\" is not an object")
    try:
        sampling, conditioning = Sampling.from_dict(stored), Conditioning.from_dict(stored)
    except ValidationError as exc:
        raise RecadFileError(f"{path}: stored options: {exc}") from None
    return run_options(count=stored.get("count"), seed=stored.get("seed"), fmt=stored.get("format"),
                       sampling=sampling, conditioning=conditioning)


def _read_progress(path: Path) -> tuple[dict, dict[int, tuple[str, str]]] | None:
    """(the stored options, index -> (reason, detail) of the invalid models), or None when
    there is no progress file."""
    if not path.exists():
        return None
    try:
        data = read_json(path, "progress file ")
        if not isinstance(data, dict):
            raise RecadFileError(f"{path}: not a progress record")
        failed = data.get("failed", {})
        if not isinstance(failed, dict):
            raise RecadFileError(f"{path}: \"failed\" is not an object")
        record = {}
        for key, value in failed.items():
            if not (key.isdigit() and isinstance(value, dict) and isinstance(value.get("reason"), str)):
                raise RecadFileError(f"{path}: failed entry {key!r} is not an index with a reason")
            record[int(key)] = (value["reason"], str(value.get("detail", "")))
        return _stored_options(path, data.get("options")), record
    except RecadFileError as exc:
        raise RecadFileError(f"cannot resume: {exc}; delete {path} to resume from the files alone") from None


def _resume_mismatch(old: dict, new: dict) -> str | None:
    diff = [k for k in new if k not in _NOT_COMPARED and old.get(k) != new[k]]
    if not diff:
        return None
    whole = ("boxes", "normalization", "complete")  # too long to show: named only
    shown = [f"{k} {old.get(k)!r} -> {new[k]!r}" for k in diff if k not in whole]
    return ", ".join(shown + [f"other {k}" for k in diff if k in whole])


def run_generate(pipeline: RecadPipeline, out: Path, *, count: int, seed: int = defaults.SEED,
                 fmt: str = defaults.MESH_FORMAT, sampling: Sampling = Sampling(),
                 conditioning: Conditioning = Conditioning(), resume: bool = False, progress: bool = True,
                 info: dict | None = None) -> dict:
    """Generate `count` models into `out`; returns the summary (also OUT/summary.json).
    `info` (e.g. the weights) is recorded with the options but not checked on resume."""
    if fmt not in OUTPUT_FORMATS:
        raise ValidationError(f"unknown output format {fmt!r}; choose one of {', '.join(OUTPUT_FORMATS)}")
    if count < 1:
        raise ValidationError("count must be at least 1")
    pipeline.check_options(sampling, conditioning)  # bad options fail here, before anything is written
    out = Path(out)
    options = run_options(count=count, seed=seed, fmt=fmt, sampling=sampling, conditioning=conditioning)
    progress_path = out / PROGRESS_FILE

    failed: dict[int, tuple[str, str]] = {}
    done: set[int] = set()
    if resume:
        record = _read_progress(progress_path)
        if record is not None:
            mismatch = _resume_mismatch(record[0], options)
            if mismatch:
                raise ValidationError(f"cannot resume in {out}: it holds a run with other options ({mismatch}); "
                                      f"use another output folder or leave out resume")
        earlier = record[1] if record else {}
        for i in range(count):
            if all(p.exists() for p in output_paths(out, i, fmt)):
                done.add(i)
            elif i in earlier:
                done.add(i)
                failed[i] = earlier[i]
    skipped = len(done)
    out.mkdir(parents=True, exist_ok=True)

    def save_progress() -> None:
        write_atomic(progress_path, json.dumps({
            "options": options, "valid": sorted(done - failed.keys()),
            "failed": {str(i): {"reason": r, "detail": d} for i, (r, d) in sorted(failed.items())}}) + "\n")

    timings_before = Counter(pipeline.timings)
    geometry = 0.0
    batches = 0
    clock = time.perf_counter()
    check_fmt = CHECK_FORMAT if fmt == JSON_ONLY else fmt
    bar = tqdm(total=count, initial=skipped, unit="model", desc="generate", file=sys.stderr, disable=not progress)
    try:
        for start in range(0, count, sampling.batch_size):
            n = min(sampling.batch_size, count - start)
            todo = [i for i in range(start, start + n) if i not in done]
            if not todo:
                continue
            results = pipeline.generate(n, seed=seed, sampling=sampling, conditioning=conditioning, start=start)
            batches += 1
            for i in todo:
                generated = results[i - start]
                paths = output_paths(out, i, fmt)
                problem = (generated.reason or "no model", "") if generated.model is None else None
                if problem is None:
                    model = replace(generated.model, id=str(i))
                    t0 = time.perf_counter()
                    checked = check_part(model, fmt=check_fmt, denormalize=conditioning.denormalize)
                    geometry += time.perf_counter() - t0
                    problem = None if checked.valid else (checked.reason, checked.detail)
                if problem is None:
                    if fmt != JSON_ONLY:
                        write_atomic(paths[1], checked.data)
                    save(model, paths[0])
                    failed.pop(i, None)
                else:
                    for p in paths:  # no stale file from an earlier run may stand for an invalid model
                        p.unlink(missing_ok=True)
                    failed[i] = problem
                done.add(i)
                bar.update()
            save_progress()
    finally:
        bar.close()
    if not progress_path.exists():
        save_progress()
    wall = time.perf_counter() - clock

    seconds = {stage: pipeline.timings[stage] - timings_before[stage] for stage in STAGES}
    seconds["geometry"] = geometry
    invalid = Counter(reason for reason, _ in failed.values())
    summary = {"out": str(out), "total": count, "valid": count - len(failed),
               "invalid": dict(sorted(invalid.items())), "skipped": skipped, "generated": count - skipped,
               "batches_sampled": batches, "seconds": seconds, "wall_seconds": wall,
               "options": {**options, **(info or {})},
               "failures": [{"index": i, "reason": r, "detail": d} for i, (r, d) in sorted(failed.items())]}
    write_atomic(out / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return summary


def format_summary(summary: dict) -> str:
    fmt = summary["options"]["format"]
    lines = [f"generated {summary['valid']} valid of {summary['total']} models into {summary['out']} ({fmt})"]
    if summary["skipped"]:
        lines.append(f"  resumed: {summary['skipped']} done earlier, {summary['generated']} now")
    for reason, n in sorted(summary["invalid"].items(), key=lambda kv: (-kv[1], kv[0])):
        lines.append(f"  invalid {n:>6}  {reason}")
    s = summary["seconds"]
    lines.append("  seconds: " + ", ".join(f"{k} {s[k]:.2f}" for k in SUMMARY_STAGES)
                 + f" (wall {summary['wall_seconds']:.2f})")
    lines.append(f"summary: {Path(summary['out']) / SUMMARY_FILE}")
    return "\n".join(lines) + "\n"
