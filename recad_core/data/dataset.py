"""Datasets: a directory tree of `*.recad.json` files, and what such a set holds.

Loading reports a file that cannot be read as a model and moves on, so one bad file in a
large import never stops a run (a bug in RECAD itself still surfaces). The statistics are the
ones that matter for learning this representation (how many extrusions, which ops and axes,
how many loops, how complex the 32x32 sketches are, how many solids are one piece), so an
import or a generator's output can be checked against a reference set.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import RecadFileError
from ..geometry.contours import extract_profiles
from ..geometry.pieces import one_piece
from ..part.boxes import ExtrusionBox
from ..part.curves import Circle, Profile
from ..part.model import CADModel
from ..part.recad_json import SUFFIX, load
from ..part.relations import relation_summary, relations
from ..part.sketch import Sketch

#: Face aspect bins (long side / short side): each bin holds values up to its upper edge.
ASPECT_BINS = (("1", 1.0), ("1-2", 2.0), ("2-4", 4.0), ("4-8", 8.0), (">8", float("inf")))
#: Sketch complexity bins: polygon vertices of all loops contour-extracted from the 32x32 raster.
COMPLEXITY_BINS = (("0", 0), ("1-4", 4), ("5-8", 8), ("9-16", 16), ("17-32", 32), ("33-64", 64),
                   (">64", float("inf")))
#: Relative slack on bin edges, so a face of 0.6 by 0.3 still counts as aspect 2.
EDGE_TOLERANCE = 1e-6


def iter_model_paths(root: str | Path) -> Iterator[Path]:
    """The `*.recad.json` files under `root` (recursively, sorted), or `root` itself if it is a file."""
    root = Path(root)
    if root.is_file():
        return iter([root])
    if not root.is_dir():
        raise RecadFileError(f"{root}: no such file or directory")
    return iter(sorted(p for p in root.rglob(f"*{SUFFIX}") if p.is_file()))


def _load(path: Path) -> CADModel | RecadFileError:
    try:
        return load(path)
    except RecadFileError as exc:
        return exc


def load_models(paths: Iterable[str | Path]) -> Iterator[tuple[Path, CADModel | RecadFileError]]:
    """(path, model) for each file, or (path, error) for one that cannot be read."""
    for path in paths:
        yield Path(path), _load(Path(path))


def _bin(value: float, bins) -> str:
    return next(label for label, edge in bins if value <= edge * (1.0 + EDGE_TOLERANCE))


def _counted(counter: Counter, keys: Iterable[str]) -> dict:
    """Counts and shares of `keys` (shares are None when nothing was counted)."""
    total = sum(counter[k] for k in keys)
    return {"counts": {k: counter[k] for k in keys},
            "shares": {k: counter[k] / total if total else None for k in keys}}


def _histogram(counter: Counter) -> dict[str, int]:
    return {str(k): counter[k] for k in sorted(counter)}


def _profiles(sketch: Sketch) -> tuple[list[Profile], bool]:
    """The sketch's profiles and whether they are its own vector ones (else contour-extracted
    from its finest raster, as the solid builder would)."""
    if sketch.profiles:
        return list(sketch.profiles), True
    return extract_profiles(sketch.finest_raster), False


def _complexity(sketch: Sketch) -> int:
    """Polygon vertices of the loops contour extraction finds in the 32x32 raster."""
    return sum(len(loop.curves) for p in extract_profiles(sketch.raster) for loop in p.loops())


def _face_aspect(box: ExtrusionBox) -> float:
    u0, u1, v0, v1 = box.face_bounds
    du, dv = u1 - u0, v1 - v0
    return max(du, dv) / min(du, dv)


def _piece_shares(pieces: Counter, key: str) -> dict:
    solids = pieces[key, True] + pieces[key, False]
    return {"solids": solids, "one_piece": pieces[key, True],
            "share": pieces[key, True] / solids if solids else None}


def dataset_stats(root: str | Path) -> dict:
    """Counts, shares and histograms over every readable model under `root` (JSON-ready).
    The one-piece shares build every solid; a model that does not build is counted apart.
    "relations" gives, in percent of the multi-extrusion models, those with a coaxial,
    centred or equal-size pair of boxes (`part.relations`)."""
    models, unreadable = 0, []
    per_model, ops, axes, loops_per_sketch = Counter(), Counter(), Counter(), Counter()
    circles, aspects, complexity, pieces = Counter(), Counter(), Counter(), Counter()
    holed, related = 0, []
    for path, item in load_models(iter_model_paths(root)):
        if isinstance(item, RecadFileError):
            unreadable.append({"path": str(path), "error": str(item)})
            continue
        models += 1
        per_model[len(item)] += 1
        one = one_piece(item)
        if one is not None:
            pieces["all", one] += 1
            if len(item) > 1:
                pieces["multi", one] += 1
        if len(item) > 1:
            related.append(relations(item))
        for ext in item.extrusions:
            ops[ext.box.op.value] += 1
            axes[ext.box.direction.value] += 1
            aspects[_bin(_face_aspect(ext.box), ASPECT_BINS)] += 1
            profiles, vector = _profiles(ext.sketch)
            loops = [loop for p in profiles for loop in p.loops()]
            loops_per_sketch[len(loops)] += 1
            holed += any(p.holes for p in profiles)
            for loop in loops:
                if not vector:
                    circles["unknown"] += 1
                elif len(loop.curves) == 1 and isinstance(loop.curves[0], Circle):
                    circles["circle"] += 1
                else:
                    circles["other"] += 1
            complexity[_bin(_complexity(ext.sketch), COMPLEXITY_BINS)] += 1
    known = circles["circle"] + circles["other"]
    return {
        "root": str(root),
        "models": models,
        "unreadable": unreadable,
        "extrusions": sum(ops.values()),
        "extrusions_per_model": _histogram(per_model),
        "ops": _counted(ops, ("union", "subtract")),
        "axes": _counted(axes, ("x", "y", "z")),
        "loops_per_sketch": _histogram(loops_per_sketch),
        "sketches_with_holes": {"count": holed, "share": holed / sum(ops.values()) if ops else None},
        "circular_loops": {"circle": circles["circle"], "other": circles["other"],
                           "unknown": circles["unknown"],
                           "share": circles["circle"] / known if known else None},
        "box_aspect": {label: aspects[label] for label, _ in ASPECT_BINS},
        "sketch_complexity": {label: complexity[label] for label, _ in COMPLEXITY_BINS},
        "one_piece": {**_piece_shares(pieces, "all"), "not_built": models - pieces["all", True] - pieces["all", False],
                      "multi_extrusion": _piece_shares(pieces, "multi")},
        "relations": relation_summary(related),
    }


def _pct(share: float | None) -> str:
    return "-" if share is None else f"{100.0 * share:.1f}%"


def _table(title: str, counts: dict[str, int]) -> list[str]:
    total = sum(counts.values())
    width = max([len(title) + 2] + [len(k) + 4 for k in counts])
    lines = [f"{title:<{width}}{'count':>8}{'share':>9}"]
    for key, n in counts.items():
        lines.append(f"  {key:<{width - 2}}{n:>8}{_pct(n / total if total else None):>9}")
    return lines + [""]


def format_stats(stats: dict) -> str:
    """`dataset_stats` as a plain-text report of small tables."""
    holes, circ, one = stats["sketches_with_holes"], stats["circular_loops"], stats["one_piece"]
    multi, rel = one["multi_extrusion"], stats["relations"]
    related = {k: "-" if v is None else f"{v:.1f}%" for k, v in rel.items()}  # already percent
    lines = [f"dataset: {stats['root']}",
             f"models: {stats['models']} readable, {len(stats['unreadable'])} unreadable",
             f"extrusions (one sketch each): {stats['extrusions']}",
             f"sketches with holes: {holes['count']} ({_pct(holes['share'])})",
             f"circular loops: {circ['circle']} of {circ['circle'] + circ['other']} vector loops "
             f"({_pct(circ['share'])}); {circ['unknown']} contour-extracted loops unknown",
             f"one-piece solids: {one['one_piece']} of {one['solids']} ({_pct(one['share'])}); "
             f"multi-extrusion {multi['one_piece']} of {multi['solids']} ({_pct(multi['share'])}); "
             f"{one['not_built']} models do not build",
             f"relations in {rel['multi_extrusion_models']} multi-extrusion models: "
             f"coaxial {related['coaxial']}, centred {related['centred']}, "
             f"equal size {related['equal_size']}, any {related['any']}",
             ""]
    lines += _table("extrusions per model", stats["extrusions_per_model"])
    lines += _table("ops", stats["ops"]["counts"])
    lines += _table("axes", stats["axes"]["counts"])
    lines += _table("loops per sketch", stats["loops_per_sketch"])
    lines += _table("box face aspect (long/short)", stats["box_aspect"])
    lines += _table("sketch vertices (32x32 contours)", stats["sketch_complexity"])
    if stats["unreadable"]:
        lines.append("unreadable files")
        lines += [f"  {u['error']}" for u in stats["unreadable"]]
    return "\n".join(lines).rstrip() + "\n"


#: Integer histograms are grouped into these bins for comparisons (label, low, high inclusive).
EXTRUSION_GROUPS = (("1", 1, 1), ("2", 2, 2), ("3", 3, 3), ("4", 4, 4), ("5+", 5, float("inf")))
LOOP_GROUPS = (("1", 1, 1), ("2", 2, 2), ("3", 3, 3), ("4", 4, 4), ("5-8", 5, 8), (">8", 9, float("inf")))


def _grouped(hist: dict[str, int], groups) -> dict[str, float | None]:
    total = sum(hist.values())
    return {label: (sum(n for k, n in hist.items() if lo <= int(k) <= hi) / total if total else None)
            for label, lo, hi in groups}


def _shares(counts: dict[str, int]) -> dict[str, float | None]:
    total = sum(counts.values())
    return {k: (n / total if total else None) for k, n in counts.items()}


def comparable_shares(stats: dict) -> dict[str, dict[str, float | None]]:
    """Every marginal of `dataset_stats` as shares per bin, ready to set beside another set's."""
    return {
        "extrusions per model": _grouped(stats["extrusions_per_model"], EXTRUSION_GROUPS),
        "ops": stats["ops"]["shares"],
        "axes": stats["axes"]["shares"],
        "loops per sketch": _grouped(stats["loops_per_sketch"], LOOP_GROUPS),
        "sketches": {"with holes": stats["sketches_with_holes"]["share"]},
        "loops": {"circular": stats["circular_loops"]["share"]},
        "one-piece solids": {"all": stats["one_piece"]["share"],
                             "multi-ext.": stats["one_piece"]["multi_extrusion"]["share"]},
        "box face aspect": _shares(stats["box_aspect"]),
        "sketch vertices": _shares(stats["sketch_complexity"]),
    }


def compare_stats(reference: dict, other: dict, tolerance: float = 0.10) -> dict:
    """Per-bin shares of two datasets' statistics, their absolute difference, and whether
    it stays within `tolerance` (absolute, the realism target for synthetic data)."""
    ref, oth = comparable_shares(reference), comparable_shares(other)
    rows = []
    for quantity, bins in ref.items():
        for label, a in bins.items():
            b = oth[quantity].get(label)
            diff = None if a is None or b is None else b - a
            rows.append({"quantity": quantity, "bin": label, "reference": a, "other": b, "difference": diff,
                         "within": diff is not None and abs(diff) <= tolerance})
    return {"reference": reference["root"], "other": other["root"], "tolerance": tolerance,
            "models": [reference["models"], other["models"]], "rows": rows,
            "all_within": all(r["within"] for r in rows if r["difference"] is not None)}


def format_comparison(comparison: dict) -> str:
    """`compare_stats` as one side-by-side table (shares in %, difference in points)."""
    ref_n, other_n = comparison["models"]
    lines = [f"reference: {comparison['reference']} ({ref_n} models)",
             f"other:     {comparison['other']} ({other_n} models)", "",
             f"{'quantity':<22}{'bin':<12}{'reference':>10}{'other':>10}{'diff':>8}"]
    for r in comparison["rows"]:
        diff = "-" if r["difference"] is None else f"{100 * r['difference']:+.1f}"
        flag = "" if r["within"] or r["difference"] is None else "  > tolerance"
        lines.append(f"{r['quantity']:<22}{r['bin']:<12}{_pct(r['reference']):>10}{_pct(r['other']):>10}{diff:>8}{flag}")
    verdict = "within" if comparison["all_within"] else "NOT within"
    lines.append(f"\nevery bin {verdict} {100 * comparison['tolerance']:.0f} points of the reference")
    return "\n".join(lines) + "\n"
