"""Painted sketches are saved with the .blend: a sketch image is packed into it, and a packed
image keeps what was painted on it since only when it is packed again, so every RECAD image
with unsaved strokes is packed just before Blender saves."""

from __future__ import annotations

import bpy

from .properties import TAG


@bpy.app.handlers.persistent
def pack_painted_sketches(*_args) -> None:
    for image in bpy.data.images:
        if image.get(TAG) and image.is_dirty:
            image.pack()


def register() -> None:
    bpy.app.handlers.save_pre.append(pack_painted_sketches)


def unregister() -> None:
    if pack_painted_sketches in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(pack_painted_sketches)
