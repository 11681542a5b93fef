"""Sketch interpolation behind `recad interpolate`: frames along the latent line between two
models' sketches, as pictures, models and one strip."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import defaults
from ..generation.interpolation import interpolate_models
from ..generation.pipeline import RecadPipeline
from ..options import Mode
from ..part.model import CADModel
from ..part.recad_json import SUFFIX, save

IMAGE_SIZE = 256


def _image(raster: np.ndarray | None, size: int = IMAGE_SIZE) -> np.ndarray:
    """An RGB picture of a boolean raster (white = material), nearest-neighbour enlarged."""
    if raster is None:
        return np.zeros((size, size, 3), np.uint8)
    import cv2

    grey = cv2.resize(raster.astype(np.uint8) * 255, (size, size), interpolation=cv2.INTER_NEAREST)
    return np.repeat(grey[:, :, None], 3, axis=2)


def run_interpolate(pipeline: RecadPipeline, a: CADModel, b: CADModel, out: Path, *,
                    frames: int = defaults.INTERPOLATE_FRAMES, extrusion: tuple[int, int] = (0, 0),
                    mode: Mode = Mode(defaults.INTERPOLATE_MODE)) -> dict:
    """The frames of `interpolation.interpolate_models` as files: OUT/<k>.png (the
    VAE-decoded raster), OUT/<k>.recad.json (the frame's model; none when its sketch is
    empty) and OUT/strip.png (all pictures side by side). A frame is buildable when its
    model passes `validity.check_part`."""
    from ..geometry.preview import save_png

    made = interpolate_models(pipeline, a, b, frames=frames, extrusion=extrusion, mode=mode)
    out = Path(out)
    images, result = [], []
    for frame in made:
        image = _image(None if frame.decoded is None else frame.decoded.raster)
        images.append(image)
        save_png(image, out / f"{frame.index}.png")
        path = out / f"{frame.index}{SUFFIX}"
        if frame.model is not None:
            save(frame.model, path)
        else:
            path.unlink(missing_ok=True)
        result.append({"index": frame.index, "t": frame.t, "model": None if frame.model is None else str(path),
                       "buildable": frame.buildable})
    gap = np.full((IMAGE_SIZE, 4, 3), 128, np.uint8)  # grey: neither material nor empty
    save_png(np.concatenate([x for image in images for x in (image, gap)][:-1], axis=1), out / "strip.png")
    return {"out": str(out), "frames": result, "mode": Mode(mode).value, "extrusion": list(extrusion),
            "written": sum(f["model"] is not None for f in result), "buildable": sum(f["buildable"] for f in result)}
