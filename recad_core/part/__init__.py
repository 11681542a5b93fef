"""The representation of a part and its file format: extrusion boxes (`boxes`), vector
loops (`curves`), binary rasters (`raster`), sketches (`sketch`), the `CADModel` itself
(`model`), the versioned `*.recad.json` format (`recad_json`) and duplicate keys (`dedup`).

May import: the shared base modules (`errors`, `defaults`, `fields`, `fileio`) only. Pure
values and their rules, no geometry kernel, no networks.
"""
