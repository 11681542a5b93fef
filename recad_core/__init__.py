"""RECAD core: sketch-and-extrude CAD models with raster sketches (no bpy in here).

The names below load on first use (PEP 562), so importing the package, or only its error
types, pulls in no OpenCV, manifold3d or torch.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Direction": "part.boxes", "ExtrusionBox": "part.boxes", "Op": "part.boxes",
    "ImportSkip": "errors", "RecadError": "errors", "RecadFileError": "errors", "ValidationError": "errors",
    "CADModel": "part.model", "Extrusion": "part.model", "Normalization": "part.model",
    "MODEL_RESOLUTION": "part.sketch", "Sketch": "part.sketch",
    "Conditioning": "options", "Mode": "options", "Sampler": "options", "Sampling": "options",
    "Checked": "geometry.validity", "check_part": "geometry.validity",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
