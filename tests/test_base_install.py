"""The base install (`pip install -e .`, no extras) in a fresh venv: no torch, no diffusers, and
still every command that samples, meshes or evaluates; what needs torch says which extra."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from recad_core.geometry.formats import MESH_FORMATS

ROOT = Path(__file__).resolve().parent.parent
pytestmark = [pytest.mark.network, pytest.mark.slow]


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """The venv's `recad` executable; pip reaches the package registry (or its cache)."""
    venv = tmp_path_factory.mktemp("base") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    done = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "-e", str(ROOT)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    return venv / "bin"


def recad(base: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([str(base / "recad"), *args], capture_output=True, text=True, env=env, timeout=900)


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def test_the_base_install_has_no_torch_diffusers_or_onnx(base):
    code = "import importlib.util as u; print([m for m in ('torch', 'diffusers', 'onnx') if u.find_spec(m)])"
    done = subprocess.run([str(base / "python"), "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


@pytest.mark.parametrize("mode", ["retrieval", "contour"])
def test_the_base_install_generates_from_noise_and_from_boxes_in_both_modes(base, tmp_path, mode):
    noise, boxes = tmp_path / "noise", tmp_path / "boxes"
    done = recad(base, "generate", "--count", "64", "--mode", mode, "--format", "json", "--out", str(noise))
    assert done.returncode == 0, done.stderr[-3000:]
    assert summary(noise)["valid"] == 64 and summary(noise)["options"]["backend"] == "onnx"
    done = recad(base, "generate", "--boxes", str(ROOT / "examples" / "table_boxes.json"), "--count", "4",
                 "--mode", mode, "--format", "json", "--out", str(boxes))
    assert done.returncode == 0, done.stderr[-3000:]
    # every table written is a valid part; in contour mode a table whose decoded sketches do not
    # fill their boxes in 8 candidates is left out (docs/results.md#box-layouts)
    written = len(list(boxes.glob("*.recad.json")))
    assert summary(boxes)["valid"] == written and written >= (4 if mode == "retrieval" else 1)


def test_the_base_install_completes_interpolates_meshes_in_every_format_and_evaluates(base, tmp_path):
    parts = tmp_path / "parts"
    assert recad(base, "generate", "--count", "6", "--format", "json", "--out", str(parts)).returncode == 0
    first, second = sorted(parts.glob("*.recad.json"))[:2]
    steps = [("generate", "--complete", str(first), "--count", "2", "--format", "json", "--out", str(tmp_path / "c")),
             ("interpolate", str(first), str(second), "--steps", "3", "--out", str(tmp_path / "i")),
             *(("mesh", str(parts), "--format", fmt, "--out", str(tmp_path / fmt)) for fmt in MESH_FORMATS),
             ("evaluate", "--generated", str(parts), "--reference", str(tmp_path / "stl"), "--runs", "1",
              "--points", "200", "--json", str(tmp_path / "eval.json"))]
    for args in steps:
        done = recad(base, *args)
        assert done.returncode == 0, (args[0], done.stderr[-3000:])
    assert summary(tmp_path / "c")["valid"] == 2
    assert len(list((tmp_path / "i").glob("*.recad.json"))) == 3
    assert all(len(list((tmp_path / fmt).glob(f"*.{fmt}"))) == 6 for fmt in MESH_FORMATS)
    row = json.loads((tmp_path / "eval.json").read_text())["tables"][0]["rows"][0]
    drawn = summary(parts)["candidates"]  # Valid is over every candidate the run drew, redrawn ones too
    assert row["COV"] > 0 and row["Valid"] == pytest.approx(100 * (drawn["drawn"] - drawn["invalid"]) / drawn["drawn"])


@pytest.mark.parametrize("args", [("generate", "--backend", "torch", "--count", "1"),
                                  ("export", "onnx", "--model", "procedural"),
                                  ("train", "vae", "--data", "unused")],
                         ids=["torch backend", "export onnx", "train"])
def test_what_needs_torch_names_the_extra_to_install(base, tmp_path, args):
    done = recad(base, *args, "--out", str(tmp_path / "o")) if args[0] != "export" else recad(base, *args)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "pip install 'recad[torch]'" in done.stderr
