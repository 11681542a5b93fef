"""Mesh files from solids (trimesh writes every format), and the read-back check that makes
an exported model count as valid: the file must load again as a closed manifold."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import trimesh
from manifold3d import Manifold, Mesh

from .model import Normalization
from .recad_json import write_atomic

FORMATS = ("stl", "obj", "ply", "glb", "3mf")


def to_trimesh(solid: Manifold, normalization: Normalization | None = None) -> trimesh.Trimesh:
    """The solid as a trimesh; with a normalization, in source units."""
    mesh = solid.to_mesh()
    verts = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    if normalization is not None:
        verts = normalization.to_source(verts)
    return trimesh.Trimesh(verts, np.asarray(mesh.tri_verts, dtype=np.int64), process=False)


def encode_mesh(mesh: trimesh.Trimesh, fmt: str) -> bytes:
    """The file bytes of a mesh in one of FORMATS."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown mesh format {fmt!r}; choose one of {', '.join(FORMATS)}")
    data = mesh.export(file_type=fmt)
    return data.encode("utf-8") if isinstance(data, str) else data


def mesh_bytes(solid: Manifold, fmt: str, normalization: Normalization | None = None) -> bytes:
    return encode_mesh(to_trimesh(solid, normalization), fmt)


def export_mesh(solid: Manifold, path: str | Path, fmt: str | None = None,
                normalization: Normalization | None = None) -> Path:
    """Write the solid atomically; the format defaults to the file's suffix."""
    path = Path(path)
    fmt = fmt or path.suffix.lstrip(".").lower()
    write_atomic(path, mesh_bytes(solid, fmt, normalization))
    return path


def read_back_problem(data: bytes, fmt: str) -> str | None:
    """None when the exported bytes load as a closed manifold of positive volume, else why not."""
    try:
        mesh = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh")
    except Exception as exc:  # any reader error means the file is not usable
        return f"export unreadable: {type(exc).__name__}: {exc}"
    mesh.merge_vertices()  # STL stores triangle soup; weld coincident corners back
    if len(mesh.faces) == 0:
        return "export has no triangles"
    back = Manifold(Mesh(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32)))
    if back.status().name != "NoError" or back.is_empty() or back.volume() <= 0:
        return f"export not manifold ({back.status().name})"
    return None
