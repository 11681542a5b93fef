"""Rules every importer shares when reading a source model: which planes count as
axis-aligned, how unordered source curves are chained into one closed loop, and the skip
reasons of a model whose extrusions cannot be normalized."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ImportSkip, ValidationError
from ..part.boxes import Op
from ..part.curves import Arc, Circle, Curve, Line, Loop
from ..part.model import CADModel
from .normalize import SourceExtrusion, normalized_model

#: |normal . axis| above this counts as axis-aligned.
AXIS_ALIGNED_DOT = 0.999
#: Curve endpoints closer than this fraction of the loop's size are the same point.
CHAIN_TOLERANCE = 1e-5


def _with_start(curve: Curve, start: tuple[float, float]) -> Curve:
    if isinstance(curve, Line):
        return Line(start, curve.end)
    return Arc(start, curve.mid, curve.end)


def chain_loop(curves: list[Curve]) -> Loop:
    """Order and orient the curves of one loop end to start, snapping the joints."""
    if len(curves) == 1 and isinstance(curves[0], Circle):
        return Loop((curves[0],))
    if any(isinstance(c, Circle) for c in curves):
        raise ImportSkip("malformed sketch loop", "a circle shares a loop with other curves")
    pts = np.concatenate([c.points() for c in curves], axis=0)
    tol = CHAIN_TOLERANCE * max(float(np.ptp(pts, axis=0).max()), 1e-12)
    rest = list(curves[1:])
    chain = [curves[0]]
    while rest:
        end = chain[-1].end
        for i, c in enumerate(rest):
            if math.dist(c.start, end) <= tol:
                chain.append(_with_start(c, end))
                break
            if math.dist(c.end, end) <= tol:
                chain.append(_with_start(c.reversed(), end))
                break
        else:
            raise ImportSkip("open sketch loop", f"no curve continues from {end}")
        rest.pop(i)
    if math.dist(chain[-1].end, chain[0].start) > tol:
        raise ImportSkip("open sketch loop", "the last curve does not return to the first")
    last = chain[-1]
    chain[-1] = Line(last.start, chain[0].start) if isinstance(last, Line) else Arc(last.start, last.mid, chain[0].start)
    return Loop(tuple(chain))


def imported_model(raws: list[SourceExtrusion], provenance: dict, model_id: str) -> CADModel:
    """The normalized model of an importer's source extrusions; ImportSkip with the reason
    when there is none, the first one is a cut, or normalizing leaves a degenerate one."""
    if not raws:
        raise ImportSkip("no extrusion")
    if raws[0].op is not Op.UNION:
        raise ImportSkip("first extrusion is a cut")
    try:
        return normalized_model(raws, provenance, model_id)
    except ValidationError as exc:
        raise ImportSkip("degenerate extrusion", str(exc)) from None
