"""CADModel <-> the arrays the networks see: per extrusion E_c (6 box coordinates), E_g (the
5-dim one-hot of direction and op) and the 32x32 sketch raster, padded to N_max slots.

Padding follows the paper's supplement: a model with fewer than N_max extrusions fills the
spare slots with copies of randomly chosen extrusions of its own, so the set is always full
and has no "empty" token; after sampling, copies are grouped again (`copy_groups`).
Sets carry no order for the networks (training shuffles slots); the pipeline builds sampled
extrusions unions first, then subtracts.
"""

from __future__ import annotations

import numpy as np

from ..part.boxes import Direction, ExtrusionBox, Op
from ..part.model import CADModel

DIRECTIONS = (Direction.X, Direction.Y, Direction.Z)
OPS = (Op.UNION, Op.SUBTRACT)
#: Width of E_c, E_g and E = E_c || E_g.
COORDS, GUIDES = 6, 5
BOX_DIMS = COORDS + GUIDES
#: Two sampled slots with the same direction and op whose corners differ by less than this
#: (normalized units, the model spans 2) are one extrusion and its padding copy.
DUPLICATE_TOLERANCE = 0.05


def guidance_vector(direction: Direction, op: Op) -> np.ndarray:
    g = np.zeros(GUIDES, np.float32)
    g[DIRECTIONS.index(Direction(direction))] = 1.0
    g[3 + OPS.index(Op(op))] = 1.0
    return g


def guidance_of(g: np.ndarray) -> tuple[Direction, Op]:
    return DIRECTIONS[int(np.argmax(g[:3]))], OPS[int(np.argmax(g[3:5]))]


def box_coords(box: ExtrusionBox) -> np.ndarray:
    return np.array([*box.min, *box.max], np.float32)


def padded_sources(n: int, n_max: int, rng: np.random.Generator) -> np.ndarray:
    """Which item fills each of n_max slots: every one of n items once, the spare slots
    copies of random items, shuffled."""
    source = np.concatenate([np.arange(n), rng.integers(0, n, n_max - n)])
    rng.shuffle(source)
    return source


def first_slots(source: np.ndarray) -> np.ndarray:
    """Each item's first slot, in slot order: the frames of a sketch denoiser that sees every
    item once (`SketchDenoiser` with item_frames). Slots are shuffled, so the items come in a
    random order."""
    return np.sort(np.unique(np.asarray(source), return_index=True)[1])


def take_frames(a: np.ndarray, rows: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """Rows `rows` of the per-slot array `a` (B, N, ...), each with only its frames: slots[r]
    (R, F), in that order."""
    return np.take_along_axis(a[rows], slots.reshape(slots.shape + (1,) * (a.ndim - 2)), 1)


def encode_model(model: CADModel, n_max: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Arrays of one model, padded to n_max slots by duplicating random extrusions, shuffled.
    `count` is the real number of extrusions; `source` says which extrusion fills each slot."""
    n = len(model)
    if n > n_max:
        raise ValueError(f"model {model.id!r} has {n} extrusions, more than N_max = {n_max}")
    source = padded_sources(n, n_max, rng)
    exts = model.extrusions
    return {
        "coords": np.stack([box_coords(exts[i].box) for i in source]),
        "guide": np.stack([guidance_vector(exts[i].box.direction, exts[i].box.op) for i in source]),
        "raster": np.stack([exts[i].sketch.raster for i in source]).astype(np.float32),
        "count": np.int64(n),
        "source": source,
    }


def slot_kinds(guide: np.ndarray) -> np.ndarray:
    """Each slot's (direction, op) as one integer, direction index * 2 + op index, from its
    E_g (..., 5): the kind `guidance_of` reads, for comparing many slots at once."""
    return np.argmax(guide[..., :3], axis=-1) * len(OPS) + np.argmax(guide[..., 3:GUIDES], axis=-1)


def copy_groups(coords: np.ndarray, guide: np.ndarray, tolerance: float) -> list[list[int]]:
    """Slots grouped as one box and its padding copies: a slot joins the first group whose
    first slot has its direction and op and corners within `tolerance` (max abs coordinate
    difference). Groups come largest first (the boxes most slots agree on), ties in slot order."""
    kinds = slot_kinds(guide).tolist()
    near = (np.abs(coords[:, None] - coords[None]).max(axis=-1) <= tolerance).tolist()
    groups: list[list[int]] = []
    for i in range(len(coords)):
        for group in groups:
            j = group[0]
            if near[i][j] and kinds[i] == kinds[j]:
                group.append(i)
                break
        else:
            groups.append([i])
    return sorted(groups, key=len, reverse=True)


def decode_box(coords: np.ndarray, guide: np.ndarray, min_size: float) -> ExtrusionBox | None:
    """An ExtrusionBox from a sampled E_c, E_g: corners sorted and clipped to [-1, 1]; None
    when the box is thinner than min_size along an axis (a degenerate sample)."""
    c = np.clip(np.asarray(coords, float), -1.0, 1.0)
    lo, hi = np.minimum(c[:3], c[3:]), np.maximum(c[:3], c[3:])
    if (hi - lo).min() < min_size:
        return None
    direction, op = guidance_of(guide)
    return ExtrusionBox(tuple(lo), tuple(hi), direction, op)
