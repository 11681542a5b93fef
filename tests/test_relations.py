"""Relations between extrusions (coaxial, centred, equal size) and their shares in a dataset."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from recad_core.cli import main
from recad_core.data.dataset import dataset_stats, format_stats
from recad_core.part.recad_json import save
from recad_core.part.relations import (RELATION_TOLERANCE, centred, coaxial, equal_size, relation_shares,
                                       relations)

from helpers import box, full_sketch, model_of

TOL = RELATION_TOLERANCE
SHAFT = box((-0.2, -0.2, -1.0), (0.2, 0.2, 1.0), "z")
COLLAR = box((-0.5, -0.5, -0.2), (0.5, 0.5, 0.2), "z")
PLATE = box((-1.0, -1.0, -0.1), (1.0, 1.0, 0.1), "z")
BOSS = box((-0.3, -0.3, 0.1), (0.3, 0.3, 0.5), "z")
POST = box((-0.1, -0.1, -1.0), (0.1, 0.1, 1.0), "z")
CROSS_BAR = box((-0.8, -0.05, 0.4), (0.8, 0.05, 0.5), "x")           # centre (0, 0, 0.45)
LEG_A = box((-0.9, -0.9, -1.0), (-0.7, -0.7, 0.0), "z")
LEG_B = box((0.7, 0.7, -1.0), (0.9, 0.9, 0.0), "z")
RING_LOW = box((-0.5, -0.5, -1.0), (0.5, 0.5, -0.5), "z")
RING_HIGH = box((-0.5, -0.5, 0.5), (0.5, 0.5, 1.0), "z")
APART_A = box((-1.0, -1.0, -1.0), (0.0, 0.0, 0.0), "z")               # centre (-0.5, -0.5, -0.5), size 1 x 1 x 1
APART_B = box((0.1, 0.2, 0.3), (0.9, 0.6, 1.0), "y")                  # centre (0.5, 0.4, 0.65), size 0.8 x 0.4 x 0.7


def shifted(b, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0, direction: str | None = None, op: str | None = None):
    d = (dx, dy, dz)
    return box(tuple(lo + s for lo, s in zip(b.min, d)), tuple(hi + s for hi, s in zip(b.max, d)),
               direction or b.direction.value, op or b.op.value)


def pair(a, b):
    return model_of((a, full_sketch()), (b, full_sketch()))


def single(b=SHAFT):
    return model_of((b, full_sketch()))


def test_the_tolerance_is_about_a_third_of_a_model_wide_raster_cell() -> None:
    assert TOL == pytest.approx(2 / 32 / 3, abs=1e-3)


def test_a_shaft_and_its_collar_are_coaxial_and_not_centred() -> None:
    assert coaxial(SHAFT, COLLAR) and coaxial(COLLAR, SHAFT)
    assert not centred(SHAFT, COLLAR)
    assert relations(pair(SHAFT, COLLAR)) == {"coaxial": True, "centred": False, "equal_size": False}


def test_a_collar_shifted_off_axis_by_0_1_is_not_coaxial() -> None:
    off = shifted(COLLAR, dx=0.1, dy=0.1)
    assert not coaxial(SHAFT, off)
    assert relations(pair(SHAFT, off)) == {"coaxial": False, "centred": False, "equal_size": False}


def test_a_collar_slid_along_one_face_axis_is_still_centred_on_the_other_two() -> None:
    off = shifted(COLLAR, dx=0.1)          # centres still agree in y and z
    assert not coaxial(SHAFT, off) and centred(SHAFT, off)


def test_a_boss_centred_on_its_plate_is_coaxial_since_both_are_extruded_along_z() -> None:
    assert coaxial(PLATE, BOSS) and not centred(PLATE, BOSS)


def test_a_cut_on_the_axis_of_its_boss_is_coaxial_whatever_the_op() -> None:
    hole = box((-0.1, -0.1, 0.1), (0.1, 0.1, 0.5), "z", "subtract")
    assert coaxial(BOSS, hole)


def test_an_x_bar_centred_through_a_z_post_is_centred_not_coaxial() -> None:
    assert not coaxial(POST, CROSS_BAR)
    assert centred(POST, CROSS_BAR) and centred(CROSS_BAR, POST)
    assert relations(pair(POST, CROSS_BAR)) == {"coaxial": False, "centred": True, "equal_size": False}


def test_boxes_of_different_directions_are_never_coaxial_even_with_one_centre() -> None:
    bar_at_mid_height = shifted(CROSS_BAR, dz=-0.45)
    assert not coaxial(POST, bar_at_mid_height) and centred(POST, bar_at_mid_height)


def test_a_bar_centred_on_one_axis_only_is_not_centred() -> None:
    off = shifted(CROSS_BAR, dy=0.3)       # centres agree in x only
    assert not centred(POST, off) and not coaxial(POST, off)


def test_two_identical_legs_are_equal_size() -> None:
    assert equal_size(LEG_A, LEG_B)
    assert relations(pair(LEG_A, LEG_B)) == {"coaxial": False, "centred": False, "equal_size": True}


def test_equal_size_ignores_direction_and_op() -> None:
    assert equal_size(LEG_A, shifted(LEG_B, direction="x", op="subtract"))


def test_a_box_is_not_equal_size_to_itself_in_the_same_place() -> None:
    retrace = shifted(LEG_A, op="subtract")
    assert not equal_size(LEG_A, retrace)
    assert coaxial(LEG_A, retrace)


def test_a_leg_longer_by_more_than_the_tolerance_is_not_equal_size() -> None:
    longer = box(LEG_B.min, (0.9, 0.9, 0.1), "z")
    assert not equal_size(LEG_A, longer)


def test_stacked_identical_rings_are_coaxial_and_equal_size() -> None:
    assert relations(pair(RING_LOW, RING_HIGH)) == {"coaxial": True, "centred": False, "equal_size": True}


def test_a_one_extrusion_model_has_no_relation() -> None:
    assert relations(single()) == {"coaxial": False, "centred": False, "equal_size": False}


def test_relations_look_at_every_pair_not_only_neighbours() -> None:
    model = model_of((SHAFT, full_sketch()), (APART_B, full_sketch()), (COLLAR, full_sketch()))
    assert relations(model)["coaxial"]


@pytest.mark.parametrize(("offset", "expected"), [(TOL - 1e-3, True), (TOL + 1e-3, False)])
def test_coaxial_tolerance_edges(offset: float, expected: bool) -> None:
    assert coaxial(SHAFT, shifted(COLLAR, dx=offset, dy=offset)) is expected


@pytest.mark.parametrize(("offset", "expected"), [(TOL - 1e-3, True), (TOL + 1e-3, False)])
def test_centred_tolerance_edges(offset: float, expected: bool) -> None:
    assert centred(POST, shifted(CROSS_BAR, dx=offset, dy=-offset)) is expected


@pytest.mark.parametrize(("extra", "expected"), [(TOL - 1e-3, True), (TOL + 1e-3, False)])
def test_equal_size_tolerance_edges(extra: float, expected: bool) -> None:
    taller = box(LEG_B.min, (0.9, 0.9, extra), "z")
    assert equal_size(LEG_A, taller) is expected


def test_one_extrusion_models_are_left_out_of_the_shares() -> None:
    shares = relation_shares([single(), single(PLATE), pair(SHAFT, COLLAR)])
    assert shares == {"multi_extrusion_models": 1, "coaxial": 100.0, "centred": 0.0, "equal_size": 0.0,
                      "any": 100.0}


def test_shares_of_a_small_list_are_the_hand_counted_percentages() -> None:
    models = [single(),                   # left out
              pair(SHAFT, COLLAR),        # coaxial
              pair(POST, CROSS_BAR),      # centred
              pair(LEG_A, LEG_B),         # equal size
              pair(RING_LOW, RING_HIGH),  # coaxial and equal size
              pair(APART_A, APART_B)]     # nothing
    assert relation_shares(models) == pytest.approx(
        {"multi_extrusion_models": 5, "coaxial": 40.0, "centred": 20.0, "equal_size": 40.0, "any": 80.0})


def test_shares_of_no_multi_extrusion_model_are_none() -> None:
    assert relation_shares([single()]) == {"multi_extrusion_models": 0, "coaxial": None, "centred": None,
                                           "equal_size": None, "any": None}


@pytest.fixture
def related(tmp_path: Path) -> Path:
    """One single box, a shaft with its collar, a cross bar through a post, two boxes apart."""
    for name, model in {"single": single(), "shaft": pair(SHAFT, COLLAR), "post": pair(POST, CROSS_BAR),
                        "apart": pair(APART_A, APART_B)}.items():
        save(model, tmp_path / f"{name}.recad.json")
    return tmp_path


def test_dataset_stats_report_the_relation_shares(related: Path) -> None:
    stats = dataset_stats(related)
    assert stats["relations"] == pytest.approx({"multi_extrusion_models": 3, "coaxial": 100 / 3,
                                                "centred": 100 / 3, "equal_size": 0.0, "any": 200 / 3})
    assert ("relations in 3 multi-extrusion models: coaxial 33.3%, centred 33.3%, equal size 0.0%, any 66.7%"
            in format_stats(stats))


def test_data_stats_json_carries_the_relations(capsys, related: Path) -> None:
    assert main(["data", "stats", str(related), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["relations"]["multi_extrusion_models"] == 3


def test_stats_of_single_extrusion_models_print_no_relation_shares(tmp_path: Path) -> None:
    save(single(), tmp_path / "one.recad.json")
    stats = dataset_stats(tmp_path)
    assert stats["relations"]["any"] is None
    assert "relations in 0 multi-extrusion models: coaxial -, centred -, equal size -, any -" in format_stats(stats)
