"""The safe reader of the build123d batch scripts: `ast` nodes -> plain model descriptions.

The scripts are programs, but they are read here as data only: the file is parsed with
`ast.parse` and every node is interpreted by this module, which accepts exactly the
constructs the dataset's SOURCES.md lists (BuildPart / BuildSketch / BuildLine blocks,
`Line`, `CenterArc`, `Circle` in `Locations`, `Ellipse`, `EllipticalCenterArc`, calls of
the `_nurbs_edge` helper, `make_face`, `extrude`, the `MODELS` dict) with literal numbers
only. Nothing is executed, imported, compiled or handed to an evaluator (not even
`ast.literal_eval`): numbers, tuples and lists are read node by node. Any other node in a
model function (another call, an attribute, a name, a loop, an import, a lambda) rejects
that model with the construct and its line; any other top-level statement rejects the file.
"""

from __future__ import annotations

import ast
import hashlib
import re
from dataclasses import dataclass, field

from ...errors import ImportSkip

#: Prefix of a model function's name; the rest is the Fusion 360 Gallery id.
MODEL_PREFIX = "model_"
#: A Fusion 360 Gallery id: design (two fields) and body number, ASCII only (it names a file).
ID_PATTERN = re.compile(r"[0-9A-Za-z]+_[0-9A-Za-z]+_[0-9A-Za-z_]+")
#: Fingerprint (see `_fingerprint`) of the `_nurbs_edge` helper every NURBS model of
#: zalo/Fusion360GalleryDataset-build123d (commit 014a2f8) defines. Only that helper's calls
#: are read as rational B-splines: a model with any other helper body is rejected.
NURBS_HELPER_FINGERPRINT = "4204d8296b7b80dd0925017e7cb6361c610f8b582afc8ce82fea64519dcbc581"
NURBS_HELPER = "_nurbs_edge"
#: Top-level imports a batch file may hold (never executed; anything else rejects the file).
_IMPORT_MODULES = ("build123d", "collections", "OCP")
#: build123d's named planes as (x_dir, z_dir) (its Plane class; y = z x x).
NAMED_PLANES = {
    "XY": ((1, 0, 0), (0, 0, 1)), "YZ": ((0, 1, 0), (1, 0, 0)), "ZX": ((0, 0, 1), (0, 1, 0)),
    "XZ": ((1, 0, 0), (0, -1, 0)), "YX": ((0, 1, 0), (0, 0, -1)), "ZY": ((0, 0, 1), (-1, 0, 0)),
}
MODES = ("ADD", "SUBTRACT", "INTERSECT")

Point = tuple[float, float]


@dataclass(frozen=True)
class LineSpec:
    start: Point
    end: Point


@dataclass(frozen=True)
class CenterArcSpec:
    """build123d `CenterArc`: angles in degrees, counter-clockwise for a positive size."""

    center: Point
    radius: float
    start_angle: float
    arc_size: float


@dataclass(frozen=True)
class CircleSpec:
    center: Point
    radius: float


@dataclass(frozen=True)
class EllipseSpec:
    """An ellipse or elliptical arc: parametric angles start -> end (degrees, counter-
    clockwise; equal angles make the whole ellipse), then turned by `rotation` degrees."""

    center: Point
    x_radius: float
    y_radius: float
    start_angle: float
    end_angle: float
    rotation: float


@dataclass(frozen=True)
class NurbsSpec:
    """The `_nurbs_edge` helper's arguments: a 2D rational B-spline, full knot vector."""

    control_points: tuple[Point, ...]
    weights: tuple[float, ...]
    knots: tuple[float, ...]
    degree: int


CurveSpec = LineSpec | CenterArcSpec | CircleSpec | EllipseSpec | NurbsSpec


@dataclass(frozen=True)
class FaceSpec:
    """One `make_face()` (a closed loop of curves) or one `Circle` / `Ellipse` face."""

    curves: tuple[CurveSpec, ...]
    subtract: bool
    line: int


@dataclass(frozen=True)
class SketchSpec:
    origin: tuple[float, float, float]
    x_dir: tuple[float, float, float]
    z_dir: tuple[float, float, float]
    faces: tuple[FaceSpec, ...]
    line: int
    comments: tuple[str, ...] = ()


@dataclass(frozen=True)
class ExtrudeSpec:
    sketches: tuple[int, ...]  # indexes into ModelSpec.sketches
    amount: float
    both: bool
    mode: str  # one of MODES
    taper: float
    line: int
    comments: tuple[str, ...] = ()


@dataclass(frozen=True)
class ModelSpec:
    id: str
    name: str
    description: str
    line: int
    sketches: tuple[SketchSpec, ...]
    extrudes: tuple[ExtrudeSpec, ...]


@dataclass
class BatchFile:
    """What one batch file holds: readable models, rejected ones, and Fusion's figures."""

    models: list[ModelSpec] = field(default_factory=list)
    rejected: list[tuple[str, ImportSkip]] = field(default_factory=list)  # (id, why)
    reference: dict[str, tuple[float, float]] = field(default_factory=dict)  # id -> (cm^3, cm^2)


class Rejected(Exception):
    """A construct outside the accepted ones: `construct` names it, `line` says where."""

    def __init__(self, construct: str, node: ast.AST | None, source_lines: list[str]) -> None:
        self.construct = construct if len(construct) <= 80 else construct[:77] + "..."  # a count's key
        self.line = getattr(node, "lineno", 0)
        text = source_lines[self.line - 1].strip() if 0 < self.line <= len(source_lines) else ""
        self.text = text if len(text) <= 80 else text[:77] + "..."
        super().__init__(f"{construct} at line {self.line}")

    def skip(self) -> ImportSkip:
        return ImportSkip(f"unsupported construct: {self.construct}", f"line {self.line}: {self.text}")


def _callee(node: ast.AST, depth: int = 0) -> str:
    """A short dotted name for what a call calls (for messages only; a long chain is cut)."""
    if depth >= 4:
        return "..."
    if isinstance(node, ast.Name):
        return node.id[:40]
    if isinstance(node, ast.Attribute):
        return f"{_callee(node.value, depth + 1)}.{node.attr[:40]}"
    if isinstance(node, ast.Call):
        return f"{_callee(node.func, depth + 1)}(...)"
    return type(node).__name__.lower()


def construct_name(node: ast.AST) -> str:
    """What a rejected node is, in a few words: 'call to open', 'lambda', 'for loop'."""
    if isinstance(node, ast.Expr):
        return construct_name(node.value)
    if isinstance(node, ast.Call):
        return f"call to {_callee(node.func)}"
    if isinstance(node, ast.Attribute):
        return f"attribute {_callee(node)}"
    if isinstance(node, ast.Name):
        return f"name {node.id}"
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        return "import"
    if isinstance(node, (ast.For, ast.AsyncFor, ast.While)):
        return "loop"
    if isinstance(node, (ast.Lambda, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return {ast.Lambda: "lambda", ast.ClassDef: "class"}.get(type(node), "function definition")
    return type(node).__name__.lower()


def _fingerprint(node: ast.AST) -> str:
    """SHA-256 of a canonical form of the node (type names, fields, constants; no positions;
    empty and None fields left out, so it does not change when Python adds a field)."""
    def canon(n) -> str:
        if isinstance(n, ast.AST):
            parts = [f"{k}={canon(v)}" for k, v in ast.iter_fields(n) if v is not None and v != []]
            return f"{type(n).__name__}({','.join(parts)})"
        if isinstance(n, list):
            return "[" + ",".join(canon(x) for x in n) + "]"
        return repr(n)
    return hashlib.sha256(canon(node).encode("utf-8")).hexdigest()


class _ModelReader:
    """Reads one model function; raises Rejected at the first construct it does not accept."""

    def __init__(self, lines: list[str]) -> None:
        self.lines = lines
        self.nurbs = False
        self.sketches: list[SketchSpec] = []
        self.extrudes: list[ExtrudeSpec] = []
        self.names: dict[str, int] = {}  # `with BuildSketch(...) as sk` -> sketch index
        self.pending: list[int] = []  # the sketches a plain extrude() takes (build123d's pending faces)

    def reject(self, node: ast.AST, construct: str | None = None):
        raise Rejected(construct or construct_name(node), node, self.lines)

    # --- values -------------------------------------------------------------------------

    def number(self, node: ast.AST) -> float:
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = self.number(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return float(node.value)
        self.reject(node, f"{construct_name(node)} where a number belongs")

    def integer(self, node: ast.AST) -> int:
        if isinstance(node, ast.Constant) and type(node.value) is int:
            return node.value
        self.reject(node, f"{construct_name(node)} where an integer belongs")

    def boolean(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Constant) and type(node.value) is bool:
            return node.value
        self.reject(node, f"{construct_name(node)} where True or False belongs")

    def vector(self, node: ast.AST, n: int) -> tuple[float, ...]:
        if isinstance(node, (ast.Tuple, ast.List)) and len(node.elts) == n:
            return tuple(self.number(e) for e in node.elts)
        self.reject(node, f"{construct_name(node)} where a {n}-vector belongs")

    def sequence(self, node: ast.AST, item) -> tuple:
        if isinstance(node, (ast.Tuple, ast.List)):
            return tuple(item(e) for e in node.elts)
        self.reject(node, f"{construct_name(node)} where a list belongs")

    def enum(self, node: ast.AST, owner: str, allowed) -> str:
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id == owner and node.attr in allowed):
            return node.attr
        self.reject(node)

    def arguments(self, call: ast.Call, positional: tuple[str, ...], keywords: tuple[str, ...] = (),
                  required: int | None = None) -> dict[str, ast.AST]:
        """The call's arguments by name: positional ones in order, then keywords; anything
        more (another keyword, *args, **kwargs, too many or too few) rejects the call."""
        name = _callee(call.func)
        if len(call.args) > len(positional) or any(isinstance(a, ast.Starred) for a in call.args):
            self.reject(call, f"{name} with {len(call.args)} positional arguments")
        args = dict(zip(positional, call.args))
        for kw in call.keywords:
            if kw.arg is None or kw.arg in args or kw.arg not in positional + keywords:
                self.reject(call, f"{name} keyword {kw.arg or '**'}")
            args[kw.arg] = kw.value
        needed = positional[: len(positional) if required is None else required]
        missing = [p for p in needed if p not in args]
        if missing:
            self.reject(call, f"{name} without {missing[0]}")
        return args

    def call(self, stmt: ast.stmt, allowed: tuple[str, ...]) -> tuple[str, ast.Call]:
        """A statement that is a plain call of one of the allowed names."""
        if (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Call)
                and isinstance(stmt.value.func, ast.Name) and stmt.value.func.id in allowed):
            return stmt.value.func.id, stmt.value
        self.reject(stmt)

    def with_block(self, stmt: ast.stmt, allowed: tuple[str, ...]) -> tuple[str, ast.Call, str | None]:
        """A `with NAME(...) [as alias]:` statement of one allowed context manager."""
        if isinstance(stmt, ast.With) and len(stmt.items) == 1:
            item = stmt.items[0]
            expr, alias = item.context_expr, item.optional_vars
            if (isinstance(expr, ast.Call) and isinstance(expr.func, ast.Name) and expr.func.id in allowed
                    and (alias is None or isinstance(alias, ast.Name))):
                return expr.func.id, expr, alias.id if alias is not None else None
        self.reject(stmt, f"with {construct_name(stmt.items[0].context_expr)}"
                    if isinstance(stmt, ast.With) and stmt.items else None)

    def comments(self, line: int) -> tuple[str, ...]:
        """The comment lines right above `line` (1-based), top to bottom, without '#'."""
        out = []
        i = line - 2
        while i >= 0 and self.lines[i].strip().startswith("#"):
            out.append(self.lines[i].strip().lstrip("#").strip())
            i -= 1
        return tuple(reversed(out))

    # --- model structure ----------------------------------------------------------------

    def model(self, fn: ast.FunctionDef, model_id: str, description: str) -> ModelSpec:
        if fn.args.args or fn.args.posonlyargs or fn.args.kwonlyargs or fn.args.vararg or fn.args.kwarg:
            self.reject(fn, "model function with parameters")
        if fn.decorator_list:
            self.reject(fn.decorator_list[0], "decorator")
        body = list(fn.body)
        name = ""
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            name = body.pop(0).value.value.strip()
            name = name[len("Model:"):].strip() if name.startswith("Model:") else name
        if body and isinstance(body[0], ast.FunctionDef) and body[0].name == NURBS_HELPER:
            helper = body.pop(0)
            if _fingerprint(helper) != NURBS_HELPER_FINGERPRINT:
                self.reject(helper, f"{NURBS_HELPER} helper that is not the dataset's")
            self.nurbs = True
        if not body:
            self.reject(fn, "model function without a BuildPart")
        kind, call, alias = self.with_block(body[0], ("BuildPart",))
        if call.args or call.keywords or alias != "part":
            self.reject(body[0], "BuildPart with arguments or another name")
        self.part(body[0].body)
        if len(body) < 2:
            self.reject(body[0], "model function without return part.part")
        ret = body[1]
        if len(body) > 2 or not (isinstance(ret, ast.Return) and isinstance(ret.value, ast.Attribute)
                and isinstance(ret.value.value, ast.Name) and ret.value.value.id == "part"
                and ret.value.attr == "part"):
            self.reject(ret)
        return ModelSpec(model_id, name, description, fn.lineno, tuple(self.sketches), tuple(self.extrudes))

    def part(self, body: list[ast.stmt]) -> None:
        for stmt in body:
            if isinstance(stmt, ast.With):
                _, call, alias = self.with_block(stmt, ("BuildSketch",))
                args = self.arguments(call, ("plane",))
                origin, x_dir, z_dir = self.plane(args["plane"])
                faces = self.sketch(stmt.body)
                self.sketches.append(SketchSpec(origin, x_dir, z_dir, tuple(faces), stmt.lineno,
                                                self.comments(stmt.lineno)))
                self.pending.append(len(self.sketches) - 1)
                if alias is not None:
                    self.names[alias] = len(self.sketches) - 1
            else:
                self.extrude(self.call(stmt, ("extrude",))[1])

    def plane(self, node: ast.AST):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "Plane":
            if node.attr not in NAMED_PLANES:
                self.reject(node)
            x_dir, z_dir = NAMED_PLANES[node.attr]
            return (0.0, 0.0, 0.0), tuple(map(float, x_dir)), tuple(map(float, z_dir))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "Plane":
            args = self.arguments(node, ("origin", "x_dir", "z_dir"))
            return tuple(self.vector(args[k], 3) for k in ("origin", "x_dir", "z_dir"))
        self.reject(node, f"{construct_name(node)} where a plane belongs")

    def extrude(self, call: ast.Call) -> None:
        args = self.arguments(call, ("to_extrude", "amount"), ("both", "taper", "mode"), required=0)
        if "to_extrude" in args:
            ref = args["to_extrude"]
            if not (isinstance(ref, ast.Attribute) and ref.attr == "sketch" and isinstance(ref.value, ast.Name)
                    and ref.value.id in self.names):
                self.reject(ref, f"extrude of {construct_name(ref)}")
            sketches = (self.names[ref.value.id],)
        else:
            if not self.pending:
                self.reject(call, "extrude without a pending sketch")
            sketches = tuple(self.pending)
            self.pending = []  # build123d consumes the pending faces of every sketch since the last extrude
        if "amount" not in args:
            self.reject(call, "extrude without amount")
        self.extrudes.append(ExtrudeSpec(
            sketches, self.number(args["amount"]),
            self.boolean(args["both"]) if "both" in args else False,
            self.enum(args["mode"], "Mode", MODES) if "mode" in args else "ADD",
            self.number(args["taper"]) if "taper" in args else 0.0,
            call.lineno, self.comments(call.lineno)))

    def sketch(self, body: list[ast.stmt]) -> list[FaceSpec]:
        faces: list[FaceSpec] = []
        edges: tuple[CurveSpec, ...] | None = None  # a BuildLine's edges until make_face
        for stmt in body:
            if isinstance(stmt, ast.With):
                kind, call, alias = self.with_block(stmt, ("BuildLine", "Locations"))
                if edges is not None:
                    self.reject(stmt, "BuildLine without make_face")
                if alias is not None:
                    self.reject(stmt, f"{kind} with a name")
                if kind == "BuildLine":
                    self.arguments(call, ())
                    edges = self.build_line(stmt.body)
                    if not edges:
                        self.reject(stmt, "empty BuildLine")
                else:
                    at = self.vector(self.arguments(call, ("location",))["location"], 2)
                    faces.extend(self.sketch_object(s, at) for s in stmt.body)
                continue
            name, call = self.call(stmt, ("make_face", "Circle", "Ellipse"))
            if name == "make_face":
                args = self.arguments(call, (), ("mode",))
                mode = self.enum(args["mode"], "Mode", ("ADD", "SUBTRACT")) if "mode" in args else "ADD"
                if edges is None:
                    self.reject(stmt, "make_face without a BuildLine")
                faces.append(FaceSpec(edges, mode == "SUBTRACT", stmt.lineno))
                edges = None
            else:
                if edges is not None:
                    self.reject(stmt, "BuildLine without make_face")
                faces.append(self.sketch_object(stmt, (0.0, 0.0)))
        if edges is not None:
            self.reject(body[-1], "BuildLine without make_face")
        return faces

    def sketch_object(self, stmt: ast.stmt, at: Point) -> FaceSpec:
        """A `Circle(r)` or `Ellipse(rx, ry[, rotation=])` face centred at `at`."""
        name, call = self.call(stmt, ("Circle", "Ellipse"))
        if name == "Circle":
            r = self.number(self.arguments(call, ("radius",))["radius"])
            return FaceSpec((CircleSpec(at, r),), False, stmt.lineno)
        args = self.arguments(call, ("x_radius", "y_radius", "rotation"), required=2)
        rotation = self.number(args["rotation"]) if "rotation" in args else 0.0
        spec = EllipseSpec(at, self.number(args["x_radius"]), self.number(args["y_radius"]), 0.0, 0.0, rotation)
        return FaceSpec((spec,), False, stmt.lineno)

    def build_line(self, body: list[ast.stmt]) -> tuple[CurveSpec, ...]:
        allowed = ("Line", "CenterArc", "EllipticalCenterArc") + ((NURBS_HELPER,) if self.nurbs else ())
        curves: list[CurveSpec] = []
        for stmt in body:
            name, call = self.call(stmt, allowed)
            if name == "Line":
                a = self.arguments(call, ("start", "end"))
                curves.append(LineSpec(self.vector(a["start"], 2), self.vector(a["end"], 2)))
            elif name == "CenterArc":
                a = self.arguments(call, ("center", "radius", "start_angle", "arc_size"))
                curves.append(CenterArcSpec(self.vector(a["center"], 2), self.number(a["radius"]),
                                            self.number(a["start_angle"]), self.number(a["arc_size"])))
            elif name == "EllipticalCenterArc":
                a = self.arguments(call, ("center", "x_radius", "y_radius", "start_angle", "end_angle",
                                          "rotation"), required=3)
                curves.append(EllipseSpec(self.vector(a["center"], 2), self.number(a["x_radius"]),
                                          self.number(a["y_radius"]),
                                          self.number(a["start_angle"]) if "start_angle" in a else 0.0,
                                          self.number(a["end_angle"]) if "end_angle" in a else 90.0,
                                          self.number(a["rotation"]) if "rotation" in a else 0.0))
            else:
                a = self.arguments(call, ("ctrl_pts", "weights", "knots", "degree"))
                curves.append(NurbsSpec(self.sequence(a["ctrl_pts"], lambda e: self.vector(e, 2)),
                                        self.sequence(a["weights"], self.number),
                                        self.sequence(a["knots"], self.number),
                                        self.integer(a["degree"])))
        return tuple(curves)


def _reference_table(node: ast.Assign, lines: list[str]) -> dict[str, tuple[float, float]]:
    """`MODELS = {"model_<id>": {"func": model_<id>, "volume": v, "area": a}, ...}`."""
    reader = _ModelReader(lines)
    if not isinstance(node.value, ast.Dict):
        reader.reject(node.value, f"MODELS as {construct_name(node.value)}")
    table = {}
    for key, value in zip(node.value.keys, node.value.values):
        if not (isinstance(key, ast.Constant) and isinstance(key.value, str) and isinstance(value, ast.Dict)):
            reader.reject(value, "MODELS entry that is not \"model_<id>\": {...}")
        fields = {}
        for k, v in zip(value.keys, value.values):
            if not (isinstance(k, ast.Constant) and k.value in ("func", "volume", "area")):
                reader.reject(v, "MODELS field other than func, volume, area")
            if k.value == "func":
                if not (isinstance(v, ast.Name) and v.id == key.value):
                    reader.reject(v, "MODELS func that is not its own model function")
            else:
                fields[k.value] = reader.number(v)
        if set(fields) != {"volume", "area"}:
            reader.reject(value, "MODELS entry without volume and area")
        table[key.value[len(MODEL_PREFIX):]] = (fields["volume"], fields["area"])
    return table


def _is_main_guard(node: ast.stmt) -> bool:
    """`if __name__ == "__main__":` (the block is the batch file's own runner; never read)."""
    test = getattr(node, "test", None)
    return (isinstance(node, ast.If) and isinstance(test, ast.Compare) and isinstance(test.left, ast.Name)
            and test.left.id == "__name__" and len(test.ops) == 1 and isinstance(test.ops[0], ast.Eq)
            and len(test.comparators) == 1 and isinstance(test.comparators[0], ast.Constant)
            and test.comparators[0].value == "__main__")


def _top_level_problem(node: ast.stmt, lines: list[str]) -> Rejected | None:
    """None for a statement a batch file may hold at top level, else why not."""
    if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
        return None  # the file's docstring
    if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
            and node.module.split(".")[0] in _IMPORT_MODULES:
        return None
    if isinstance(node, ast.FunctionDef) and node.name.startswith(MODEL_PREFIX):
        return None
    if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name) \
            and node.targets[0].id == "MODELS":
        return None
    if _is_main_guard(node):
        return None
    construct = construct_name(node)
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        names = node.names[0].name if isinstance(node, ast.Import) else node.module
        construct = f"import of {names}"
    return Rejected(construct, node, lines)


def _description(lines: list[str], line: int) -> str:
    """The `# Description: ...` comment right above the model function."""
    i = line - 2
    while i >= 0 and lines[i].strip().startswith("#"):
        text = lines[i].strip().lstrip("#").strip()
        if text.startswith("Description:"):
            return text[len("Description:"):].strip()
        i -= 1
    return ""


def read_batch(text: str) -> BatchFile:
    """Every model of one batch file's text, read as data. A model function with a construct
    outside the accepted ones is that model's rejection; a top-level statement outside them
    (or a malformed MODELS table) rejects every model of the file, none of which is read.
    Raises ImportSkip only when the text does not parse (then no model id is known)."""
    try:
        tree = ast.parse(text)
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        raise ImportSkip("unreadable file", f"{type(exc).__name__}: {exc}") from None
    lines = text.splitlines()
    out = BatchFile()
    functions = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith(MODEL_PREFIX)]
    try:
        for node in tree.body:
            problem = _top_level_problem(node, lines)
            if problem is not None:
                raise problem
        for node in tree.body:
            if isinstance(node, ast.Assign):
                out.reference.update(_reference_table(node, lines))
    except Rejected as exc:
        skip = exc.skip()
        whole_file = ImportSkip(skip.reason, f"{skip.detail} (at file level: no model of the file is read)")
        out.rejected = [(fn.name[len(MODEL_PREFIX):], whole_file) for fn in functions]
        return out
    for fn in functions:
        model_id = fn.name[len(MODEL_PREFIX):]
        if not ID_PATTERN.fullmatch(model_id):
            out.rejected.append((model_id, ImportSkip("malformed model id", f"line {fn.lineno}: {fn.name}")))
            continue
        try:
            out.models.append(_ModelReader(lines).model(fn, model_id, _description(lines, fn.lineno)))
        except Rejected as exc:
            out.rejected.append((model_id, exc.skip()))
    return out
