"""Preview pictures of solids without a GPU or Blender: a small painter's-algorithm renderer
(orthographic, z up, flat Lambert shading) and a grid layout, enough to look at a batch of
generated parts at a glance."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
from manifold3d import Manifold

from ..fileio import write_atomic

_LIGHT = np.array([0.45, -0.35, 0.82])
_LIGHT /= np.linalg.norm(_LIGHT)
_BACKGROUND = (250, 250, 250)
#: Part colours (RGB), cycled over a grid.
PALETTE = [(96, 148, 214), (222, 142, 74), (112, 176, 112), (196, 104, 120), (150, 126, 196), (176, 160, 96)]


def _view(azimuth: float, elevation: float) -> np.ndarray:
    """Rows are the camera's right, up and towards-viewer axes in world coordinates (z up)."""
    a, e = math.radians(azimuth), math.radians(elevation)
    toward = np.array([math.cos(e) * math.sin(a), -math.cos(e) * math.cos(a), math.sin(e)])
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(toward, right), toward])


def render(solid: Manifold, size: int = 256, color: tuple[int, int, int] = PALETTE[0],
           azimuth: float = 35.0, elevation: float = 28.0) -> np.ndarray:
    """An RGB image (size x size) of the solid, fitted to the frame."""
    image = np.full((size, size, 3), _BACKGROUND, np.uint8)
    mesh = solid.to_mesh()
    verts = np.asarray(mesh.vert_properties, np.float64)[:, :3]
    tris = np.asarray(mesh.tri_verts, np.int64)
    if len(tris) == 0:
        return image
    cam = verts @ _view(azimuth, elevation).T
    normals = np.cross(verts[tris[:, 1]] - verts[tris[:, 0]], verts[tris[:, 2]] - verts[tris[:, 0]])
    lengths = np.linalg.norm(normals, axis=1)
    keep = lengths > 0
    tris, normals = tris[keep], normals[keep] / lengths[keep, None]
    facing = (normals @ _view(azimuth, elevation)[2]) > 0
    tris, normals = tris[facing], normals[facing]
    lo, hi = cam[:, :2].min(axis=0), cam[:, :2].max(axis=0)
    scale = 0.9 * size / max(float((hi - lo).max()), 1e-12)
    centre = (lo + hi) / 2
    px = (cam[:, :2] - centre) * scale * (1, -1) + size / 2
    shade = 0.35 + 0.65 * np.clip(normals @ _LIGHT, 0, 1)
    order = np.argsort(cam[tris, 2].mean(axis=1))  # far to near
    fixed = np.round(px * 16).astype(np.int32)
    base = np.asarray(color, float)[::-1]  # OpenCV draws BGR
    for t in order:
        cv2.fillConvexPoly(image, fixed[tris[t]], tuple(float(c) for c in base * shade[t]), cv2.LINE_AA, 4)
    return image[:, :, ::-1].copy()


def grid(images: list[np.ndarray], columns: int, gap: int = 4, labels: list[str] | None = None) -> np.ndarray:
    """Lay images of one size out in rows, optional caption under each."""
    h, w = images[0].shape[:2]
    rows = math.ceil(len(images) / columns)
    sheet = np.full((rows * (h + gap) + gap, columns * (w + gap) + gap, 3), 255, np.uint8)
    for i, img in enumerate(images):
        r, c = divmod(i, columns)
        y, x = gap + r * (h + gap), gap + c * (w + gap)
        sheet[y:y + h, x:x + w] = img
        if labels:
            cv2.putText(sheet, labels[i][:28], (x + 4, y + h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                        (60, 60, 60), 1, cv2.LINE_AA)
    return sheet


def save_png(image: np.ndarray, path: str | Path) -> Path:
    ok, data = cv2.imencode(".png", image[:, :, ::-1])
    if not ok:
        raise ValueError("could not encode the preview as PNG")
    write_atomic(Path(path), data.tobytes())
    return Path(path)
