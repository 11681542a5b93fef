"""STEP files (AP214) of the B-rep (`brep.py`), and their check: a part's STEP file is good
when the mesh check passes (`validity.check_part`, the one validity rule), the B-rep builds,
the file reads back with STEPControl_Reader as a shape that BRepCheck_Analyzer passes, and
its volume agrees with the manifold solid's. An exception OCCT raises while the B-rep is
built, moved, written, read or checked is the part's reason `invalid B-rep`, with OCCT's
message as the detail (`brep.occt_errors`).

The two volumes differ because STEP keeps arcs and circles exact while the mesh polygonizes
them (`curves.CHORD_TOLERANCE`: 72 segments a circle of a frame, 0.13% less area), and
because the mesh builder closes and snaps its sections to a grid (`solid.GRID`). So they
agree when the difference is within the polygonization's own share (`brep.polygon_gap`,
the slivers between each arc or circle and its polygon, computed from the curves and not
from the B-rep) plus VOLUME_TOLERANCE of the volume; more means the two builders disagree
on the part. Measured on the 296 DeepCAD samples and 1,000 generated parts
(docs/benchmarks.md).

Coordinates are written as they are (normalized, or the model's source units with
`denormalize`) and STEP labels them millimetres, OCCT's default unit. The file's time
stamp is fixed, so the same part gives the same bytes.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..part.model import CADModel
from .brep import (INVALID_BREP, Brep, analyzer_valid, build_brep, normalization_matrix, occt_detail, occt_errors,
                   require_ocp, shape_volume, transformed)
from .formats import STEP
from .solid import LoopSource
from .validity import CHECK_FORMAT, Checked, check_part

#: Largest relative difference between a STEP file's volume and the manifold solid's beyond
#: the polygonization's share (see the module docstring; the measured spread is in
#: docs/benchmarks.md).
VOLUME_TOLERANCE = 0.005
#: The STEP schema written: AP214, what the peers' files and most CAD programs use.
SCHEMA = "AP214IS"
#: FILE_NAME's time stamp (ISO 8601), fixed so that files are reproducible.
TIME_STAMP = "2000-01-01T00:00:00"
#: The product a file holds, when the model has no id.
PRODUCT = "recad part"


@dataclass(frozen=True, eq=False)
class StepChecked:
    """A part's STEP verdict: the mesh check's, the file bytes and the two volumes (in the
    file's units) when good, else a short reason and a detail."""

    checked: Checked
    data: bytes | None = None
    volume: float = 0.0
    solid_volume: float = 0.0
    polygon_gap: float = 0.0  # `brep.Brep.polygon_gap` in the file's units
    reason: str | None = None
    detail: str = ""

    @property
    def valid(self) -> bool:
        return self.reason is None

    @property
    def volume_difference(self) -> float:
        """(STEP - solid) / solid volume."""
        return (self.volume - self.solid_volume) / self.solid_volume


def _quiet() -> None:
    """OCCT's translators print statistics to stdout; only failures are kept."""
    from OCP.Message import Message, Message_Gravity

    for printer in Message.DefaultMessenger_s().Printers():
        printer.SetTraceLevel(Message_Gravity.Message_Fail)


def step_bytes(shape, name: str = "") -> bytes | None:
    """The shape as AP214 STEP file bytes, its product named `name` (OCCT writes through a
    file), or None when the writer refuses the shape."""
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.StepBasic import StepBasic_Product
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
    from OCP.TCollection import TCollection_HAsciiString

    require_ocp()
    _quiet()
    Interface_Static.SetCVal_s("write.step.schema", SCHEMA)
    writer = STEPControl_Writer()
    if writer.Transfer(shape, STEPControl_AsIs) != IFSelect_RetDone:
        return None
    model = writer.Model()
    APIHeaderSection_MakeHeader(model).SetTimeStamp(TCollection_HAsciiString(TIME_STAMP))
    for i in range(1, model.NbEntities() + 1):  # OCCT numbers its products per session: name it here
        entity = model.Value(i)
        if isinstance(entity, StepBasic_Product):
            entity.SetId(TCollection_HAsciiString(name or PRODUCT))
            entity.SetName(TCollection_HAsciiString(name or PRODUCT))
    with tempfile.TemporaryDirectory(prefix="recad-step-") as tmp:
        path = Path(tmp) / "part.step"
        if writer.Write(str(path)) != IFSelect_RetDone:
            return None
        return path.read_bytes()


def read_step(data: bytes):
    """STEP file bytes as one OCC shape, or None when STEPControl_Reader cannot read them or
    finds no shape in them."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader

    require_ocp()
    _quiet()
    with tempfile.TemporaryDirectory(prefix="recad-step-") as tmp:
        path = Path(tmp) / "part.step"
        path.write_bytes(data)
        reader = STEPControl_Reader()
        if reader.ReadFile(str(path)) != IFSelect_RetDone or reader.TransferRoots() == 0:
            return None
        shape = reader.OneShape()
    return None if shape.IsNull() else shape


def _read_back(brep: Brep, name: str, matrix: np.ndarray) -> tuple[Brep, bytes | None]:
    """The built B-rep moved by a 4x4 `matrix`, written as STEP (its product named `name`)
    and read back: (the shape read, which BRepCheck_Analyzer passes, and the file bytes),
    else (why not, None). An exception OCCT raises on the way is INVALID_BREP."""
    try:
        shape = brep.shape if np.array_equal(matrix, np.eye(4)) else transformed(brep.shape, matrix)
        data = step_bytes(shape, name)
        if data is None:
            return Brep(None, "STEP not written", "STEPControl_Writer refused the B-rep"), None
        back = read_step(data)
        if back is None:
            return Brep(None, "STEP unreadable", "STEPControl_Reader found no shape"), None
        if not analyzer_valid(back):
            return Brep(None, INVALID_BREP, "BRepCheck_Analyzer fails the STEP shape read back"), None
    except occt_errors() as exc:
        return Brep(None, INVALID_BREP, occt_detail(exc)), None
    return replace(brep, shape=back), data


def step_of_checked(model: CADModel, checked: Checked, *, denormalize: bool = False,
                    transform: np.ndarray | None = None, source: LoopSource = LoopSource.AUTO) -> StepChecked:
    """The STEP verdict of a part whose mesh check passed: its B-rep in the same frame
    (source units with `denormalize`, then moved by a 4x4 `transform`) written, read back
    and compared."""
    matrix = normalization_matrix(model) if denormalize else np.eye(4)
    if transform is not None:
        matrix = np.asarray(transform, float) @ matrix
    brep = build_brep(model, source)
    back, data = _read_back(brep, model.id, matrix) if brep.valid else (brep, None)
    if not back.valid:
        return StepChecked(checked, reason=back.reason, detail=back.detail)
    units = abs(float(np.linalg.det(matrix[:3, :3])))  # volume of a normalized unit cube in the file
    expected = checked.solid.volume * units
    found = StepChecked(checked, data, shape_volume(back.shape), expected, polygon_gap=back.polygon_gap * units)
    if not abs(found.volume - expected) <= VOLUME_TOLERANCE * expected + found.polygon_gap:
        return StepChecked(checked, volume=found.volume, solid_volume=expected, polygon_gap=found.polygon_gap,
                           reason="STEP volume differs",
                           detail=f"STEP {found.volume:.6g} vs solid {expected:.6g} "
                                  f"({100 * found.volume_difference:+.3f}%; allowed: polygonized arcs "
                                  f"{100 * found.polygon_gap / expected:.3f}% + {100 * VOLUME_TOLERANCE:g}%)")
    return found


def check_step(model: CADModel, *, denormalize: bool = False, transform: np.ndarray | None = None,
               source: LoopSource = LoopSource.AUTO) -> StepChecked:
    """The mesh check (`validity.check_part`), then the STEP file's (`step_of_checked`)."""
    require_ocp()
    checked = check_part(model, fmt=CHECK_FORMAT, denormalize=denormalize, transform=transform, source=source)
    if not checked.valid:
        return StepChecked(checked, reason=checked.reason, detail=checked.detail)
    return step_of_checked(model, checked, denormalize=denormalize, transform=transform, source=source)


def check_brep(model: CADModel, source: LoopSource = LoopSource.AUTO) -> Brep:
    """The peers' Valid (HNC-CAD checks every Boolean with BRepCheck_Analyzer), whatever the
    mesh check says: the model's B-rep as its STEP file reads back when it builds, reads
    back and the analyzer passes it, else why not (the reason and detail to count)."""
    brep = build_brep(model, source)
    return _read_back(brep, model.id, np.eye(4))[0] if brep.valid else brep


def check_file(model: CADModel, *, fmt: str, denormalize: bool = False, transform: np.ndarray | None = None,
               source: LoopSource = LoopSource.AUTO) -> Checked | StepChecked:
    """The part's verdict as a file of `fmt` (one of `formats.names(Front.MESH)`), with
    the bytes to write when valid: `check_step` for STEP, else `validity.check_part`."""
    if fmt == STEP:
        return check_step(model, denormalize=denormalize, transform=transform, source=source)
    return check_part(model, fmt=fmt, denormalize=denormalize, transform=transform, source=source)
