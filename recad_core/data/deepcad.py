"""DeepCAD `cad_json` -> CADModel, following DeepCAD's own reading of its files (cadlib):

* curve coordinates are in the sketch plane's local frame; world = origin + x * x_axis +
  y * y_axis, and the extrusion runs along the plane's z_axis (its normal);
* an arc is the counter-clockwise sweep of `reference_vector` from `start_angle` to
  `end_angle` about `center_point`;
* OneSide extrudes `extent_one` along the normal (it may be negative); Symmetric extrudes
  `extent_one` to both sides; TwoSides extrudes `extent_one` along and `extent_two`
  against the normal;
* NewBody and Join add material, Cut removes it; Intersect has no RECAD op (skipped);
  an extrude with several profiles of one NewBody acts as NewBody + Joins;
* extrudes with an empty `profiles` list are dropped, as DeepCAD drops them.

Differences that come from RECAD's representation: all profiles of one sketch in one
extrude form one extrusion box (the sketch holds several regions); a sketch plane must be
axis-aligned; the model is normalized uniformly so the union boxes fill [-1, 1]^3 along
their longest side; cut boxes reaching outside that are clipped to it (their profiles,
when clipped across the face, become polygons).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from ..errors import FieldError, ImportSkip, RecadFileError, ValidationError
from ..fields import Field
from ..fileio import write_atomic
from ..part import recad_json
from ..part.boxes import Direction, Op
from ..part.curves import Arc, Circle, Curve, Line, Loop, Profile, profiles_bounds
from ..part.model import CADModel
from .normalize import SourceExtrusion
from .source_models import AXIS_ALIGNED_DOT, chain_loop, imported_model

_OPS = {"NewBodyFeatureOperation": Op.UNION, "JoinFeatureOperation": Op.UNION, "CutFeatureOperation": Op.SUBTRACT}
_EXTENTS = ("OneSideFeatureExtentType", "SymmetricFeatureExtentType", "TwoSidesFeatureExtentType")


def _vec(d: Field, n: int = 3) -> np.ndarray:
    return np.array([d[k].number() for k in "xyz"[:n]], dtype=np.float64)


class _Plane:
    """An axis-aligned sketch plane: maps local (x, y) to RECAD (u, v) of its direction."""

    def __init__(self, transform: Field) -> None:
        normal = _vec(transform["z_axis"])
        length = float(np.linalg.norm(normal))
        if not (math.isfinite(length) and length > 0):
            raise transform["z_axis"].error(f"the plane normal must be a non-zero vector, got {normal.tolist()}")
        normal = normal / length
        axis = int(np.argmax(np.abs(normal)))
        if abs(normal[axis]) < AXIS_ALIGNED_DOT:
            raise ImportSkip("non-axis-aligned sketch plane", f"normal {normal.round(4).tolist()}")
        self.direction = Direction("xyz"[axis])
        self.sign = 1.0 if normal[axis] > 0 else -1.0
        self.origin = _vec(transform["origin"])
        self.offset = float(self.origin[axis])
        u, v, _ = self.direction.frame
        x_axis, y_axis = _vec(transform["x_axis"]), _vec(transform["y_axis"])
        # 2x2 linear part of local (x, y) -> world (u, v), plus the origin's (u, v)
        self.linear = np.array([[x_axis[u], y_axis[u]], [x_axis[v], y_axis[v]]])
        self.shift = self.origin[[u, v]]

    def uv(self, local: np.ndarray) -> tuple[float, float]:
        p = self.linear @ local + self.shift
        return (float(p[0]), float(p[1]))


def _curve(c: Field, plane: _Plane) -> Curve | None:
    """One DeepCAD curve in world (u, v); None for a zero-length line."""
    kind = c["type"].text()
    if kind == "Line3D":
        a, b = plane.uv(_vec(c["start_point"], 2)), plane.uv(_vec(c["end_point"], 2))
        return None if a == b else Line(a, b)
    if kind == "Circle3D":
        return Circle(plane.uv(_vec(c["center_point"], 2)), c["radius"].number())
    if kind == "Arc3D":
        a, b = plane.uv(_vec(c["start_point"], 2)), plane.uv(_vec(c["end_point"], 2))
        mid_angle = (c["start_angle"].number() + c["end_angle"].number()) / 2.0
        rot = np.array([[math.cos(mid_angle), -math.sin(mid_angle)], [math.sin(mid_angle), math.cos(mid_angle)]])
        m = _vec(c["center_point"], 2) + c["radius"].number() * (rot @ _vec(c["reference_vector"], 2))
        mid = plane.uv(m)
        if not all(map(math.isfinite, mid)):
            raise ValidationError(f"{c.path}: the arc's mid point is not finite")
        try:
            return Arc(a, mid, b)
        except ValidationError:  # a flat arc (radius far beyond its chord) is a line
            return Line(a, b)
    raise ImportSkip("unsupported curve type", kind)


def _profile(entity: Field, plane: _Plane) -> Profile:
    loops = []
    for loop in entity.get("loops", []):
        curves = [c for c in (_curve(raw, plane) for raw in loop["profile_curves"]) if c is not None]
        if curves:
            loops.append((loop.get("is_outer", False).flag(), chain_loop(curves)))
    if not loops:
        raise ImportSkip("empty sketch profile")

    def extent(lp: Loop) -> float:  # in Python floats: a side beyond the float range is inf, no warning
        lo, hi = profiles_bounds([Profile(lp)])
        return math.prod(float(b) - float(a) for a, b in zip(lo, hi))

    # the outer loop is the flagged one; with none or several flagged, the largest one
    outers = [lp for flag, lp in loops if flag] or [lp for _, lp in loops]
    outer = max(outers, key=extent)
    return Profile(outer, tuple(lp for _, lp in loops if lp is not outer))


def _distance(extent: Field) -> float:
    return extent["distance"]["value"].number()


def _height_range(entity: Field, plane: _Plane) -> tuple[float, float]:
    kind = entity["extent_type"].text()
    if kind not in _EXTENTS:
        raise ImportSkip("unsupported extent type", kind)
    d1 = _distance(entity["extent_one"])
    c, s = plane.offset, plane.sign
    if kind == "OneSideFeatureExtentType":
        ends = [c, c + s * d1]
    elif kind == "SymmetricFeatureExtentType":
        ends = [c - abs(d1), c + abs(d1)]
    else:
        ends = [c, c + s * d1, c - s * _distance(entity["extent_two"])]
    return min(ends), max(ends)


def _extrusions_of(entities: Field, entity: Field) -> list[SourceExtrusion]:
    start = entity.get("start_extent", {}).get("type").value
    if start != "ProfilePlaneStartDefinition":
        raise ImportSkip("unsupported start extent", str(start)[:60])
    operation = entity["operation"].text()
    if operation not in _OPS:
        name = operation.replace("FeatureOperation", "").lower()
        raise ImportSkip(f"unsupported operation: {name[:40]}")
    by_sketch: dict[str, list[Profile]] = {}
    planes: dict[str, _Plane] = {}
    seen = set()
    for ref in entity["profiles"]:
        name, key = ref["sketch"].text(), ref["profile"].text()
        if (name, key) in seen:  # a few files list a profile twice
            continue
        seen.add((name, key))
        sketch = entities[name]
        if name not in planes:
            planes[name] = _Plane(sketch["transform"])
        by_sketch.setdefault(name, []).append(_profile(sketch["profiles"][key], planes[name]))
    return [SourceExtrusion(planes[k].direction, _OPS[operation], tuple(profs), _height_range(entity, planes[k]))
            for k, profs in by_sketch.items()]


def import_model(data, model_id: str = "", source_name: str = "") -> CADModel:
    """One DeepCAD file's parsed JSON as a CADModel; ImportSkip says why it cannot be one
    ("malformed file" with the field's path when a value is missing or of the wrong type)."""
    root = Field(data)
    raws: list[SourceExtrusion] = []
    dropped = 0
    try:
        stored_bounding_box(data)  # checked here so that the importer's box check can rely on it
        entities = root["entities"]
        for item in root["sequence"]:
            if item.get("type").value != "ExtrudeFeature":
                continue
            entity = entities[item["entity"].text()]
            if not entity.get("profiles").value:
                dropped += 1
                continue
            raws.extend(_extrusions_of(entities, entity))
    except FieldError as exc:
        raise ImportSkip("malformed file", str(exc)) from None
    except ValidationError as exc:
        raise ImportSkip("invalid sketch geometry", str(exc)) from None
    provenance = {"source": "deepcad", "file": source_name}
    if dropped:
        provenance["dropped_empty_extrudes"] = dropped
    return imported_model(raws, provenance, model_id)


def stored_bounding_box(data) -> tuple[np.ndarray, np.ndarray]:
    """The file's `properties.bounding_box` corners; FieldError when it has none."""
    bb = Field(data)["properties"]["bounding_box"]
    return _vec(bb["min_point"]), _vec(bb["max_point"])


def _source_files(src: Path) -> list[Path]:
    if src.is_file():
        return [src]
    if not src.is_dir():
        raise FileNotFoundError(f"{src}: no such file or directory")
    return sorted(p for p in src.rglob("*.json") if p.is_file() and not p.name.endswith(recad_json.SUFFIX))


def _split_lookup(split: Path | None) -> dict[str, str] | None:
    """id -> split name from DeepCAD's `{"train": [ids], ...}`; RecadFileError when it is not that."""
    if split is None:
        return None
    table = recad_json.read_json(split, "split file ")
    if not isinstance(table, dict):
        raise RecadFileError(f"split file {split}: expected an object of id lists, like {{\"train\": [...]}}")
    lookup = {}
    for name, ids in table.items():
        if not isinstance(ids, list) or not all(isinstance(i, str) for i in ids):
            raise RecadFileError(f"split file {split}: {name!r} must be a list of id strings")
        lookup.update(dict.fromkeys(ids, name))
    return lookup


def import_deepcad(src: Path, out: Path, split: Path | None = None, *, check_bbox: bool = True,
                   progress: bool = False) -> dict:
    """Import every DeepCAD JSON below src into out/<rel>/<id>.recad.json and write
    out/import_report.json (counts, skip reasons, and the bounding-box check)."""
    from ..geometry.solid import build_solid

    src, out = Path(src), Path(out)
    files = _source_files(src)
    splits = _split_lookup(split)
    skipped: Counter = Counter()
    skipped_files, bbox_failures = [], []
    per_split: Counter = Counter()
    checked = inside = equal = 0
    iterator = files
    if progress:
        from tqdm import tqdm
        iterator = tqdm(files, desc="import", unit="file")
    for path in iterator:
        rel = path.relative_to(src).with_suffix("") if path != src else Path(path.stem)
        try:
            try:
                data = recad_json.read_json(path)
            except RecadFileError as exc:
                raise ImportSkip("unreadable file", str(exc)) from None
            subset = None
            if splits is not None:
                subset = splits.get(rel.as_posix(), splits.get(path.stem))
                if subset is None:
                    raise ImportSkip("not in split file")
            model = import_model(data, path.stem, path.name)
        except ImportSkip as skip:
            skipped[skip.reason] += 1
            skipped_files.append({"file": str(rel), "reason": skip.reason, "detail": skip.detail})
            continue
        target = out / subset / rel if subset else out / rel
        recad_json.save(model, target.with_name(target.name + recad_json.SUFFIX))
        per_split[subset or "all"] += 1
        if check_bbox:
            checked += 1
            verdict = bbox_verdict(model, data, build_solid)
            inside += verdict["inside"]
            equal += verdict["equal"]
            if not verdict["equal"]:
                bbox_failures.append({"file": str(rel), **verdict})
    report = {"total": len(files), "imported": sum(per_split.values()), "skipped": dict(skipped),
              "skipped_files": skipped_files}
    if splits is not None:
        report["splits"] = dict(per_split)
    if check_bbox:
        report["bbox_check"] = {"checked": checked, "inside": inside, "equal": equal,
                                "inside_rate": inside / checked if checked else None,
                                "equal_rate": equal / checked if checked else None,
                                "tolerance": "1e-3 of the stored box's largest side",
                                "not_equal": bbox_failures}
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "import_report.json", json.dumps(report, indent=1))
    return report


def bbox_verdict(model: CADModel, data: dict, build) -> dict:
    """Compare the rebuilt solid's box, in source units, with the file's stored one."""
    solid = build(model)
    if not solid.valid:
        return {"inside": False, "equal": False, "why": f"rebuild invalid: {solid.reason} ({solid.detail})"}
    lo_s, hi_s = stored_bounding_box(data)
    b = solid.manifold.bounding_box()
    lo = model.normalization.to_source(np.array(b[:3]))
    hi = model.normalization.to_source(np.array(b[3:]))
    tol = 1e-3 * float((hi_s - lo_s).max())
    is_inside = bool((lo >= lo_s - tol).all() and (hi <= hi_s + tol).all())
    is_equal = bool(is_inside and (np.abs(lo - lo_s) <= tol).all() and (np.abs(hi - hi_s) <= tol).all())
    out = {"inside": is_inside, "equal": is_equal}
    if not is_equal:
        out["why"] = f"rebuilt {_corners(lo, hi)} vs stored {_corners(lo_s, hi_s)}"
    return out


def _corners(lo: np.ndarray, hi: np.ndarray) -> str:
    return "..".join("[" + ", ".join(f"{float(x):.6g}" for x in p) + "]" for p in (lo, hi))
