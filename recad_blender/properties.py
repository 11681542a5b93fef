"""`obj.recad`: what a RECAD object is (a box the user laid out, one generated extrusion, a
combined result, or the canvas a sketch is painted on) and the extrusion parameters it
carries."""

import bpy
from bpy.props import EnumProperty, IntProperty, PointerProperty, StringProperty

ROLES = [
    ("NONE", "None", "Not a RECAD object"),
    ("BOX", "Box", "An extrusion box laid out by the user (a cube empty)"),
    ("EXTRUSION", "Extrusion", "One generated extrusion (hidden; its sketch is editable)"),
    ("RESULT", "Result", "A generated model: all extrusions combined by their Booleans"),
    ("CANVAS", "Canvas", "The plane on an extrusion's sketch face that Texture Paint paints the sketch on"),
]
DIRECTIONS = [("X", "X", "Extrude along X"), ("Y", "Y", "Extrude along Y"), ("Z", "Z", "Extrude along Z")]
OPS = [("UNION", "Union", "Add material"), ("SUBTRACT", "Subtract", "Cut material away")]
#: Data RECAD made (meshes, images, materials, its collection) carry this custom property, so
#: only those are ever removed.
TAG = "recad_output"


class RecadObjectProperties(bpy.types.PropertyGroup):
    role: EnumProperty(name="Role", items=ROLES, default="NONE")
    direction: EnumProperty(name="Direction", items=DIRECTIONS, default="Z")
    op: EnumProperty(name="Operation", items=OPS, default="UNION")
    order: IntProperty(name="Order", min=0, description="Booleans apply in this order (then by name)")
    sketch: PointerProperty(name="Sketch", type=bpy.types.Image,
                            description="The extrusion's sketch: white is material, black is empty")
    # Generated objects only:
    model: StringProperty(name="Model", description="The result's CAD model (recad JSON)", options={"HIDDEN"})
    group: StringProperty(name="Group", description="Which action made this result; regenerating "
                          "replaces the results of the same action", options={"HIDDEN"})


def extrusions_of(result) -> list:
    """A result's extrusion objects in Boolean order."""
    return sorted((c for c in result.children if c.recad.role == "EXTRUSION"), key=lambda c: c.recad.order)


def canvas_of(extrusion):
    """The extrusion's canvas (while its sketch is being painted), or None."""
    return next((c for c in extrusion.children if c.recad.role == "CANVAS"), None)


def register() -> None:
    bpy.utils.register_class(RecadObjectProperties)
    bpy.types.Object.recad = PointerProperty(type=RecadObjectProperties)


def unregister() -> None:
    del bpy.types.Object.recad
    bpy.utils.unregister_class(RecadObjectProperties)
