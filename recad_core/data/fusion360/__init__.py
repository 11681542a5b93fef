"""The Fusion 360 Gallery reconstruction importer (build123d scripts read as data).

`reader` parses a batch file with `ast` and accepts only the constructs the dataset uses;
`sampling` turns NURBS edges and ellipses into polylines; `semantics` gives the read model
its build123d meaning as extrusions in centimetres; `splits` assigns splits by design;
`importer` runs a folder on several processes, checks every part and writes the report.
"""

from .importer import import_fusion360

__all__ = ["import_fusion360"]
