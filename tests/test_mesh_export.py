"""Mesh export through trimesh: every format, source units, atomic writes. What makes an
export valid is tested in test_validity.py."""

import io

import numpy as np
import pytest
import trimesh

from recad_core.part.curves import Profile
from recad_core.geometry.mesh_export import FORMATS, export_mesh, mesh_bytes, to_trimesh
from recad_core.part.model import Normalization
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import build_solid
from recad_core.geometry.validity import read_back

from helpers import box, circle_loop, full_sketch, model_of, rect_loop


@pytest.fixture(scope="module")
def solid():
    """A valid model with a curved through-hole and a boss: genus 1, non-trivial mesh."""
    plate = Sketch.from_profiles([Profile(rect_loop(0.0, 0.0, 1.0, 0.5), (circle_loop(0.3, 0.25, 0.1),))],
                                 (1.0, 0.5))
    m = model_of((box((-1, -0.5, -0.1), (1, 0.5, 0.1), "z"), plate),
                 (box((0.2, -0.3, 0.1), (0.8, 0.3, 0.5), "z"), full_sketch()))
    s = build_solid(m)
    assert s.valid, s.reason
    return s.manifold


def test_formats():
    assert set(FORMATS) == {"stl", "obj", "ply", "glb", "3mf"}


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_format_reads_back_as_a_closed_manifold(solid, fmt):
    data = mesh_bytes(solid, fmt)
    assert isinstance(data, bytes) and data
    assert read_back(data, fmt)[1] is None
    back = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh")
    back.merge_vertices()
    assert back.is_watertight
    assert back.volume == pytest.approx(solid.volume(), rel=1e-5)


@pytest.mark.parametrize("fmt", FORMATS)
def test_normalization_puts_the_mesh_in_source_units(solid, fmt):
    norm = Normalization(25.0, (100.0, -50.0, 10.0))
    data = mesh_bytes(solid, fmt, norm)
    assert read_back(data, fmt)[1] is None
    back = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh")
    lo, hi = np.asarray(solid.bounding_box()[:3]), np.asarray(solid.bounding_box()[3:])
    np.testing.assert_allclose(back.bounds, [lo * 25 + norm.offset, hi * 25 + norm.offset], atol=1e-3)


def test_to_trimesh_keeps_the_solid(solid):
    mesh = to_trimesh(solid)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(solid.volume(), rel=1e-6)  # float32 vertices
    assert mesh.euler_number == 2 - 2 * solid.genus()


def test_unknown_format_raises(solid):
    with pytest.raises(ValueError, match="unknown mesh format 'step'"):
        mesh_bytes(solid, "step")


def test_export_mesh_by_suffix_atomically(solid, tmp_path):
    for fmt in FORMATS:
        path = export_mesh(solid, tmp_path / "out" / f"part.{fmt.upper()}")
        assert read_back(path.read_bytes(), fmt)[1] is None
    explicit = export_mesh(solid, tmp_path / "out" / "named.bin", fmt="ply")
    assert read_back(explicit.read_bytes(), "ply")[1] is None
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == sorted([f"part.{f.upper()}" for f in FORMATS] + ["named.bin"])  # no temp files
