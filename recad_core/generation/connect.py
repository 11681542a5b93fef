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
part. A part that is one piece with its nearest sketches keeps them. In a run that keeps
parts in pieces (`--allow-pieces`), a part still in pieces then leaves out the sampled
extrusions that keep it so (a cut that severs it, a boss that does not meet it); with the
one-piece rule it is drawn again instead, which measured closer to the validation parts.
A trial on a part of unions only is not built where its prisms certainly stay apart
(`geometry/apart.py`), which leaves the same parts.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable, Sequence

import numpy as np
from manifold3d import CrossSection, Manifold

from ..geometry.pieces import gaps_between, piece_count, touch_groups, touching
from ..geometry.apart import UnionBound
from ..geometry.solid import Solid, combine, extrusion_face, face_prism
from ..geometry.validity import check_part
from ..part.boxes import Op
from ..part.model import CADModel, Extrusion, starts_with_union

#: The overlap (normalized units, the model spans 2) that a joined gap is pulled to: enough
#: for the boxes to share a face area after the solid builder's snapping.
MARGIN = 0.02
#: How many of a latent's nearest training sketches (the nearest included) a part in pieces
#: may choose from, per extrusion.
SKETCH_CHOICES = 8
#: The most a candidate in given boxes may choose from (`sketch_choices`).
MOST_SKETCH_CHOICES = 64


def sketch_choices(candidate: int, *, given_boxes: bool) -> int:
    """How many near sketches each extrusion of candidate `candidate` (0 first) may choose
    from: SKETCH_CHOICES, and in given boxes twice as many for each candidate drawn again, up
    to MOST_SKETCH_CHOICES. A redraw in given boxes can only change sketches, and the near
    sketches of a plate's latent tend to share what keeps it from its legs (holes or no
    material where they stand), so each redraw looks further."""
    return SKETCH_CHOICES if not given_boxes else min(SKETCH_CHOICES << candidate, MOST_SKETCH_CHOICES)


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


def _split_max(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """d max(a, b) / da and / db: 1 to the larger, 0 to the smaller, half each on a tie."""
    return np.where(a > b, 1.0, np.where(a == b, 0.5, 0.0)), np.where(b > a, 1.0, np.where(a == b, 0.5, 0.0))


def pull_together(x0: np.ndarray, unions: np.ndarray, movable: np.ndarray, *, strength: float,
                  margin: float = MARGIN) -> np.ndarray:
    """Predicted clean boxes x0 (B, N, 6: min and max corners, either order) with the faces
    across each bridging gap of each sample's union slots (`unions`, (B, N) bool) moved
    `strength` of the way to an overlap of `margin`, on the `movable` (B, N) slots only: one
    gradient step on the energy 1/4 sum relu(gap + margin)^2 over the bridged pairs' axes
    (each face moves half the way)."""
    a, b = x0[..., :3].astype(np.float64), x0[..., 3:].astype(np.float64)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    d_lo, d_hi = np.zeros_like(lo), np.zeros_like(hi)
    bridged = False
    for s in np.flatnonzero(unions.sum(axis=1) > 1):  # one union slot or none: nothing to bridge
        for i, j in _bridges(lo[s], hi[s], unions[s], margin):
            bridged = True
            gap = np.maximum(lo[s, i], lo[s, j]) - np.minimum(hi[s, i], hi[s, j])
            pull = 0.5 * np.maximum(gap + margin, 0.0)  # d energy / d gap, per axis
            to_i, to_j = _split_max(lo[s, i], lo[s, j])
            d_lo[s, i] += pull * to_i
            d_lo[s, j] += pull * to_j
            to_i, to_j = _split_max(-hi[s, i], -hi[s, j])  # min(hi_i, hi_j) = -max(-hi_i, -hi_j)
            d_hi[s, i] -= pull * to_i
            d_hi[s, j] -= pull * to_j
    if not bridged:
        return x0
    a_is_lo, b_is_lo = _split_max(-a, -b)
    a_is_hi, b_is_hi = _split_max(a, b)
    grad = np.concatenate([d_lo * a_is_lo + d_hi * a_is_hi, d_lo * b_is_lo + d_hi * b_is_hi], axis=-1)
    return (x0 - strength * grad * movable[..., None]).astype(x0.dtype)


def _unions_only(extrusions: Sequence[Extrusion]) -> bool:
    return all(e.box.op is Op.UNION for e in extrusions)


def hold_together(model: CADModel, alternatives: Callable[[int], Iterable[Extrusion]], *,
                  optional: Sequence[int] = (), given_boxes: Collection[int] = ()) -> tuple[CADModel, Solid]:
    """`model` with extrusion i swapped for one of `alternatives(i)`, for each i in order,
    wherever the swap leaves its solid in fewer pieces and a valid part (`validity.check_part`:
    solids that touch along an edge only count as one piece but are not), until it is one
    piece; still in pieces, it leaves out the extrusions `optional` names, last first,
    wherever that leaves it in fewer pieces and a valid part starting with a union (a cut that
    severs it, a boss that does not meet it). A model that is one piece or does not build is
    left as it is. The alternatives of the extrusions `given_boxes` names keep their box (a
    given layout's), so where no sketch in that box can join the part, none is looked at.
    Returns the model and its solid (`solid.build_solid`'s)."""
    faces: dict[int, tuple[Extrusion, CrossSection]] = {}  # by id, holding the extrusion so the id stays its own
    prisms: dict[int, Manifold] = {}

    def face(e: Extrusion) -> CrossSection:
        if id(e) not in faces:
            faces[id(e)] = (e, extrusion_face(e))
        return faces[id(e)][1]

    def built(extrusions: tuple[Extrusion, ...], prefix: tuple[Manifold, ...] = ()) -> tuple[Solid, int | None]:
        """The solid of `extrusions`, going on from the solids after the first ones (`combine`)."""
        rest = extrusions[len(prefix):]
        for e in rest:
            if id(e) not in prisms:
                prisms[id(e)] = face_prism(e.box, face(e))
        solid = combine((prisms[id(e)] for e in rest), [e.box.op for e in rest], prefix=prefix)
        return solid, (piece_count(solid.manifold) if solid.valid else None)

    bound = UnionBound(face)

    def cannot_join(extrusions: tuple[Extrusion, ...], count: int) -> bool:
        """Whether `extrusions` are all unions and certainly leave no fewer than `count`
        pieces (`apart`), so a trial need not build them."""
        return _unions_only(extrusions) and bound.at_least(extrusions) >= count

    def no_sketch_joins(i: int, count: int) -> bool:
        """Whether no sketch at all in extrusion i's given box leaves fewer than `count` pieces."""
        return i in given_boxes and _unions_only(model.extrusions) and bound.at_least_in_box(model.extrusions, i) >= count

    solid, count = built(model.extrusions)
    for i in range(len(model.extrusions)):
        if count is None or count <= 1:
            break
        if no_sketch_joins(i, count):
            continue
        for other in alternatives(i):
            swapped = model.with_extrusion(i, other)
            if cannot_join(swapped.extrusions, count):
                continue
            trial_solid, fewer = built(swapped.extrusions, solid.steps[:i])
            if fewer is None or fewer >= count:
                continue
            if check_part(swapped, solid=trial_solid).valid:
                model, solid, count = swapped, trial_solid, fewer
                if count == 1:
                    break
    for i in sorted(optional, reverse=True):
        if count is None or count <= 1:
            break
        if not starts_with_union([e.box.op for k, e in enumerate(model.extrusions) if k != i]):
            continue
        fewer_model = model.without_extrusion(i)
        if cannot_join(fewer_model.extrusions, count):
            continue
        trial_solid, fewer = built(fewer_model.extrusions, solid.steps[:i])
        if fewer is not None and fewer < count and check_part(fewer_model, solid=trial_solid).valid:
            model, solid, count = fewer_model, trial_solid, fewer
    return model, solid
