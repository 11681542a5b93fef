"""Every file format a part is written in, and who offers which: one table, so `recad mesh`,
`recad generate`, Blender's Export Result and the Blender batch command list the same names
with the same meaning. Light on purpose (no trimesh, no OCP): the command lines and the
Blender extension read it while they register, before the geometry packages load.

What writes each format is `mesh_export` (the meshes), `step` (STEP), the batch runners
(json) and Blender (blend)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class Front(str, Enum):
    """Who writes part files for a user."""

    MESH = "recad mesh"
    GENERATE = "recad generate"
    BLENDER_EXPORT = "Blender's Export Result"
    BLENDER_BATCH = "blender --command recad generate"


#: The B-rep with true arcs and circles (needs the `step` extra, OCP).
STEP = "step"
#: `recad generate --format json`: the *.recad.json files alone.
JSON_ONLY = "json"
#: The Blender batch command's .blend with the results alone.
BLEND = "blend"


@dataclass(frozen=True)
class FileFormat:
    """A format's name (the --format value and the file suffix), its label and description
    (Blender's menus and --help), whether it is a triangle mesh (trimesh writes it and the
    validity check reads it back), whether it needs the `step` extra, and who offers it."""

    name: str
    label: str
    description: str
    fronts: frozenset[Front]
    mesh: bool = False
    needs_step: bool = False


_EVERYWHERE = frozenset(Front)
_COMMAND_LINE = frozenset({Front.MESH, Front.GENERATE})

TABLE = (
    FileFormat("stl", "STL", "Stereolithography (.stl)", _EVERYWHERE, mesh=True),
    FileFormat("obj", "OBJ", "Wavefront OBJ (.obj)", _EVERYWHERE, mesh=True),
    FileFormat("ply", "PLY", "Stanford polygon file (.ply)", _COMMAND_LINE, mesh=True),
    FileFormat("glb", "GLB", "Binary glTF (.glb)", _EVERYWHERE, mesh=True),
    FileFormat("3mf", "3MF", "3D Manufacturing Format (.3mf)", _COMMAND_LINE, mesh=True),
    FileFormat(STEP, "STEP", "STEP AP214 B-rep with true arcs and circles (.step)",
               _COMMAND_LINE | {Front.BLENDER_EXPORT}, needs_step=True),
    FileFormat(JSON_ONLY, "JSON", "the *.recad.json files alone", frozenset({Front.GENERATE})),
    FileFormat(BLEND, "Blend", "the .blend with the results alone", frozenset({Front.BLENDER_BATCH})),
)
#: The triangle meshes, in the table's order.
MESH_FORMATS = tuple(f.name for f in TABLE if f.mesh)


def offered_by(front: Front, *, step: bool = True) -> tuple[FileFormat, ...]:
    """The formats `front` offers, in the table's order; without `step` (OCP is not
    installed), those that need it are left out."""
    return tuple(f for f in TABLE if front in f.fronts and (step or not f.needs_step))


def names(front: Front) -> tuple[str, ...]:
    """The --format choices of `front`."""
    return tuple(f.name for f in offered_by(front))
