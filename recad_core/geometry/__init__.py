"""Where sketches become solids and solids become files: contour extraction (`contours`),
prisms and Booleans (`solid`), the one validity check (`validity`), one-piece parts
(`pieces`), unions shown to stay in pieces without their Booleans (`apart`), the file
formats and who offers which (`formats`), mesh export (`mesh_export`), the B-rep and STEP
export (`brep`, `step`) and CPU preview pictures (`preview`).

May import: the base modules and `part`. Never the data importers, the networks or the
pipeline (`generation`), so geometry runs and tests without torch.
"""
