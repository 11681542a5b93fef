"""RECAD extension entry: the one place that registers classes and the `recad` command.

Registration has two phases so that it stays light and never fails for a missing package:
the properties, preferences, panel and box operator (and its Add menu entry) always
register; the generation operators (and File > Export) register only when ONNX Runtime,
OpenCV, manifold3d, trimesh and safetensors can be found (found, not imported: the model loads
on first use). Without them the panel and the preferences say what is missing.
"""

from __future__ import annotations

import bpy

from . import operators
from .recad_blender import command, deps, menus, model_loader, panel, preferences, properties, saving

_registered: list = []
_cli_handle = None


def _register_classes(classes) -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
        _registered.append(cls)


def register() -> None:
    global _cli_handle
    properties.register()
    _register_classes((preferences.RecadPreferences, *panel.CLASSES, *operators.BASE_CLASSES))
    menus.register_add()
    saving.register()
    missing = deps.missing()
    if missing:
        print(f"RECAD: {deps.message(missing)}")
    else:
        _register_classes(operators.generation_classes())
        menus.register_export()
    _cli_handle = bpy.utils.register_cli_command("recad", command.main)


def unregister() -> None:
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    menus.unregister()
    saving.unregister()
    while _registered:
        bpy.utils.unregister_class(_registered.pop())
    properties.unregister()
    model_loader.forget()


def cli_main(argv: list[str]) -> int:
    """The `blender --command recad ...` handler, for callers without Blender's C dispatch."""
    return command.main(argv)
