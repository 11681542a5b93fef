"""Generation options as values: how to sample (`Sampling`) and what to condition on
(`Conditioning`), each frozen, checked when made, and round-tripped through plain JSON
(`to_dict` / `from_dict`) so a run can record them and a resumed run compare them.

Light on purpose (no torch): the command line and the Blender preferences build these
before the pipeline loads.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import Enum

from . import defaults
from .errors import ValidationError
from .part.boxes import Direction, ExtrusionBox, Op
from .part.model import CADModel, Normalization, check_first_union
from .part.recad_json import model_from_dict, model_to_dict

#: The (direction, op) of each extrusion, e.g. ((Direction.Z, Op.UNION), (Direction.X, Op.SUBTRACT)).
Guidance = tuple[tuple[Direction, Op], ...]


class Sampler(str, Enum):
    """The sampler that runs the reverse process (`schedulers.make`; each is diffusers'
    scheduler of that name, step for step)."""

    PNDM = "pndm"
    DDPM = "ddpm"
    DDIM = "ddim"
    DPMSOLVER = "dpmsolver++"  # multistep, the data-prediction ODE solver

    def __str__(self) -> str:
        return self.value


class Mode(str, Enum):
    """Where a sampled sketch's curves come from: the nearest training sketch's vector loops
    (retrieval), or the contours of the VAE-decoded raster (contour)."""

    RETRIEVAL = "retrieval"
    CONTOUR = "contour"

    def __str__(self) -> str:
        return self.value


def _enum(kind: type[Enum], value, what: str):
    try:
        return kind(value)
    except ValueError:
        raise ValidationError(f"unknown {what} {value!r}; choose one of {', '.join(k.value for k in kind)}") from None


def _positive(value, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValidationError(f"{what} must be a positive integer, got {value!r}")
    return value


def parse_guidance(text: str) -> Guidance:
    """'z:union,z:subtract,x:union' -> ((z, union), (z, subtract), (x, union))."""
    out = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        try:
            d, o = item.split(":")
            out.append((Direction(d.strip().lower()), Op(o.strip().lower())))
        except ValueError:
            raise ValidationError(f"guidance item {item!r} is not direction:op (e.g. z:union)") from None
    return _checked_guidance(out)


def _checked_guidance(items) -> Guidance:
    """Guidance gives the kinds, not the order (the sampled unions come first), so it needs a
    union somewhere for the part to have a first one."""
    guidance = tuple((Direction(d), Op(o)) for d, o in items)
    if not guidance:
        raise ValidationError("guidance is empty")
    if all(o is Op.SUBTRACT for _, o in guidance):
        raise ValidationError("guidance needs at least one union")
    return guidance


def guidance_text(guidance: Guidance) -> str:
    return ",".join(f"{d.value}:{o.value}" for d, o in guidance)


@dataclass(frozen=True)
class Sampling:
    """How models are sampled. `guidance` fixes the number and kinds of the extrusions;
    `device` is where the networks run (a pipeline is loaded there). A candidate that falls
    into pieces is drawn again (`pieces.PieceRule`) unless `allow_pieces`, up to
    `max_candidates` per model. `connect` (0 to 1) is how far each box sampling step pulls
    union boxes that do not touch towards each other (`connect.pull_together`); above 0, a
    part in pieces also takes other near sketches that join it (`connect.hold_together`;
    in contour mode, the decoded rasters of near training latents), and with `allow_pieces`
    leaves out the sampled extrusions that keep it in pieces. `align` (0 to 1) is how far
    a sampled box's centre may be from a larger box's axis to be moved onto it
    (`align.align_axes`; 0: never). `steps` are the sketch stage's, `box_steps` the box
    stage's (a layout's given boxes are not sampled)."""

    steps: int = defaults.STEPS
    box_steps: int = defaults.BOX_STEPS
    sampler: Sampler = Sampler(defaults.SAMPLER)
    mode: Mode = Mode(defaults.MODE)
    guidance: Guidance | None = None
    batch_size: int = defaults.BATCH_SIZE
    device: str = defaults.DEVICE
    allow_pieces: bool = defaults.ALLOW_PIECES
    max_candidates: int = defaults.MAX_CANDIDATES
    connect: float = defaults.CONNECT
    align: float = defaults.ALIGN

    def __post_init__(self) -> None:
        _positive(self.steps, "the number of sampling steps")
        _positive(self.box_steps, "the number of box sampling steps")
        _positive(self.batch_size, "the batch size")
        _positive(self.max_candidates, "the number of candidates per model")
        if isinstance(self.connect, bool) or not isinstance(self.connect, (int, float)) or not 0 <= self.connect <= 1:
            raise ValidationError(f"the connect strength must be a number from 0 to 1, got {self.connect!r}")
        object.__setattr__(self, "connect", float(self.connect))
        if isinstance(self.align, bool) or not isinstance(self.align, (int, float)) or not 0 <= self.align <= 1:
            raise ValidationError(f"the align radius must be a number from 0 to 1, got {self.align!r}")
        object.__setattr__(self, "align", float(self.align))
        if not isinstance(self.allow_pieces, bool):
            raise ValidationError(f"allow_pieces must be true or false, got {self.allow_pieces!r}")
        object.__setattr__(self, "sampler", _enum(Sampler, self.sampler, "sampler"))
        object.__setattr__(self, "mode", _enum(Mode, self.mode, "sketch mode"))
        if self.guidance is not None:
            object.__setattr__(self, "guidance", _checked_guidance(self.guidance))
        if not isinstance(self.device, str) or not self.device:
            raise ValidationError(f"device must be a name like cpu or cuda, got {self.device!r}")

    def to_dict(self) -> dict:
        """Every field as plain JSON (enums by value, guidance as `guidance_text`)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return {**values, "sampler": self.sampler.value, "mode": self.mode.value,
                "guidance": guidance_text(self.guidance) if self.guidance else None}

    @classmethod
    def from_dict(cls, data: dict) -> "Sampling":
        """The options `to_dict` wrote (keys that are not fields are ignored, missing fields
        take their defaults); bad values are a ValidationError."""
        if not isinstance(data, dict):
            raise ValidationError(f"sampling options must be an object, got {type(data).__name__}")
        values = {f.name: data[f.name] for f in fields(cls) if f.name in data}
        guidance = values.get("guidance")
        if guidance is not None and not isinstance(guidance, str):
            raise ValidationError(f"guidance must be text like z:union,x:subtract, got {guidance!r}")
        return cls(**{**values, "guidance": parse_guidance(guidance) if guidance else None})


def sampling_of(source: object, **given) -> Sampling:
    """The Sampling of the fields `source` holds as attributes (parsed command-line options,
    the Blender settings); fields it lacks take their defaults, `given` overrides."""
    held = {f.name: getattr(source, f.name) for f in fields(Sampling) if hasattr(source, f.name)}
    return Sampling(**{**held, **given})


@dataclass(frozen=True)
class Conditioning:
    """What the sampled models must contain: `boxes` (normalized, with the `normalization`
    back to the user's units: only sketches are sampled), a partial model to `complete`
    (its extrusions are kept and more are added, in its units), or only the number of
    `extrusions`. At most one of the three; none is unconditional generation."""

    boxes: tuple[ExtrusionBox, ...] | None = None
    normalization: Normalization | None = None
    complete: CADModel | None = None
    extrusions: int | None = None

    def __post_init__(self) -> None:
        given = [name for name in ("boxes", "complete", "extrusions") if getattr(self, name) is not None]
        if len(given) > 1:
            raise ValidationError(f"condition on one of boxes, a partial model or a number of extrusions, "
                                  f"not {' and '.join(given)}")
        if self.boxes is not None:
            boxes = tuple(self.boxes)
            if not all(isinstance(b, ExtrusionBox) for b in boxes):
                raise ValidationError("boxes must be ExtrusionBox values")
            check_first_union([b.op for b in boxes], "box")
            object.__setattr__(self, "boxes", boxes)
        if self.extrusions is not None:
            _positive(self.extrusions, "the number of extrusions")
        if self.complete is not None:
            if not isinstance(self.complete, CADModel):
                raise ValidationError("the partial model must be a CADModel")
            if self.normalization is None:  # a completion stays in the partial model's units
                object.__setattr__(self, "normalization", self.complete.normalization)

    @property
    def denormalize(self) -> bool:
        """Meshes go out in source units when there are user units to go back to."""
        return self.normalization is not None

    def to_dict(self) -> dict:
        return {"boxes": [b.to_dict() for b in self.boxes] if self.boxes is not None else None,
                "normalization": self.normalization.to_dict() if self.normalization is not None else None,
                "complete": model_to_dict(self.complete) if self.complete is not None else None,
                "extrusions": self.extrusions}

    @classmethod
    def from_dict(cls, data: dict) -> "Conditioning":
        """The conditioning `to_dict` wrote; bad values are a ValidationError."""
        if not isinstance(data, dict):
            raise ValidationError(f"conditioning must be an object, got {type(data).__name__}")
        boxes, norm, complete = data.get("boxes"), data.get("normalization"), data.get("complete")
        if boxes is not None and not isinstance(boxes, list):
            raise ValidationError(f"boxes must be a list, got {type(boxes).__name__}")
        if norm is not None and not isinstance(norm, dict):
            raise ValidationError(f"normalization must be an object, got {type(norm).__name__}")
        return cls(boxes=tuple(map(ExtrusionBox.from_dict, boxes)) if boxes is not None else None,
                   normalization=Normalization(norm.get("scale"), norm.get("offset")) if norm is not None else None,
                   complete=model_from_dict(complete) if complete is not None else None,
                   extrusions=data.get("extrusions"))
