"""Relations between the extrusions of one part: the alignments real designs are full of.

A shaft and its collar, a pin and its hole or a stack of rings share an axis; a boss sits
in the middle of its plate; a cross bar passes through the middle of a post; a table has
four identical legs. A generator that places boxes independently rarely lands on these by
chance, so the share of parts holding at least one such pair is a cheap check of how
designed its output looks beside a real set (`recad data stats` reports it).

Only the boxes are compared (their centres and sizes), not the sketches: a circle drawn
off the middle of its box is not seen. All three relations are symmetric tests of a pair.
"""

from __future__ import annotations

from collections.abc import Iterable
from itertools import combinations

import numpy as np

from .boxes import ExtrusionBox
from .model import CADModel

#: Slack, in normalized units (a model spans [-1, 1]), under which two centre coordinates or
#: two box sizes count as equal. A model-wide 32x32 sketch raster has cells of 2 / 32 = 0.0625,
#: so 0.02 is about a third of a cell: well above the rounding of imported coordinates and of
#: the half step of the 6-bit box quantization that
#: duplicate detection uses (2 / 63 / 2, about 0.016), yet far below any offset a
#: designer would draw on purpose (a part 100 mm long: 1 mm).
RELATION_TOLERANCE = 0.02

#: The keys of `relations`, in report order.
RELATIONS = ("coaxial", "centred", "equal_size")


def _centre(box: ExtrusionBox) -> np.ndarray:
    return (np.asarray(box.min) + np.asarray(box.max)) / 2.0


def _close(a: np.ndarray, b: np.ndarray, tolerance: float) -> np.ndarray:
    """Per axis, whether `a` and `b` agree within `tolerance` (inclusive)."""
    return np.abs(a - b) <= tolerance


def coaxial(a: ExtrusionBox, b: ExtrusionBox, tolerance: float = RELATION_TOLERANCE) -> bool:
    """Same extrusion direction and the centres coincide on both axes across it (the sketch
    plane's u and v): the two boxes share one extrusion axis, whatever their heights and
    face sizes (a shaft and its collar, a pin and its hole, a boss centred on its plate)."""
    if a.direction is not b.direction:
        return False
    u, v, _ = a.direction.frame
    close = _close(_centre(a), _centre(b), tolerance)
    return bool(close[u] and close[v])


def centred(a: ExtrusionBox, b: ExtrusionBox, tolerance: float = RELATION_TOLERANCE) -> bool:
    """The centres coincide on at least two of the three world axes, and the pair is not
    `coaxial`: one box sits in the middle of the other seen along the remaining axis, with
    any directions (an x bar centred through a z post, a side boss centred on a plate's
    edge, two same-direction boxes centred on the height axis and one face axis)."""
    if coaxial(a, b, tolerance):
        return False
    return int(_close(_centre(a), _centre(b), tolerance).sum()) >= 2


def equal_size(a: ExtrusionBox, b: ExtrusionBox, tolerance: float = RELATION_TOLERANCE) -> bool:
    """Sizes equal within tolerance on all three world axes, and not the same box: the
    centres differ by more than the tolerance on some axis (two identical legs, not a cut
    that retraces the box it cuts). Directions and ops do not matter."""
    same_size = bool(_close(a.size, b.size, tolerance).all())
    same_place = bool(_close(_centre(a), _centre(b), tolerance).all())
    return same_size and not same_place


_TESTS = {"coaxial": coaxial, "centred": centred, "equal_size": equal_size}


def relations(model: CADModel, tolerance: float = RELATION_TOLERANCE) -> dict[str, bool]:
    """For each relation, whether any pair of the model's extrusions holds it (all False
    for a one-extrusion model: there is no pair)."""
    found = dict.fromkeys(RELATIONS, False)
    boxes = [e.box for e in model.extrusions]
    for a, b in combinations(boxes, 2):
        for name in RELATIONS:
            found[name] = found[name] or _TESTS[name](a, b, tolerance)
        if all(found.values()):
            break
    return found


def relation_summary(flags: Iterable[dict[str, bool]]) -> dict:
    """Percent of the given per-model `relations` results holding each relation, and "any"
    of them, with how many there were (percentages are None when there were none). The
    caller passes multi-extrusion models only, as `relation_shares` does."""
    flags = list(flags)
    n = len(flags)
    counts = {name: sum(f[name] for f in flags) for name in RELATIONS}
    counts["any"] = sum(any(f[name] for name in RELATIONS) for f in flags)
    return {"multi_extrusion_models": n,
            **{name: 100.0 * c / n if n else None for name, c in counts.items()}}


def relation_shares(models: Iterable[CADModel], tolerance: float = RELATION_TOLERANCE) -> dict:
    """Over the multi-extrusion models only (a single extrusion has no pair to relate), the
    percent holding each relation and "any" of them, plus how many such models there were:
    {"multi_extrusion_models": n, "coaxial": pct, "centred": pct, "equal_size": pct, "any": pct}."""
    return relation_summary(relations(m, tolerance) for m in models if len(m) > 1)
