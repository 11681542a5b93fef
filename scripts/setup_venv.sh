#!/usr/bin/env bash
# Make .venv in the repo root (if absent) and install RECAD with every extra into it: torch
# (training, export, the torch backend), test, Blender (bpy), Fusion 360 importer (scipy),
# STEP export (OCP) and Ray (recad generate --ray).
# torch goes in first, by exact version: 2.13.0 is the CPU wheel on the project's machines;
# left to the dependency resolver, an unpinned request could fetch a CUDA build of several GB.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q torch==2.13.0
.venv/bin/python -m pip install -q -e '.[torch,test,blender,fusion360,step,ray]'
