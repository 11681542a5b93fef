"""Bad files are skipped, not crashed on: a seeded fuzzer mutates real DeepCAD files and
`*.recad.json` files (keys dropped, wrong types, NaN/inf, huge values, negative sizes, empty
lists, truncated text, random bytes, deep nesting), mixes them in folders with good ones, and
runs `recad data import-deepcad` and `recad mesh` on the folders through `cli.main`.

Every file must be accounted for once (written, or skipped with a reason), every good file
must still be imported or meshed, and the command must end normally with exit code 0. The
box-layout reader (`recad generate --boxes`) and retrieval databases get the same treatment.
"""

from __future__ import annotations

import gzip
import json
import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
torch = pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")
from safetensors.torch import save as safetensors_bytes

from recad_core.part import recad_json
from recad_core.part.curves import Arc, Circle, Line, Loop, Profile
from recad_core.errors import RecadFileError, ValidationError
from recad_core.part.model import Normalization
from recad_core.data.normalize import normalized_boxes
from recad_core.generation.retrieval import LATENTS_FILE, LIST_FILE, SKETCHES_FILE, SketchRetrieval
from recad_core.part.sketch import Sketch

from helpers import box, full_sketch, model_of, rect_loop

SAMPLES = Path(__file__).resolve().parents[2] / "shared" / "data" / "deepcad_samples"
SEED = 20261217
#: Mutated files per format; together at least the 1,000 the issue asks for.
DEEPCAD_MUTANTS = 700
RECAD_MUTANTS = 500
#: Good files mixed in with them (DeepCAD: the first this many importable samples).
DEEPCAD_GOOD = 60
RECAD_GOOD = 40

MUTATIONS = ("drop_key", "wrong_type", "nan_inf", "huge", "negative", "empty", "truncate",
             "random_bytes", "deep_nesting", "several")
_WRONG_VALUES = (None, "text", "", [], {}, True, 7, -1, 0.5, [1, 2], {"x": 1})
_HUGE_VALUES = (1e308, -1e308, 1e300, 1e-320, 10 ** 400, -(10 ** 400), 2 ** 63)
_SPECIAL_FLOATS = (float("nan"), float("inf"), float("-inf"))
_DEEP = "\x00deep\x00"


# --- the fuzzer ------------------------------------------------------------------------

def _slots(tree) -> list[tuple[object, object, int]]:
    """(container, key, depth) of every value inside the JSON tree."""
    out, stack = [], [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for key, value in items:
            out.append((node, key, depth))
            stack.append((value, depth + 1))
    return out


def _pick(rng: np.random.Generator, slots: list):
    """One slot, drawn depth first so top-level structure is hit as often as curve points."""
    depths = sorted({d for _, _, d in slots})
    depth = depths[rng.integers(len(depths))]
    level = [s for s in slots if s[2] == depth]
    return level[rng.integers(len(level))]


def _mutate_tree(tree, kind: str, rng: np.random.Generator) -> bool:
    """Apply one structural mutation in place; False when the tree has nothing it applies to."""
    slots = _slots(tree)
    if kind == "drop_key":
        slots = [s for s in slots if isinstance(s[0], dict)]
    elif kind in ("nan_inf", "huge", "negative"):
        slots = [s for s in slots if isinstance(s[0][s[1]], (int, float)) and not isinstance(s[0][s[1]], bool)]
    elif kind == "empty":
        slots = [s for s in slots if isinstance(s[0][s[1]], (list, dict))]
    if not slots:
        return False
    node, key, _ = _pick(rng, slots)
    if kind == "drop_key":
        del node[key]
    elif kind == "wrong_type":
        old = node[key]
        choices = [v for v in _WRONG_VALUES if type(v) is not type(old)]
        node[key] = choices[rng.integers(len(choices))]
    elif kind == "nan_inf":
        node[key] = _SPECIAL_FLOATS[rng.integers(3)]
    elif kind == "huge":
        node[key] = _HUGE_VALUES[rng.integers(len(_HUGE_VALUES))]
    elif kind == "negative":
        node[key] = -abs(node[key]) * (1, 10 ** 6)[rng.integers(2)]
    elif kind == "empty":
        node[key] = type(node[key])()
    elif kind == "deep_nesting":
        node[key] = _DEEP
    return True


def mutate(data, kind: str, rng: np.random.Generator) -> bytes:
    """The file bytes of one mutation of `data` (left unchanged)."""
    if kind == "random_bytes":
        raw = rng.bytes(int(rng.integers(0, 3000)))
        if rng.random() < 0.5:  # garbage spliced into real text, not only pure noise
            text = json.dumps(data).encode("utf-8")
            at = int(rng.integers(len(text) + 1))
            raw = text[:at] + raw[:64] + text[at:]
        return raw
    if kind == "truncate":
        text = json.dumps(data).encode("utf-8")
        return text[: int(rng.integers(len(text)))]
    tree = json.loads(json.dumps(data))
    kinds = [MUTATIONS[i] for i in rng.integers(0, 6, size=int(rng.integers(2, 5)))] if kind == "several" else [kind]
    for k in kinds:
        _mutate_tree(tree, k, rng)
    text = json.dumps(tree)  # NaN and Infinity are written as JSON's common extension, which Python reads
    if kind == "deep_nesting":
        depth = int(rng.choice([64, 3000, 200_000]))
        text = text.replace(json.dumps(_DEEP), "[" * depth + "]" * depth)
    return text.encode("utf-8")


def mutants(bases: list[dict], count: int, rng: np.random.Generator, *,
            id_key: str | None = None) -> list[tuple[str, bytes]]:
    """`count` mutated files as (mutation kind, bytes), cycling the kinds over random bases.
    With `id_key`, mutant i first gets the id `m<i>` there, so one that still reads is
    taken as itself, not as a duplicate of its base."""
    out = []
    for i in range(count):
        kind = MUTATIONS[i % len(MUTATIONS)]
        data = bases[int(rng.integers(len(bases)))]
        if id_key is not None:
            data = dict(data, **{id_key: f"m{i:04d}"})
        out.append((kind, mutate(data, kind, rng)))
    return out


# --- good recad.json models ------------------------------------------------------------

def _good_models() -> list:
    """Models the strict check accepts: raster-only, vector with arcs, circles and holes,
    a cut, a finer raster."""
    outer = Loop((Line((0.0, 0.0), (0.75, 0.0)), Arc((0.75, 0.0), (0.9375, 0.1875), (0.75, 0.375)),
                  Line((0.75, 0.375), (0.0, 0.375)), Line((0.0, 0.375), (0.0, 0.0))))
    vector = Sketch.from_profiles([Profile(outer, (Loop((Circle((0.3, 0.2), 0.1),)),))], (1.0, 0.5))
    ring = Sketch.from_profiles([Profile(Loop((Circle((0.5, 0.5), 0.5),)), (rect_loop(0.4, 0.4, 0.6, 0.6),))],
                                (1.0, 1.0), hi_resolution=64)
    blob = np.zeros((64, 64), bool)
    blob[8:56, 12:40] = True
    blob[20:30, 30:60] = True
    return [
        model_of((box(), full_sketch())),
        model_of((box((-1, -0.5, -0.25), (1, 0.5, 0.25)), vector),
                 normalization=Normalization(12.5, (1.0, -2.0, 3.5)), provenance={"source": "fuzz"}),
        model_of((box(), full_sketch()), (box((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0), "z", "subtract"), ring)),
        model_of((box((-1, -1, -1), (1, 1, 0)), full_sketch()), (box((-1, -1, 0), (1, 1, 1), "x"), Sketch.from_raster(blob))),
    ]


# --- running the commands --------------------------------------------------------------

def _write(folder: Path, name: str, payload: bytes) -> str:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(payload)
    return name


def _run(argv: list[str], caplog) -> int:
    from recad_core.cli import main  # here, so the reader fuzzing above runs without the CLI

    with caplog.at_level(logging.ERROR, logger="recad"):
        code = main(argv)
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR], "the command logged an error"
    return code


@pytest.mark.skipif(not SAMPLES.is_dir(), reason="the DeepCAD samples in ../shared/data are not here")
def test_import_deepcad_skips_every_mutated_file_and_imports_every_good_one(tmp_path, caplog, capsys):
    originals = sorted(SAMPLES.glob("*.json"))
    clean = tmp_path / "clean"
    assert _run(["data", "import-deepcad", str(SAMPLES), "--out", str(clean)], caplog) == 0
    importable = [p for p in originals if (clean / (p.stem + recad_json.SUFFIX)).is_file()]
    goods = importable[:: max(1, len(importable) // DEEPCAD_GOOD)][:DEEPCAD_GOOD]
    bases = [json.loads(p.read_text()) for p in originals]

    src, out = tmp_path / "src", tmp_path / "out"
    good_names = {_write(src, f"{i % 4}/good_{p.stem}.json", p.read_bytes()) for i, p in enumerate(goods)}
    bad_names = {_write(src, f"{i % 4}/m{i:04d}_{kind}.json", payload)
                 for i, (kind, payload) in enumerate(mutants(bases, DEEPCAD_MUTANTS, np.random.default_rng(SEED)))}
    capsys.readouterr()
    assert _run(["data", "import-deepcad", str(src), "--out", str(out)], caplog) == 0
    assert "Traceback" not in capsys.readouterr().err

    report = json.loads((out / "import_report.json").read_text())
    names = {Path(n).with_suffix("").as_posix() for n in good_names | bad_names}
    skipped = {e["file"]: e for e in report["skipped_files"]}
    written = {p.relative_to(out).as_posix()[: -len(recad_json.SUFFIX)] for p in out.rglob(f"*{recad_json.SUFFIX}")}
    assert report["total"] == len(names)
    assert skipped.keys() | written == names and not skipped.keys() & written
    assert report["imported"] == len(written)
    assert sum(report["skipped"].values()) == len(skipped)
    assert {Path(n).with_suffix("").as_posix() for n in good_names} <= written
    for entry in skipped.values():
        assert entry["reason"], entry
    assert {"unreadable file", "malformed file"} <= report["skipped"].keys()  # both checks were reached

    # what the importer writes, even from a damaged file, `recad mesh` reads and builds or refuses
    assert _run(["mesh", str(out), "--out", str(tmp_path / "meshes"), "--format", "stl"], caplog) == 0
    summary = json.loads((tmp_path / "meshes" / "summary.json").read_text())
    assert summary["total"] == len(written)
    assert all(f["reason"] != "unreadable file" and f["detail"] for f in summary["failures"]), summary["failures"]


def test_mesh_skips_every_mutated_recad_json_and_meshes_every_good_one(tmp_path, caplog, capsys):
    models = _good_models()
    bases = [recad_json.model_to_dict(m) for m in models]
    src, out = tmp_path / "src", tmp_path / "out"
    good_ids = set()
    for i in range(RECAD_GOOD):
        data = dict(bases[i % len(bases)], id=f"good_{i:03d}")
        good_ids.add(data["id"])
        _write(src, f"{i % 3}/good_{i:03d}{recad_json.SUFFIX}", json.dumps(data).encode())
    for i, (kind, payload) in enumerate(mutants(bases, RECAD_MUTANTS, np.random.default_rng(SEED), id_key="id")):
        _write(src, f"{i % 3}/m{i:04d}_{kind}{recad_json.SUFFIX}", payload)
    capsys.readouterr()
    assert _run(["mesh", str(src), "--out", str(out), "--format", "stl"], caplog) == 0
    assert "Traceback" not in capsys.readouterr().err

    summary = json.loads((out / "summary.json").read_text())
    total = RECAD_GOOD + RECAD_MUTANTS
    assert summary["total"] == total
    assert summary["valid"] + len(summary["failures"]) == total
    assert sum(summary["invalid"].values()) == len(summary["failures"])
    failed = {Path(f["path"]).name for f in summary["failures"]}
    assert len(failed) == len(summary["failures"])
    for f in summary["failures"]:
        assert f["reason"] and f["detail"], f
    assert not any(n.startswith("good_") for n in failed)
    for gid in good_ids:
        assert (out / f"{gid}.stl").is_file()
    assert len(list(out.glob("*.stl"))) == summary["valid"]


# --- retrieval databases -----------------------------------------------------------------

def _database(folder: Path) -> None:
    sketches = [s.to_dict() for s in (full_sketch(), *(e.sketch for m in _good_models() for e in m.extrusions))]
    latents = torch.from_numpy(np.random.default_rng(SEED).normal(size=(len(sketches), 48)).astype(np.float32))
    SketchRetrieval(latents, sketches).save(folder)


def _database_mutants(good: Path, rng: np.random.Generator) -> list[tuple[str, bytes, bool]]:
    """(file name, bytes, whether the damage must be found) for damaged copies of one of the
    two database files; a few overwritten bytes may hit a field nobody reads."""
    latents, sketches = (good / LATENTS_FILE).read_bytes(), (good / SKETCHES_FILE).read_bytes()
    lines = gzip.decompress(sketches).splitlines()
    out = []
    for name, raw in ((LATENTS_FILE, latents), (SKETCHES_FILE, sketches)):
        out += [(name, raw[: int(rng.integers(len(raw)))], True) for _ in range(10)]
        out += [(name, rng.bytes(int(rng.integers(0, 400))), True) for _ in range(5)]
        for _ in range(10):  # a few bytes overwritten, often in the header
            damaged = bytearray(raw)
            for at in rng.integers(0, min(len(raw), 120), size=int(rng.integers(1, 4))):
                damaged[at] = int(rng.integers(256))
            out.append((name, bytes(damaged), False))
    for value in (-1, 2 ** 62):  # a header length that points outside the file
        out.append((LATENTS_FILE, int(value).to_bytes(8, "little", signed=True) + latents[8:], True))
    n = len(lines)
    for tensors in ({"other": torch.zeros(n, 48)}, {"latents": torch.full((n, 48), float("nan"))},
                    {"latents": torch.zeros(n - 1, 48)}, {"latents": torch.zeros(48)}):
        out.append((LATENTS_FILE, safetensors_bytes(tensors), True))
    texts = [b"", b"{", b"\n".join(lines[:-1]), b"\n".join(lines + [b"{}"]),  # a line too few or too many
             b"\n".join([b"[" * 100_000 + b"]" * 100_000] + lines[1:]), b"\n".join([b'{"raster": 5}'] + lines[1:]),
             b"\n".join([b"[1, 2]"] + lines[1:]), b"\n".join(lines)[:-3], b"\n".join([b"\xff\xfe\x00["] + lines[1:]),
             b"\n".join(lines[:1] + [b""] + lines[2:])]  # an empty line
    out += [(SKETCHES_FILE, gzip.compress(t), True) for t in texts]
    return out


def test_a_database_in_the_earlier_format_of_one_json_list_loads_the_same(tmp_path):
    good, listed = tmp_path / "good", tmp_path / "listed"
    _database(good)
    shutil.copytree(good, listed)
    lines = gzip.decompress((good / SKETCHES_FILE).read_bytes()).splitlines()
    (listed / SKETCHES_FILE).unlink()
    (listed / LIST_FILE).write_bytes(gzip.compress(b"[" + b",".join(lines) + b"]"))
    new, old = SketchRetrieval.load(good), SketchRetrieval.load(listed)
    assert len(new) == len(old) == len(lines)
    assert all(new.sketch(i).to_dict() == old.sketch(i).to_dict() for i in range(len(new)))
    (listed / LIST_FILE).write_bytes(gzip.compress(b'{"not": "a list"}'))
    with pytest.raises(RecadFileError, match="not a list of sketches"):
        SketchRetrieval.load(listed)


def test_damaged_retrieval_databases_are_file_errors_naming_the_database(tmp_path):
    good = tmp_path / "good"
    _database(good)
    for i, (name, payload, must_fail) in enumerate(_database_mutants(good, np.random.default_rng(SEED))):
        folder = tmp_path / f"db{i:03d}"
        shutil.copytree(good, folder)
        (folder / name).write_bytes(payload)
        try:
            database = SketchRetrieval.load(folder)
            for index in range(len(database)):  # entries are parsed when first retrieved
                database.sketch(index)
        except RecadFileError as exc:
            assert str(folder) in str(exc), exc
        else:
            assert not must_fail, f"damaged {name} #{i} was read as a database"
    for name in (LATENTS_FILE, SKETCHES_FILE):
        folder = tmp_path / f"without-{name}"
        shutil.copytree(good, folder)
        (folder / name).unlink()
        with pytest.raises(RecadFileError, match=f"incomplete: .*{name} is missing"):
            SketchRetrieval.load(folder)


# --- box-layout JSON ---------------------------------------------------------------------

BOX_LAYOUT = [{"min": [0, 0, 0], "max": [40, 20, 5], "direction": "z", "op": "union"},
              {"min": [5, 5, 0], "max": [15, 15, 5], "direction": "z", "op": "subtract"},
              {"min": [30, 0, 5], "max": [40, 20, 25], "direction": "x", "op": "union"}]


def test_mutated_box_layout_files_are_read_or_refused_with_our_errors(tmp_path):
    """The reading `recad generate --boxes` does: read_json, then normalized_boxes."""
    path, refused = tmp_path / "boxes.json", 0
    for payload in (p for _, p in mutants([BOX_LAYOUT], 400, np.random.default_rng(SEED))):
        path.write_bytes(payload)
        try:
            normalized_boxes(recad_json.read_json(path, "boxes file "))
        except (RecadFileError, ValidationError) as exc:
            assert str(exc)
            refused += 1
    assert refused > 200
