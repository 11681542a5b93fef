"""The one sketch interpolation (`recad interpolate` and Blender's Interpolate Sketches): what
each frame is, on a stand-in for the pipeline's latent line."""

from __future__ import annotations

import numpy as np
import pytest

from recad_core.errors import ValidationError
from recad_core.generation.interpolation import MIN_FRAMES, interpolate_models
from recad_core.options import Mode
from recad_core.part.model import Normalization
from recad_core.part.sketch import Sketch

from helpers import box, full_sketch, model_of


def square(half: int) -> Sketch:
    raster = np.zeros((32, 32), bool)
    raster[16 - half:16 + half, 16 - half:16 + half] = True
    return Sketch(raster)


class Line:
    """Stands in for RecadPipeline.interpolate: frame k is a square of half-size k (empty at
    k = 0), whatever the mode; records the modes asked for."""

    def __init__(self) -> None:
        self.modes: list[Mode] = []

    def interpolate(self, a: Sketch, b: Sketch, count: int, *, mode: Mode) -> list[Sketch | None]:
        self.modes.append(mode)
        return [square(k) if k else None for k in range(count)]


A = model_of((box(), full_sketch()), (box((-0.5, -0.5, 0), (0.5, 0.5, 1), op="subtract"), square(4)),
             normalization=Normalization(5.0), id="a")
B = model_of((box(), square(8)), id="b")


def test_frame_k_is_a_with_the_kth_sketch_of_the_line_and_says_where_it_came_from():
    line = Line()
    frames = interpolate_models(line, A, B, frames=4, extrusion=(1, 0), mode=Mode.RETRIEVAL)
    assert [f.t for f in frames] == [0.0, 1 / 3, 2 / 3, 1.0]
    assert line.modes == [Mode.CONTOUR, Mode.RETRIEVAL]  # the pictures are always the decoded rasters
    empty, *made = frames
    assert empty.model is None and empty.decoded is None and not empty.buildable
    for k, frame in enumerate(made, start=1):
        model = frame.model
        assert np.array_equal(model.extrusions[1].sketch.raster, square(k).raster)
        assert model.extrusions[1].box == A.extrusions[1].box and model.extrusions[0] is A.extrusions[0]
        assert model.normalization == A.normalization and model.id == str(k)
        assert model.provenance == {"source": "recad.interpolate", "a": "a", "b": "b", "extrusion": [1, 0],
                                    "t": frame.t, "mode": "retrieval"}
        assert frame.buildable == frame.checked.valid


def test_contour_mode_decodes_the_line_once():
    line = Line()
    frames = interpolate_models(line, A, B, frames=MIN_FRAMES, mode=Mode.CONTOUR)
    assert line.modes == [Mode.CONTOUR] and len(frames) == MIN_FRAMES


@pytest.mark.parametrize("kwargs, words", [
    ({"frames": MIN_FRAMES - 1}, f"at least {MIN_FRAMES} frames"),
    ({"extrusion": (2, 0)}, "extrusion 2 of A does not exist \\(A has 2 extrusions\\)"),
    ({"extrusion": (0, 1), "names": ("'Start'", "'End'")}, "extrusion 1 of 'End' does not exist"),
])
def test_what_cannot_be_interpolated_is_refused_before_sampling(kwargs, words):
    line = Line()
    with pytest.raises(ValidationError, match=words):
        interpolate_models(line, A, B, **kwargs)
    assert line.modes == []
