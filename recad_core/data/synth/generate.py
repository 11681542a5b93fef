"""`recad data synth`: procedural sketch-and-extrude parts, deterministic per (seed, index).

Model `index` of seed `seed` draws from `numpy.random.default_rng([seed, index])` only, so
its file is the same whatever the worker count. A drawn part is kept when it builds, every
union touches the material before it, every cut removes something, and no step leaves
floating pieces (unless a sketch is several regions on purpose); otherwise the same stream
draws again. Exact and near duplicates (`dedup.model_key`) are dropped in index order.
"""

from __future__ import annotations

import json
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from ... import defaults
from ...errors import ValidationError
from ...fileio import write_atomic
from ...geometry.solid import extrusion_prism
from ...part import recad_json
from ...part.boxes import Direction, Op
from ...part.dedup import model_key
from ...part.model import CADModel
from ..normalize import SourceExtrusion, normalized_model
from ..splits import SPLITS, check_fractions
from .families import pick
from .patterns import PATTERNS

#: Share of parts whose main axis ends up along x, y, z; side extrusions (ribs, cross holes)
#: add to x, so the extrusion shares come out as the real sample's 11 / 44 / 45 %.
AXIS_SHARES = {Direction.X: 0.07, Direction.Y: 0.44, Direction.Z: 0.49}
_ATTEMPTS = 50
#: A cut must remove at least this share of its own prism's volume.
_MIN_CUT_SHARE = 1e-3


def _turn(ext: SourceExtrusion, shift: int) -> SourceExtrusion:
    """Relabel world axes cyclically (x->y->z->x, `shift` times): a proper rotation that
    maps each direction's (u, v) frame onto the new direction's frame unchanged."""
    return replace(ext, direction=Direction("xyz"[(ext.direction.axis + shift) % 3]))


def _build(prisms, ops, skip: int | None = None):
    solid = prisms[0]
    for k in range(1, len(prisms)):
        if k != skip:
            solid = solid + prisms[k] if ops[k] is Op.UNION else solid - prisms[k]
    return solid


def assembly_problem(model: CADModel, allow_pieces: bool = False) -> str | None:
    """Why the part is not a plausible assembly, or None. The first sketch may be several
    separate regions only when `allow_pieces` (a pattern that means it); after that every
    union must add material and touch what is there, every cut must remove something (also
    at the end: a later cut may swallow an earlier one), and no step may split off a piece."""
    prisms = [extrusion_prism(e) for e in model.extrusions]
    ops = [e.box.op for e in model.extrusions]
    if any(p.is_empty() or p.volume() <= 0 for p in prisms):
        return "an extrusion is empty"
    solid = prisms[0]
    pieces = len(solid.decompose())
    if pieces > 1 and not allow_pieces:
        return "the first sketch is in pieces"
    for i in range(1, len(prisms)):
        before = solid.volume()
        solid = solid + prisms[i] if ops[i] is Op.UNION else solid - prisms[i]
        if solid.is_empty():
            return f"extrusion {i} empties the solid"
        change = abs(solid.volume() - before)
        if change < _MIN_CUT_SHARE * prisms[i].volume():
            return f"extrusion {i} ({ops[i].value}) changes nothing"
        now = len(solid.decompose())
        if now > pieces:
            return f"extrusion {i} leaves a floating piece"
        pieces = now
    cuts = [i for i, op in enumerate(ops) if op is Op.SUBTRACT]
    if len(cuts) > 1:
        final = solid.volume()
        for k in cuts:
            if _build(prisms, ops, skip=k).volume() - final < _MIN_CUT_SHARE * prisms[k].volume():
                return f"cut {k} is swallowed by a later cut"
    return None


def synth_model(seed: int, index: int, max_extrusions: int = defaults.SYNTH_MAX_EXTRUSIONS) -> CADModel:
    """The index-th part of a seed (deterministic)."""
    rng = np.random.default_rng([seed, index])
    patterns = {n: p for n, p in PATTERNS.items() if max_extrusions > 1 or n == "prism"}  # others need 2+
    axes = list(AXIS_SHARES)
    shares = np.array([AXIS_SHARES[a] for a in axes])
    for _ in range(_ATTEMPTS):
        name, pattern = pick(rng, patterns)
        extrusions, families = pattern(rng, max_extrusions)
        shift = (axes[int(rng.choice(3, p=shares))].axis - Direction.Z.axis) % 3
        extrusions = [_turn(e, shift) for e in extrusions]
        provenance = {"source": "synth", "seed": seed, "index": index, "pattern": name, "families": families}
        try:
            model = normalized_model(extrusions, provenance, f"{index:07d}")
        except ValidationError:
            continue
        if len(model) <= max_extrusions and assembly_problem(model, "multi_region" in families) is None:
            return model
    raise RuntimeError(f"seed {seed} index {index}: no valid part in {_ATTEMPTS} draws")


def _job(args: tuple[int, int, int]) -> tuple[int, str, str]:
    seed, index, max_extrusions = args
    model = synth_model(seed, index, max_extrusions)
    return index, model_key(model), recad_json.dumps(model)


def _split_names(split: tuple[float, float, float] | None, count: int, seed: int) -> list[str] | None:
    """Split assignment for the count unique models: a seeded permutation cut by the fractions."""
    if split is None:
        return None
    fractions = np.asarray(check_fractions(split))
    fractions = fractions / fractions.sum()  # "sums to 1" within rounding: make it exact
    order = np.random.default_rng([seed, 2**31]).permutation(count)
    bounds = np.round(np.cumsum(fractions) * count).astype(int)
    names = np.empty(count, dtype=object)
    for name, a, b in zip(SPLITS, [0, *bounds[:2]], bounds):
        names[order[a:b]] = name
    return list(names)


def synthesize(count: int, seed: int, out: Path, *, max_extrusions: int = defaults.SYNTH_MAX_EXTRUSIONS,
               workers: int = defaults.SYNTH_WORKERS, split: tuple[float, float, float] | None = None,
               progress: bool = True) -> dict:
    """Write `count` unique parts to out/ (or out/train|val|test/ with a split) and
    out/synth_report.json; returns the report."""
    if count < 1:
        raise ValueError("count must be at least 1")
    if max_extrusions < 1:
        raise ValueError("max_extrusions must be at least 1")
    out = Path(out)
    if out.is_dir() and next(out.rglob(f"*{recad_json.SUFFIX}"), None) is not None:
        raise ValueError(f"{out} already holds models; synthesize into an empty folder so no stale "
                         f"model from another run is mixed in")
    splits = _split_names(split, count, seed)
    seen: set[str] = set()
    duplicates = 0
    written: list[str] = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=count, desc="synth", unit="model")

    def jobs():
        index = 0
        while True:
            yield seed, index, max_extrusions
            index += 1

    ctx = get_context("spawn")
    pool = ctx.Pool(workers) if workers > 1 else None
    try:
        results = pool.imap(_job, jobs(), chunksize=16) if pool else map(_job, jobs())
        for index, key, payload in results:
            if key in seen:
                duplicates += 1
                continue
            seen.add(key)
            folder = out / splits[len(written)] if splits else out
            write_atomic(folder / f"{index:07d}{recad_json.SUFFIX}", payload)
            written.append(f"{index:07d}")
            if bar:
                bar.update()
            if len(written) == count:
                break
    finally:
        if pool:
            pool.terminate()
        if bar:
            bar.close()
    report = {"count": count, "seed": seed, "max_extrusions": max_extrusions,
              "drawn": len(written) + duplicates, "duplicates_dropped": duplicates}
    if splits:
        report["splits"] = {name: splits.count(name) for name in SPLITS}
    write_atomic(out / "synth_report.json", json.dumps(report, indent=1))
    return report
