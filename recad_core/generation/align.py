"""Where sampled boxes that nearly share an axis are made to share it.

Real parts stack coaxial extrusions (a shaft and its collar, rings, a boss on its plate):
in the Fusion 360 validation split 61% of the multi-extrusion parts have a pair of boxes of
one direction whose centres coincide across it, and 52% of such same-direction pairs are
coaxial to 0.02. The box denoiser lands near such layouts but rarely on them: 20% of its
same-direction pairs are coaxial to 0.02, 48% to 0.05 (`part/relations.py`;
docs/results.md). So after the boxes are sampled, each box whose centre lies within
`radius` of a larger box's axis (both coordinates across their common direction) is moved
onto it, keeping its size; the larger box stays. Given boxes never move.
"""

from __future__ import annotations

import numpy as np


def align_axes(coords: np.ndarray, guide: np.ndarray, movable: np.ndarray, radius: float) -> np.ndarray:
    """Sampled boxes (B, N, 6) with each movable box that is within `radius` of the axis of a
    box of its direction with a larger cross-section moved onto the largest such axis. Boxes
    are taken largest first, so a moved box can carry a smaller one with it."""
    out = np.array(coords, copy=True)
    lo, hi = np.minimum(out[..., :3], out[..., 3:]), np.maximum(out[..., :3], out[..., 3:])
    directions = np.argmax(guide[..., :3], -1)
    for b in range(out.shape[0]):
        across = [[a for a in range(3) if a != d] for d in directions[b]]
        size = hi[b] - lo[b]
        area = [size[k, across[k][0]] * size[k, across[k][1]] for k in range(len(size))]
        order = sorted(range(len(area)), key=lambda k: -area[k])
        for rank, j in enumerate(order):
            if not movable[b, j]:
                continue
            for i in order[:rank]:
                if directions[b, i] != directions[b, j]:
                    continue
                axes = across[j]
                shift = (lo[b, i, axes] + hi[b, i, axes] - lo[b, j, axes] - hi[b, j, axes]) / 2
                if np.abs(shift).max() <= radius:
                    lo[b, j, axes] += shift
                    hi[b, j, axes] += shift
                    break
    out[..., :3], out[..., 3:] = lo, hi
    return out.astype(coords.dtype, copy=False)
