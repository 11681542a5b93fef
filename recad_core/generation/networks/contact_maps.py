"""Contact maps: where the other boxes of a model meet each box's sketch face, at the
latent's 4x4 resolution, so the sketch denoiser sees which part of its face must hold
material for the part to stay one piece (a boss standing on a plate needs the plate's sketch
under it).

For frame i and every other box j that touches or overlaps box i (gaps of at most
`CONTACT_TOLERANCE` along all three axes), j's footprint is projected onto i's face in i's
(u, v) frame and rasterized as the share of each latent cell it covers; a footprint thinner
than `MIN_WIDTH` (a box beside i touches a side) is widened to it about its centre, so side
contacts mark the cells along that side. Channel 0 takes the union boxes, channel 1 the
subtract boxes (maximum over boxes). Padding copies of box i (same kind, corners within
`encoding.DUPLICATE_TOLERANCE`) are not "other" boxes. Row 0 of a map is the top of the
sketch (v = 1), as in the rasters.
"""

from __future__ import annotations

import torch

from ..encoding import COORDS, DIRECTIONS, DUPLICATE_TOLERANCE

#: Boxes closer than this (normalized units, the model spans 2) along every axis are in contact.
CONTACT_TOLERANCE = 0.02
#: Narrowest footprint drawn (unit-square units of the face): half a latent cell.
MIN_WIDTH = 0.125
#: One map per kind of neighbour: union, subtract.
CONTACT_CHANNELS = 2
#: Smallest face side divided by (sampled boxes can be degenerate before they are dropped).
MIN_FACE = 1e-3

_FRAMES = torch.tensor([d.frame for d in DIRECTIONS])  # (3 directions, 3): world axes of u, v, normal


def _cell_overlap(a: torch.Tensor, b: torch.Tensor, size: int) -> torch.Tensor:
    """Share of each of `size` equal cells of [0, 1] covered by [a, b]: (..., size)."""
    edges = torch.linspace(0.0, 1.0, size + 1, dtype=a.dtype, device=a.device)
    lo, hi = edges[:-1], edges[1:]
    return (torch.minimum(b[..., None], hi) - torch.maximum(a[..., None], lo)).clamp(min=0.0) * size


def _widened(a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    centre, half = (a + b) / 2, torch.maximum(b - a, torch.full_like(a, MIN_WIDTH)) / 2
    return (centre - half).clamp(0.0, 1.0), (centre + half).clamp(0.0, 1.0)


def contact_maps(boxes: torch.Tensor, size: int = 4) -> torch.Tensor:
    """boxes (B, N, 11) = E_c || E_g, as the sketch denoiser gets them -> (B, N, 2, size, size)."""
    coords, guide = boxes[..., :COORDS].clamp(-1.0, 1.0), boxes[..., COORDS:]
    lo, hi = torch.minimum(coords[..., :3], coords[..., 3:]), torch.maximum(coords[..., :3], coords[..., 3:])
    direction, subtract = guide[..., :3].argmax(-1), guide[..., 3:5].argmax(-1) == 1
    b, n = boxes.shape[:2]
    frame = _FRAMES.to(boxes.device)[direction]  # (B, N, 3): box i's world axes of u, v, normal
    index = frame[:, :, None, :].expand(b, n, n, 3)
    lo_j = torch.gather(lo[:, None].expand(b, n, n, 3), 3, index)  # box j in box i's frame
    hi_j = torch.gather(hi[:, None].expand(b, n, n, 3), 3, index)
    lo_i, hi_i = lo_j.diagonal(dim1=1, dim2=2).transpose(1, 2), hi_j.diagonal(dim1=1, dim2=2).transpose(1, 2)
    lo_i, hi_i = lo_i[:, :, None], hi_i[:, :, None]  # (B, N, 1, 3)
    gaps = torch.maximum(lo_i, lo_j) - torch.minimum(hi_i, hi_j)
    touching = (gaps <= CONTACT_TOLERANCE).all(-1)
    same_kind = (direction[:, :, None] == direction[:, None, :]) & (subtract[:, :, None] == subtract[:, None, :])
    copy = same_kind & ((coords[:, :, None] - coords[:, None, :]).abs().amax(-1) <= DUPLICATE_TOLERANCE)
    other = touching & ~copy  # excludes i itself, its own copy
    face = (hi_i - lo_i)[..., :2].clamp(min=MIN_FACE)
    start = ((torch.maximum(lo_j, lo_i) - lo_i)[..., :2] / face).clamp(0.0, 1.0)
    end = ((torch.minimum(hi_j, hi_i) - lo_i)[..., :2] / face).clamp(0.0, 1.0)
    start, end = _widened(start, torch.maximum(start, end))
    across_u = _cell_overlap(start[..., 0], end[..., 0], size)  # (B, N, N, size)
    down_v = _cell_overlap(start[..., 1], end[..., 1], size).flip(-1)  # row 0 is v = 1
    cover = down_v[..., :, None] * across_u[..., None, :] * other[..., None, None]  # (B, N, N, size, size)
    maps = [(cover * kind[:, None, :, None, None]).amax(2) for kind in (~subtract, subtract)]
    return torch.stack(maps, dim=2).to(boxes.dtype)
