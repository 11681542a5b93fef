"""Generation metrics against their definitions and known cases (COV and MMD: the search in
test_evaluate.py)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from recad_core.evaluation.metrics import jsd, normalize_cloud, occupancy, sample_surface, unique_and_novel
from recad_core.data.synth.generate import synth_model


def test_a_set_against_itself_has_zero_jsd():
    clouds = np.random.default_rng(0).normal(size=(5, 64, 3)).astype(np.float32)
    norm = np.stack([normalize_cloud(x) for x in clouds])
    assert jsd(occupancy(norm), occupancy(norm)) == pytest.approx(0.0, abs=1e-12)


def test_jsd_is_in_bits_so_disjoint_distributions_give_one():
    p, q = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    assert jsd(p, q) == pytest.approx(1.0)


def test_occupancy_counts_points_at_their_nearest_of_28_grid_points_spanning_the_cube():
    # grid points are at -1 + k * 2/27; 0.0 lies between points 13 and 14, -1 and 1 are the end points
    step = 2 / 27
    cloud = np.array([[[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [-1 + 13.4 * step, -1.0, -1.0]]])
    occ = occupancy(cloud).reshape(28, 28, 28)
    assert occ[0, 0, 0] == pytest.approx(1 / 3) and occ[27, 27, 27] == pytest.approx(1 / 3)
    assert occ[13, 0, 0] == pytest.approx(1 / 3)


def test_normalized_clouds_fit_the_unit_cube_and_centring_is_optional():
    pts = np.array([[2.0, 0, 0], [4.0, 0, 0], [3.0, 1.0, 0]])
    centred = normalize_cloud(pts)
    assert np.abs(centred).max() == pytest.approx(1.0) and np.allclose(centred.mean(axis=0), 0, atol=1e-6)
    assert np.abs(normalize_cloud(pts, center=False)).max() == pytest.approx(1.0)
    assert normalize_cloud(pts, center=False)[1, 0] == pytest.approx(1.0)


def test_surface_samples_lie_on_the_mesh_and_are_seeded():
    box = trimesh.creation.box((2, 2, 2))
    p = sample_surface(box, 500, seed=3)
    assert p.shape == (500, 3) and np.allclose(np.abs(p).max(axis=1), 1.0, atol=1e-5)
    assert np.array_equal(p, sample_surface(box, 500, seed=3))


def test_unique_counts_first_copies_and_novel_is_against_training_keys():
    from recad_core.part.dedup import model_key
    models = [synth_model(0, i) for i in range(3)]
    generated = [models[0], models[1], models[0], models[2]]
    unique, novel = unique_and_novel(generated, {model_key(models[2])})
    assert unique == pytest.approx(3 / 4)
    assert novel == pytest.approx(3 / 4)
