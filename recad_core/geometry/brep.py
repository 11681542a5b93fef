"""Where sketches become B-rep solids (OpenCASCADE through OCP, the optional `step` extra):
each profile -> wires of true edges on the box face's plane -> a face with its holes -> a
prism over the box's height -> the Booleans in the model's order.

The frame is the mesh builder's (`solid.py`): the sketch's frame maps onto the box face by
t -> lo * (1 - t) + hi * t per axis, the face's (u, v) are world axes by
`Direction.frame`, and u x v = +direction, so a loop counter-clockwise in the sketch is
counter-clockwise seen from the side the prism grows towards. Lines become segments,
three-point arcs arcs of circles and circles circles; a frame stretched unequally onto its
face turns them into arcs of ellipses and ellipses, still exact. Sketches built from their
raster (no vector profiles, or `LoopSource.CONTOUR`) use the very polygons the mesh builder
extrudes (`solid.face_section` of the contour extraction), so both builders agree on them.

OCP is imported only inside the functions that build, so `recad_core` imports without it;
a missing OCP raises `StepUnavailable`, which names the extra to install. An exception OCCT
raises while building (`occt_errors`) is the part's reason INVALID_BREP with OCCT's message,
never the end of a run: it says the geometry is beyond OCCT, not that RECAD failed.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import RecadError
from ..extras import install_hint
from ..part.boxes import ExtrusionBox, Op, frame_matrix
from ..part.curves import Arc, Circle, Line, Loop, Profile
from ..part.model import CADModel, Extrusion
from .contours import extract_cross_section, polygon_profiles
from .solid import MIN_VOLUME, LoopSource, _from_profiles, face_section

#: How to get OCP, as every message about it says.
INSTALL_HINT = install_hint("step")
#: A frame is stretched onto its face when its two scales differ by more than this (relative):
#: its circles become ellipses.
STRETCH_TOLERANCE = 1e-9
#: Curves whose ends come closer than this on the face (normalized units) are left out of a
#: wire (OCCT's own confusion distance, Precision::Confusion()).
MIN_EDGE = 1e-7
#: Relative precision of `shape_volume`'s integration.
VOLUME_PRECISION = 1e-9
#: The reason of a part whose B-rep OCCT cannot build, read back or pass.
INVALID_BREP = "invalid B-rep"


class StepUnavailable(RecadError):
    """OCP (OpenCASCADE) is not installed, so no B-rep or STEP file can be made."""


def ocp_problem() -> str | None:
    """None when OCP imports, else a sentence saying it does not and how to install it."""
    try:
        import OCP.BRepAlgoAPI  # noqa: F401
    except ImportError as exc:
        return f"OpenCASCADE (OCP) is not installed ({exc}): {INSTALL_HINT}"
    return None


def require_ocp() -> None:
    problem = ocp_problem()
    if problem:
        raise StepUnavailable(problem)


@functools.cache
def occt_errors() -> tuple[type[Exception], ...]:
    """The Python classes of OCCT's exceptions, Standard_Failure and all its subclasses. OCP
    binds each as a direct subclass of Exception (not of Standard_Failure, so `except
    Standard_Failure` misses a Standard_ConstructionError), in the module of its OCCT
    package, and loads every package's module when OCP itself is imported."""
    import OCP  # noqa: F401

    return tuple({value for name, module in tuple(sys.modules.items()) if name.startswith("OCP.")
                  for value in vars(module).values() if isinstance(value, type) and issubclass(value, Exception)})


def occt_detail(exc: Exception) -> str:
    """OCCT's exception as a reason's detail: its class and message (some have none)."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


@dataclass(frozen=True, eq=False)
class Brep:
    """A built model as an OCC shape when it builds, else a short reason and where.
    `polygon_gap` (normalized units) is how much the mesh builder's solid may differ from
    this one because it polygonizes arcs and circles (`polygon_gap`)."""

    shape: Any = None
    reason: str | None = None
    detail: str = ""
    polygon_gap: float = 0.0

    @property
    def valid(self) -> bool:
        return self.reason is None


def shape_volume(shape) -> float:
    """The shape's volume by adaptive integration to VOLUME_PRECISION (the fixed-order
    default is exact on planes and cylinders, but off by 0.2% on the B-spline surfaces
    that a stretching transform makes)."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, VOLUME_PRECISION)
    return props.Mass()


def analyzer_valid(shape) -> bool:
    """Whether OCCT's BRepCheck_Analyzer passes the shape (HNC-CAD's validity)."""
    from OCP.BRepCheck import BRepCheck_Analyzer

    return BRepCheck_Analyzer(shape).IsValid()


class _Face:
    """The map from a sketch's frame (or, for contour polygons, the face itself) onto the
    box face's plane in world coordinates."""

    def __init__(self, box: ExtrusionBox, lo: np.ndarray, scale: np.ndarray):
        self.lo, self.scale = lo, scale
        self.height = box.height_range[0]
        self.frame = frame_matrix(box.direction)  # columns: world u, v, normal

    @classmethod
    def of_frame(cls, box: ExtrusionBox, frame: tuple[float, float]) -> "_Face":
        """A sketch frame (0, 0)..frame mapped onto the box face."""
        u0, u1, v0, v1 = box.face_bounds
        return cls(box, np.array([u0, v0]), np.array([u1 - u0, v1 - v0]) / np.asarray(frame, float))

    @classmethod
    def itself(cls, box: ExtrusionBox) -> "_Face":
        """Points that are already (u, v) on the face."""
        return cls(box, np.zeros(2), np.ones(2))

    @property
    def stretched(self) -> bool:
        sx, sy = self.scale
        return abs(sx - sy) > STRETCH_TOLERANCE * max(sx, sy)

    def uv(self, p) -> np.ndarray:
        return self.lo + self.scale * np.asarray(p, float)

    def world(self, uv) -> np.ndarray:
        return self.frame @ np.array([uv[0], uv[1], self.height])

    def point(self, p):
        from OCP.gp import gp_Pnt

        return gp_Pnt(*map(float, self.world(self.uv(p))))

    def axes(self, centre, x_axis: int):
        """gp_Ax2 at a frame point, normal along +direction, x along world u (0) or v (1)."""
        from OCP.gp import gp_Ax2, gp_Dir

        return gp_Ax2(self.point(centre), gp_Dir(*map(float, self.frame[:, 2])),
                      gp_Dir(*map(float, self.frame[:, x_axis])))


def _circle_curve(face: _Face, centre, radius: float):
    """The circle of the frame on the face: a gp_Circ, or a gp_Elips when stretched."""
    from OCP.gp import gp_Circ, gp_Elips

    ru, rv = radius * face.scale
    if not face.stretched:
        return gp_Circ(face.axes(centre, 0), float(ru))
    major = 0 if ru >= rv else 1
    return gp_Elips(face.axes(centre, major), float(max(ru, rv)), float(min(ru, rv)))


def _edge(face: _Face, curve, start, end):
    """One curve of a loop from `start` to `end` (frame points) as a topological edge."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
    from OCP.GC import GC_MakeArcOfCircle, GC_MakeArcOfEllipse, GC_MakeSegment
    from OCP.TopoDS import TopoDS

    p0, p1 = face.point(start), face.point(end)
    if isinstance(curve, Line):
        return BRepBuilderAPI_MakeEdge(GC_MakeSegment(p0, p1).Value()).Edge()
    if not face.stretched:
        return BRepBuilderAPI_MakeEdge(GC_MakeArcOfCircle(p0, face.point(curve.mid), p1).Value()).Edge()
    centre, radius = curve.circle()
    _, sweep = curve.sweep()
    # The map keeps orientation (both scales positive): a counter-clockwise arc stays so. A
    # clockwise one is the counter-clockwise arc from its end to its start, reversed:
    # GC_MakeArcOfEllipse's Sense=False gives the complementary arc, running end to start.
    ellipse = _circle_curve(face, centre, radius)
    if sweep > 0:
        return BRepBuilderAPI_MakeEdge(GC_MakeArcOfEllipse(ellipse, p0, p1, True).Value()).Edge()
    edge = BRepBuilderAPI_MakeEdge(GC_MakeArcOfEllipse(ellipse, p1, p0, True).Value()).Edge()
    return TopoDS.Edge_s(edge.Reversed())


def _wire(face: _Face, loop: Loop, outer: bool):
    """The loop as a closed wire, counter-clockwise on the face when `outer`, else clockwise;
    None when nothing of it is longer than MIN_EDGE, or when it encloses no area (thinner
    than MIN_EDGE on average: a slit that runs out and back, which OCCT takes for a wire of
    bad orientation and the mesh for nothing)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeWire
    from OCP.TopoDS import TopoDS

    polygon = np.array([face.uv(p) for p in loop.polygon()])
    area = _signed_area(polygon)
    if abs(area) < MIN_EDGE * float(np.linalg.norm(polygon - np.roll(polygon, 1, axis=0), axis=1).sum()):
        return None
    wire = BRepBuilderAPI_MakeWire()
    if isinstance(loop.curves[0], Circle):
        circle = loop.curves[0]
        wire.Add(BRepBuilderAPI_MakeEdge(_circle_curve(face, circle.center, circle.radius)).Edge())
    else:
        # each curve runs from its start to the next curve's start, so the wire closes exactly
        starts = [c.start for c in loop.curves]
        edges = 0
        for k, curve in enumerate(loop.curves):
            start, end = starts[k], starts[(k + 1) % len(starts)]
            if np.linalg.norm(face.uv(end) - face.uv(start)) < MIN_EDGE:
                continue
            wire.Add(_edge(face, curve, start, end))
            edges += 1
        if edges == 0 or not wire.IsDone():
            return None
    built = wire.Wire()
    return built if (area > 0) == outer else TopoDS.Wire_s(built.Reversed())


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _prism(face: _Face, box: ExtrusionBox, profile: Profile):
    """The profile's face (outer loop, holes) extruded over the box's height; None when its
    outer loop has no extent."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Ax3, gp_Dir, gp_Pln, gp_Vec

    outer = _wire(face, profile.outer, outer=True)
    if outer is None:
        return None
    plane = gp_Pln(gp_Ax3(face.point((0.0, 0.0)), gp_Dir(*map(float, face.frame[:, 2])),
                          gp_Dir(*map(float, face.frame[:, 0]))))
    maker = BRepBuilderAPI_MakeFace(plane, outer, True)
    for hole in profile.holes:
        wire = _wire(face, hole, outer=False)
        if wire is not None:
            maker.Add(wire)
    h0, h1 = box.height_range
    return BRepPrimAPI_MakePrism(maker.Face(), gp_Vec(*map(float, face.frame[:, 2] * (h1 - h0)))).Shape()


def _sliver(curve) -> float:
    """Area (frame units) between an arc or a circle and its polygon (`points`), whose
    vertices lie on the curve: the sector less the fan of triangles from the centre."""
    if isinstance(curve, Line):
        return 0.0
    if isinstance(curve, Circle):
        centre, radius, sweep, polygon = np.asarray(curve.center), curve.radius, 2 * np.pi, curve.points()
    else:
        (centre, radius), (_, sweep) = curve.circle(), curve.sweep()
        polygon = np.vstack([curve.points(), [curve.end], [centre]])
    return 0.5 * radius**2 * abs(sweep) - abs(_signed_area(polygon - centre))


def polygon_gap(ext: Extrusion, source: LoopSource = LoopSource.AUTO) -> float:
    """An upper bound on |exact - polygonized| volume of the extrusion's prism (normalized
    units): the slivers between each arc or circle and its polygon, mapped onto the face
    (areas scale by the map's determinant, a stretch included) and over the box's height.
    Every point where the two regions differ lies in a sliver, whatever the loops' overlaps;
    0 for a raster sketch, whose polygons are the mesh's own. Computed from the curves, not
    from the B-rep, so that a B-rep that is wrong cannot excuse itself."""
    sketch = ext.sketch
    if not _from_profiles(sketch, LoopSource(source)):
        return 0.0
    face = _Face.of_frame(ext.box, sketch.frame)
    h0, h1 = ext.box.height_range
    slivers = sum(_sliver(c) for p in sketch.profiles for loop in p.loops() for c in loop.curves)
    return slivers * float(np.prod(face.scale)) * (h1 - h0)


def extrusion_prisms(ext: Extrusion, source: LoopSource = LoopSource.AUTO) -> list:
    """One prism per profile of the extrusion's sketch (vector profiles, or the polygons of
    its raster that the mesh builder uses); an empty list when the sketch is empty."""
    box, sketch = ext.box, ext.sketch
    if _from_profiles(sketch, LoopSource(source)):
        face, profiles = _Face.of_frame(box, sketch.frame), sketch.profiles
    else:
        face = _Face.itself(box)
        profiles = polygon_profiles(face_section(box, extract_cross_section(sketch.finest_raster), raster=True))
    return [p for p in (_prism(face, box, profile) for profile in profiles) if p is not None]


def _boolean(op: Op, objects: list, tools: list):
    """objects op tools (several of each: shapes within a group may overlap); None when
    OCCT reports an error."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut, BRepAlgoAPI_Fuse
    from OCP.TopTools import TopTools_ListOfShape

    maker = BRepAlgoAPI_Fuse() if op is Op.UNION else BRepAlgoAPI_Cut()
    for shapes, setter in ((objects, maker.SetArguments), (tools, maker.SetTools)):
        listed = TopTools_ListOfShape()
        for s in shapes:
            listed.Append(s)
        setter(listed)
    maker.SetRunParallel(False)
    maker.Build()
    return maker.Shape() if maker.IsDone() else None


def _unified(shape):
    """Faces of one surface merged (the Booleans leave a union of two boxes sharing a face
    with that face cut in two): what a CAD user expects to pick."""
    from OCP.ShapeUpgrade import ShapeUpgrade_UnifySameDomain

    unify = ShapeUpgrade_UnifySameDomain(shape, True, True, True)
    unify.Build()
    return unify.Shape()


def build_brep(model: CADModel, source: LoopSource = LoopSource.AUTO) -> Brep:
    """The model's B-rep, Booleans in order; geometry that does not build is a reason, as
    in `solid.build_solid` (an empty sketch, a Boolean OCCT reports failed, an empty
    solid), and so is an exception OCCT raises (INVALID_BREP). Raises StepUnavailable
    without OCP."""
    require_ocp()
    try:
        return _built(model, source)
    except occt_errors() as exc:
        return Brep(None, INVALID_BREP, occt_detail(exc))


def _built(model: CADModel, source: LoopSource) -> Brep:
    """`build_brep` where OCCT may raise. Each extrusion's prisms are fused first and the
    Boolean takes them as one tool: a Boolean of many tools whose faces nearly coincide
    (the profiles of one sketch that share an arc) can leave an invalid solid."""
    result, gap = None, 0.0
    for i, ext in enumerate(model.extrusions):
        prisms = extrusion_prisms(ext, source)
        if not prisms:
            return Brep(None, "empty sketch", f"extrusion {i}")
        gap += polygon_gap(ext, source)
        tool = prisms[0] if len(prisms) == 1 else _boolean(Op.UNION, prisms[:1], prisms[1:])
        if result is None or tool is None:
            result = tool
        else:
            result = _boolean(ext.box.op, [result], [tool])
        if result is None:
            return Brep(None, "B-rep Boolean failed", f"after extrusion {i} ({ext.box.op.value})")
        if shape_volume(result) <= MIN_VOLUME:
            return Brep(None, "empty solid", f"after extrusion {i} ({ext.box.op.value})")
    return Brep(_unified(result), polygon_gap=gap)


def transformed(shape, matrix: np.ndarray):
    """The shape moved by a 4x4 affine matrix: exactly (gp_Trsf) when it is a similarity,
    else through OCCT's general transform, which turns the surfaces into B-splines."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_GTransform, BRepBuilderAPI_Transform
    from OCP.gp import gp_GTrsf, gp_Mat, gp_Trsf, gp_XYZ

    m = np.asarray(matrix, float)
    linear = m[:3, :3]
    gram = linear.T @ linear
    scale2 = float(np.trace(gram)) / 3.0
    if np.allclose(gram, scale2 * np.eye(3), rtol=0.0, atol=1e-12 * max(scale2, 1e-300)) and \
            np.linalg.det(linear) > 0:
        trsf = gp_Trsf()
        trsf.SetValues(*map(float, m[:3, :4].ravel()))
        return BRepBuilderAPI_Transform(shape, trsf, True).Shape()
    gtrsf = gp_GTrsf(gp_Mat(*map(float, linear.ravel())), gp_XYZ(*map(float, m[:3, 3])))
    return BRepBuilderAPI_GTransform(shape, gtrsf, True).Shape()


def normalization_matrix(model: CADModel) -> np.ndarray:
    """4x4 map of the model's normalized coordinates to its source units."""
    n = model.normalization
    m = np.eye(4)
    m[:3, :3] *= n.scale
    m[:3, 3] = n.offset
    return m
