"""Training augmentation: the 24 axis relabellings and mirror flips keep a part a valid part,
and the training arrays move exactly as the part does."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import box, circle_loop, model_of, polygon_loop

from recad_core.training.augment import SYMMETRIES, flip_raster, flip_sketch, transform_boxes, transform_model
from recad_core.part.curves import Arc, Line, Loop, Profile
from recad_core.generation.encoding import encode_model
from recad_core.part.recad_json import save
from recad_core.part.sketch import Sketch
from recad_core.geometry.validity import check_part


def l_bracket() -> object:
    """A part with no symmetry at all: an L plate with a rounded corner and an off-centre hole,
    and a boss standing on one arm."""
    outer = Loop((Line((0.0, 0.0), (2.0, 0.0)), Line((2.0, 0.0), (2.0, 0.6)),
                  Arc((2.0, 0.6), (1.7, 0.9), (1.4, 0.6)), Line((1.4, 0.6), (0.6, 0.6)),
                  Line((0.6, 0.6), (0.6, 1.5)), Line((0.6, 1.5), (0.0, 1.5)), Line((0.0, 1.5), (0.0, 0.0))))
    plate = Sketch.from_profiles([Profile(outer, (circle_loop(0.3, 1.1, 0.15),))], (2.0, 1.5))
    boss = Sketch.from_profiles([Profile(polygon_loop([(0, 0), (1, 0), (0.2, 1)]))], (1.0, 1.0))
    return model_of((box((-1.0, -0.8, -0.5), (0.6, 0.4, -0.2), "z"), plate),
                    (box((0.1, -0.8, -0.2), (0.5, -0.4, 0.7), "z"), boss))


def test_there_are_24_distinct_symmetries() -> None:
    coords = np.array([0.1, -0.2, -0.9, 0.5, 0.3, 0.4], np.float32)
    guide = np.array([0, 0, 1, 1, 0], np.float32)
    images = {tuple(transform_boxes(coords, guide, s)[0]) + tuple(transform_boxes(coords, guide, s)[1]) for s in SYMMETRIES}
    assert len(SYMMETRIES) == len(images) == 24


@pytest.mark.parametrize("symmetry", SYMMETRIES)
def test_a_mapped_part_is_the_same_solid_moved(symmetry) -> None:
    part = l_bracket()
    before, after = check_part(part), check_part(transform_model(part, symmetry))
    assert before.valid and after.valid
    assert after.solid.manifold.volume() == pytest.approx(before.solid.manifold.volume(), rel=1e-6)
    # the mapped part's bounds are the mapped bounds of the original
    lo, hi = before.mesh.bounds
    lo, hi = np.roll(lo, symmetry.shift), np.roll(hi, symmetry.shift)
    mirror = np.asarray(symmetry.mirror)
    expected = np.where(mirror, -hi, lo), np.where(mirror, -lo, hi)
    assert np.allclose(after.mesh.bounds, expected, atol=1e-5)


def test_a_mirrored_sketch_rasterizes_to_the_mirrored_image() -> None:
    sketch = l_bracket().extrusions[0].sketch
    for code in range(4):
        mirrored = flip_sketch(sketch, code)
        redrawn = Sketch.from_profiles(mirrored.profiles, mirrored.frame)
        assert np.array_equal(redrawn.raster, flip_raster(sketch.raster, code))
        assert np.array_equal(mirrored.raster, redrawn.raster)


@pytest.mark.parametrize("symmetry", SYMMETRIES[::5])
def test_the_training_arrays_move_as_the_part_does(symmetry) -> None:
    part = l_bracket()
    plain, moved = (encode_model(m, 4, np.random.default_rng(0)) for m in (part, transform_model(part, symmetry)))
    coords, guide, codes = transform_boxes(plain["coords"], plain["guide"], symmetry)
    assert np.allclose(coords, moved["coords"], atol=1e-6) and np.array_equal(guide, moved["guide"])
    assert all(np.array_equal(flip_raster(r, c), m) for r, c, m in zip(plain["raster"], codes, moved["raster"]))


@pytest.fixture
def training():
    """recad_core.training.data, which builds torch datasets."""
    pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")
    from recad_core.training import data

    return data


def test_augmented_epochs_show_each_part_under_some_symmetry(training, tmp_path: Path) -> None:
    part = l_bracket()
    save(part, tmp_path / "bracket.recad.json")
    data = training.load_training_data(tmp_path, n_max=3, augment=True)
    assert len(data.rasters) == 8  # two sketches, each in four mirror images, none alike
    images = [encode_model(transform_model(part, s), 3, np.random.default_rng(0)) for s in SYMMETRIES]
    seen = set()
    for epoch in range(40):
        arrays = training.box_sets(data, np.random.default_rng([7, epoch]))
        for slot in range(3):
            coords, raster = arrays["coords"][0, slot], data.rasters[arrays["raster"][0, slot]]
            match = [k for k, im in enumerate(images) for c, r in zip(im["coords"], im["raster"])
                     if np.allclose(c, coords, atol=1e-6) and np.array_equal(r, raster)]
            assert match
            seen.update(match)
    assert len(seen) > 12  # the epochs wander over the symmetries
    # a retrieval entry for a mirror image carries mirrored vector loops
    for v in range(len(data.rasters)):
        sketch = data.sketch(v)
        assert np.array_equal(sketch.raster, data.rasters[v]) and sketch.profiles


def test_one_piece_only_skips_parts_that_fall_apart(training, tmp_path: Path) -> None:
    square = Sketch(np.ones((32, 32), bool))
    save(model_of((box((-1, -1, -1), (-0.5, -0.5, -0.5)), square), (box((0.5, 0.5, 0.5), (1, 1, 1)), square)),
         tmp_path / "apart.recad.json")
    save(model_of((box(), square)), tmp_path / "cube.recad.json")
    data = training.load_training_data(tmp_path, n_max=3, one_piece_only=True)
    assert (len(data.models), data.in_pieces) == (1, 1)
    assert training.load_training_data(tmp_path, n_max=3).in_pieces == 0
