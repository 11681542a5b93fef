"""Sketch images <-> rasters. A sketch image is white where there is material and black
where there is none (the paper's 1/0). It has the proportions of its box face, so that its
pixels are square on the part and a painted circle stays a circle; the core works on
square rasters over the face's unit square, so rasters are resampled between the two.
Raster row 0 is the top of the sketch (v = 1) while Blender stores pixel rows bottom-up,
hence the flips."""

from __future__ import annotations

import bpy
import cv2
import numpy as np

from ..recad_core.part import raster as rasters
from ..recad_core.part.boxes import ExtrusionBox
from ..recad_core.errors import ValidationError
from ..recad_core.part.sketch import MODEL_RESOLUTION, Sketch
from .properties import TAG

#: Pixels along the longer side of the image a generated extrusion's sketch gets.
IMAGE_RESOLUTION = 128


def face_size(box: ExtrusionBox, longer: int) -> tuple[int, int]:
    """(width, height) in pixels of an image in the proportions of the box's sketch face
    (u to the right, v up), with the longer side `longer`."""
    u0, u1, v0, v1 = box.face_bounds
    width, height = u1 - u0, v1 - v0
    if width >= height:
        return longer, max(1, round(longer * height / width))
    return max(1, round(longer * width / height)), longer


def resize(values: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-average (or repeat) a float raster to `size` = (width, height), threshold at half."""
    width, height = size
    if values.shape == (height, width):
        return values >= 0.5
    shrink = width * height < values.shape[0] * values.shape[1]
    return cv2.resize(values.astype(np.float32), (width, height),
                      interpolation=cv2.INTER_AREA if shrink else cv2.INTER_NEAREST) >= 0.5


def sketch_raster(sketch: Sketch, size: tuple[int, int]) -> np.ndarray:
    """The sketch as a (height, width) boolean raster (from its vector loops when it has them)."""
    longer = max(size)
    if sketch.profiles:
        return resize(rasters.coverage(sketch.unit_polygons(), longer), size)
    return resize(sketch.finest_raster, size)


def square_raster(raster: np.ndarray) -> np.ndarray:
    """A face-proportioned raster stretched onto the core's unit square, at its longer side
    (each pixel is repeated, never averaged, so what was painted is what is built)."""
    height, width = raster.shape
    n = max(height, width)
    rows = (np.arange(n) + 0.5) * height // n
    cols = (np.arange(n) + 0.5) * width // n
    return raster[rows.astype(np.intp)][:, cols.astype(np.intp)]


def write_raster(image, raster: np.ndarray) -> None:
    """Replace the image's pixels (and size) by the (height, width) raster, and pack it."""
    height, width = raster.shape
    if tuple(image.size) != (width, height):
        image.scale(width, height)
    grey = np.flipud(raster).astype(np.float32)
    rgba = np.empty((height, width, 4), np.float32)
    rgba[..., :3] = grey[..., None]
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.pack()


def new_sketch_image(name: str, raster: np.ndarray):
    height, width = raster.shape
    image = bpy.data.images.new(name, width, height, alpha=False)
    image[TAG] = True
    write_raster(image, raster)
    return image


def image_raster(image) -> np.ndarray:
    """The painted image as a (height, width) boolean raster (material where it is brighter
    than mid-grey)."""
    width, height = image.size
    if width == 0 or height == 0:
        raise ValidationError(f"sketch image '{image.name}' has no pixels")
    buf = np.empty(width * height * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    pixels = buf.reshape(height, width, image.channels)
    grey = pixels[..., :3].mean(axis=2) if image.channels >= 3 else pixels[..., 0]
    return np.flipud(grey > 0.5)


def painted_sketch(image) -> tuple[Sketch, np.ndarray]:
    """The sketch a painted image of any proportions stands for, and the image's raster."""
    raster = image_raster(image)
    if not raster.any():
        raise ValidationError("the painted sketch is empty (all black): paint material in white")
    if max(raster.shape) < MODEL_RESOLUTION:
        raise ValidationError(f"the sketch image is {image.size[0]} x {image.size[1]} px; paint at "
                              f"{MODEL_RESOLUTION} px or more along its longer side")
    return Sketch.from_raster(square_raster(raster)), raster
