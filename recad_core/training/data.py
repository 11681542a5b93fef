"""A dataset directory in memory, in the shapes the stages train on.

The VAE learns each distinct 32x32 raster once (datasets repeat sketches a lot), so rasters
are deduplicated by their bytes and every extrusion points at its unique raster; each unique
raster keeps one source sketch (one with vector profiles when there is one) for retrieval.
The denoisers see whole models: every epoch pads each model again with freshly drawn
duplicates and shuffles its slots (the paper's supplement), from numpy's Generator of
(seed, epoch), so any batch is a pure function of (seed, step) and a resumed or distributed
run needs no data-loader state.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from ..data.dataset import iter_model_paths, load_models
from ..errors import RecadFileError
from ..generation.encoding import encode_model
from ..geometry.pieces import one_piece
from ..part.model import CADModel
from ..part.sketch import Sketch
from . import TrainingError
from .augment import FLIP_CODES, SYMMETRIES, flip_raster, flip_sketch, transform_boxes

Arrays = dict[str, np.ndarray]


@dataclass(frozen=True, eq=False)
class TrainingData:
    """`rasters` (V, 32, 32) bool are the unique rasters, `raster_index[m][i]` the unique
    raster of extrusion i of `models[m]`, and `sketches[u]` one source sketch of each raster
    that occurs in a model. With `augment`, `rasters` also holds every mirror image of those
    (`flips[u, code]` is the index of raster u flipped by flip code `code`) and
    `box_sets` draws one of `augment.SYMMETRIES` per model and epoch."""

    models: list[CADModel]
    rasters: np.ndarray
    sketches: list[Sketch]
    raster_index: list[np.ndarray]
    n_max: int
    unreadable: int
    too_many_extrusions: int
    in_pieces: int = 0
    augment: bool = False
    flips: np.ndarray | None = None

    def counts(self) -> dict[str, int]:
        """What was loaded and skipped, for the stages' summaries."""
        return {"models": len(self.models), "unique_rasters": len(self.rasters),
                "skipped_unreadable": self.unreadable, "skipped_over_n_max": self.too_many_extrusions,
                "skipped_in_pieces": self.in_pieces, "augmented": self.augment}

    def sketch(self, index: int) -> Sketch:
        """A sketch whose raster is `rasters[index]` (a source sketch, mirrored if need be)."""
        if self.flips is None or index < len(self.sketches):
            return self.sketches[index]
        u, code = (int(a[0]) for a in np.nonzero(self.flips == index))
        return flip_sketch(self.sketches[u], code)

    def with_profiles(self) -> np.ndarray:
        """(V,) whether each raster's sketch has vector profiles (mirrors keep them)."""
        base = np.array([bool(s.profiles) for s in self.sketches])
        if self.flips is None:
            return base
        out = np.zeros(len(self.rasters), bool)
        for code in range(len(FLIP_CODES)):
            out[self.flips[:, code]] |= base
        return out


def _mirror_images(rasters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rasters followed by their new mirror images (deduplicated), and the (U, 4) table of
    where each raster's flips went."""
    index = {r.tobytes(): i for i, r in enumerate(rasters)}
    extra, flips = [], np.zeros((len(rasters), len(FLIP_CODES)), np.int64)
    for u, raster in enumerate(rasters):
        for c, code in enumerate(FLIP_CODES):
            image = flip_raster(raster, code)
            key = image.tobytes()
            if key not in index:
                index[key] = len(rasters) + len(extra)
                extra.append(image)
            flips[u, c] = index[key]
    return (np.concatenate([rasters, np.stack(extra)]) if extra else rasters), flips


def load_training_data(data_dir: str | Path, n_max: int, *, augment: bool = False,
                       one_piece_only: bool = False) -> TrainingData:
    """Every readable model under `data_dir` with at most `n_max` extrusions (the others are
    counted, not fatal: one bad file must not stop a run on a large import); with
    `one_piece_only`, only models whose solid is one connected piece, so the networks learn
    parts that hold together."""
    try:
        paths = list(iter_model_paths(data_dir))
    except RecadFileError as exc:
        raise TrainingError(f"--data {exc}") from None
    models, index, rasters, sketches = [], [], {}, []
    unreadable = too_many = in_pieces = 0
    for _, item in load_models(paths):
        if not isinstance(item, CADModel):
            unreadable += 1
            continue
        if len(item) > n_max:
            too_many += 1
            continue
        if one_piece_only and not one_piece(item):
            in_pieces += 1
            continue
        slots = []
        for ext in item.extrusions:
            u = rasters.setdefault(ext.sketch.raster.tobytes(), len(rasters))
            if u == len(sketches):
                sketches.append(ext.sketch)
            elif ext.sketch.profiles and not sketches[u].profiles:
                sketches[u] = ext.sketch
            slots.append(u)
        models.append(item)
        index.append(np.asarray(slots, np.int64))
    if not models:
        raise TrainingError(f"no usable models under {data_dir}: {len(paths)} files, {unreadable} unreadable, "
                            f"{too_many} with more than --n-max {n_max} extrusions, {in_pieces} in pieces")
    unique = np.stack([s.raster for s in sketches])
    flips = None
    if augment:
        unique, flips = _mirror_images(unique)
    return TrainingData(models, unique, sketches, index, n_max, unreadable, too_many, in_pieces, augment, flips)


class RasterDataset(Dataset):
    """The unique rasters as the VAE's input: float 0/1 of shape (1, 32, 32) per item; an
    index array gives a batch (B, 1, 32, 32)."""

    def __init__(self, rasters: np.ndarray):
        self.rasters = torch.from_numpy(np.ascontiguousarray(rasters, bool))

    def __len__(self) -> int:
        return len(self.rasters)

    def __getitem__(self, index: int | np.ndarray | torch.Tensor) -> torch.Tensor:
        return self.rasters[torch.as_tensor(index)].unsqueeze(-3).float()


def guidance_histogram(models: list[CADModel]) -> list:
    """How often each model-level multiset of (direction, op) occurs, as the BoxDenoiser
    config stores it: [[count, [[direction, op], ...]], ...], most frequent first, ties in
    lexicographic order, so the same data always gives the same config."""
    counts = Counter(tuple(sorted((e.box.direction.value, e.box.op.value) for e in m.extrusions)) for m in models)
    return [[n, [list(pair) for pair in key]] for key, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))]


def box_sets(data: TrainingData, rng: np.random.Generator) -> Arrays:
    """One epoch of models in a shuffled order, each padded to n_max slots with fresh random
    duplicates in shuffled slots (and, with augmentation, under a random symmetry each):
    coords (M, n_max, 6), guide (M, n_max, 5), raster (M, n_max), the unique raster of
    each slot, and source (M, n_max), the extrusion each slot holds."""
    order = rng.permutation(len(data.models))
    encoded = [encode_model(data.models[m], data.n_max, rng) for m in order]
    coords, guide = np.stack([e["coords"] for e in encoded]), np.stack([e["guide"] for e in encoded])
    raster = np.stack([data.raster_index[m][e["source"]] for m, e in zip(order, encoded)])
    if data.augment:
        chosen = rng.integers(0, len(SYMMETRIES), len(order))
        for s in np.unique(chosen):
            rows = chosen == s
            coords[rows], guide[rows], codes = transform_boxes(coords[rows], guide[rows], SYMMETRIES[s])
            raster[rows] = data.flips[raster[rows], codes]
    return {"coords": coords, "guide": guide, "raster": raster, "source": np.stack([e["source"] for e in encoded])}


class EpochBatches:
    """Global batch `step` (from 0) of an endless run of epochs, epoch e being
    `epoch_fn(numpy.random.default_rng([seed, e]))` (arrays of `size` rows). A batch that
    runs past an epoch's end goes on into the next one, so nothing is dropped and a set
    smaller than the batch still fills it."""

    def __init__(self, size: int, batch_size: int, seed: int, epoch_fn: Callable[[np.random.Generator], Arrays]):
        self.size, self.batch_size, self.seed, self.epoch_fn = size, batch_size, seed, epoch_fn
        self._epochs: dict[int, Arrays] = {}

    def _epoch(self, epoch: int) -> Arrays:
        if epoch not in self._epochs:
            self._epochs[epoch] = self.epoch_fn(np.random.default_rng([self.seed, epoch]))
        return self._epochs[epoch]

    def __call__(self, step: int) -> Arrays:
        start, end = step * self.batch_size, (step + 1) * self.batch_size
        first = start // self.size
        self._epochs = {e: a for e, a in self._epochs.items() if e >= first}  # batches only move forward
        parts = []
        for epoch in range(first, (end - 1) // self.size + 1):
            lo, hi = max(start - epoch * self.size, 0), min(end - epoch * self.size, self.size)
            parts.append({k: v[lo:hi] for k, v in self._epoch(epoch).items()})
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def raster_batches(data: TrainingData, batch_size: int, seed: int) -> EpochBatches:
    """Batches of unique-raster indices ("index"), each epoch a fresh permutation."""
    return EpochBatches(len(data.rasters), batch_size, seed, lambda rng: {"index": rng.permutation(len(data.rasters))})


def box_set_batches(data: TrainingData, batch_size: int, seed: int) -> EpochBatches:
    """Batches of padded, shuffled box sets (`box_sets`), each epoch padded afresh."""
    return EpochBatches(len(data.models), batch_size, seed, lambda rng: box_sets(data, rng))
