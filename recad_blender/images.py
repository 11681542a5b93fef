"""Sketch images <-> rasters. A sketch image is white where there is material and black
where there is none (the paper's 1/0). Raster row 0 is the top of the sketch (v = 1) while
Blender stores pixel rows bottom-up, hence the flips."""

from __future__ import annotations

import bpy
import numpy as np

from ..recad_core import raster as rasters
from ..recad_core.errors import ValidationError
from ..recad_core.sketch import Sketch

#: Pixels per side of the image a generated extrusion's sketch gets.
IMAGE_RESOLUTION = 128
#: Images RECAD made carry this custom property, so only those are ever removed.
TAG = "recad_output"


def sketch_raster(sketch: Sketch, resolution: int) -> np.ndarray:
    """The sketch as a boolean raster at `resolution` (from its vector loops when it has them)."""
    if sketch.profiles:
        return rasters.rasterize(sketch.unit_polygons(), resolution)
    return rasters.resample(sketch.finest_raster, resolution)


def write_raster(image, raster: np.ndarray) -> None:
    """Replace the image's pixels (and size) by the raster, and pack it into the .blend."""
    n = raster.shape[0]
    if tuple(image.size) != (n, n):
        image.scale(n, n)
    grey = np.flipud(raster).astype(np.float32)
    rgba = np.empty((n, n, 4), np.float32)
    rgba[..., :3] = grey[..., None]
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.pack()


def new_sketch_image(name: str, raster: np.ndarray):
    n = raster.shape[0]
    image = bpy.data.images.new(name, n, n, alpha=False)
    image[TAG] = True
    write_raster(image, raster)
    return image


def image_raster(image) -> np.ndarray:
    """The painted image as a boolean raster (material where it is brighter than mid-grey)."""
    w, h = image.size
    if w == 0 or h == 0:
        raise ValidationError(f"sketch image '{image.name}' has no pixels")
    if w != h:
        raise ValidationError(f"sketch image '{image.name}' is {w}x{h}; sketches are square")
    buf = np.empty(w * h * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    pixels = buf.reshape(h, w, image.channels)
    grey = pixels[..., :3].mean(axis=2) if image.channels >= 3 else pixels[..., 0]
    return np.flipud(grey > 0.5)
