"""The folder importer: batch scripts -> `DIR/<split>/<id>.recad.json` + `import_report.json`.

Each model is read as data (`reader`), given its build123d meaning (`semantics`), normalized,
and checked twice before it is written: the strict validity check (`validity.check_part`),
then its volume rebuilt in centimetres against Fusion's own figure from the file's `MODELS`
table. A model more than VOLUME_SKIP off is not written (a wrong part in a training set is
worse than a missing one); every model more than 1% off in volume or surface area is listed
in the report with both numbers. Work is spread over processes in a fixed order and the
results are taken in that order, so the output does not depend on the number of workers.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

from ... import defaults
from ...errors import ImportSkip
from ...fileio import write_atomic
from ...geometry.validity import check_part
from ...part import recad_json
from ...part.model import CADModel
from ..splits import SPLITS, check_fractions
from .reader import ModelSpec, read_batch
from .semantics import import_model
from .splits import SplitTable, design_of, hashed_split

#: Relative volume difference above which a model is skipped as `volume mismatch`.
VOLUME_SKIP = 0.05
#: Relative difference within which a model agrees with Fusion (the goal: 97% of them).
AGREEMENT = 0.01
#: Models per task sent to a worker (a fixed chunking: the order of results never changes).
CHUNK = 8


@dataclass(frozen=True)
class _Job:
    spec: ModelSpec
    file: str
    reference: tuple[float, float]
    target: str


def source_files(src: Path) -> list[Path]:
    """The batch scripts: `src` itself, or every `*.py` below it, sorted."""
    if src.is_file():
        return [src]
    if not src.is_dir():
        raise FileNotFoundError(f"{src}: no such file or directory")
    return sorted(p for p in src.rglob("*.py") if p.is_file())


def _read(task: tuple[str, str]) -> dict:
    path, rel = task
    try:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ImportSkip("unreadable file", f"{type(exc).__name__}: {exc}") from None
        batch = read_batch(text)
    except ImportSkip as skip:
        return {"file": rel, "error": {"reason": skip.reason, "detail": skip.detail}}
    return {"file": rel, "models": batch.models, "reference": batch.reference,
            "rejected": [(model_id, skip.reason, skip.detail) for model_id, skip in batch.rejected]}


def _relative_error(ours: float, theirs: float) -> float:
    return abs(ours - theirs) / max(abs(theirs), 1e-10)


def _convert(job: _Job) -> dict:
    """One model read, built, checked and (when it passes) written; never raises ImportSkip."""
    out = {"id": job.spec.id, "file": job.file}
    try:
        model = import_model(job.spec, job.file)
        checked = check_part(model)
        if not checked.valid:
            raise ImportSkip(f"invalid part: {checked.reason}", checked.detail)
        scale = model.normalization.scale
        volume, area = checked.solid.volume * scale ** 3, checked.solid.manifold.surface_area() * scale ** 2
        fusion_volume, fusion_area = job.reference
        out.update(volume=[volume, fusion_volume], volume_error=_relative_error(volume, fusion_volume),
                   area=[area, fusion_area], area_error=_relative_error(area, fusion_area))
        if out["volume_error"] > VOLUME_SKIP:
            raise ImportSkip("volume mismatch", f"{volume:.6g} cm^3 rebuilt, {fusion_volume:.6g} cm^3 in Fusion")
    except ImportSkip as skip:
        return {**out, "reason": skip.reason, "detail": skip.detail}
    provenance = {**model.provenance, "check": {"volume_cm3": out["volume"], "area_cm2": out["area"]}}
    recad_json.save(CADModel(model.extrusions, model.normalization, provenance, model.id), job.target)
    return out


def _bar(progress: bool, total: int, desc: str, unit: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=not progress)


def import_fusion360(src: str | Path, out: str | Path, *, split_table: dict | None = None,
                     fractions=defaults.FUSION_SPLIT_FRACTIONS, workers: int = defaults.FUSION_WORKERS,
                     progress: bool = False) -> dict:
    """Import every model of the batch scripts below `src` into out/<split>/<id>.recad.json
    and write out/import_report.json; returns the report. `split_table` (an explicit
    `{"train": [...], ...}` of ids or designs) replaces the hashed split by `fractions`."""
    src, out = Path(src), Path(out)
    table = SplitTable(split_table) if split_table is not None else None
    fractions = check_fractions(fractions)
    files = source_files(src)
    rel = [p.relative_to(src).as_posix() if p != src else p.name for p in files]
    skipped: list[dict] = []
    file_errors: list[dict] = []
    splits: dict[str, str] = {}
    jobs: list[_Job] = []
    seen: set[str] = set()
    pool = get_context("spawn").Pool(workers) if workers > 1 else None
    try:
        mapper = pool.imap if pool else map
        with _bar(progress, len(files), "read", "file") as bar:
            batches = []
            for batch in mapper(_read, [(str(p), r) for p, r in zip(files, rel)]):
                batches.append(batch)
                bar.update()
        for batch in batches:
            if "error" in batch:
                file_errors.append({"file": batch["file"], **batch["error"]})
                continue
            for model_id, reason, detail in batch["rejected"]:
                skipped.append({"id": model_id, "file": batch["file"], "reason": reason, "detail": detail})
                split = table.split_of(model_id) if table else hashed_split(model_id, fractions)
                if split is not None:
                    splits.setdefault(model_id, split)
                seen.add(model_id)
            for spec in batch["models"]:
                entry = {"id": spec.id, "file": batch["file"]}
                split = table.split_of(spec.id) if table else hashed_split(spec.id, fractions)
                if split is not None:
                    splits.setdefault(spec.id, split)
                if spec.id in seen:
                    skipped.append({**entry, "reason": "duplicate id", "detail": "an earlier file defines it"})
                elif split is None:
                    skipped.append({**entry, "reason": "not in split file", "detail": ""})
                elif spec.id not in batch["reference"]:
                    skipped.append({**entry, "reason": "no reference volume", "detail": "not in the file's MODELS"})
                else:
                    target = out / split / f"{spec.id}{recad_json.SUFFIX}"
                    jobs.append(_Job(spec, batch["file"], batch["reference"][spec.id], str(target)))
                seen.add(spec.id)
        results = []
        with _bar(progress, len(jobs), "import", "model") as bar:
            for result in (pool.imap(_convert, jobs, chunksize=CHUNK) if pool else map(_convert, jobs)):
                results.append(result)
                bar.update()
    finally:
        if pool:
            pool.terminate()
    imported = [r for r in results if "reason" not in r]
    skipped += [{k: r[k] for k in ("id", "file", "reason", "detail")} for r in results if "reason" in r]
    per_split = Counter(splits[r["id"]] for r in imported)
    report = {
        "source": str(src),
        "total": len(imported) + len(skipped),
        "imported": len(imported),
        "skipped": dict(sorted(Counter(s["reason"] for s in skipped).items(), key=lambda kv: (-kv[1], kv[0]))),
        "skipped_ids": sorted(skipped, key=lambda s: s["id"]),
        "unreadable_files": file_errors,
        "split_rule": "explicit table" if table else f"sha256 of the design, fractions {list(fractions)}",
        "split_counts": {name: per_split[name] for name in (SPLITS if table is None else sorted(per_split))},
        "splits": dict(sorted(splits.items())),
        "designs": len({design_of(i) for i in seen}),
        "check": agreement(results),
    }
    write_atomic(out / "import_report.json", json.dumps(report, indent=1))
    return report


def agreement(results: list[dict]) -> dict:
    """The volume and area comparison with Fusion over every model that was rebuilt: shares
    within AGREEMENT among the imported ones, and every model outside it with both numbers."""
    measured = [r for r in results if "volume" in r]
    imported = [r for r in measured if "reason" not in r]

    def share(key: str) -> float | None:
        return sum(r[key] <= AGREEMENT for r in imported) / len(imported) if imported else None

    failures = [{"id": r["id"], "volume_cm3": r["volume"], "volume_error": r["volume_error"],
                 "area_cm2": r["area"], "area_error": r["area_error"], "written": "reason" not in r}
                for r in measured if r["volume_error"] > AGREEMENT or r["area_error"] > AGREEMENT]
    return {"rebuilt": len(measured), "imported": len(imported),
            "volume_within_1pct": share("volume_error"), "area_within_1pct": share("area_error"),
            "volume_skip_above": VOLUME_SKIP,
            "failures": sorted(failures, key=lambda f: (-max(f["volume_error"], f["area_error"]), f["id"]))}
