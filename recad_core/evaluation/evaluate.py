"""The evaluation protocol behind `recad evaluate`: sets of models or meshes, their surface
clouds, a COV / MMD search that computes few of the Chamfer pairs, and the Table-1 rows.

Protocol (HNC-CAD's `gen/eval_cad.py` defaults, as the paper uses them): 2,000 points per
model, sampled with trimesh from the checked mesh; each cloud normalized on its own
(`metrics.normalize_cloud`); Chamfer distance = sum of the two mean squared nearest
distances; COV = share of references that are some generated cloud's nearest; MMD = mean
over references of the nearest generated cloud's distance; JSD between the two sets' point
counts on a 28^3 grid (`metrics.occupancy`); MMD and JSD are reported x100. Each of the runs
draws a fresh subset of at most `n_ref` references (and `n_gen` generated models), from
(seed, run, the set's name) alone so that adding a row changes no other, and fresh
surface samples (model i of every set draws from (run, i), so a set against itself gives
COV 100, MMD 0, JSD 0); results are the runs' mean and standard deviation. With `folds` K > 1,
each reference set is split into K folds by design (`design_of`, `fold_of`) and every run is
measured against each fold's references apart (at most `n_ref` of them), so the mean and
standard deviation are over runs x K measurements and a gain can be seen to hold across
designs; a run's references are sampled once and shared out among the folds. OnePiece is the
share of a set's valid parts that are one connected solid (`pieces.piece_count` of the built
solid, of the read-back mesh for mesh files), over all of them and over the parts of more
than one extrusion; it is a property of the set, not of a run. Valid (B-rep) is the peers'
Valid: the share of the raw outputs whose B-rep, written as STEP and read back, passes
OpenCASCADE's BRepCheck_Analyzer (`step.check_brep`); it needs the `step` extra and models
(mesh files have no B-rep), and says so when it is not computed.

**The COV / MMD search.** All 25 million Chamfer pairs of the full protocol would take days
on two cores (one exact pair is about 2 ms with a KD-tree), but COV needs only each generated
cloud's nearest reference and MMD each reference's nearest generated cloud. Every cloud gets
a distance field: the exact squared distance from each node of a 24^3 grid over [-1, 1]^3
to the cloud. A Chamfer term is a mean of squared point-to-cloud distances, so reading them
from the other cloud's field makes every pair's value a dot product of per-cloud vectors,
and all pairs are a few dense matrix products:

- the *estimate* spreads each point onto its 8 surrounding nodes (trilinear weights);
- the *bound* puts each point on its nearest node and uses max(0, sqrt(field) - h)^2, with h
  half a node cell's diagonal: distance to a cloud is 1-Lipschitz, so this is never above the
  point's true squared distance.

Default search (`candidates` = k, 4): every row and every column takes exact distances for
its k best-estimated pairs (and any pair already computed) and keeps the nearest. It is not
guaranteed exact; its agreement with the exact search is measured (tests, README). Exact
search (`candidates` None; the default on CUDA, where exact pairs are cheap): a row or column
takes exact distances in increasing bound order and stops when the next bound is not below
the best exact distance found, so no skipped pair can be nearer and the minima and argmins
are the brute-force ones. Exact distances are KD-tree nearest neighbours (OpenCV's FLANN
single KD-tree, exact search) on the CPU and torch distances on CUDA; the rest is numpy, so
evaluation needs torch only for --device cuda.
"""

from __future__ import annotations

import os
import re
import time
import zlib
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import trimesh

from .. import defaults
from ..data.dataset import iter_model_paths, load_models
from ..errors import RecadFileError, ValidationError
from ..geometry.brep import ocp_problem
from ..geometry.formats import MESH_FORMATS
from ..geometry.pieces import mesh_piece_count, piece_count
from ..geometry.step import check_brep
from ..geometry.validity import check_part, read_back
from ..part.boxes import ExtrusionBox
from ..part.dedup import model_key
from ..part.model import CADModel, Extrusion
from ..part.recad_json import SUFFIX, read_json
from .metrics import jsd, normalize_cloud, occupancy, sample_surface, unique_and_novel

#: Nodes per axis of the per-cloud distance fields.
NODES = 24
#: Threads for KD-tree work (the CPU's cores).
WORKERS = os.cpu_count() or 1
#: A pair is skipped only when its bound beats the best by this relative margin (float rounding).
SAFETY = 1.0 - 1e-5


# --- sets of models or meshes ----------------------------------------------------------

@dataclass
class EvalSet:
    """What is evaluated: the valid meshes, the models behind them when the set is models
    (for Unique / Novel), the raw count Valid is a share of, each valid part's pieces and
    (for models) extrusions, and how many models pass the B-rep check (None, with the
    reason in `brep_note`, when it was not computed) and why each other one fails."""

    name: str
    meshes: list[trimesh.Trimesh]
    models: list[CADModel] | None
    total: int
    pieces: list[int] = field(default_factory=list)
    extrusions: list[int] | None = None
    brep_valid: int | None = None
    brep_note: str = ""
    brep_checked: int | None = None
    #: {"id", "reason", "detail"} of each B-rep checked model that fails the check.
    brep_failures: list[dict] = field(default_factory=list)
    #: (valid parts, raw outputs) among every candidate a generator drew, where it recorded them
    #: (`recad generate` redraws rejected candidates, so its files alone hold only valid ones).
    raw: tuple[int, int] | None = None
    #: Each valid part's file name (a model's id when the models were given, not read): its design
    #: (`design_of`) decides its fold.
    names: list[str] = field(default_factory=list)

    @property
    def valid(self) -> int:
        return len(self.meshes)

    @property
    def valid_share(self) -> float:
        """The share of the raw outputs that are valid parts."""
        return self.raw[0] / self.raw[1] if self.raw else self.valid / self.total

    @property
    def valid_brep(self) -> float | None:
        """Percent of the raw outputs whose STEP solid passes BRepCheck_Analyzer; when only the
        first `brep_checked` models were checked, their pass rate times the models' share of
        the raw outputs."""
        if self.brep_valid is None:
            return None
        checked = len(self.models) if self.brep_checked is None else self.brep_checked
        share = self.raw[0] / self.raw[1] if self.raw else len(self.models) / self.total
        return 100 * self.brep_valid / checked * share if checked else 0.0

    def one_piece(self, multi: bool = False) -> float | None:
        """Percent of the valid parts (of more than one extrusion, with `multi`) that are one
        piece; None when there are none (or, for `multi`, the set has no models)."""
        if multi and self.extrusions is None:
            return None
        counts = [p for k, p in enumerate(self.pieces) if not multi or self.extrusions[k] > 1]
        return 100 * sum(p == 1 for p in counts) / len(counts) if counts else None


def models_set(name: str, models: Sequence[CADModel], total: int | None = None, *, brep: bool = False,
               brep_limit: int | None = None, names: Sequence[str] | None = None) -> EvalSet:
    """Each model checked by `validity.check_part` (built, exported to STL, read back as a
    closed, consistently wound 2-manifold and welded): the valid ones' meshes are sampled
    the way HNC-CAD samples its exported files. With `brep` (and OCP), every model's B-rep
    is checked too (`step.check_brep`), whatever its mesh check says: the evaluated sets ask
    for it, the references (thousands of parts, whose B-rep nobody reports) do not. With
    `brep_limit`, only the first that many models are B-rep checked (about 0.1 s a part).
    `names` are the models' file names (default: their ids), for the folds by design."""
    meshes, pieces, extrusions, kept = [], [], [], []
    for model, label in zip(models, [m.id for m in models] if names is None else names, strict=True):
        checked = check_part(model)
        if checked.valid:
            meshes.append(checked.mesh)
            pieces.append(piece_count(checked.solid.manifold))
            extrusions.append(len(model))
            kept.append(label)
    no_brep = ocp_problem() if brep else "not asked for"
    limit = len(models) if brep_limit is None else min(brep_limit, len(models))
    verdicts = [] if no_brep else [(model.id, check_brep(model)) for model in models[:limit]]
    failures = [{"id": i, "reason": v.reason, "detail": v.detail} for i, v in verdicts if not v.valid]
    return EvalSet(name, meshes, list(models), len(models) if total is None else total, pieces, extrusions,
                   None if no_brep else len(verdicts) - len(failures), f"not computed: {no_brep}" if no_brep else "",
                   None if no_brep else limit, brep_failures=failures, names=kept)


def _run_counts(summary: Path) -> tuple[int, tuple[int, int] | None]:
    """A `recad generate` run's model count and (valid parts, raw outputs) among its candidates
    (None from a summary that does not record them)."""
    data = read_json(summary, "summary ")
    if not isinstance(data, dict) or not isinstance(data.get("total"), int):
        raise RecadFileError(f"{summary}: not a recad generate summary (no integer \"total\")")
    drawn = data.get("candidates")
    if not (isinstance(drawn, dict) and isinstance(drawn.get("drawn"), int) and isinstance(drawn.get("invalid"), int)
            and drawn["drawn"] > 0):
        return data["total"], None
    return data["total"], (drawn["drawn"] - drawn["invalid"], drawn["drawn"])


def load_set(folder: str | Path, name: str | None = None, *, brep: bool = False,
             brep_limit: int | None = None) -> EvalSet:
    """A folder of `*.recad.json` models (built the way the core builds them) or, when it has
    none, of mesh files (valid when they read back as closed manifolds). A folder written by
    `recad generate` counts Valid from its summary: the share of every candidate it drew that
    was a valid part (the rejected ones leave no file)."""
    folder = Path(folder)
    name = name or folder.name
    paths = list(iter_model_paths(folder))
    if paths:
        loaded = [(path, m) for path, m in load_models(paths) if isinstance(m, CADModel)]
        summary = folder / "summary.json"
        total, raw = _run_counts(summary) if summary.is_file() else (len(paths), None)
        return replace(models_set(name, [m for _, m in loaded], total, brep=brep, brep_limit=brep_limit,
                                  names=[path.name for path, _ in loaded]), raw=raw)
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower().lstrip(".") in MESH_FORMATS)
    meshes, names = [], []
    for path in files:
        mesh, _ = read_back(path.read_bytes(), path.suffix.lower().lstrip("."))
        if mesh is not None:
            meshes.append(mesh)
            names.append(path.name)
    return EvalSet(name, meshes, None, len(files), [mesh_piece_count(m) for m in meshes],
                   brep_note="not computed: mesh files have no B-rep", names=names)


def sample_clouds(meshes: Sequence[trimesh.Trimesh], points: int, seed: int, center: bool) -> np.ndarray:
    """(N, points, 3) normalized surface clouds; mesh i of run seed s draws from (s, i)."""
    return np.stack([normalize_cloud(sample_surface(m, points, seed=[seed, i]), center)
                     for i, m in enumerate(meshes)])


# --- baselines -------------------------------------------------------------------------

def resample_baseline(train: Sequence[CADModel], count: int, seed: int) -> list[CADModel]:
    """Training models drawn with replacement: the ceiling (Novel near 0)."""
    rng = np.random.default_rng(seed)
    return [train[i] for i in rng.integers(0, len(train), count)]


def random_boxes_baseline(train: Sequence[CADModel], count: int, seed: int) -> list[CADModel]:
    """The floor: as many extrusions as a random training model, each a uniform random box
    in [-1, 1]^3 (at least 0.02 thick) with a random training extrusion's direction, op
    (the first a union) and sketch."""
    rng = np.random.default_rng(seed)
    extrusions = [e for m in train for e in m.extrusions]
    out = []
    for i in range(count):
        chosen = []
        for k in range(len(train[rng.integers(len(train))])):
            e = extrusions[rng.integers(len(extrusions))]
            a, b = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
            lo, hi = np.minimum(a, b), np.minimum(np.maximum(a, b) + 0.02, 1.0)
            op = "union" if k == 0 else e.box.op.value
            chosen.append(Extrusion(ExtrusionBox(tuple(lo), tuple(hi), e.box.direction, op), e.sketch))
        out.append(CADModel(tuple(chosen), id=f"random-{i}"))
    return out


# --- the COV / MMD search --------------------------------------------------------------

class Clouds:
    """A set of clouds with what the search needs of each: the squared distance from every
    node of a NODES^3 grid over [-1, 1]^3 to the cloud (exact, by KD-tree), and the cloud's
    points spread onto those nodes (trilinear weights, nearest-node counts). Chamfer terms are
    means of squared distances, so both the estimate and the bound of a pair are dot products
    of these per-cloud vectors. Everything is numpy; only the exact pairs on CUDA use torch."""

    def __init__(self, clouds: np.ndarray, device: str = "cpu", nodes: int = NODES, workers: int = WORKERS):
        self.points = np.ascontiguousarray(clouds, np.float32)
        self.device, self.nodes = device, nodes
        self.spacing = 2.0 / (nodes - 1)
        axis = np.linspace(-1.0, 1.0, nodes, dtype=np.float32)
        grid = np.ascontiguousarray(np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3))
        with ThreadPoolExecutor(workers) as pool:  # OpenCV releases the GIL
            self._trees = list(pool.map(_kd_tree, self.points))
            self.fields = np.stack(list(pool.map(lambda t: t.knnSearch(grid, 1, params=_EXACT)[1][:, 0],
                                                 self._trees)))
        self.trilinear, self.nearest = self._spread()

    def _spread(self) -> tuple[np.ndarray, np.ndarray]:
        (count, n, _), s = self.points.shape, self.nodes
        u = (self.points.astype(np.float64) + 1.0) / self.spacing
        low = np.clip(np.floor(u).astype(np.int64), 0, s - 2)
        frac = u - low
        rows = np.arange(count)[:, None] * s ** 3

        def accumulate(idx: np.ndarray, weights: np.ndarray | float, out: np.ndarray) -> None:
            flat = rows + (idx[..., 0] * s + idx[..., 1]) * s + idx[..., 2]
            out += np.bincount(flat.ravel(), np.broadcast_to(weights, flat.shape).ravel(),
                               minlength=count * s ** 3).reshape(count, s ** 3)

        trilinear, nearest = np.zeros((count, s ** 3)), np.zeros((count, s ** 3))
        for corner in range(8):
            bits = np.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
            accumulate(low + bits, np.where(bits.astype(bool), frac, 1.0 - frac).prod(-1) / n, trilinear)
        accumulate(np.clip(np.round(u).astype(np.int64), 0, s - 1), 1.0 / n, nearest)
        return trilinear.astype(np.float32), nearest.astype(np.float32)

    def bound_fields(self) -> np.ndarray:
        """Per node, a lower bound on a point's squared distance to the cloud for every point
        whose nearest node it is: d(p) >= d(node) - |p - node| (distance is 1-Lipschitz) and
        |p - node| <= half the diagonal of a node cell."""
        half_diagonal = np.float32(0.5 * np.sqrt(3.0) * self.spacing)
        return np.maximum(np.sqrt(self.fields) - half_diagonal, 0.0) ** 2

    def chamfer(self, other: "Clouds", i: int, js: np.ndarray) -> np.ndarray:
        """Exact Chamfer distances from cloud i of self to clouds js of other."""
        if self.device != "cpu":
            return _chamfer_torch(self.points[i], other.points[js], self.device)
        a = self.points[i]
        return np.array([float(other._trees[j].knnSearch(a, 1, params=_EXACT)[1].mean(dtype=np.float64))
                         + float(self._trees[i].knnSearch(other.points[j], 1, params=_EXACT)[1].mean(
                             dtype=np.float64)) for j in js])


#: FLANN's exact search (eps 0) in its single KD-tree; its L2 distances come back squared.
_EXACT = {"eps": 0.0}


def _kd_tree(cloud: np.ndarray):
    import cv2

    return cv2.flann_Index(cloud, {"algorithm": 4, "leaf_max_size": 8})  # 4: KDTREE_SINGLE, exact


def _chamfer_torch(a: np.ndarray, b: np.ndarray, device: str) -> np.ndarray:
    """Chamfer distances of one cloud a (n, 3) to clouds b (k, m, 3), all pairs on the GPU."""
    import torch

    ta, tb = torch.as_tensor(a, device=device), torch.as_tensor(b, device=device)
    d = torch.cdist(ta.expand(len(tb), -1, -1), tb) ** 2
    return (d.min(2).values.mean(1) + d.min(1).values.mean(1)).cpu().numpy().astype(np.float64)


def pair_estimates(a: Clouds, b: Clouds, chunk: int = 2048) -> np.ndarray:
    """(M, K) Chamfer estimates: each point's squared distance to the other cloud is read from
    the other's node field by trilinear interpolation."""
    return np.concatenate([a.trilinear[k:k + chunk] @ b.fields.T + a.fields[k:k + chunk] @ b.trilinear.T
                           for k in range(0, len(a.points), chunk)])


def pair_bounds(a: Clouds, b: Clouds, chunk: int = 2048) -> np.ndarray:
    """(M, K) lower bounds on the Chamfer distance (nearest-node counts times bound fields)."""
    fb, fa = b.bound_fields(), a.bound_fields()
    return np.concatenate([a.nearest[k:k + chunk] @ fb.T + fa[k:k + chunk] @ b.nearest.T
                           for k in range(0, len(a.points), chunk)])


@dataclass
class Matches:
    """Nearest matches both ways, and how much exact work finding them took."""

    row_arg: np.ndarray  # (M,) each generated cloud's nearest reference
    row_min: np.ndarray  # (M,) its distance
    col_min: np.ndarray  # (K,) each reference's distance to its nearest generated cloud
    exact_pairs: int
    seconds: dict = field(default_factory=dict)


def _scan(bounds: np.ndarray, order: np.ndarray, best: float, exact: Callable[[np.ndarray], np.ndarray],
          block: int) -> tuple[float, int]:
    """Exact distances in increasing bound order until no bound is below the best; returns
    the best and its position in `order` (-1 when `best` was not beaten)."""
    arg, pos = -1, 0
    while pos < len(order) and bounds[order[pos]] * SAFETY < best:
        js = order[pos:pos + block]
        js = js[bounds[js] * SAFETY < best]
        values = exact(js)
        k = int(np.argmin(values))
        if values[k] < best:
            best, arg = float(values[k]), pos + k
        pos += block
    return best, arg


def nearest_matches(a: np.ndarray | Clouds, b: np.ndarray | Clouds, *, device: str = defaults.DEVICE,
                    candidates: int | None = defaults.EVAL_CANDIDATES, nodes: int = NODES,
                    workers: int = WORKERS) -> Matches:
    """COV / MMD minima between generated clouds a (M, n, 3) and references b (K, n, 3).
    With `candidates` = k, each row and column takes exact distances of its k best-estimated
    pairs (plus any pair already known); with None, the exact search (see the module
    docstring). Arrays are wrapped in `Clouds` here; pass `Clouds` to reuse their fields."""
    ca = a if isinstance(a, Clouds) else Clouds(a, device, nodes, workers)
    cb = b if isinstance(b, Clouds) else Clouds(b, device, nodes, workers)
    clock = time.perf_counter()
    order_by = pair_estimates(ca, cb) if candidates else pair_bounds(ca, cb)
    seconds = {"estimates": time.perf_counter() - clock}
    clock = time.perf_counter()
    known: dict[tuple[int, int], float] = {}

    def pairs(i: int, js: np.ndarray) -> np.ndarray:
        todo = np.array([j for j in js if (i, j) not in known], dtype=np.int64)
        if len(todo):
            known.update(zip(((i, int(j)) for j in todo), ca.chamfer(cb, i, todo).tolist()))
        return np.array([known[i, int(j)] for j in js])

    m, k = order_by.shape
    row_arg, row_min = np.empty(m, np.int64), np.empty(m)
    col_min = np.full(k, np.inf)
    block = 1 if ca.device == "cpu" else 64

    def row(i: int) -> None:
        if candidates:
            js = np.argpartition(order_by[i], min(candidates, k) - 1)[:candidates]
            values = pairs(i, js)
            row_arg[i], row_min[i] = js[np.argmin(values)], values.min()
        else:
            order = np.argsort(order_by[i], kind="stable")
            row_min[i], pos = _scan(order_by[i], order, np.inf, lambda js: pairs(i, js), block)
            row_arg[i] = order[pos]

    with ThreadPoolExecutor(workers if ca.device == "cpu" else 1) as pool:
        list(pool.map(row, range(m), chunksize=64))
    for (i, j), v in known.items():
        col_min[j] = min(col_min[j], v)
    for j in range(k):
        column = lambda iis, j=j: np.array([pairs(int(i), np.array([j]))[0] for i in iis])  # noqa: E731
        if candidates:
            iis = np.argpartition(order_by[:, j], min(candidates, m) - 1)[:candidates]
            col_min[j] = min(col_min[j], column(iis).min())
        else:
            col_min[j], _ = _scan(order_by[:, j], np.argsort(order_by[:, j], kind="stable"), col_min[j], column,
                                  block)
    seconds["exact"] = time.perf_counter() - clock
    return Matches(row_arg, row_min, col_min, len(known), seconds)


# --- the protocol ----------------------------------------------------------------------

@dataclass(frozen=True)
class Protocol:
    points: int = defaults.EVAL_POINTS
    n_ref: int = defaults.EVAL_N_REF
    n_gen: int | None = None  # None: every valid generated model
    runs: int = defaults.EVAL_RUNS
    seed: int = defaults.SEED
    center: bool = True
    device: str = defaults.DEVICE
    candidates: int | None = defaults.EVAL_CANDIDATES  # None: the exact search
    folds: int = 1  # design folds of each reference set (1: none)

    def describe(self) -> dict:
        folds = {"folds": self.folds, "fold_of": "CRC-32 of the design (file name less its last _NNNN) mod folds"}
        return {"points": self.points, "n_ref": self.n_ref, "n_gen": self.n_gen or "all valid", "runs": self.runs,
                "seed": self.seed, "device": self.device,
                "normalization": ("centred, divided by max |p|" if self.center else "divided by max |p| (not centred)"),
                "chamfer": "mean squared nearest distance a->b + b->a", "jsd": "28^3 grid points, log base 2",
                "cov_mmd_search": (f"{self.candidates} best-estimated pairs per row and column, exact distances"
                                   if self.candidates else "exact (pruned by lower bounds)"),
                "distance_field_nodes": f"{NODES}^3",
                "sampling": ("trimesh.sample.sample_surface on the STL read back; fresh samples each run; each "
                             "set's subset drawn from (seed, run, CRC-32 of its name)"),
                "unique_novel": "dedup.model_key: 6-bit boxes + direction + op + 32x32 raster, in order",
                **(folds if self.folds > 1 else {})}


#: A last `_NNNN` component of a file name's stem: which body of its design the part is.
_PART_NUMBER = re.compile(r"(.+)_\d+")


def design_of(name: str) -> str:
    """The design of a reference file (a name or path): its name without the `.recad.json` or
    mesh suffix and without a last `_NNNN` component, so Fusion 360 Gallery's
    `100221_4d7b66c4_0003.recad.json` is of design `100221_4d7b66c4`; a name without such a
    component is its own design. Folds are made of designs, not parts, because the parts of one
    design are near copies (bodies and variants of one assembly): a split by part would put a
    copy of a held-out part on the other side and leak."""
    stem = Path(name).name
    if stem.endswith(SUFFIX):
        stem = stem[:-len(SUFFIX)]
    elif Path(stem).suffix.lower().lstrip(".") in MESH_FORMATS:
        stem = Path(stem).stem
    whole = _PART_NUMBER.fullmatch(stem)
    return whole.group(1) if whole else stem


def fold_of(design: str, folds: int) -> int:
    """The fold (0 to folds - 1) of a design: the CRC-32 of its name modulo `folds`. It depends on
    the design alone, not on the set, its order or its size, so every part of a design lands in
    one fold and a design keeps its fold whatever else is added (the Fusion 360 split is by design
    for the same reason: its parts are near copies)."""
    return zlib.crc32(design.encode("utf-8")) % folds


def design_folds(names: Sequence[str], folds: int) -> list[np.ndarray]:
    """The positions in `names` of each fold's parts (`design_of`, `fold_of`), fold by fold."""
    of = np.array([fold_of(design_of(name), folds) for name in names], dtype=np.int64)
    return [np.flatnonzero(of == k) for k in range(folds)]


def _reference_folds(reference: EvalSet, folds: int) -> list[np.ndarray]:
    """Each fold's valid parts of a reference set (one fold of all of them when `folds` is 1); a
    ValidationError names a fold that has none."""
    if folds < 1:
        raise ValidationError(f"folds must be a positive number, got {folds}")
    if folds == 1:
        return [np.arange(reference.valid)]
    if len(reference.names) != reference.valid:
        raise ValidationError(f"reference {reference.name}: its parts have no file names to split by design")
    parts = design_folds(reference.names, folds)
    empty = [str(k) for k, p in enumerate(parts) if not len(p)]
    if empty:
        designs = len({design_of(name) for name in reference.names})
        raise ValidationError(f"reference {reference.name}: design fold {', '.join(empty)} of folds 0-{folds - 1} has "
                              f"no valid reference (its {reference.valid} valid parts are {designs} designs); "
                              f"use fewer folds")
    return parts


def _subset(name: str, run: int, seed: int, n: int, limit: int | None, fold: int = 0) -> np.ndarray:
    """Set `name`'s subset of `limit` of its n valid parts in run `run`, drawn from (seed, run,
    the name's CRC-32) alone: a row's figures do not depend on the other sets in the table. A
    reference's design fold k > 0 adds k, so its folds draw apart (fold 0 draws as a set does)."""
    if limit is None or n <= limit:
        return np.arange(n)
    rng = np.random.default_rng([seed, run, zlib.crc32(name.encode("utf-8")), *([fold] if fold else [])])
    return np.sort(rng.choice(n, limit, replace=False))


def _row(method: EvalSet, per_run: list[dict], train_keys: set[str] | None, folds: list[int] | None = None) -> dict:
    """A method's row against one reference: COV / MMD / JSD are the mean and sd of `per_run`
    (each run's measurement, or with design folds each run's against each fold: then `folds`
    holds each fold's count of valid references and the row each fold's values)."""
    row = {"method": method.name, "models": method.total, "Valid": 100 * method.valid_share,
           "Valid_brep": method.valid_brep, "Valid_brep_note": method.brep_note,
           "Valid_brep_checked": method.brep_checked,
           "Valid_brep_invalid": dict(sorted(Counter(f["reason"] for f in method.brep_failures).items())),
           "Valid_brep_failures": method.brep_failures,
           "OnePiece": method.one_piece(), "OnePiece_multi": method.one_piece(multi=True),
           "runs": per_run, "seconds": sum(r["seconds"]["total"] for r in per_run)}
    for metric in ("COV", "MMD", "JSD"):
        values = [r[metric] for r in per_run]
        row[metric], row[metric + "_sd"] = float(np.mean(values)), float(np.std(values))
    if folds:
        row["folds"] = [{"fold": k, "references": n, **{metric: [r[metric] for r in per_run if r["fold"] == k]
                                                         for metric in ("COV", "MMD", "JSD")}}
                        for k, n in enumerate(folds)]
    if method.models:
        unique, novel = unique_and_novel(method.models, train_keys or set())
        row["Unique"], row["Novel"] = 100 * unique, (100 * novel if train_keys is not None else None)
    return row


def evaluate(methods: Sequence[EvalSet], references: Sequence[EvalSet], protocol: Protocol,
             train_keys: set[str] | None = None, progress: Callable[[str], None] | None = None) -> dict:
    """One table per reference set, a row per method with its per-run values (per run and
    design fold with `protocol.folds` > 1). A method's clouds of a run (and their fields) serve
    every reference and fold; a reference's folds of a run are sampled in one go."""
    say = progress or (lambda _: None)
    folds = [_reference_folds(ref, protocol.folds) for ref in references]  # before any work: a fold may be empty
    runs: dict[tuple[str, str], list[dict]] = {}
    ref_seconds = {ref.name: 0.0 for ref in references}
    for run in range(protocol.runs):
        refs = []
        for reference, parts in zip(references, folds):
            clock = time.perf_counter()
            subsets = [p[_subset(reference.name, run, protocol.seed, len(p), protocol.n_ref, k)]
                       for k, p in enumerate(parts)]
            points = sample_clouds([reference.meshes[i] for i in np.concatenate(subsets)], protocol.points, run,
                                   protocol.center)
            for k, fold in enumerate(np.split(points, np.cumsum([len(s) for s in subsets])[:-1])):
                refs.append((reference, k, Clouds(fold, protocol.device), occupancy(fold)))
            ref_seconds[reference.name] += time.perf_counter() - clock
        for method in methods:
            clock = time.perf_counter()
            idx = _subset(method.name, run, protocol.seed, method.valid, protocol.n_gen)
            points = sample_clouds([method.meshes[i] for i in idx], protocol.points, run, protocol.center)
            sampled = time.perf_counter() - clock
            gen = Clouds(points, protocol.device)
            prepared = {"sampling": sampled, "fields": time.perf_counter() - clock - sampled}
            gen_occ = occupancy(points)
            for reference, fold, ref, ref_occ in refs:
                found = nearest_matches(gen, ref, candidates=protocol.candidates)
                seconds = {**prepared, **found.seconds}
                r = {"COV": 100 * len(np.unique(found.row_arg)) / len(ref.points),
                     "MMD": 100 * float(found.col_min.mean()), "JSD": 100 * jsd(gen_occ, ref_occ),
                     "generated": len(points), "reference": len(ref.points), "exact_pairs": found.exact_pairs,
                     "all_pairs": len(points) * len(ref.points), "seconds": {**seconds, "total": sum(seconds.values())}}
                if protocol.folds > 1:
                    r = {"run": run, "fold": fold, **r}
                runs.setdefault((method.name, reference.name), []).append(r)
                against = f"{reference.name} fold {fold}" if protocol.folds > 1 else reference.name
                say(f"run {run + 1}/{protocol.runs} {method.name} vs {against}: COV {r['COV']:.2f} "
                    f"MMD {r['MMD']:.3f} JSD {r['JSD']:.3f}; {r['exact_pairs']:,} exact pairs of "
                    f"{r['all_pairs']:,}, {r['seconds']['total']:.0f} s")
    tables = [{"reference": {"name": ref.name, "models": ref.total, "valid": ref.valid,
                             "OnePiece": ref.one_piece(), "OnePiece_multi": ref.one_piece(multi=True),
                             "seconds_clouds": ref_seconds[ref.name]},
               "rows": [_row(m, runs[m.name, ref.name], train_keys, [len(p) for p in parts] if len(parts) > 1 else None)
                        for m in methods]}
              for ref, parts in zip(references, folds)]
    return {"protocol": protocol.describe(), "tables": tables}


def _cell(value: float | None, sd: float | None = None, digits: int = 2) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}f}" + (f" ± {sd:.{digits}f}" if sd is not None else "")


def format_table(result: dict) -> str:
    """Each reference's rows as a Markdown table (mean ± sd over runs, or over runs x design folds)."""
    p, lines = result["protocol"], []
    for table in result["tables"]:
        ref = table["reference"]
        measured = f"{p['runs']} run(s)" + (f" x {p['folds']} design folds" if "folds" in p else "")
        lines += [f"reference: {ref['name']} ({ref['valid']} valid, one piece {_cell(ref['OnePiece'], None, 1)} %, "
                  f"multi-extrusion {_cell(ref['OnePiece_multi'], None, 1)} %); {measured}, "
                  f"{p['points']} points, normalization: {p['normalization']}; search: {p['cov_mmd_search']}",
                  "| method | COV % | MMD x100 | JSD x100 | Valid % | Valid (B-rep) % | Novel % | Unique % "
                  "| OnePiece % | OnePiece multi-ext. % | exact pairs | seconds |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in table["rows"]:
            exact = sum(x["exact_pairs"] for x in r["runs"]) / sum(x["all_pairs"] for x in r["runs"])
            lines.append(f"| {r['method']} | {_cell(r['COV'], r['COV_sd'])} | {_cell(r['MMD'], r['MMD_sd'], 3)} | "
                         f"{_cell(r['JSD'], r['JSD_sd'], 3)} | {_cell(r['Valid'])} | "
                         f"{_cell(r['Valid_brep']) if r['Valid_brep'] is not None else 'not computed'} | "
                         f"{_cell(r.get('Novel'), None, 1)} | {_cell(r.get('Unique'), None, 1)} | "
                         f"{_cell(r['OnePiece'], None, 1)} | {_cell(r['OnePiece_multi'], None, 1)} | "
                         f"{100 * exact:.3f}% | {r['seconds']:.0f} |")
        notes = sorted({f"{r['method']}: Valid (B-rep) {r['Valid_brep_note']}" for r in table["rows"]
                        if r["Valid_brep"] is None})
        lines += notes + [""]
    return "\n".join(lines)


def train_keys_of(folder: str | Path) -> tuple[list[CADModel], set[str]]:
    models = [m for _, m in load_models(iter_model_paths(folder)) if isinstance(m, CADModel)]
    return models, {model_key(m) for m in models}
