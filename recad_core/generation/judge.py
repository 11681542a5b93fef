"""The judge of a sampled candidate: one object that says whether the part is kept, and why
not. A candidate is kept when it is a valid part (`validity.check_part`), passes the run's
one-piece rule (`pieces.PieceRule`: one piece, a layout's boxes filled) and, for STEP, its
B-rep file passes too (`step.step_of_checked`). Every rejected candidate is drawn again
(`RecadPipeline.generate`, up to `Sampling.max_candidates`), so a run that asks for N parts
gets N unless a model runs out of candidates.

A rejection says whether the candidate was a valid part the rule turned away (`valid`), so
Valid stays the share of the model's raw outputs that are valid parts
(`invalid_candidates`).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..geometry.brep import require_ocp
from ..geometry.formats import STEP
from ..geometry.pieces import NOT_FILLED, PIECES, PieceRule
from ..geometry.step import step_of_checked
from ..geometry.validity import CHECK_FORMAT, Checked, check_part
from ..options import Conditioning, Sampling
from ..part.model import CADModel

if TYPE_CHECKING:  # assembly imports torch (connect); the Blender add-on imports this module while it registers
    from .assembly import Generated

#: The reasons of candidates that were valid parts, turned away by the one-piece rule.
RULE_REASONS = (PIECES, NOT_FILLED)


@dataclass(frozen=True)
class Verdict:
    """The judge's answer on one candidate: the kept model, its mesh check and the bytes of
    its file in the asked format (accepted), or the reason and detail of the rejection."""

    model: CADModel | None = None
    checked: Checked | None = None
    data: bytes | None = None
    reason: str | None = None
    detail: str = ""

    @property
    def accepted(self) -> bool:
        return self.reason is None


def invalid_candidates(dropped: Counter) -> int:
    """How many of the dropped candidates (counted by reason) were not valid parts."""
    return sum(n for reason, n in dropped.items() if reason not in RULE_REASONS)


class Judge:
    """Judges a run's candidates: the rule, the file format the parts are written in (a mesh
    format, STEP, or None for the *.recad.json files alone, checked through `CHECK_FORMAT`)
    and whether meshes go out in source units."""

    def __init__(self, rule: PieceRule, *, fmt: str | None = None, denormalize: bool = False):
        if fmt == STEP:
            require_ocp()
        self.rule, self.fmt, self.denormalize = rule, fmt, denormalize

    @classmethod
    def of(cls, sampling: Sampling, conditioning: Conditioning, *, fmt: str | None = None) -> "Judge":
        """The judge of a run with these options."""
        return cls(PieceRule.of(boxes=conditioning.boxes, allow_pieces=sampling.allow_pieces), fmt=fmt,
                   denormalize=conditioning.denormalize)

    def __call__(self, candidate: Generated) -> Verdict:
        model = candidate.model
        if model is None:
            return Verdict(reason=candidate.reason or "no model")
        problem = self.rule.sketch_problem(model)
        if problem:
            return Verdict(reason=problem[0], detail=problem[1])
        mesh_fmt = CHECK_FORMAT if self.fmt in (None, STEP) else self.fmt
        checked = check_part(model, fmt=mesh_fmt, denormalize=self.denormalize, solid=candidate.solid)
        if not checked.valid:
            return Verdict(reason=checked.reason, detail=checked.detail)
        problem = self.rule.solid_problem(checked.solid.manifold)
        if problem:
            return Verdict(reason=problem[0], detail=problem[1])
        if self.fmt is None:
            return Verdict(model, checked)
        if self.fmt != STEP:
            return Verdict(model, checked, checked.data)
        stepped = step_of_checked(model, checked, denormalize=self.denormalize)
        if not stepped.valid:
            return Verdict(reason=stepped.reason, detail=stepped.detail)
        return Verdict(model, checked, stepped.data)
