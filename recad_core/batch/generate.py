"""Batch generation behind `recad generate`: files, resume and summary.

`run_generate` writes, for each model index n in 0..count-1, `OUT/<n>.recad.json` (the
normalized model, id "<n>") and `OUT/<n>.<format>` (none for format "json"). Its candidates
are judged by one `judge.Judge`: a valid part (`validity.check_part`; formats "json" and
"step" are checked through their STL bytes, and a "step" part's B-rep file must pass
`step.step_of_checked` too) that passes the one-piece rule (`pieces.PieceRule`: one piece
unless the options allow pieces or a layout's union boxes form separate groups; a layout's
sketches reach all four sides of their boxes). Every rejected candidate is drawn again, so
`--count N` gives N parts unless a model's `max_candidates` are all rejected: then it is
counted in the summary by its last reason, never aborts the run, and leaves no file (a stale
one from an earlier run is removed). Meshes are in the model's source units when the
conditioning has a normalization (box-conditional: the user's units; completion: the
partial model's), else normalized.

The summary counts the candidates drawn, the rejected ones by reason, and how many of them
were not valid parts (`candidates.invalid`), so Valid stays the share of raw model outputs
that are valid parts (`recad evaluate` reads it from there).

Candidate k of model n draws its noise from (seed, n, k) alone. Batches are aligned: batch
j covers indices [j * batch_size, min((j + 1) * batch_size, count)) and draws its rounds of
candidates whole (`RecadPipeline.generate`), so a resumed run repeats the same batched
forward passes and every model is byte-identical to the one an uninterrupted run makes.
`resume=True` skips the indices whose files exist (or that `OUT/.progress.json` records as
invalid with the same options) and does not sample a batch at all when every index in it is
done; a batch with some indices left is sampled whole and only the missing indices are
written. Every write is atomic.
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from .. import defaults
from ..errors import RecadFileError, ValidationError
from ..fileio import write_atomic
from ..generation.judge import Judge, invalid_candidates
from ..generation.pipeline import STAGES, Drawn, RecadPipeline
from ..geometry.formats import JSON_ONLY, Front, names
from ..options import Conditioning, Sampling
from ..part.recad_json import SUFFIX, read_json, save

#: `recad generate --format`: a mesh format, or "json" for the *.recad.json files alone.
OUTPUT_FORMATS = names(Front.GENERATE)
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


def _read_candidates(path: Path, data) -> dict[int, tuple[int, Counter]]:
    """index -> (candidates drawn, dropped reasons), as a progress file records them."""
    if not isinstance(data, dict):
        raise RecadFileError(f"{path}: \"candidates\" is not an object")
    out = {}
    for key, value in data.items():
        drawn = value.get("drawn") if isinstance(value, dict) else None
        dropped = value.get("dropped", {}) if isinstance(value, dict) else None
        if not (key.isdigit() and isinstance(drawn, int) and drawn >= 1 and isinstance(dropped, dict)
                and all(isinstance(n, int) for n in dropped.values())):
            raise RecadFileError(f"{path}: candidates entry {key!r} is not an index with drawn and dropped counts")
        out[int(key)] = (drawn, Counter(dropped))
    return out


def _read_progress(path: Path) -> tuple[dict, dict[int, tuple[str, str]], dict[int, tuple[int, Counter]]] | None:
    """(the stored options, index -> (reason, detail) of the invalid models, index ->
    (candidates, dropped reasons)), or None when there is no progress file."""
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
        return _stored_options(path, data.get("options")), record, _read_candidates(path, data.get("candidates", {}))
    except RecadFileError as exc:
        raise RecadFileError(f"cannot resume: {exc}; delete {path} to resume from the files alone") from None


def _resume_mismatch(old: dict, new: dict) -> str | None:
    diff = [k for k in new if k not in _NOT_COMPARED and old.get(k) != new[k]]
    if not diff:
        return None
    whole = ("boxes", "normalization", "complete")  # too long to show: named only
    shown = [f"{k} {old.get(k)!r} -> {new[k]!r}" for k in diff if k not in whole]
    return ", ".join(shown + [f"other {k}" for k in diff if k in whole])


@dataclass
class _RunState:
    """What a run has done: the indices done, the models with no part (index -> (reason,
    detail)) and the candidates drawn per index (index -> (candidates, rejected reasons))."""

    done: set[int] = field(default_factory=set)
    failed: dict[int, tuple[str, str]] = field(default_factory=dict)
    drawn: dict[int, tuple[int, Counter]] = field(default_factory=dict)

    @classmethod
    def resumed(cls, out: Path, *, count: int, fmt: str, options: dict) -> "_RunState":
        """The state an earlier run in `out` left: its files, and what its progress file
        records, refused when that run had other options."""
        state = cls()
        record = _read_progress(out / PROGRESS_FILE)
        if record is not None:
            mismatch = _resume_mismatch(record[0], options)
            if mismatch:
                raise ValidationError(f"cannot resume in {out}: it holds a run with other options ({mismatch}); "
                                      f"use another output folder or leave out resume")
        earlier, earlier_drawn = (record[1], record[2]) if record else ({}, {})
        for i in range(count):
            if all(p.exists() for p in output_paths(out, i, fmt)):
                state.done.add(i)
            elif i in earlier:
                state.done.add(i)
                state.failed[i] = earlier[i]
            if i in state.done and i in earlier_drawn:
                state.drawn[i] = earlier_drawn[i]
        return state

    def write(self, outcome: Drawn, out: Path, fmt: str) -> None:
        """A model's files (its part, or none: no stale file from an earlier run may stand for
        a model with no part), recorded as done."""
        i, verdict = outcome.index, outcome.verdict
        paths = output_paths(out, i, fmt)
        if verdict.accepted:
            if fmt != JSON_ONLY:
                write_atomic(paths[1], verdict.data)
            save(verdict.model, paths[0])
            self.failed.pop(i, None)
        else:
            for path in paths:
                path.unlink(missing_ok=True)
            self.failed[i] = (verdict.reason, verdict.detail)
        self.done.add(i)

    def save(self, path: Path, options: dict) -> None:
        write_atomic(path, json.dumps({
            "options": options, "valid": sorted(self.done - self.failed.keys()),
            "failed": {str(i): {"reason": r, "detail": d} for i, (r, d) in sorted(self.failed.items())},
            "candidates": {str(i): {"drawn": k, "dropped": dict(sorted(c.items()))}
                           for i, (k, c) in sorted(self.drawn.items())}}) + "\n")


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
    judge = Judge.of(sampling, conditioning, fmt=None if fmt == JSON_ONLY else fmt)
    out = Path(out)
    options = run_options(count=count, seed=seed, fmt=fmt, sampling=sampling, conditioning=conditioning)
    state = _RunState.resumed(out, count=count, fmt=fmt, options=options) if resume else _RunState()
    skipped = len(state.done)
    out.mkdir(parents=True, exist_ok=True)

    timings_before = Counter(pipeline.timings)
    batches = 0
    clock = time.perf_counter()
    bar = tqdm(total=count, initial=skipped, unit="model", desc="generate", file=sys.stderr, disable=not progress)
    try:
        for start in range(0, count, sampling.batch_size):
            n = min(sampling.batch_size, count - start)
            if all(i in state.done for i in range(start, start + n)):
                continue
            results = pipeline.generate(count=n, start=start, seed=seed, sampling=sampling,
                                        conditioning=conditioning, judge=judge)
            batches += 1
            for outcome in results:
                state.drawn[outcome.index] = (outcome.candidates, outcome.dropped)
                if outcome.index not in state.done:
                    state.write(outcome, out, fmt)
                    bar.update()
            state.save(out / PROGRESS_FILE, options)
    finally:
        bar.close()
    if not (out / PROGRESS_FILE).exists():
        state.save(out / PROGRESS_FILE, options)
    wall = time.perf_counter() - clock

    failed = state.failed
    seconds = {stage: pipeline.timings[stage] - timings_before[stage] for stage in STAGES}
    invalid = Counter(reason for reason, _ in failed.values())  # every model here ran out of candidates
    summary = {"out": str(out), "total": count, "valid": count - len(failed), "invalid": dict(sorted(invalid.items())),
               "draw_limit_reached": len(failed), "skipped": skipped, "generated": count - skipped,
               "batches_sampled": batches, "one_piece_rule": judge.rule.describe(),
               "candidates": candidate_summary(state.drawn, failed, count), "seconds": seconds, "wall_seconds": wall,
               "options": {**options, **(info or {})},
               "failures": [{"index": i, "reason": r, "detail": d} for i, (r, d) in sorted(failed.items())]}
    write_atomic(out / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return summary


def candidate_summary(drawn: dict[int, tuple[int, Counter]], failed: dict, count: int) -> dict:
    """Candidates drawn and rejected over the models with a record (a run resumed from its
    files alone has none for the models done before): `invalid` of them were not valid parts."""
    kept = [k for i, (k, _) in drawn.items() if i not in failed]
    total = sum(k for k, _ in drawn.values())
    dropped = sum((c for _, c in drawn.values()), Counter())
    return {"drawn": total, "models": len(drawn), "unrecorded": count - len(drawn),
            "dropped": dict(sorted(dropped.items())), "invalid": invalid_candidates(dropped),
            "per_kept_model": total / len(kept) if kept else None,
            "kept_at": {str(k): n for k, n in sorted(Counter(kept).items())}}


def format_summary(summary: dict) -> str:
    fmt = summary["options"]["format"]
    lines = [f"generated {summary['valid']} of {summary['total']} models into {summary['out']} ({fmt})"]
    if summary["skipped"]:
        lines.append(f"  resumed: {summary['skipped']} done earlier, {summary['generated']} now")
    if summary["draw_limit_reached"]:
        lines.append(f"  {summary['draw_limit_reached']} models ran out of candidates "
                     f"(max candidates {summary['options']['max_candidates']}); their last reasons:")
    for reason, n in sorted(summary["invalid"].items(), key=lambda kv: (-kv[1], kv[0])):
        lines.append(f"  no part {n:>6}  {reason}")
    c, rule = summary["candidates"], summary["one_piece_rule"]
    dropped = ", ".join(f"{n} {reason}" for reason, n in sorted(c["dropped"].items(), key=lambda kv: (-kv[1], kv[0])))
    per_kept = f"{c['per_kept_model']:.3f}" if c["per_kept_model"] is not None else "-"
    lines.append(f"  candidates: {c['drawn']} drawn, {c['drawn'] - c['invalid']} valid parts, {per_kept} per kept "
                 f"model" + (f"; rejected {dropped}" if dropped else ""))
    if not rule["one_piece"]:
        lines.append(f"  pieces allowed: {rule['pieces_allowed_because']}")
    s = summary["seconds"]
    lines.append("  seconds: " + ", ".join(f"{k} {s[k]:.2f}" for k in STAGES)
                 + f" (wall {summary['wall_seconds']:.2f})")
    lines.append(f"summary: {Path(summary['out']) / SUMMARY_FILE}")
    return "\n".join(lines) + "\n"
