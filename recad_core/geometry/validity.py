"""What makes a part valid: the one check behind `recad mesh`, `recad generate`, the
benchmarks, `recad evaluate` and every Blender action that puts a part in the scene.

A part is valid when every Boolean step leaves a non-empty solid of positive volume
(`solid.build_solid`), its exported file reads back, and, once coincident vertices are
welded, every edge has exactly two faces of opposite orientation: a closed, consistently
wound 2-manifold, which is what trimesh's `is_watertight` / `is_winding_consistent`,
Blender's *Select Non-Manifold* and slicers check. manifold3d's own `Mesh` constructor
pairs the half-edges of an edge shared by four faces, so its status alone is not enough.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
import trimesh
from trimesh.exchange.stl import load_stl

from ..part.model import CADModel
from .mesh_export import MESH_READ_ERRORS, encode_mesh, to_trimesh
from .solid import LoopSource, Solid, build_solid

#: The mesh format a check exports through when the caller writes no mesh.
CHECK_FORMAT = "stl"


@dataclass(frozen=True, eq=False)
class Checked:
    """A part's verdict: the solid and the checked file bytes when valid, else a short
    reason (for counting, e.g. "non-manifold edges") and a detail saying where."""

    solid: Solid
    data: bytes | None = None
    mesh: trimesh.Trimesh | None = None
    reason: str | None = None
    detail: str = ""

    @property
    def valid(self) -> bool:
        return self.reason is None


def read_mesh(data: bytes, fmt: str) -> trimesh.Trimesh:
    """Mesh file bytes as a welded trimesh (STL stores triangle soup; coincident corners are
    welded back as every mesh tool does). Raises the readers' own errors.

    STL, the format every generated candidate is checked through, is read by trimesh's STL
    reader straight into a processed (welded) Trimesh: the same arrays `trimesh.load` gives,
    without the scene it wraps them in and unwraps (a third of a check's time)."""
    if fmt == "stl":
        return trimesh.Trimesh(**load_stl(io.BytesIO(data)))
    mesh = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh")
    mesh.merge_vertices()
    return mesh


def _where(mesh: trimesh.Trimesh, edges: np.ndarray) -> str:
    point = mesh.vertices[edges[0]].mean(axis=0)
    return "near (" + ", ".join(f"{c:.4g}" for c in point) + ")"


def _edge_keys(edges: np.ndarray, vertices: int) -> np.ndarray:
    """One int64 per (a, b) vertex pair, equal exactly when the pairs are (a sort of numbers is
    several times as fast as numpy's unique over rows)."""
    return edges[:, 0].astype(np.int64) * vertices + edges[:, 1]


def manifold_problem(mesh: trimesh.Trimesh) -> tuple[str, str] | None:
    """None when every edge of the welded mesh has exactly two faces of opposite
    orientation, else (reason, detail)."""
    if len(mesh.faces) == 0:
        return "export has no triangles", ""
    directed = mesh.edges  # (3F, 2) half-edges, face by face
    undirected = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(_edge_keys(undirected, len(mesh.vertices)), return_inverse=True,
                                   return_counts=True)
    bad = counts[inverse] != 2
    if bad.any():
        faces_per_edge = sorted({int(c) for c in counts if c != 2})
        n = int(np.count_nonzero(counts != 2))
        return ("non-manifold edges",
                f"{n} edges with {'/'.join(map(str, faces_per_edge))} faces, first {_where(mesh, undirected[bad])}")
    # two faces per edge: they are consistently wound when the half-edges run opposite ways
    _, inverse, counts = np.unique(_edge_keys(directed, len(mesh.vertices)), return_inverse=True,
                                   return_counts=True)
    repeated = counts[inverse] != 1
    if repeated.any():
        n = int(np.count_nonzero(counts != 1))
        return "inconsistent winding", f"{n} edges, first {_where(mesh, directed[repeated])}"
    return None


def read_back(data: bytes, fmt: str) -> tuple[trimesh.Trimesh | None, tuple[str, str] | None]:
    """(the welded mesh, None) when mesh file bytes load as a closed, consistently wound
    2-manifold of positive volume, else (None, (reason, detail))."""
    try:
        mesh = read_mesh(data, fmt)
    except MESH_READ_ERRORS as exc:
        return None, ("export unreadable", f"{fmt}: {type(exc).__name__}: {exc}")
    problem = manifold_problem(mesh)
    if problem is None and mesh.volume <= 0:
        problem = ("export not positive", f"{fmt} volume {mesh.volume:.3g}")
    return (None, problem) if problem else (mesh, None)


def check_part(model: CADModel, *, fmt: str = CHECK_FORMAT, denormalize: bool = False,
               transform: np.ndarray | None = None, source: LoopSource = LoopSource.AUTO,
               solid: Solid | None = None) -> Checked:
    """Build the model (unless `solid` is its `build_solid(model, source)` already), export it
    as `fmt` (in source units with `denormalize`, then moved by a 4x4 `transform`, e.g. a
    Blender object's world matrix) and check what reads back."""
    solid = solid if solid is not None else build_solid(model, source)
    if not solid.valid:
        return Checked(solid, reason=solid.reason, detail=solid.detail)
    mesh = to_trimesh(solid.manifold, model.normalization if denormalize else None)
    if transform is not None:
        mesh.apply_transform(np.asarray(transform, dtype=np.float64))
    data = encode_mesh(mesh, fmt)
    back, problem = read_back(data, fmt)
    if problem:
        return Checked(solid, reason=problem[0], detail=problem[1])
    return Checked(solid, data=data, mesh=back)
