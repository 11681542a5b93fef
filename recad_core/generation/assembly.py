"""Where one sampled set becomes a part: its slots are grouped into boxes and their padding
copies (`take_slots`), each new item's box is fitted to its sketch
(`pieces.fit_to_sketch`), the Booleans are ordered unions first, and a part in pieces takes
near sketches that join it (`connect.hold_together`).

The networks sample N_max slots per model and cannot tell an item's padding copies from other
items of its direction and op, so this step decides which slots become extrusions. It works on
plain values (`SampledSet`, the given boxes or kept extrusions) and never runs a network: the
near sketches come from the `near` function it is given.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np

from ..geometry.pieces import fills_face, fit_to_sketch
from ..geometry.solid import Solid
from ..part.boxes import ExtrusionBox, Op
from ..part.model import CADModel, Extrusion, Normalization, starts_with_union
from ..part.sketch import Sketch
from . import encoding as enc
from .connect import hold_together

#: A sampled box thinner than this along any axis is degenerate and dropped.
MIN_BOX_SIZE = 0.01
#: What a part made by the pipeline records as its source (`CADModel.provenance`).
SOURCE = "recad.generate"

T = TypeVar("T")
#: near(database indices) -> those retrieval entries as sketches of the set's mode.
NearSketches = Callable[[list[int]], Iterable[Sketch]]


@dataclass(frozen=True)
class Generated:
    """One candidate: the model, or why there is none; `solid` is its built solid where
    assembly built it (`connect.hold_together`), so that judging it need not build it again."""

    model: CADModel | None
    reason: str | None = None
    solid: Solid | None = None


@dataclass(frozen=True)
class SampledSet:
    """One model's sampled slots: box coordinates (N, 6) and guidance (N, 5) per slot, the
    item each slot stands for (`source`: an item's padding copies repeat its index; items
    below the number given are the given ones), each slot's sketch (None where it decoded
    empty), and the retrieval entries each slot may take instead when the part is in pieces
    (`choices`; empty lists when it may not)."""

    coords: np.ndarray
    guide: np.ndarray
    source: list[int]
    sketches: list[Sketch | None]
    choices: list[list[int]]


def take_slots(coords: np.ndarray, guide: np.ndarray, source: list[int], n_given: int,
               make: Callable[[int], T | None]) -> list[tuple[int, T]]:
    """The slots one sampled set's new items (source >= n_given) are built from, and what
    `make` built of each. The new items' slots are grouped into boxes and their copies
    (`encoding.copy_groups`), and each new item of a kind takes one of that kind's groups,
    largest first: the first of its slots that `make` builds something of. Fewer groups than
    items give fewer extrusions."""
    kinds = enc.slot_kinds(guide).tolist()
    wanted = Counter(kinds[source.index(i)] for i in set(source) if i >= n_given)
    slots = [slot for slot, i in enumerate(source) if i >= n_given]
    taken = []
    for group in enc.copy_groups(coords[slots], guide[slots], enc.DUPLICATE_TOLERANCE):
        kind = kinds[slots[group[0]]]
        if wanted[kind] == 0:
            continue
        for slot in (slots[row] for row in group):
            made = make(slot)
            if made is not None:
                taken.append((slot, made))
                wanted[kind] -= 1
                break
    return taken


def assemble(sampled: SampledSet, *, near: NearSketches, boxes: Sequence[ExtrusionBox] = (),
             kept: Sequence[Extrusion] = (), normalization: Normalization | None = None,
             provenance: dict, leave_out: bool = False) -> Generated:
    """The part of one sampled set. Given `boxes` (a layout: only their sketches were sampled)
    or `kept` extrusions (a completion) come first, in their order; the new items follow,
    unions first, each the first slot of its group with a usable box and sketch. With
    `leave_out`, a part still in pieces leaves out new items that keep it so
    (`hold_together`'s `optional`): for a run that keeps parts in pieces, where the part is
    not drawn again. The part is named by `provenance["index"]`."""
    if boxes and kept:
        raise ValueError("a set is conditioned on given boxes or on kept extrusions, not both")
    n_given = len(boxes) or len(kept)
    extrusions, slots = list(kept), [None] * len(kept)
    for i, box in enumerate(boxes):
        slot = sampled.source.index(i)
        if sampled.sketches[slot] is None:
            return Generated(None, "empty sketch")
        extrusions.append(Extrusion(box, sampled.sketches[slot]))
        slots.append(slot)

    def fitted(slot: int, sketch: Sketch | None) -> Extrusion | None:
        box = enc.decode_box(sampled.coords[slot], sampled.guide[slot], MIN_BOX_SIZE)
        return fit_to_sketch(box, sketch, MIN_BOX_SIZE) if box is not None and sketch is not None else None

    new = take_slots(sampled.coords, sampled.guide, sampled.source, n_given,
                     lambda slot: fitted(slot, sampled.sketches[slot]))
    new.sort(key=lambda se: se[1].box.op is Op.SUBTRACT)  # stable: unions first, then cuts
    extrusions += [extrusion for _, extrusion in new]
    slots += [slot for slot, _ in new]
    if kept and not new:
        return Generated(None, "nothing added")
    if not starts_with_union([e.box.op for e in extrusions]):
        return Generated(None, "no union box")

    def alternatives(e: int) -> Iterator[Extrusion]:
        """Made as they are tried: a part joined early needs few of them."""
        slot = slots[e]
        if slot is None:
            return iter(())
        others = near(sampled.choices[slot])
        if e < len(boxes):  # a given box: only sketches that fill it (`PieceRule`)
            return (Extrusion(boxes[e], sketch) for sketch in others if fills_face(sketch))
        return (x for x in (fitted(slot, sketch) for sketch in others) if x is not None)

    model = CADModel(tuple(extrusions), normalization or Normalization(), provenance, str(provenance["index"]))
    if not any(sampled.choices):
        return Generated(model)
    held, solid = hold_together(model, alternatives, optional=range(n_given, len(extrusions)) if leave_out else (),
                                given_boxes=range(len(boxes)))
    sampled_ones = {id(e) for e in model.extrusions}
    swapped = [e for e, now in enumerate(held.extrusions) if id(now) not in sampled_ones]
    left_out = len(model.extrusions) - len(held.extrusions)
    changes = {**({"near_sketches": swapped} if swapped else {}), **({"left_out": left_out} if left_out else {})}
    if changes:  # the extrusions that took a near sketch in place of their latent's own; how many were left out
        held = replace(held, provenance={**provenance, **changes})
    return Generated(held, solid=solid)
