"""Mesh files from solids (trimesh writes every format), and the list of every file format a
part is written in: the meshes, and STEP (the B-rep, `step.py`). What makes an exported part
valid is `validity.py` (and, for STEP, `step.py`)."""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path

import numpy as np
import trimesh
from manifold3d import Manifold

from ..fileio import write_atomic
from ..part.model import Normalization

FORMATS = ("stl", "obj", "ply", "glb", "3mf")
#: The B-rep format, with true arcs and circles (needs the `step` extra).
STEP_FORMAT = "step"
#: What `recad mesh` and `recad generate` write: a mesh format or STEP.
EXPORT_FORMATS = (*FORMATS, STEP_FORMAT)
#: What trimesh's readers raise on bytes that are not a mesh of the format they were told
#: (truncated or foreign files): parsing, unpacking, decoding and zip errors.
MESH_READ_ERRORS = (ValueError, KeyError, IndexError, TypeError, struct.error, UnicodeDecodeError,
                    zipfile.BadZipFile, OSError)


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
