"""Sketch interpolation behind `recad interpolate`: frames along the latent line between two
models' sketches, as pictures, models and one strip."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import ValidationError
from ..generation.pipeline import RecadPipeline
from ..geometry.validity import check_part
from ..options import Mode
from ..part.model import CADModel, Extrusion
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
    """Frames k = 0..frames-1 from sketch I of A to sketch J of B along the latent line:
    OUT/<k>.png (the VAE-decoded raster), OUT/<k>.recad.json (A with extrusion I's sketch
    replaced by the frame's sketch in `mode`; none when that sketch is empty) and
    OUT/strip.png (all pictures side by side). A frame is buildable when its model passes
    `validity.check_part`."""
    from ..geometry.preview import save_png

    i, j = extrusion
    if not 0 <= i < len(a):
        raise ValidationError(f"extrusion {i} of A does not exist (A has {len(a)} extrusions)")
    if not 0 <= j < len(b):
        raise ValidationError(f"extrusion {j} of B does not exist (B has {len(b)} extrusions)")
    if frames < 1:
        raise ValidationError("interpolation needs at least one frame")
    mode = Mode(mode)
    sa, sb = a.extrusions[i].sketch, b.extrusions[j].sketch
    decoded = pipeline.interpolate(sa, sb, frames, mode=Mode.CONTOUR)
    sketches = decoded if mode is Mode.CONTOUR else pipeline.interpolate(sa, sb, frames, mode=mode)
    out = Path(out)
    images, result = [], []
    for k, (pic, sketch) in enumerate(zip(decoded, sketches)):
        image = _image(None if pic is None else pic.raster)
        images.append(image)
        save_png(image, out / f"{k}.png")
        frame = {"index": k, "t": k / (frames - 1) if frames > 1 else 0.0, "model": None, "buildable": False}
        if sketch is not None:
            exts = list(a.extrusions)
            exts[i] = Extrusion(exts[i].box, sketch)
            provenance = {"source": "recad.interpolate", "a": a.id, "b": b.id, "extrusion": [i, j],
                          "t": frame["t"], "mode": mode.value}
            model = CADModel(tuple(exts), a.normalization, provenance, str(k))
            frame["model"] = str(save(model, out / f"{k}{SUFFIX}"))
            frame["buildable"] = check_part(model).valid
        else:
            (out / f"{k}{SUFFIX}").unlink(missing_ok=True)
        result.append(frame)
    gap = np.full((IMAGE_SIZE, 4, 3), 128, np.uint8)  # grey: neither material nor empty
    save_png(np.concatenate([x for image in images for x in (image, gap)][:-1], axis=1), out / "strip.png")
    return {"out": str(out), "frames": result, "mode": mode.value, "extrusion": [i, j],
            "written": sum(f["model"] is not None for f in result), "buildable": sum(f["buildable"] for f in result)}
