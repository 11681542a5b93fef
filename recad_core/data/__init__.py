"""Data: importers that read files as data, never as code (`deepcad`, `fusion360/`), the
procedural parts (`synth/`), the steps they share (`normalize`, `source_models`), train /
validation / test splits (`splits`) and folders of parts loaded with their bad files
reported (`dataset`).

May import: the base modules, `part` and `geometry`. Never `generation`, `training`,
`evaluation`, `batch` or `commands`.
"""
