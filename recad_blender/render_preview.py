"""A preview picture of results with Blender's Workbench engine (it renders headless in about
a second); the temporary camera goes away afterwards and the scene's render settings are
restored."""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

#: The camera looks from this direction (front-right, above), orthographically.
VIEW = Vector((1.0, -1.4, 1.1)).normalized()
#: What Blender's GPU context prints for every render on a machine without a display: the
#: picture is drawn all the same, so a user should not read it as a failure.
EGL_NOISE = re.compile(rb"^EGL Error \(0x3009\): EGL_BAD_MATCH[^\n]*\n?", re.MULTILINE)


@contextlib.contextmanager
def _without_egl_noise():
    """Blender's C code writes to file descriptor 2, not to sys.stderr, so the filter sits on
    the descriptor: what is written there meanwhile goes through a temporary file and back,
    less the EGL lines."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            rest = EGL_NOISE.sub(b"", caught.read())
            if rest:
                os.write(2, rest)


def _corners(objects) -> np.ndarray:
    """World-space corners of the objects' bounding boxes, (8 * len(objects), 3)."""
    return np.array([np.array(o.matrix_world) @ np.append(c, 1.0) for o in objects
                     for c in np.array(o.bound_box)])[:, :3]


def render(objects, path: str | Path, resolution: int = 512, *, textured: bool = False) -> Path:
    """Render `objects` (framed together) to a PNG at `path`; `textured` shows image
    textures (a sketch canvas) instead of material colours."""
    if not objects:
        raise ValueError("nothing to render")
    scene = bpy.context.scene
    (bpy.context.view_layer or scene.view_layers[0]).update()
    corners = _corners(objects)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    centre, radius = Vector((lo + hi) / 2.0), float(np.linalg.norm(hi - lo)) / 2.0 or 1.0
    rotation = (-VIEW).to_track_quat("-Z", "Y")
    in_view = (corners - np.array(centre)) @ np.array(rotation.to_matrix())  # camera x, y, z per corner
    cam_data = bpy.data.cameras.new("RECAD preview")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = 2.1 * max(np.abs(in_view[:, :2]).max(), 1e-6)  # a 5% margin around the parts
    cam_data.clip_end = 10.0 * radius + 100.0
    cam = bpy.data.objects.new("RECAD preview", cam_data)
    scene.collection.objects.link(cam)
    cam.location = centre + VIEW * (4.0 * radius)
    cam.rotation_euler = rotation.to_euler()
    render_settings = scene.render
    saved = (scene.camera, render_settings.engine, render_settings.resolution_x, render_settings.resolution_y,
             render_settings.resolution_percentage, render_settings.filepath,
             render_settings.image_settings.file_format, render_settings.film_transparent,
             scene.display.shading.color_type)
    hidden = [o for o in scene.objects if o not in objects and o is not cam and not o.hide_render]
    try:
        for o in hidden:
            o.hide_render = True
        scene.camera = cam
        render_settings.engine = "BLENDER_WORKBENCH"
        render_settings.resolution_x = render_settings.resolution_y = resolution
        render_settings.resolution_percentage = 100
        render_settings.image_settings.file_format = "PNG"
        render_settings.film_transparent = False
        if textured:
            scene.display.shading.color_type = "TEXTURE"
        render_settings.filepath = str(Path(path).resolve())
        with _without_egl_noise():
            bpy.ops.render.render(write_still=True)
    finally:
        for o in hidden:
            o.hide_render = False
        (scene.camera, render_settings.engine, render_settings.resolution_x, render_settings.resolution_y,
         render_settings.resolution_percentage, render_settings.filepath,
         render_settings.image_settings.file_format, render_settings.film_transparent,
         scene.display.shading.color_type) = saved
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(cam_data)
    return Path(path)
