"""A sketch: the binary raster the model sees (32x32), optionally a finer raster for
editing, and optionally the vector profiles it came from.

Vector profiles live in the sketch's own `frame`, a (width, height) rectangle with corner
(0, 0) that maps onto the box face (the raster's unit square). Sketches read from vector
sources use an isotropic frame (the face's aspect, longer side 1), so circles stay circles;
sketches that come from a raster have the unit square as frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ValidationError
from ..fields import finite_floats
from . import raster as rasters
from .curves import Line, Profile

#: The sketch resolution the learned model works at (the paper's 32x32).
MODEL_RESOLUTION = 32
#: Profiles may leave their frame by this much (frame units) before it is an error.
FRAME_TOLERANCE = 1e-6


def _check_raster(raster, name: str, *, exact: int | None = None) -> np.ndarray:
    arr = np.asarray(raster)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValidationError(f"{name} must be a square 2D image, got shape {arr.shape}")
    if exact is not None and arr.shape != (exact, exact):
        raise ValidationError(f"{name} must be {exact}x{exact}, got {arr.shape[0]}x{arr.shape[1]}")
    if exact is None and arr.shape[0] <= MODEL_RESOLUTION:
        raise ValidationError(f"{name} must be finer than {MODEL_RESOLUTION}x{MODEL_RESOLUTION}, "
                              f"got {arr.shape[0]}x{arr.shape[1]}")
    if arr.dtype != bool:
        try:
            values = np.unique(arr)
            binary = bool(np.isin(values, (0, 1)).all())
        except TypeError:  # unorderable objects (None, mixed types)
            values, binary = arr.ravel(), False
        if not binary:
            raise ValidationError(f"{name} must be binary (0/1), found values {values[:5]}")
    return arr.astype(bool)


def unit_polygons(profiles, frame: tuple[float, float]) -> list[list[np.ndarray]]:
    """Profiles polygonized and mapped from their frame onto the unit square, one list per region."""
    w, h = frame
    return [[poly / (w, h) for poly in p.polygons()] for p in profiles]


@dataclass(frozen=True, eq=False)
class Sketch:
    raster: np.ndarray
    profiles: tuple[Profile, ...] = ()
    frame: tuple[float, float] = (1.0, 1.0)
    raster_hi: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "raster", _check_raster(self.raster, "sketch raster", exact=MODEL_RESOLUTION))
        if self.raster_hi is not None:
            object.__setattr__(self, "raster_hi", _check_raster(self.raster_hi, "high-resolution raster"))
        object.__setattr__(self, "profiles", tuple(self.profiles))
        frame = finite_floats(self.frame, 2)
        if frame is None or min(frame) <= 0:
            raise ValidationError(f"sketch frame must be two positive sizes, got {self.frame!r:.60}")
        w, h = frame
        object.__setattr__(self, "frame", (w, h))
        if self.profiles:
            # every loop, holes too: a stray hole would be filled in (even-odd) outside the frame
            pts = np.concatenate([poly for p in self.profiles for poly in p.polygons()])
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            tol = FRAME_TOLERANCE * max(w, h)
            if lo.min() < -tol or hi[0] > w + tol or hi[1] > h + tol:
                raise ValidationError(f"sketch profiles {lo}..{hi} leave their frame (0, 0)..({w}, {h})")
        if not self.profiles and not self.raster.any() and (self.raster_hi is None or not self.raster_hi.any()):
            raise ValidationError("empty sketch: the raster has no material and there are no profiles")

    @classmethod
    def from_profiles(cls, profiles, frame: tuple[float, float], hi_resolution: int | None = None) -> "Sketch":
        """Sketch of vector profiles, rasterized at the model resolution (and a finer one)."""
        profiles = tuple(profiles)
        if not profiles:
            raise ValidationError("empty sketch: no profiles")
        polygons = unit_polygons(profiles, frame)
        hi = rasters.rasterize(polygons, hi_resolution) if hi_resolution else None
        return cls(rasters.rasterize(polygons, MODEL_RESOLUTION), profiles, frame, hi)

    @classmethod
    def from_raster(cls, image) -> "Sketch":
        """Sketch of a square binary image of any resolution (a painted edit, a decoded latent)."""
        if np.shape(image) == (MODEL_RESOLUTION, MODEL_RESOLUTION):
            return cls(image)
        arr = _check_raster(image, "sketch image")
        return cls(rasters.resample(arr, MODEL_RESOLUTION), raster_hi=arr)

    @property
    def finest_raster(self) -> np.ndarray:
        return self.raster if self.raster_hi is None else self.raster_hi

    @property
    def has_round_curves(self) -> bool:
        """Whether a profile has an arc or a circle: such a sketch keeps its shape only on a
        face of its frame's aspect (elsewhere a circle becomes an ellipse)."""
        return any(not isinstance(c, Line) for p in self.profiles for loop in p.loops() for c in loop.curves)

    def unit_polygons(self) -> list[list[np.ndarray]]:
        return unit_polygons(self.profiles, self.frame)

    def to_dict(self) -> dict:
        out = {"raster": rasters.encode(self.raster)}
        if self.raster_hi is not None:
            out["raster_hi"] = rasters.encode(self.raster_hi)
        if self.profiles:
            out["frame"] = list(self.frame)
            out["profiles"] = [p.to_dict() for p in self.profiles]
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "Sketch":
        if not isinstance(data, dict) or "raster" not in data:
            raise ValidationError("a sketch must be an object with a raster")
        profiles = data.get("profiles", [])
        if not isinstance(profiles, list):
            raise ValidationError("sketch profiles must be a list")
        hi = rasters.decode(data["raster_hi"]) if data.get("raster_hi") is not None else None
        return cls(rasters.decode(data["raster"]), tuple(Profile.from_dict(p) for p in profiles),
                   data.get("frame", (1.0, 1.0)), hi)
