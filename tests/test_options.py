"""The generation options as values: Sampling's plain-JSON round trip is its own fields, and
`sampling_of` reads them from parsed options and Blender-like settings alike."""

from __future__ import annotations

import json
from dataclasses import fields
from types import SimpleNamespace

import pytest

from recad_core.cli import build_parser
from recad_core.errors import ValidationError
from recad_core.options import Mode, Sampling, parse_guidance, sampling_of

CHANGED = Sampling(steps=7, box_steps=13, sampler="ddim", mode="contour",
                   guidance=parse_guidance("z:union,x:subtract"),
                   batch_size=3, device="cuda", allow_pieces=True, max_candidates=2, connect=0.5)


def test_every_field_round_trips_through_plain_json():
    data = json.loads(json.dumps(CHANGED.to_dict()))
    assert list(data) == [f.name for f in fields(Sampling)]
    assert data["sampler"] == "ddim" and data["guidance"] == "z:union,x:subtract"
    assert Sampling.from_dict(data) == CHANGED


@pytest.mark.parametrize("name", [f.name for f in fields(Sampling)])
def test_a_missing_field_takes_its_default_and_the_others_are_kept(name):
    data = CHANGED.to_dict()
    del data[name]
    back = Sampling.from_dict({**data, "count": 12, "format": "stl"})  # a run's other options are ignored
    assert getattr(back, name) == getattr(Sampling(), name)
    assert all(getattr(back, f.name) == getattr(CHANGED, f.name) for f in fields(Sampling) if f.name != name)


@pytest.mark.parametrize("data, words", [([], "must be an object"), ({"guidance": 3}, "guidance must be text"),
                                         ({"steps": 0}, "positive integer"), ({"sampler": "euler"}, "sampler")])
def test_bad_stored_options_are_a_validation_error(data, words):
    with pytest.raises(ValidationError, match=words):
        Sampling.from_dict(data)


def test_sampling_of_reads_the_fields_a_source_holds_and_given_ones_win():
    settings = SimpleNamespace(steps=3, mode="contour", device="cpu", allow_pieces=True, threads=1, weights="")
    assert sampling_of(settings) == Sampling(steps=3, mode=Mode.CONTOUR, allow_pieces=True)
    assert sampling_of(settings, steps=5, batch_size=2) == Sampling(steps=5, mode=Mode.CONTOUR, allow_pieces=True,
                                                                   batch_size=2)


def test_recad_generate_parses_every_sampling_field():
    args = build_parser().parse_args(["generate", "--out", "x", "--steps", "7", "--box-steps", "13", "--sampler",
                                      "ddim", "--mode", "contour", "--guidance", "z:union,x:subtract",
                                      "--batch-size", "3",
                                      "--allow-pieces", "--max-candidates", "2", "--connect", "0.5"])
    assert sampling_of(args) == Sampling(**{**{f.name: getattr(CHANGED, f.name) for f in fields(Sampling)},
                                            "device": "cpu"})
    defaults = build_parser().parse_args(["generate", "--out", "x"])
    assert sampling_of(defaults) == Sampling()
