"""Cube empties as extrusion boxes (light: no geometry core, so the panel can use it). A box empty spans -size..size (its display size) in its
own space; its world bounds are the box. Boxes are axis-aligned, so a rotated empty is an
error, never silently replaced by its bounding box."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..recad_core.errors import ValidationError

#: Off-diagonal entries of the world matrix below this fraction of its largest entry are rounding.
ROTATION_TOLERANCE = 1e-6


def is_box(obj) -> bool:
    return obj is not None and obj.type == "EMPTY" and obj.recad.role == "BOX"


def world_bounds(obj) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of the empty's cube in world space; ValidationError if it is rotated or flat."""
    m = np.array(obj.matrix_world, dtype=float)
    linear = m[:3, :3]
    off = linear - np.diag(np.diag(linear))
    scale = np.abs(linear).max()
    if scale == 0 or np.abs(off).max() > ROTATION_TOLERANCE * scale:
        raise ValidationError(f"box '{obj.name}' is rotated (or sheared); RECAD boxes are axis-aligned: "
                              "clear its rotation (Alt+R) and size it with scale")
    half = np.abs(np.diag(linear)) * obj.empty_display_size
    if (half <= 0).any():
        axis = "xyz"[int(np.argmin(half))]
        raise ValidationError(f"box '{obj.name}' has no size along {axis}")
    return m[:3, 3] - half, m[:3, 3] + half


def scene_boxes(context, selected_only: bool) -> list:
    """The box empties (selected ones, or all in the scene) in Boolean order."""
    objs = context.selected_objects if selected_only else context.scene.objects
    return sorted((o for o in objs if is_box(o)), key=lambda o: (o.recad.order, o.name))


def add_box_empty(context, location, size, direction: str, op: str):
    """A new box empty at `location` with full edge lengths `size`, last in Boolean order."""
    if min(size) <= 0:
        raise ValidationError(f"box size must be positive along every axis, got {tuple(size)}")
    existing = [o.recad.order for o in context.scene.objects if is_box(o)]
    obj = bpy.data.objects.new("RECAD Box", None)
    obj.empty_display_type = "CUBE"
    obj.empty_display_size = 1.0
    # matrix_world, not location/scale: those reach matrix_world only at the next depsgraph update
    obj.matrix_world = Matrix.LocRotScale(Vector(location), None, Vector([s / 2.0 for s in size]))
    obj.recad.role = "BOX"
    obj.recad.direction = direction
    obj.recad.op = op
    obj.recad.order = max(existing, default=-1) + 1
    (context.collection or context.scene.collection).objects.link(obj)
    return obj
