"""The `*.recad.json` file format (versioned).

    {"format": "recad", "version": 1, "id": "...",
     "normalization": {"scale": s, "offset": [x, y, z]},   # source = normalized * s + offset
     "provenance": {...},                                   # free-form: source, file, generator
     "extrusions": [{"box": {"min": [..], "max": [..], "direction": "z", "op": "union"},
                     "sketch": {"raster": {"shape": [32, 32], "bits": "<zlib+base64>"},
                                "raster_hi": {...},          # optional
                                "frame": [w, h],             # with profiles
                                "profiles": [{"outer": [curve, ...], "holes": [[curve, ...]]}]}}]}

Curves: {"type": "line", "points": [p0, p1]}, {"type": "arc", "points": [start, mid, end]},
{"type": "circle", "center": p, "radius": r}; points are in the sketch frame.
Writes are atomic (temporary file, then rename), so a killed run leaves no half file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import RecadFileError, ValidationError
from ..fileio import write_atomic
from .boxes import ExtrusionBox
from .model import CADModel, Extrusion, Normalization
from .sketch import Sketch

FORMAT = "recad"
VERSION = 1
SUFFIX = ".recad.json"


def model_to_dict(model: CADModel) -> dict:
    return {"format": FORMAT, "version": VERSION, "id": model.id,
            "normalization": model.normalization.to_dict(),
            "provenance": model.provenance,
            "extrusions": [{"box": e.box.to_dict(), "sketch": e.sketch.to_dict()} for e in model.extrusions]}


def model_from_dict(data: dict) -> CADModel:
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValidationError("not a RECAD model (missing \"format\": \"recad\")")
    version = data.get("version")
    if type(version) is not int or version != VERSION:
        raise ValidationError(f"unsupported recad.json version {version!r:.20} (this RECAD reads version {VERSION})")
    exts = data.get("extrusions")
    if not isinstance(exts, list):
        raise ValidationError("\"extrusions\" must be a list")
    extrusions = []
    for i, e in enumerate(exts):
        if not isinstance(e, dict) or not {"box", "sketch"} <= e.keys():
            raise ValidationError(f"extrusion {i} must be an object with a box and a sketch")
        try:
            extrusions.append(Extrusion(ExtrusionBox.from_dict(e["box"]), Sketch.from_dict(e["sketch"])))
        except ValidationError as exc:
            raise ValidationError(f"extrusion {i}: {exc}") from None
    norm = data.get("normalization", {})
    if not isinstance(norm, dict):
        raise ValidationError("\"normalization\" must be an object")
    provenance = data.get("provenance", {})
    if not isinstance(provenance, dict):
        raise ValidationError("\"provenance\" must be an object")
    model_id = data.get("id", "")
    if not isinstance(model_id, str):
        raise ValidationError(f"\"id\" must be a string, got {model_id!r:.40}")
    normalization = Normalization(norm.get("scale", 1.0), norm.get("offset", (0.0, 0.0, 0.0)))
    return CADModel(tuple(extrusions), normalization, provenance, model_id)


def dumps(model: CADModel) -> str:
    return json.dumps(model_to_dict(model), separators=(",", ":"))


def save(model: CADModel, path: str | os.PathLike) -> Path:
    path = Path(path)
    write_atomic(path, dumps(model))
    return path


def read_json(path: str | os.PathLike, what: str = ""):
    """A JSON file's data; a missing or unreadable file is a RecadFileError naming it
    (prefixed with `what`, e.g. "boxes file ")."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecadFileError(f"{what}{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecadFileError(f"{what}{path}: not readable JSON ({exc})") from None
    except RecursionError:
        raise RecadFileError(f"{what}{path}: not readable JSON (nested too deeply)") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise RecadFileError(f"{what}{path}: not readable JSON ({exc})") from None


def load(path: str | os.PathLike) -> CADModel:
    """Read a `*.recad.json`; every problem is a RecadFileError naming the file."""
    path = Path(path)
    data = read_json(path)
    try:
        model = model_from_dict(data)
    except ValidationError as exc:
        raise RecadFileError(f"{path}: {exc}") from None
    if not model.id:
        model = CADModel(model.extrusions, model.normalization, model.provenance, model_id(path))
    return model


def model_id(path: Path) -> str:
    name = Path(path).name
    return name[: -len(SUFFIX)] if name.endswith(SUFFIX) else Path(path).stem
