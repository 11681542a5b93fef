"""Blender glue that is not an operator: properties, panel, preferences, the scene bridge
(cube empties <-> boxes, models -> objects, images <-> rasters), generation in the scene, and
the `blender --command recad` handler. Imports only downwards (bpy and recad_core)."""
