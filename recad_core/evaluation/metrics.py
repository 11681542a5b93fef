"""Generation metrics as the paper reports them (following DeepCAD's and HNC-CAD's public
evaluation): the surface point clouds and their normalization that COV and MMD compare
(by Chamfer distance, in `evaluate.py`'s search), JSD between occupancy distributions on a
28^3 grid, and Unique / Novel by model identity.

Clouds are normalized one by one; by default each is centred and divided by its largest |p|;
`center=False` only scales (DeepCAD, SkexGen).
"""

from __future__ import annotations

import numpy as np
import trimesh

from ..part.dedup import model_key
from ..part.model import CADModel

JSD_RESOLUTION = 28


def sample_surface(mesh: trimesh.Trimesh, count: int, seed: int | list[int]) -> np.ndarray:
    """`count` points uniformly on the mesh surface (trimesh's area-weighted sampler)."""
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(points, np.float32)


def normalize_cloud(points: np.ndarray, center: bool = True) -> np.ndarray:
    p = np.asarray(points, np.float64)
    if center:
        p = p - p.mean(axis=0)
    return (p / max(float(np.abs(p).max()), 1e-12)).astype(np.float32)


def occupancy(clouds: np.ndarray, resolution: int = JSD_RESOLUTION) -> np.ndarray:
    """Normalized counts of all points of all clouds at their nearest of resolution^3 grid
    points spanning [-1, 1]^3 (spacing 2 / (resolution - 1)), as DeepCAD's and HNC-CAD's
    `entropy_of_occupancy_grid` counts them (the nearest grid point is found per axis)."""
    idx = np.clip(np.rint((clouds.reshape(-1, 3) + 1.0) / 2.0 * (resolution - 1)).astype(int), 0, resolution - 1)
    hist = np.bincount(np.ravel_multi_index(idx.T, (resolution,) * 3), minlength=resolution ** 3).astype(float)
    return hist / hist.sum()


def jsd(p: np.ndarray, q: np.ndarray) -> float:
    """Jensen-Shannon divergence in bits (log base 2, as the reference scripts) between two
    distributions."""
    m = (p + q) / 2

    def kl(x, y):
        nz = x > 0
        return float(np.sum(x[nz] * np.log2(x[nz] / y[nz])))

    return (kl(p, m) + kl(q, m)) / 2


def unique_and_novel(generated: list[CADModel], train_keys: set[str]) -> tuple[float, float]:
    """Unique: share of generated models whose key occurs once among the generated (the first
    copy of a duplicate counts as unique, as HNC-CAD's rand_gen.py); Novel: share whose key
    is not a training model's. Keys: dedup.model_key (6-bit boxes + raster)."""
    keys = [model_key(m) for m in generated]
    seen, unique = set(), 0
    for k in keys:
        unique += k not in seen
        seen.add(k)
    return unique / len(keys), sum(k not in train_keys for k in keys) / len(keys)
