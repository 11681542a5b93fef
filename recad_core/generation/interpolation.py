"""Sketch interpolation, the one behind `recad interpolate` and Blender's Interpolate
Sketches: frames along the straight latent line (`RecadPipeline.interpolate`) from sketch I
of model A to sketch J of model B, each frame A with extrusion I's sketch replaced by the
frame's, checked by `validity.check_part`."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from .. import defaults
from ..errors import ValidationError
from ..geometry.validity import Checked, check_part
from ..options import Mode
from ..part.model import CADModel
from ..part.sketch import Sketch

if TYPE_CHECKING:
    from .pipeline import RecadPipeline

#: Both ends of the line, at least: frame k lies at t = k / (frames - 1).
MIN_FRAMES = 2


@dataclass(frozen=True, eq=False)
class Frame:
    """Frame `index` at `t` (0 at A's sketch, 1 at B's): `decoded` is the sketch of the
    VAE-decoded raster (what the latent draws; None where it is empty), `model` is A with
    the frame's sketch in the asked mode (None when that sketch is empty) and `checked` its
    verdict."""

    index: int
    t: float
    decoded: Sketch | None
    model: CADModel | None
    checked: Checked | None

    @property
    def buildable(self) -> bool:
        return self.checked is not None and self.checked.valid


def interpolate_models(pipeline: RecadPipeline, a: CADModel, b: CADModel, *,
                       frames: int = defaults.INTERPOLATE_FRAMES, extrusion: tuple[int, int] = (0, 0),
                       mode: Mode = Mode(defaults.INTERPOLATE_MODE), names: tuple[str, str] = ("A", "B")
                       ) -> list[Frame]:
    """`frames` frames from sketch I of A to sketch J of B (`extrusion` = (I, J)); `names`
    are how messages call A and B. Frame k's model has id "k" and records where it came
    from (A's and B's ids, I and J, t and the mode) as its provenance."""
    for model, index, name in ((a, extrusion[0], names[0]), (b, extrusion[1], names[1])):
        if not 0 <= index < len(model):
            raise ValidationError(f"extrusion {index} of {name} does not exist ({name} has {len(model)} extrusions)")
    if frames < MIN_FRAMES:
        raise ValidationError(f"an interpolation needs at least {MIN_FRAMES} frames (both ends), got {frames}")
    i, j = extrusion
    mode = Mode(mode)
    sa, sb = a.extrusions[i].sketch, b.extrusions[j].sketch
    decoded = pipeline.interpolate(sa, sb, frames, mode=Mode.CONTOUR)
    sketches = decoded if mode is Mode.CONTOUR else pipeline.interpolate(sa, sb, frames, mode=mode)
    out = []
    for k, (pic, sketch) in enumerate(zip(decoded, sketches, strict=True)):
        t = k / (frames - 1)
        model = checked = None
        if sketch is not None:
            provenance = {"source": "recad.interpolate", "a": a.id, "b": b.id, "extrusion": [i, j], "t": t,
                          "mode": mode.value}
            model = replace(a.with_sketch(i, sketch), provenance=provenance, id=str(k))
            checked = check_part(model)
        out.append(Frame(k, t, pic, model, checked))
    return out
