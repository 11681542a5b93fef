"""The generation dependencies, looked up without importing them, so that registering the
extension stays light and still works (with a clear message) when one is missing."""

from __future__ import annotations

from ..recad_core.extras import unfound

#: import name -> the package a user installs.
REQUIRED = {
    "safetensors": "safetensors",
    "onnxruntime": "onnxruntime",
    "cv2": "opencv-contrib-python-headless",
    "manifold3d": "manifold3d",
    "trimesh": "trimesh",
}


def missing() -> list[str]:
    """The packages to install before RECAD can generate (empty when all are there)."""
    return [REQUIRED[module] for module in unfound(REQUIRED)]


def message(packages: list[str]) -> str:
    return ("RECAD cannot generate: missing Python package(s) " + ", ".join(packages)
            + ". Install the full extension build (with bundled wheels) or add them to Blender's Python.")
