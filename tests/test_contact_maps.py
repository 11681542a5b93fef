"""Contact maps: each frame sees where the model's other boxes meet its sketch face."""

import numpy as np
import pytest
torch = pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")
from helpers import box

from recad_core.generation import encoding as enc
from recad_core.generation.networks.contact_maps import CONTACT_CHANNELS, contact_maps
from recad_core.generation.networks.sketch_denoiser import SketchDenoiser

UNION, SUBTRACT = 0, 1
PLATE = box((-1, -1, -1), (1, 1, -0.8))  # z-plate, face u = x, v = y


def maps_of(*boxes) -> np.ndarray:
    rows = [np.concatenate([enc.box_coords(b), enc.guidance_vector(b.direction, b.op)]) for b in boxes]
    return contact_maps(torch.as_tensor(np.array(rows, np.float32))[None])[0].numpy()


def test_a_boss_on_a_plate_marks_the_cell_under_it_and_sees_the_plate_everywhere():
    boss = box((0.5, 0.5, -0.8), (1, 1, 0))  # the plate's top-right quarter of a quarter: u, v in 0.75..1
    maps = maps_of(PLATE, boss)
    expected = np.zeros((4, 4))
    expected[0, 3] = 1.0  # row 0 is v = 1, column 3 is u = 1
    np.testing.assert_allclose(maps[0, UNION], expected, atol=1e-6)
    np.testing.assert_allclose(maps[1, UNION], np.ones((4, 4)), atol=1e-6)
    assert not maps[:, SUBTRACT].any()


def test_a_cut_goes_to_its_own_channel():
    hole = box((-0.5, -0.5, -1), (0.5, 0.5, -0.8), op="subtract")  # u, v in 0.25..0.75
    maps = maps_of(PLATE, hole)
    assert not maps[0, UNION].any()
    np.testing.assert_allclose(maps[0, SUBTRACT][1:3, 1:3], np.ones((2, 2)), atol=1e-6)
    assert maps[0, SUBTRACT].sum() == 4.0


def test_a_box_beside_a_side_marks_that_side_only():
    plate = box((-1, -1, -1), (0.5, 1, -0.8))
    wall = box((0.5, -1, -1), (0.7, 1, 0), direction="x")  # stands against the plate's x = 0.5 side
    side = maps_of(plate, wall)[0, UNION]
    assert side[:, 3].min() > 0 and not side[:, :3].any()


def test_boxes_apart_padding_copies_and_the_box_itself_mark_nothing():
    far = box((-1, -1, 0.5), (1, 1, 1))
    maps = maps_of(PLATE, PLATE, far)
    assert not maps.any()


def test_rotated_frames_use_each_box_s_own_u_and_v():
    # an x-plate (u = y, v = z) with a boss at high y, low z
    plate = box((-1, -1, -1), (-0.8, 1, 1), direction="x")
    boss = box((-0.8, 0.5, -1), (0, 1, -0.5), direction="x")
    expected = np.zeros((4, 4))
    expected[3, 3] = 1.0  # v (z) low is the bottom row, u (y) high the last column
    np.testing.assert_allclose(maps_of(plate, boss)[0, UNION], expected, atol=1e-6)


def test_the_denoiser_with_contact_maps_takes_them_as_extra_channels_and_old_configs_load_without():
    tiny = dict(cond_dim=16, own_box_channels=2, block_channels=(8, 16), head_dim=8, groups=4)
    with_maps, without = SketchDenoiser(contact_maps=True, **tiny), SketchDenoiser(**tiny)
    assert with_maps.unet.config.in_channels == without.unet.config.in_channels + CONTACT_CHANNELS
    assert without.config.contact_maps is False
    boxes = torch.zeros(2, 3, enc.BOX_DIMS)
    out = with_maps(torch.randn(2, 3, 3, 4, 4), boxes, torch.tensor([10, 500]))
    assert out.shape == (2, 3, 3, 4, 4)
