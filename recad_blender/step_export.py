"""STEP export of a result (Export Result offers it when OCP, the `step` extra, can be
imported): the B-rep rebuilt from the result's model, placed by the object's world matrix,
checked by `step.check_step` (the mesh check first, then the STEP file read back)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from ..recad_core.geometry.brep import INSTALL_HINT
from ..recad_core.errors import ValidationError
from ..recad_core.fileio import write_atomic
from ..recad_core.geometry.step import check_step
from .objects import result_model

#: What the preferences say when STEP export is not available.
STEP_HINT = ("STEP export needs OpenCASCADE (OCP): install the extension built with --with-step, "
             f"or {INSTALL_HINT} in Blender's Python")


def step_available() -> bool:
    """Whether OCP is installed, looked up without importing it (menus and enums ask often)."""
    try:
        return importlib.util.find_spec("OCP") is not None
    except (ImportError, ValueError):  # a broken install counts as missing
        return False


def export_step(result, path: str | Path) -> Path:
    """Write the result as a STEP file in source units where the object is; raises
    ValidationError when the part (or its STEP file) does not pass the check."""
    path = Path(path)
    stepped = check_step(result_model(result), denormalize=True, transform=np.array(result.matrix_world, dtype=float))
    if not stepped.valid:
        raise ValidationError(f"'{result.name}' is not a valid part ({stepped.reason}, {stepped.detail})")
    write_atomic(path, stepped.data)
    return path
