"""RECAD's actions on a scene, shared by the operators and the batch command: generate
(from noise or from box empties), complete, apply a sketch edit, interpolate, export.
Each raises ValidationError / RecadFileError with a message for the user and changes the
scene only once it has something valid to put there: every part that reaches the scene or a
file passed the judge of `recad generate` (`judge.Judge`: a valid part by `validity.check_part`,
one piece unless allowed or a layout of separate groups, a layout's sketches filling their
boxes)."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from mathutils import Matrix

from ..recad_core import defaults
from ..recad_core.batch.shards import Shard, batch_indices
from ..recad_core.part.boxes import ExtrusionBox
from ..recad_core.errors import ValidationError
from ..recad_core.part.model import CADModel, Normalization
from ..recad_core.data.normalize import normalized_boxes
from ..recad_core.generation.interpolation import interpolate_models
from ..recad_core.geometry.formats import MESH_FORMATS
from ..recad_core.options import Conditioning, Guidance, Mode, sampling_of
from ..recad_core.generation.judge import Judge
from ..recad_core.fileio import write_atomic
from ..recad_core.geometry.validity import check_part
from . import model_loader
from .box_empties import world_bounds
from .images import face_size, image_raster, painted_sketch, resize, sketch_raster, write_raster
from .objects import add_result, remove_results, result_model, update_result
from .preferences import Settings

Progress = Callable[[float], None]
#: Space between results laid out side by side, as a fraction of a result's extent.
SPACING = 1.25


@dataclass
class Outcome:
    """What an action made (each result with its model's index in the run), and why the
    candidates it dropped were dropped."""

    results: list = field(default_factory=list)
    indices: list[int] = field(default_factory=list)
    dropped: Counter = field(default_factory=Counter)
    replaced: int = 0

    def describe(self, what: str) -> str:
        text = f"{what}: {len(self.results)} made"
        if self.replaced:
            text += f", {self.replaced} earlier replaced"
        if self.dropped:
            text += "; dropped " + ", ".join(f"{n} ({reason})" for reason, n in self.dropped.most_common())
        return text


def _candidates(settings: Settings, want: int, seed: int, progress: Progress | None, *,
                conditioning: Conditioning = Conditioning(), guidance: Guidance | None = None,
                shard: Shard = Shard()):
    """The valid (index, model, manifold) of models 0..want-1 (of `shard`'s batches only),
    model k the first accepted of its candidates (seed, k, 0..max_candidates-1), judged as
    `recad generate` judges them."""
    pipe = model_loader.pipeline(settings)
    sampling = sampling_of(settings, guidance=guidance)
    judge = Judge.of(sampling, conditioning)
    found, dropped, drawn = [], Counter(), 0
    starts = shard.starts(want, sampling.batch_size)  # progress is reported between batches
    if not starts:
        raise ValidationError(f"shard {shard} has no models: {want} models in batches of {sampling.batch_size} "
                              f"make {-(-want // sampling.batch_size)} batches, fewer than the {shard.of} shards")
    for done, first in enumerate(starts, 1):
        for outcome in pipe.generate(count=len(batch_indices(first, want, sampling.batch_size)), start=first,
                                     seed=seed, sampling=sampling, conditioning=conditioning, judge=judge):
            drawn += outcome.candidates
            dropped += outcome.dropped
            if outcome.verdict.accepted:
                found.append((outcome.index, outcome.verdict.model, outcome.verdict.checked.solid.manifold))
        if progress:
            progress(done / len(starts))
    if not found:
        reasons = ", ".join(f"{n} {r}" for r, n in dropped.most_common()) or "none sampled"
        why = f"; {judge.rule.why}" if judge.rule.why else ""
        raise ValidationError(f"no valid model in {drawn} candidates ({reasons}{why}); try another seed")
    return found, dropped


def boxes_of(objs: list) -> tuple[list[ExtrusionBox], Normalization]:
    """Normalized boxes of the empties (in order) and the map back to world units."""
    if not objs:
        raise ValidationError("no RECAD boxes: add some with Add Extrusion Box")
    specs = []
    for obj in objs:
        lo, hi = world_bounds(obj)
        specs.append({"min": lo.tolist(), "max": hi.tolist(), "direction": obj.recad.direction.lower(),
                      "op": obj.recad.op.lower()})
    try:
        return normalized_boxes(specs)
    except ValidationError as exc:
        raise ValidationError(f"{exc} (boxes in order: {', '.join(o.name for o in objs)})") from None


def _placed(model: CADModel, scale: float, offset) -> CADModel:
    return dataclasses.replace(model, normalization=Normalization(scale, tuple(float(x) for x in offset)))


def generate_random(context, settings: Settings, *, count: int, seed: int = defaults.SEED,
                    guidance: Guidance | None = None, extrusions: int | None = None, size: float = 2.0,
                    location=(0.0, 0.0, 0.0), replace: bool = True, progress: Progress | None = None,
                    shard: Shard = Shard()) -> Outcome:
    """`count` models from noise (those of `shard`) in a grid at `location`, each `size` across
    and in the place its index gives (one piece each unless the settings allow pieces): of the
    kinds `guidance` gives, else of `extrusions` extrusions, else as the training parts come."""
    if count < 1 or size <= 0:
        raise ValidationError("count must be at least 1 and size positive")
    conditioning = Conditioning(extrusions=extrusions) if guidance is None else Conditioning()
    found, dropped = _candidates(settings, count, seed, progress, conditioning=conditioning, guidance=guidance,
                                 shard=shard)
    replaced = remove_results(context.scene, "random") if replace else 0
    columns = math.ceil(math.sqrt(count))
    step = size * SPACING
    origin = np.asarray(location, float)
    out = Outcome(dropped=dropped, replaced=replaced)
    for k, model, manifold in found:
        where = origin + [step * (k % columns), -step * (k // columns), 0.0]
        out.results.append(add_result(context.scene, _placed(model, size / 2.0, where), manifold, "random",
                                      f"RECAD Model {k}"))
        out.indices.append(k)
    return out


def generate_from_boxes(context, settings: Settings, box_objects: list, *, count: int = defaults.COUNT,
                        seed: int = defaults.SEED, replace: bool = True, progress: Progress | None = None,
                        shard: Shard = Shard()) -> Outcome:
    """Sketches for the box empties (`count` variants, those of `shard`), each reaching all four
    sides of its box (and one piece when the union boxes hold together, unless the settings
    allow pieces); variant 0 fills the boxes, variant k stands k places beside them along +x."""
    (context.view_layer or context.scene.view_layers[0]).update()  # world matrices of boxes moved by scripts
    boxes, norm = boxes_of(box_objects)
    if count < 1:
        raise ValidationError("count must be at least 1")
    found, dropped = _candidates(settings, count, seed, progress,
                                 conditioning=Conditioning(boxes=tuple(boxes), normalization=norm), shard=shard)
    replaced = remove_results(context.scene, "boxes") if replace else 0
    out = Outcome(dropped=dropped, replaced=replaced)
    for k, model, manifold in found:
        shift = np.array([2.0 * norm.scale * SPACING * k, 0.0, 0.0])
        out.results.append(add_result(context.scene, _placed(model, norm.scale, np.add(norm.offset, shift)),
                                      manifold, "boxes", "RECAD Boxes Result" if k == 0 else f"RECAD Variant {k}"))
        out.indices.append(k)
    return out


def autocomplete(settings: Settings, result, *, seed: int = defaults.SEED,
                 progress: Progress | None = None) -> Outcome:
    """Keep the result's extrusions and add more (RePaint-style completion), in place; the
    completed part is one piece unless the settings allow pieces."""
    model = result_model(result)
    found, _ = _candidates(settings, 1, seed, progress, conditioning=Conditioning(complete=model))
    _, completed, manifold = found[0]
    update_result(result, completed, manifold)
    return Outcome(results=[result])


def _extrusion_target(extrusion_obj) -> tuple[object, CADModel, int]:
    """The extrusion's result, the result's model, and the extrusion's index in it."""
    result = extrusion_obj.parent
    if extrusion_obj.recad.role != "EXTRUSION" or result is None or result.recad.role != "RESULT":
        raise ValidationError(f"'{extrusion_obj.name}' is not an extrusion of a RECAD result")
    model = result_model(result)
    index = extrusion_obj.recad.order
    if not 0 <= index < len(model):
        raise ValidationError(f"'{extrusion_obj.name}' is extrusion {index}, but its result has {len(model)}")
    return result, model, index


def sketch_target(extrusion_obj) -> tuple[CADModel, int]:
    """The model of the extrusion's result and the extrusion's index in it (a ValidationError
    for an object that is not an extrusion of a result)."""
    _, model, index = _extrusion_target(extrusion_obj)
    return model, index


def prepare_sketch_edit(extrusion_obj, resolution: int):
    """Bring the extrusion's sketch image to the face's proportions with the longer side at
    `resolution` for painting (unpainted images are drawn afresh from the sketch's loops;
    painted ones are resampled) and pack it."""
    _, model, index = _extrusion_target(extrusion_obj)
    extrusion = model.extrusions[index]
    image = extrusion_obj.recad.sketch
    if image is None:
        raise ValidationError(f"'{extrusion_obj.name}' has no sketch image")
    size = face_size(extrusion.box, resolution)
    if tuple(image.size) != size:
        current = image_raster(image)
        untouched = np.array_equal(current, sketch_raster(extrusion.sketch, tuple(image.size)))
        write_raster(image, sketch_raster(extrusion.sketch, size) if untouched else resize(current, size))
    return image


def apply_sketch_edit(extrusion_obj) -> CADModel:
    """Contour-extract the painted image (of any proportions) and rebuild the extrusion and
    its result's Booleans. Nothing changes when the painted sketch is empty or the model
    would not be valid."""
    result, model, index = _extrusion_target(extrusion_obj)
    if extrusion_obj.recad.sketch is None:
        raise ValidationError(f"'{extrusion_obj.name}' has no sketch image")
    sketch, raster = painted_sketch(extrusion_obj.recad.sketch)
    edited_before = set(model.provenance.get("edited", []))
    edited = dataclasses.replace(model.with_sketch(index, sketch),
                                 provenance={**model.provenance, "edited": sorted(edited_before | {index})})
    checked = check_part(edited)
    if not checked.valid:
        raise ValidationError(f"the edited sketch gives no valid part ({checked.reason}, {checked.detail}); "
                              "the model is unchanged")
    update_result(result, edited, checked.solid.manifold)
    # the edit stays visible as painted: write back what was read, packed into the .blend
    write_raster(extrusion_obj.recad.sketch, raster)
    return edited


def interpolate(context, settings: Settings, a, b, *, extrusion: tuple[int, int] = (0, 0),
                frames: int = defaults.INTERPOLATE_FRAMES, replace: bool = True) -> Outcome:
    """Results beside A along its own +x (placed from A's world matrix, so they follow A
    wherever it was moved): the valid frames of A's sketch I morphing into B's sketch J
    (`interpolation.interpolate_models`, in the settings' sketch mode)."""
    made = interpolate_models(model_loader.pipeline(settings), result_model(a), result_model(b), frames=frames,
                              extrusion=extrusion, mode=Mode(settings.mode), names=(f"'{a.name}'", f"'{b.name}'"))
    built = [frame for frame in made if frame.buildable]
    dropped = Counter("empty sketch" if frame.model is None else frame.checked.reason
                      for frame in made if not frame.buildable)
    if not built:
        raise ValidationError(f"no interpolated sketch gives a valid solid ({dict(dropped)})")
    out = Outcome(dropped=dropped, replaced=remove_results(context.scene, "interpolate") if replace else 0)
    placed = a.matrix_world.copy()
    for frame in built:
        shift = 2.0 * frame.model.normalization.scale * SPACING * (frame.index + 1)
        made_result = add_result(context.scene, frame.model, frame.checked.solid.manifold, "interpolate",
                                 f"RECAD Interpolation {frame.index}")
        made_result.matrix_world = placed @ Matrix.Translation((shift, 0.0, 0.0))
        out.results.append(made_result)
    return out


def export_result(result, path: str | Path, fmt: str | None = None) -> Path:
    """Write the result's solid (rebuilt exactly from its model, placed by the object's world
    matrix) as a mesh (`formats.MESH_FORMATS`; by default the suffix's); the file must read
    back as a closed manifold."""
    path = Path(path)
    fmt = (fmt or path.suffix.lstrip(".")).lower()
    if fmt not in MESH_FORMATS:
        raise ValidationError(f"unknown mesh format {fmt!r}; choose one of {', '.join(MESH_FORMATS)}")
    checked = check_part(result_model(result), fmt=fmt, denormalize=True,
                         transform=np.array(result.matrix_world, dtype=float))
    if not checked.valid:
        raise ValidationError(f"'{result.name}' is not a valid part ({checked.reason}, {checked.detail})")
    write_atomic(path, checked.data)
    return path

