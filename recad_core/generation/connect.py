"""Where a sampled part is made to hold together: its union boxes are pulled into contact
while they are denoised, and a part still in pieces takes other near training sketches
where they join it (in contour mode, the decoded rasters of near training latents).

The box denoiser lays out a multi-extrusion part whose union boxes do not touch in about one
sample in five (the real parts: one in twenty), and such a part can only fall into pieces.
At every sampling step the clean boxes the denoiser predicts are looked at: where their
union boxes form several groups that do not touch, the groups are joined along the
shortest gaps (a spanning tree over the groups), and the faces that look at each other
across each gap are moved towards each other, `strength` of the way to an overlap of
`margin`. The step then goes on from the corrected prediction (`diffusion.steer`), so the
denoiser lays out the rest around it, and after the last step the pipeline closes what is
left (strength 1). Samples whose union boxes already hold together are left exactly as they
are.

Boxes in contact are not enough: a sketch need not have material where its box meets the
next one (a ring on a plate, a boss beside a rib). The retrieval decoder gives each sampled
latent its nearest training sketch; `hold_together` looks, for a part that is in pieces, at
each extrusion's next-nearest sketches (`SKETCH_CHOICES` in all), one extrusion at a time
in the part's order, and keeps a swap that leaves the solid in fewer pieces and a valid
part. A part that is one piece with its nearest sketches keeps them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from manifold3d import Manifold

from ..geometry.pieces import gaps_between, piece_count, touch_groups, touching
from ..geometry.solid import Solid, combine, extrusion_prism
from ..geometry.validity import check_part
from ..part.model import CADModel, Extrusion

#: The overlap (normalized units, the model spans 2) that a joined gap is pulled to: enough
#: for the boxes to share a face area after the solid builder's snapping.
MARGIN = 0.02
#: How many of a latent's nearest training sketches (the nearest included) a part in pieces
#: may choose from, per extrusion.
SKETCH_CHOICES = 8


def _bridges(lo: np.ndarray, hi: np.ndarray, unions: np.ndarray, margin: float) -> list[tuple[int, int]]:
    """The slot pairs that join one sample's union groups along the shortest gaps (Prim's
    spanning tree over the groups); none when the unions already hold together."""
    gaps = gaps_between(lo, hi)
    groups = touch_groups(touching(gaps), [int(i) for i in np.flatnonzero(unions)])
    if len(groups) < 2:
        return []
    distance = np.sqrt((np.maximum(gaps + margin, 0.0) ** 2).sum(-1))
    tree, rest, pairs = list(groups[0]), groups[1:], []
    while rest:
        k, i, j = min(((k, i, j) for k, g in enumerate(rest) for i in tree for j in g),
                      key=lambda kij: distance[kij[1], kij[2]])
        pairs.append((i, j))
        tree += rest.pop(k)
    return pairs


def pull_together(x0: torch.Tensor, unions: torch.Tensor, movable: torch.Tensor, *, strength: float,
                  margin: float = MARGIN) -> torch.Tensor:
    """Predicted clean boxes x0 (B, N, 6: min and max corners, either order) with the faces
    across each bridging gap of each sample's union slots (`unions`, (B, N) bool) moved
    `strength` of the way to an overlap of `margin`, on the `movable` (B, N) slots only."""
    with torch.enable_grad():  # samplers run under no_grad
        coords = x0.detach().clone().requires_grad_(True)
        lo = torch.minimum(coords[..., :3], coords[..., 3:])
        hi = torch.maximum(coords[..., :3], coords[..., 3:])
        lo_np, hi_np = lo.detach().numpy(), hi.detach().numpy()
        energy = coords.new_zeros(())
        for b in range(x0.shape[0]):
            for i, j in _bridges(lo_np[b], hi_np[b], unions[b].numpy(), margin):
                gap = torch.maximum(lo[b, i], lo[b, j]) - torch.minimum(hi[b, i], hi[b, j])
                energy = energy + 0.25 * (torch.relu(gap + margin) ** 2).sum()  # each face moves half
        if not energy.requires_grad:
            return x0
        (grad,) = torch.autograd.grad(energy, coords)
    return x0 - strength * grad * movable[..., None].to(x0.dtype)


def hold_together(model: CADModel, alternatives: Callable[[int], list[Extrusion]]) -> tuple[CADModel, Solid]:
    """`model` with extrusion i swapped for one of `alternatives(i)`, for each i in order,
    wherever the swap leaves its solid in fewer pieces and a valid part (`validity.check_part`:
    solids that touch along an edge only count as one piece but are not), until it is one
    piece (a model that is one piece or does not build is left as it is), and its solid
    (`solid.build_solid`'s)."""
    prisms: dict[int, tuple[Extrusion, Manifold]] = {}  # by id, holding the extrusion so the id stays its own

    def built(extrusions: tuple[Extrusion, ...]) -> tuple[Solid, int | None]:
        for e in extrusions:
            if id(e) not in prisms:
                prisms[id(e)] = (e, extrusion_prism(e))
        solid = combine((prisms[id(e)][1] for e in extrusions), [e.box.op for e in extrusions])
        return solid, (piece_count(solid.manifold) if solid.valid else None)

    solid, count = built(model.extrusions)
    for i in range(len(model.extrusions)):
        if count is None or count <= 1:
            break
        for other in alternatives(i):
            swapped = model.with_extrusion(i, other)
            trial_solid, fewer = built(swapped.extrusions)
            if fewer is None or fewer >= count:
                continue
            if check_part(swapped, solid=trial_solid).valid:
                model, solid, count = swapped, trial_solid, fewer
                if count == 1:
                    break
    return model, solid
