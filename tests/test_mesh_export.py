"""Mesh export through trimesh: every mesh format of the format table, in source units. What
makes an export valid is tested in test_validity.py."""

import io

import numpy as np
import pytest
import trimesh

from recad_core.part.curves import Profile
from recad_core.geometry.formats import MESH_FORMATS, TABLE
from recad_core.geometry.mesh_export import encode_mesh, to_trimesh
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


def test_only_the_tables_meshes_go_to_trimesh_each_named_as_the_suffix_it_is_read_by(solid, tmp_path):
    """A mesh format's name is its files' suffix, and trimesh (as other tools) reads such a file
    by the suffix alone as the same solid; the table's other formats (STEP, json, blend) are
    written elsewhere, so encode_mesh refuses them."""
    mesh = to_trimesh(solid)
    for fmt in TABLE:
        if not fmt.mesh:
            with pytest.raises(ValueError, match=f"unknown mesh format '{fmt.name}'"):
                encode_mesh(mesh, fmt.name)
            continue
        path = tmp_path / f"part.{fmt.name}"
        path.write_bytes(encode_mesh(mesh, fmt.name))
        back = trimesh.load(str(path), force="mesh")
        back.merge_vertices()
        assert back.is_watertight and back.volume == pytest.approx(solid.volume(), rel=1e-5), fmt.name


@pytest.mark.parametrize("fmt", MESH_FORMATS)
def test_every_format_reads_back_as_a_closed_manifold(solid, fmt):
    data = encode_mesh(to_trimesh(solid), fmt)
    assert isinstance(data, bytes) and data
    assert read_back(data, fmt)[1] is None
    back = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh")
    back.merge_vertices()
    assert back.is_watertight
    assert back.volume == pytest.approx(solid.volume(), rel=1e-5)


@pytest.mark.parametrize("fmt", MESH_FORMATS)
def test_normalization_puts_the_mesh_in_source_units(solid, fmt):
    norm = Normalization(25.0, (100.0, -50.0, 10.0))
    data = encode_mesh(to_trimesh(solid, norm), fmt)
    assert read_back(data, fmt)[1] is None
    back = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh")
    lo, hi = np.asarray(solid.bounding_box()[:3]), np.asarray(solid.bounding_box()[3:])
    np.testing.assert_allclose(back.bounds, [lo * 25 + norm.offset, hi * 25 + norm.offset], atol=1e-3)


def test_to_trimesh_keeps_the_solid(solid):
    mesh = to_trimesh(solid)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(solid.volume(), rel=1e-6)  # float32 vertices
    assert mesh.euler_number == 2 - 2 * solid.genus()


def test_unknown_format_raises_naming_the_choices(solid):
    with pytest.raises(ValueError, match="unknown mesh format 'dxf'; choose one of stl, obj"):
        encode_mesh(to_trimesh(solid), "dxf")

