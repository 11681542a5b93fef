"""Mesh files from solids: trimesh writes every mesh format of `formats.MESH_FORMATS`. What
makes an exported part valid is `validity.py` (and, for STEP, `step.py`)."""

from __future__ import annotations

import struct
import zipfile

import numpy as np
import trimesh
from manifold3d import Manifold

from ..part.model import Normalization
from .formats import MESH_FORMATS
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
    """The file bytes of a mesh in one of `formats.MESH_FORMATS`."""
    if fmt not in MESH_FORMATS:
        raise ValueError(f"unknown mesh format {fmt!r}; choose one of {', '.join(MESH_FORMATS)}")
    data = mesh.export(file_type=fmt)
    return data.encode("utf-8") if isinstance(data, str) else data

