"""CADModel <-> the arrays the networks see: per extrusion E_c (6 box coordinates), E_g (the
5-dim one-hot of direction and op) and the 32x32 sketch raster, padded to N_max slots.

Padding follows the paper's supplement: a model with fewer than N_max extrusions fills the
spare slots with copies of randomly chosen extrusions of its own, so the set is always full
and has no "empty" token; after sampling, copies are grouped again (`copy_groups`).
Sets carry no order for the networks (training shuffles slots); the pipeline builds sampled
extrusions unions first, then subtracts.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..part.boxes import LIMIT, Direction, ExtrusionBox, Op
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


#: The box denoiser's coordinate spaces: the paper's corners E_c (min, max), or each box's
#: centre and its half-sizes (centre_size) or their logarithms (centre_log_size), the sizes
#: standardized by the training boxes' mean and spread (`box_space_of`). A thin plate is a
#: small size in one coordinate there, rather than two corners that must move together. In
#: local frames, each box's coordinates come in its sketch frame's order (u, v, normal;
#: `Direction.frame`), so an extrusion's height is always the third size, whatever its
#: direction. A BoxDenoiser config without `box_space` is corners in world axes.
CORNERS, CENTRE_SIZE, CENTRE_LOG_SIZE = "corners", "centre_size", "centre_log_size"
BOX_SPACES = (CORNERS, CENTRE_SIZE, CENTRE_LOG_SIZE)
#: The smallest half-size a space of sizes holds, so a log stays finite and a box is never inverted.
SIZE_FLOOR = 1e-3
#: Per direction (DIRECTIONS order), the world coordinates of (min, max) in local frame order.
_LOCAL_ORDER = np.array([[*d.frame, *(3 + axis for axis in d.frame)] for d in DIRECTIONS])
_WORLD_ORDER = np.argsort(_LOCAL_ORDER, axis=1)


def box_space_of(kind: str, coords: np.ndarray, *, local: bool = False) -> dict | None:
    """The BoxDenoiser config entry for coordinate space `kind` (in local frames or world
    axes), fitted to training corners (..., 6): None for corners in world axes; the sizes'
    mean and standard deviation over all axes (augmentation permutes the axes, so they share
    one) for the spaces of sizes."""
    if kind not in BOX_SPACES:
        raise ValueError(f"box space {kind!r}: expected one of {', '.join(BOX_SPACES)}")
    if kind == CORNERS and not local:
        return None
    space = {"kind": kind, "local": local}
    if kind != CORNERS:
        sizes = _sizes(np.asarray(coords, np.float64), kind)
        space.update(size_mean=float(sizes.mean()), size_std=float(sizes.std()))
    return space


def is_box_space(value) -> bool:
    """Whether `value`, read from a saved config, is a `box_space_of` entry (None included)."""
    if value is None:
        return True
    if not isinstance(value, dict) or value.get("kind") not in BOX_SPACES or not isinstance(value.get("local"), bool):
        return False
    return value["kind"] == CORNERS or (
        all(isinstance(value.get(k), (int, float)) and np.isfinite(value[k]) for k in ("size_mean", "size_std"))
        and value["size_std"] > 0)


def _sizes(coords: np.ndarray, kind: str) -> np.ndarray:
    half = np.maximum(np.abs(coords[..., 3:] - coords[..., :3]) / 2, SIZE_FLOOR)
    return np.log(half) if kind == CENTRE_LOG_SIZE else half


def _directions(guide: np.ndarray) -> np.ndarray:
    return np.argmax(guide[..., :3], axis=-1)


def to_box_space(coords: np.ndarray, guide: np.ndarray, space: dict | None) -> np.ndarray:
    """Corners (..., 6) of boxes with guidance (..., 5) in the denoiser's space `space` (a
    `box_space_of` entry)."""
    if space is None:
        return coords
    if space["local"]:
        coords = np.take_along_axis(coords, _LOCAL_ORDER[_directions(guide)], axis=-1)
    if space["kind"] == CORNERS:
        return coords
    centre = (coords[..., :3] + coords[..., 3:]) / 2
    sizes = (_sizes(coords, space["kind"]) - space["size_mean"]) / space["size_std"]
    return np.concatenate([centre, sizes], axis=-1).astype(coords.dtype)


def from_box_space(z: np.ndarray, guide: np.ndarray, space: dict | None) -> np.ndarray:
    """Corners (..., 6) of boxes (..., 6) in the denoiser's space; half-sizes are clipped to
    [SIZE_FLOOR, LIMIT], so a prediction far out at a noisy step stays a finite box."""
    if space is None:
        return z
    corners = z
    if space["kind"] != CORNERS:
        log = space["kind"] == CENTRE_LOG_SIZE
        sizes = np.clip(z[..., 3:] * space["size_std"] + space["size_mean"],
                        *((np.log(SIZE_FLOOR), np.log(LIMIT)) if log else (SIZE_FLOOR, LIMIT)))
        half = np.exp(sizes) if log else sizes
        corners = np.concatenate([z[..., :3] - half, z[..., :3] + half], axis=-1).astype(z.dtype)
    if space["local"]:
        corners = np.take_along_axis(corners, _WORLD_ORDER[_directions(guide)], axis=-1)
    return corners


def moved_on_corners(z: np.ndarray, guide: np.ndarray, move: Callable[[np.ndarray], np.ndarray],
                     space: dict | None) -> np.ndarray:
    """Boxes z in the denoiser's space after `move` (corners -> corners) has acted on their
    corners, as a change of z: boxes that `move` leaves alone stay exactly as they are."""
    if space is None:
        return move(z)
    corners = from_box_space(z, guide, space)
    return z + (to_box_space(move(corners), guide, space) - to_box_space(corners, guide, space))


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
