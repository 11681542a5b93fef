"""Batch generation behind `recad generate`: files, shards, resume and summary.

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

`OUT/summary.json` holds what the run made and nothing else: the counts, the candidates
drawn, the rejected ones by reason and how many of them were not valid parts
(`candidates.invalid`, so Valid stays the share of raw model outputs that are valid parts;
`recad evaluate` reads it from there), the options and the failures. What differs between
two runs of the same options (the folder, the seconds, what was resumed) is in `OUT/run.json`.

Candidate k of model n draws its noise from (seed, n, k) alone. Batches are aligned: batch
j covers indices [j * batch_size, min((j + 1) * batch_size, count)) and draws its rounds of
candidates whole (`RecadPipeline.generate`), so a resumed run repeats the same batched
forward passes and every model is byte-identical to the one an uninterrupted run makes.
`resume=True` skips the indices that `OUT/.progress.json` records as done with the same
options (a valid one only while its files exist), or without a progress file the indices
whose files exist, and does not sample a batch at all when every index in it is done; a
batch with some indices left is sampled whole and only the missing indices are written.
Every write is atomic.

Shards: `Shard(K, N)` makes the aligned batches j with j % N == K - 1 and nothing else, so N
shards written into one folder make the single run's files. Each keeps its bookkeeping beside
them (`.progress.K-of-N.json`, `summary.K-of-N.json`, `run.K-of-N.json`); the shard that
finishes and finds every shard finished writes the whole run's `summary.json`
(`merge_shards`; `recad merge-shards` for shards run elsewhere and copied together).

A run samples its batches in this process, or hands them to `batches` (`ray_run.RayBatches`,
actors on Ray) which gives them back in any order; either way this process alone writes the
files and the progress file, and an index already written is never written again.
"""

from __future__ import annotations

import json
import re
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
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
from .shards import Shard, batch_indices

#: `recad generate --format`: a mesh format, or "json" for the *.recad.json files alone.
OUTPUT_FORMATS = names(Front.GENERATE)
PROGRESS_FILE, SUMMARY_FILE, RUN_FILE = ".progress.json", "summary.json", "run.json"
#: Recorded with the options but free to differ on resume (float rounding aside, the same
#: options make the same models on any device).
_NOT_COMPARED = ("device",)
#: The progress file is rewritten at most this often, and when the run ends or stops: it lists
#: every index, so rewriting it after each batch of a million-part run would cost more than the
#: run. A run killed outright samples again the batches written since (the same bytes).
SAVE_SECONDS = 10.0
_SHARD_FILE = re.compile(r"(?:summary|\.progress)\.(\d+)-of-(\d+)\.json")


def output_paths(out: Path, index: int, fmt: str) -> list[Path]:
    paths = [out / f"{index}{SUFFIX}"]
    if fmt != JSON_ONLY:
        paths.append(out / f"{index}.{fmt}")
    return paths


def run_options(*, count: int, seed: int, fmt: str, sampling: Sampling, conditioning: Conditioning) -> dict:
    """What a run is, as plain JSON: what the progress file stores and a resumed run compares."""
    return {"count": count, "seed": seed, "format": fmt, **sampling.to_dict(), **conditioning.to_dict()}


@dataclass(frozen=True)
class Job:
    """What every batch of a run is sampled with (sent whole to the workers that sample
    batches elsewhere)."""

    count: int
    seed: int
    sampling: Sampling
    conditioning: Conditioning
    judge: Judge

    def indices(self, start: int) -> range:
        return batch_indices(start, self.count, self.sampling.batch_size)

    def sample(self, pipeline: RecadPipeline, start: int) -> tuple[list[Drawn], dict[str, float]]:
        """The batch that starts at `start`, sampled whole, and the seconds each stage took."""
        before = Counter(pipeline.timings)
        drawn = pipeline.generate(count=len(self.indices(start)), start=start, seed=self.seed,
                                  sampling=self.sampling, conditioning=self.conditioning, judge=self.judge)
        return drawn, {stage: pipeline.timings[stage] - before[stage] for stage in STAGES}


#: (the first index of each batch to sample, the job) -> each batch's outcomes and seconds per
#: stage, in any order (`Job.sample` in this process; `ray_run.RayBatches` on Ray).
Batches = Callable[[list[int], Job], Iterable[tuple[list[Drawn], dict[str, float]]]]


def _stored_options(path: Path, stored) -> dict:
    """The options a progress file stores, rebuilt through the option objects (so a value
    they would refuse is caught here)."""
    if not isinstance(stored, dict):
        raise RecadFileError(f"{path}: \"options\" is not an object")
    if "box_steps" not in stored and "steps" in stored:  # written before --box-steps: the boxes took the steps
        stored = {**stored, "box_steps": stored["steps"]}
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
    def read(cls, path: Path) -> tuple[dict, "_RunState"] | None:
        """(the stored options, the state) a progress file records, or None when there is none."""
        if not path.exists():
            return None
        data = read_json(path, "progress file ")
        if not isinstance(data, dict):
            raise RecadFileError(f"{path}: not a progress record")
        valid, failed = data.get("valid", []), data.get("failed", {})
        if not (isinstance(valid, list) and all(isinstance(i, int) for i in valid)):
            raise RecadFileError(f"{path}: \"valid\" is not a list of indices")
        if not isinstance(failed, dict):
            raise RecadFileError(f"{path}: \"failed\" is not an object")
        state = cls(done=set(valid), drawn=_read_candidates(path, data.get("candidates", {})))
        for key, value in failed.items():
            if not (key.isdigit() and isinstance(value, dict) and isinstance(value.get("reason"), str)):
                raise RecadFileError(f"{path}: failed entry {key!r} is not an index with a reason")
            state.failed[int(key)] = (value["reason"], str(value.get("detail", "")))
        state.done |= state.failed.keys()
        return _stored_options(path, data.get("options")), state

    @classmethod
    def resumed(cls, path: Path, out: Path, *, indices: list[int], fmt: str, options: dict) -> "_RunState":
        """The state an earlier run in `out` left of `indices`: what its progress file `path`
        records (a valid model only while its files exist; refused when that run had other
        options), or without one the files."""
        try:
            record = cls.read(path)
        except RecadFileError as exc:
            raise RecadFileError(f"cannot resume: {exc}; delete {path} to resume from the files alone") from None
        if record is not None:
            mismatch = _resume_mismatch(record[0], options)
            if mismatch:
                raise ValidationError(f"cannot resume in {out}: it holds a run with other options ({mismatch}); "
                                      f"use another output folder or leave out resume")
        earlier = record[1] if record else None
        state = cls()
        for i in indices:
            if all(p.exists() for p in output_paths(out, i, fmt)) and (earlier is None or i in earlier.done):
                state.done.add(i)
            elif earlier is not None and i in earlier.failed:
                state.done.add(i)
                state.failed[i] = earlier.failed[i]
            if i in state.done and earlier is not None and i in earlier.drawn:
                state.drawn[i] = earlier.drawn[i]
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
                 info: dict | None = None, shard: Shard = Shard(), batches: Batches | None = None) -> dict:
    """Generate the models of `shard` (by default all `count`) into `out`; returns the summary
    and the run's facts in one dict (OUT/summary.json and OUT/run.json, or the shard's own).
    `info` (e.g. the weights) is recorded with the options but not checked on resume.
    `pipeline` checks the options and samples, unless `batches` samples elsewhere."""
    if fmt not in OUTPUT_FORMATS:
        raise ValidationError(f"unknown output format {fmt!r}; choose one of {', '.join(OUTPUT_FORMATS)}")
    if count < 1:
        raise ValidationError("count must be at least 1")
    pipeline.check_options(sampling, conditioning)  # bad options fail here, before anything is written
    job = Job(count, seed, sampling, conditioning, Judge.of(sampling, conditioning,
                                                           fmt=None if fmt == JSON_ONLY else fmt))
    out = Path(out)
    options = run_options(count=count, seed=seed, fmt=fmt, sampling=sampling, conditioning=conditioning)
    indices = shard.indices(count, sampling.batch_size)
    progress_path = out / shard.file(PROGRESS_FILE)
    state = (_RunState.resumed(progress_path, out, indices=indices, fmt=fmt, options=options) if resume
             else _RunState())
    skipped = len(state.done)
    out.mkdir(parents=True, exist_ok=True)

    todo = [start for start in shard.starts(count, sampling.batch_size)
            if not all(i in state.done for i in job.indices(start))]
    sample = batches or (lambda starts, job: (job.sample(pipeline, start) for start in starts))
    seconds, sampled = Counter(), 0
    clock = time.perf_counter()
    bar = tqdm(total=len(indices), initial=skipped, unit="model", desc="generate", file=sys.stderr,
               disable=not progress)
    state.save(progress_path, options)  # from here on, the progress file says what is done
    saved = time.monotonic()
    try:
        for drawn, spent in sample(todo, job):
            sampled += 1
            seconds.update(spent)
            for outcome in drawn:
                state.drawn[outcome.index] = (outcome.candidates, outcome.dropped)
                if outcome.index not in state.done:
                    state.write(outcome, out, fmt)
                    bar.update()
            if time.monotonic() - saved >= SAVE_SECONDS:
                state.save(progress_path, options)
                saved = time.monotonic()
    finally:
        bar.close()
        state.save(progress_path, options)
    wall = time.perf_counter() - clock

    summary = _summary(state, len(indices), {**options, **(info or {})}, job.judge.rule.describe())
    write_atomic(out / shard.file(SUMMARY_FILE), _dumped(summary))
    merged = shard.of > 1 and _merged_if_finished(out, shard.of)
    facts = {"out": str(out), "shard": str(shard), "skipped": skipped, "generated": len(indices) - skipped,
             "batches_sampled": sampled, "seconds": {stage: seconds[stage] for stage in STAGES},
             "wall_seconds": wall, "merged_shards": merged}
    write_atomic(out / shard.file(RUN_FILE), _dumped(facts))
    return {**summary, **facts}


def _dumped(record: dict) -> str:
    return json.dumps(record, indent=2) + "\n"


def _summary(state: _RunState, total: int, options: dict, rule: dict) -> dict:
    """What a run (or a shard, or the shards merged) of `total` models made, as summary.json
    holds it: the same state and options give the same bytes."""
    failed = state.failed
    invalid = Counter(reason for reason, _ in failed.values())  # every model here ran out of candidates
    return {"total": total, "valid": total - len(failed), "invalid": dict(sorted(invalid.items())),
            "draw_limit_reached": len(failed), "one_piece_rule": rule,
            "candidates": candidate_summary(state.drawn, failed, total), "options": options,
            "failures": [{"index": i, "reason": r, "detail": d} for i, (r, d) in sorted(failed.items())]}


class UnfinishedShards(ValidationError):
    """Some shard of a run is not finished (or not there) in the folder."""


def merge_shards(out: Path, of: int) -> dict:
    """The whole run's summary from its `of` shards' records in `out`, written to
    OUT/summary.json: the bytes the single run writes there, however many shards write it at
    once. Raises UnfinishedShards naming the shards not finished, a ValidationError when two
    ran with other options."""
    out = Path(out)
    merged, first, unfinished = _RunState(), None, []
    for shard in (Shard(k, of) for k in range(1, of + 1)):
        summary_path = out / shard.file(SUMMARY_FILE)
        record = _RunState.read(out / shard.file(PROGRESS_FILE))
        if record is None or not summary_path.is_file():
            unfinished.append(shard)
            continue
        options, state = record
        if not state.done >= set(shard.indices(options["count"], options["batch_size"])):
            unfinished.append(shard)
            continue
        if first is None:
            first = options, summary_path
        mismatch = _resume_mismatch(first[0], options)
        if mismatch:
            raise ValidationError(f"{out}: shard {shard} ran with other options than the first ({mismatch})")
        merged.done |= state.done
        merged.failed.update(state.failed)
        merged.drawn.update(state.drawn)
    if unfinished:
        raise UnfinishedShards(f"{out}: shard {', '.join(map(str, unfinished))} not finished there (a finished "
                               f"shard K leaves summary.K-of-{of}.json and a .progress.K-of-{of}.json that covers its "
                               f"models); copy each shard's folder whole, dot files included")
    options, summary_path = first
    made = read_json(summary_path, "shard summary ")  # the options as recorded, with the weights, and the rule
    if not (isinstance(made, dict) and isinstance(made.get("options"), dict)
            and isinstance(made.get("one_piece_rule"), dict)):
        raise RecadFileError(f"{summary_path}: not a recad generate summary (no \"options\" and \"one_piece_rule\")")
    summary = _summary(merged, options["count"], made["options"], made["one_piece_rule"])
    write_atomic(out / SUMMARY_FILE, _dumped(summary))
    return summary


def _merged_if_finished(out: Path, of: int) -> bool:
    """Whether every shard has finished in `out`, its summaries then merged."""
    try:
        merge_shards(out, of)
    except UnfinishedShards:
        return False
    return True


def shards_in(out: Path) -> int:
    """N, of the shards K-of-N whose files are in `out` (one N only)."""
    found = {int(m[2]) for m in (_SHARD_FILE.fullmatch(p.name) for p in Path(out).iterdir()) if m}
    if len(found) != 1:
        what = f"shards of runs split {' and '.join(map(str, sorted(found)))} ways" if found else "no shard files"
        raise ValidationError(f"{out} holds {what} (summary.K-of-N.json, .progress.K-of-N.json)")
    return found.pop()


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
    """The summary and run facts `run_generate` returns, for the terminal."""
    fmt, shard = summary["options"]["format"], Shard.parse(summary["shard"])
    part = f", shard {shard}" if shard.of > 1 else ""
    lines = [f"generated {summary['valid']} of {summary['total']} models into {summary['out']} ({fmt}{part})"]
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
    out = Path(summary["out"])
    lines.append(f"summary: {out / shard.file(SUMMARY_FILE)}, run: {out / shard.file(RUN_FILE)}")
    if summary["merged_shards"]:
        lines.append(f"every shard of {shard.of} is done: merged into {out / SUMMARY_FILE}")
    return "\n".join(lines) + "\n"
