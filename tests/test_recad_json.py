"""The versioned *.recad.json format: round trips, malformed files, atomic writes."""

import json
import os

import numpy as np
import pytest

from recad_core.part import recad_json
from recad_core.part.curves import Arc, Circle, Line, Loop, Profile
from recad_core.errors import RecadFileError
from recad_core.part.model import Normalization
from recad_core.part.sketch import Sketch

from helpers import box, model_of, rect_loop


def rich_model(model_id="part-7"):
    rng = np.random.default_rng(3)
    noise = rng.random((32, 32)) < 0.4
    noise[0, 0] = True
    outer = Loop((Line((0.0, 0.0), (1.0, 0.0)), Arc((1.0, 0.0), (1.25, 0.25), (1.0, 0.5)),
                  Line((1.0, 0.5), (0.0, 0.5)), Line((0.0, 0.5), (0.0, 0.0))))
    outer = outer.transformed((0.75, 0.75), (0.0, 0.0))  # fits the (1, 0.5) frame
    vector = Sketch.from_profiles(
        [Profile(outer, (Loop((Circle((0.3, 0.2), 0.1),)), rect_loop(0.5, 0.1, 0.6, 0.2))),
         Profile(Loop((Circle((0.9, 0.3), 0.05),)))],
        (1.0, 0.5), hi_resolution=128)
    return model_of(
        (box((-1, -0.5, -0.25), (1, 0.5, 0.25), "z", "union"), vector),
        (box((-0.2, -0.3, -0.4), (0.6, 0.7, 0.1), "x", "subtract"), Sketch(noise)),
        (box((-0.125, -1, 0), (0.375, 1, 1), "y", "union"), Sketch.from_raster(rng.random((64, 64)) < 0.5)),
        normalization=Normalization(12.5, (1.0, -2.0, 3.5)),
        provenance={"source": "deepcad", "file": "00/001.json", "tags": [1, 2, {"k": None}]},
        id=model_id)


def assert_models_equal(a, b):
    assert a.id == b.id
    assert a.normalization == b.normalization
    assert a.provenance == b.provenance
    assert len(a) == len(b)
    for ea, eb in zip(a.extrusions, b.extrusions):
        assert ea.box == eb.box
        np.testing.assert_array_equal(ea.sketch.raster, eb.sketch.raster)
        if ea.sketch.raster_hi is None:
            assert eb.sketch.raster_hi is None
        else:
            np.testing.assert_array_equal(ea.sketch.raster_hi, eb.sketch.raster_hi)
        assert ea.sketch.frame == eb.sketch.frame
        assert ea.sketch.profiles == eb.sketch.profiles


def test_save_load_round_trip(tmp_path):
    m = rich_model()
    path = recad_json.save(m, tmp_path / "part.recad.json")
    back = recad_json.load(path)
    assert_models_equal(m, back)
    # the curve types are kept: arcs stay arcs, circles stay circles
    p0 = back.extrusions[0].sketch.profiles[0]
    assert [type(c) for c in p0.outer.curves] == [Line, Arc, Line, Line]
    assert isinstance(p0.holes[0].curves[0], Circle)
    assert back.extrusions[0].sketch.profiles[0].holes[0].curves[0].radius == 0.1


def test_saved_file_is_versioned_compact_json(tmp_path):
    path = recad_json.save(rich_model(), tmp_path / "a.recad.json")
    data = json.loads(path.read_text())
    assert data["format"] == "recad" and data["version"] == recad_json.VERSION == 1
    assert data["extrusions"][1]["box"] == {"min": [-0.2, -0.3, -0.4], "max": [0.6, 0.7, 0.1],
                                            "direction": "x", "op": "subtract"}
    assert data["normalization"] == {"scale": 12.5, "offset": [1.0, -2.0, 3.5]}
    assert "\n" not in path.read_text()
    assert recad_json.dumps(rich_model()) == path.read_text()


def test_model_from_dict_of_model_to_dict():
    m = rich_model()
    assert_models_equal(m, recad_json.model_from_dict(json.loads(json.dumps(recad_json.model_to_dict(m)))))


def test_load_without_id_takes_the_file_name(tmp_path):
    path = recad_json.save(rich_model(model_id=""), tmp_path / "bracket_01.recad.json")
    assert recad_json.load(path).id == "bracket_01"
    other = recad_json.save(rich_model(model_id=""), tmp_path / "plain.json")
    assert recad_json.load(other).id == "plain"


def test_save_creates_folders_and_overwrites(tmp_path):
    path = tmp_path / "a" / "b" / "m.recad.json"
    recad_json.save(rich_model("one"), path)
    recad_json.save(rich_model("two"), path)
    assert recad_json.load(path).id == "two"


def test_save_is_atomic_no_temp_files_left(tmp_path):
    for i in range(3):
        recad_json.save(rich_model(f"m{i}"), tmp_path / f"m{i}.recad.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"m{i}.recad.json" for i in range(3)]


def test_failed_write_keeps_the_old_file_and_no_temp(tmp_path, monkeypatch):
    path = recad_json.save(rich_model("old"), tmp_path / "m.recad.json")
    before = path.read_bytes()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        recad_json.save(rich_model("new"), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["m.recad.json"]


# --- malformed files ---------------------------------------------------------------------

def _valid_dict():
    return json.loads(recad_json.dumps(rich_model()))


def _edit(fn):
    def make():
        d = _valid_dict()
        fn(d)
        return json.dumps(d)
    return make


def _set(path, value):
    def fn(d):
        *head, last = path
        for k in head:
            d = d[k]
        d[last] = value
    return _edit(fn)


def _delete(path):
    def fn(d):
        *head, last = path
        for k in head:
            d = d[k]
        del d[last]
    return _edit(fn)


BAD_FILES = {
    "not json": (lambda: "{not json", "not readable JSON"),
    "truncated": (lambda: recad_json.dumps(rich_model())[:-10], "not readable JSON"),
    "json list": (lambda: "[1, 2]", 'missing "format"'),
    "wrong format": (_set(["format"], "stl"), 'missing "format": "recad"'),
    "no format": (_delete(["format"]), 'missing "format"'),
    "version 2": (_set(["version"], 2), "unsupported recad.json version 2"),
    "no version": (_delete(["version"]), "unsupported recad.json version None"),
    "version true": (_set(["version"], True), "unsupported recad.json version True"),
    "id a list": (_set(["id"], ["part"]), '"id" must be a string'),
    "extrusions not a list": (_set(["extrusions"], {}), '"extrusions" must be a list'),
    "no extrusions": (_set(["extrusions"], []), "at least one extrusion"),
    "box missing min": (_delete(["extrusions", 0, "box", "min"]), "extrusion 0: box is missing ['min']"),
    "box missing op": (_delete(["extrusions", 1, "box", "op"]), "extrusion 1: box is missing ['op']"),
    "no box": (_delete(["extrusions", 0, "box"]), "extrusion 0 must be an object with a box and a sketch"),
    "inverted box": (_set(["extrusions", 0, "box", "max"], [-2, 0, 0]), "extrusion 0: box"),
    "bad direction": (_set(["extrusions", 0, "box", "direction"], "w"), "direction must be x, y or z"),
    "bad raster bits": (_set(["extrusions", 0, "sketch", "raster", "bits"], "!!!!"), "raster text is malformed"),
    "short raster bits": (_set(["extrusions", 1, "sketch", "raster", "bits"], "eJwDAAAAAAE="), "bits"),
    "raster 16x16": (_set(["extrusions", 1, "sketch", "raster", "shape"], [16, 64]), "extrusion 1"),
    "bad hi raster": (_set(["extrusions", 2, "sketch", "raster_hi"], 5), "raster text is malformed"),
    "first is subtract": (_set(["extrusions", 0, "box", "op"], "subtract"), "first extrusion must be a union"),
    "loop not closed": (_set(["extrusions", 0, "sketch", "profiles", 0, "holes", 1, 0, "points", 0], [0.55, 0.1]),
                        "not closed"),
    "bad curve type": (_set(["extrusions", 0, "sketch", "profiles", 1, "outer", 0, "type"], "nurbs"),
                       "unknown curve type"),
    "circle radius text": (_set(["extrusions", 0, "sketch", "profiles", 1, "outer", 0, "radius"], "big"),
                           "radius"),
    "frame of three": (_set(["extrusions", 0, "sketch", "frame"], [1, 0.5, 2]), "frame"),
    "frame text": (_set(["extrusions", 0, "sketch", "frame"], "wide"), "frame"),
    "profiles out of frame": (_set(["extrusions", 0, "sketch", "frame"], [0.5, 0.25]), "leave their frame"),
    "normalization not object": (_set(["normalization"], [1, 2]), '"normalization" must be an object'),
    "scale text": (_set(["normalization", "scale"], "huge"), "normalization scale"),
    "scale negative": (_set(["normalization", "scale"], -1), "normalization scale"),
    "offset number": (_set(["normalization", "offset"], 3), "normalization offset"),
    "provenance list": (_set(["provenance"], []), '"provenance" must be an object'),
    "extrusion not object": (_set(["extrusions", 0], "box"), "extrusion 0"),
    "sketch not object": (_set(["extrusions", 0, "sketch"], [1]), "extrusion 0: a sketch must be an object"),
    "nested too deeply": (lambda: '{"format": "recad", "id": ' + "[" * 100_000 + "]" * 100_000 + "}",
                          "nested too deeply"),
    "integer of 5000 digits": (lambda: '{"format": "recad", "version": ' + "9" * 5000 + "}", "digits"),
    "NaN in a box": (_set(["extrusions", 0, "box", "min"], [float("nan"), 0, 0]), "box min must be 3 finite numbers"),
    "scale too large for a float": (_set(["normalization", "scale"], 10 ** 400), "normalization scale"),
    "point of text": (_set(["extrusions", 0, "sketch", "profiles", 0, "outer", 0, "points", 0], "ab"), "2D point"),
    "raster shape infinite": (_set(["extrusions", 1, "sketch", "raster", "shape"], [float("inf"), 32]),
                              "raster shape must be two positive sizes"),
}


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_malformed_files_raise_recad_file_error_naming_the_file(tmp_path, name):
    make, words = BAD_FILES[name]
    path = tmp_path / "broken.recad.json"
    path.write_text(make(), encoding="utf-8")
    with pytest.raises(RecadFileError) as info:
        recad_json.load(path)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    assert words in msg, msg


def test_missing_file_raises_recad_file_error(tmp_path):
    path = tmp_path / "nowhere.recad.json"
    with pytest.raises(RecadFileError, match="no such file") as info:
        recad_json.load(path)
    assert str(path) in str(info.value)


def test_directory_and_binary_files_raise_recad_file_error(tmp_path):
    with pytest.raises(RecadFileError, match="not readable"):
        recad_json.load(tmp_path)
    path = tmp_path / "bin.recad.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(RecadFileError, match="not readable JSON") as info:
        recad_json.load(path)
    assert str(path) in str(info.value)


def test_model_id_helper():
    assert recad_json.model_id("x/y/abc.recad.json") == "abc"
    assert recad_json.model_id("x/y/abc.json") == "abc"


def test_saved_files_get_the_usual_permissions_not_mkstemps_private_ones(tmp_path):
    import os
    from recad_core.fileio import write_atomic
    umask = os.umask(0)
    os.umask(umask)
    write_atomic(tmp_path / "f.txt", b"x")
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o666 & ~umask
