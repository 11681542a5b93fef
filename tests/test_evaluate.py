"""The evaluation protocol: the COV / MMD search against brute force, the known cases, sets of
models and meshes, the baselines and `recad evaluate`."""

from __future__ import annotations

import json
import zlib

import numpy as np
import pytest
import trimesh

from recad_core import defaults
from recad_core.geometry.brep import ocp_problem
from recad_core.cli import main
from recad_core.part.dedup import model_key
from recad_core.evaluation.evaluate import (Clouds, Protocol, _chamfer_torch, design_folds, design_of, evaluate, fold_of,
                                 load_set, models_set, nearest_matches, pair_bounds, pair_estimates,
                                 random_boxes_baseline, resample_baseline, sample_clouds)
from recad_core.part.recad_json import save
from recad_core.data.synth.generate import synth_model

from helpers import box, full_sketch, model_of

POINTS = 300


@pytest.fixture(scope="module")
def parts() -> list:
    return [synth_model(7, i) for i in range(30)]


@pytest.fixture(scope="module")
def clouds(parts) -> tuple[np.ndarray, np.ndarray]:
    """18 'generated' and 12 'reference' clouds of real parts (different parts, some alike)."""
    meshes = models_set("parts", parts).meshes
    return sample_clouds(meshes[:18], POINTS, 0, True), sample_clouds(meshes[18:], POINTS, 1, True)


def brute_force(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Every Chamfer pair (M, K) by the definition: the sum of the two mean squared nearest
    distances, in float64."""
    out = np.empty((len(a), len(b)))
    for i, x in enumerate(a.astype(np.float64)):
        for j, y in enumerate(b.astype(np.float64)):
            d = ((x[:, None, :] - y[None, :, :]) ** 2).sum(-1)
            out[i, j] = d.min(axis=1).mean() + d.min(axis=0).mean()
    return out


def test_exact_search_finds_the_brute_force_minima_both_ways(clouds):
    a, b = clouds
    d = brute_force(a, b)
    found = nearest_matches(a, b, candidates=None, workers=1)
    assert np.array_equal(found.row_arg, d.argmin(axis=1))
    np.testing.assert_allclose(found.row_min, d.min(axis=1), rtol=1e-5)
    np.testing.assert_allclose(found.col_min, d.min(axis=0), rtol=1e-5)
    assert found.exact_pairs < d.size  # the bounds skipped some pairs


def test_estimate_search_is_brute_force_when_every_pair_is_a_candidate(clouds):
    a, b = clouds
    d = brute_force(a, b)
    found = nearest_matches(a, b, candidates=max(d.shape), workers=2)
    assert np.array_equal(found.row_arg, d.argmin(axis=1))
    np.testing.assert_allclose(found.col_min, d.min(axis=0), rtol=1e-5)
    assert found.exact_pairs == d.size


def test_default_estimate_search_agrees_with_the_exact_one_on_real_parts(clouds):
    a, b = clouds
    d = brute_force(a, b)
    found = nearest_matches(a, b, workers=1)  # 4 candidates per row and column
    assert found.exact_pairs < d.size
    assert len(np.unique(found.row_arg)) == len(np.unique(d.argmin(axis=1)))
    assert found.col_min.mean() == pytest.approx(d.min(axis=0).mean(), rel=1e-3)


def test_bounds_never_exceed_the_chamfer_distance_and_estimates_follow_it(clouds):
    a, b = clouds
    rng = np.random.default_rng(5)
    noise = np.clip(a + rng.normal(scale=0.05, size=a.shape), -1, 1).astype(np.float32)  # off-node points too
    for x in (a, noise):
        d = brute_force(x, b)
        cx, cb = Clouds(x, workers=1), Clouds(b, workers=1)
        bounds, estimates = pair_bounds(cx, cb), pair_estimates(cx, cb)
        assert (bounds <= d * (1 + 1e-5)).all()
        assert bounds.mean() > 0.3 * d.mean()
        assert np.corrcoef(estimates.ravel(), d.ravel())[0, 1] > 0.95


def test_identical_sets_cover_everything_at_zero_distance(clouds):
    a, _ = clouds
    found = nearest_matches(a, a, candidates=None, workers=1)
    assert np.array_equal(found.row_arg, np.arange(len(a)))
    assert np.allclose(found.col_min, 0.0, atol=1e-7)


def test_matches_do_not_depend_on_the_order_of_points(clouds):
    a, b = clouds
    rng = np.random.default_rng(3)
    shuffled = np.stack([x[rng.permutation(len(x))] for x in a])
    for candidates in (None, 4):
        one = nearest_matches(a, b, candidates=candidates, workers=1)
        other = nearest_matches(shuffled, b, candidates=candidates, workers=1)
        assert np.array_equal(one.row_arg, other.row_arg)
        np.testing.assert_allclose(one.col_min, other.col_min, rtol=1e-5)


def test_the_cuda_path_chamfer_matches_brute_force(clouds):
    pytest.importorskip("torch", reason="the CUDA path's exact pairs are torch's (the torch extra)")
    a, b = clouds
    got = _chamfer_torch(a[0], b, "cpu")
    np.testing.assert_allclose(got, brute_force(a[:1], b)[0], rtol=1e-4)


def test_a_set_evaluated_against_itself_has_full_coverage_and_zero_mmd_and_jsd(parts):
    same = models_set("same", parts[:10])
    result = evaluate([same], [same], Protocol(points=POINTS, runs=2, n_ref=10, candidates=None))
    row = result["tables"][0]["rows"][0]
    assert (row["COV"], row["MMD"], row["JSD"]) == (100.0, pytest.approx(0.0, abs=1e-5), pytest.approx(0.0, abs=1e-9))
    assert [r["reference"] for r in row["runs"]] == [10, 10]
    assert result["protocol"]["normalization"] == "centred, divided by max |p|"


def test_runs_draw_reference_subsets_and_report_mean_and_spread(parts):
    gen, ref = models_set("gen", parts[:8]), models_set("ref", parts[8:30])
    result = evaluate([gen], [ref], Protocol(points=POINTS, runs=3, n_ref=6, center=False), train_keys=set())
    row = result["tables"][0]["rows"][0]
    covs = [r["COV"] for r in row["runs"]]
    assert [r["reference"] for r in row["runs"]] == [6, 6, 6]
    assert row["COV"] == pytest.approx(np.mean(covs)) and row["COV_sd"] == pytest.approx(np.std(covs))
    assert row["Novel"] == 100.0 and row["Unique"] == 100.0
    assert result["protocol"]["normalization"] == "divided by max |p| (not centred)"


def test_a_rows_figures_do_not_depend_on_the_other_rows_of_the_table(parts):
    gen, other, ref = models_set("gen", parts[:12]), models_set("other", parts[12:20]), models_set("ref", parts[20:])
    protocol = Protocol(points=POINTS, runs=2, n_ref=6, n_gen=5)
    alone = evaluate([gen], [ref], protocol)["tables"][0]["rows"][0]
    beside = evaluate([other, gen], [ref], protocol)["tables"][0]["rows"][1]
    assert [(r["COV"], r["MMD"], r["JSD"]) for r in alone["runs"]] == [(r["COV"], r["MMD"], r["JSD"])
                                                                      for r in beside["runs"]]
    assert alone["runs"][0]["MMD"] != alone["runs"][1]["MMD"]  # each run draws its own subsets


def test_a_generate_folder_counts_valid_against_its_summary(tmp_path, parts):
    for i, m in enumerate(parts[:4]):
        save(m, tmp_path / f"{i}.recad.json")
    (tmp_path / "summary.json").write_text(json.dumps({"total": 5, "valid": 4}))
    s = load_set(tmp_path, "gen")
    assert (s.valid, s.total, len(s.models)) == (4, 5, 4)
    assert s.valid_share == pytest.approx(4 / 5)


def test_valid_is_the_share_of_every_drawn_candidate_that_was_a_valid_part(tmp_path, parts):
    # recad generate drew 10 candidates for 4 parts: 3 were not valid parts, 3 more were in pieces
    for i, m in enumerate(parts[:4]):
        save(m, tmp_path / f"{i}.recad.json")
    candidates = {"drawn": 10, "invalid": 3, "dropped": {"pieces": 3, "non-manifold edges": 2, "empty sketch": 1}}
    (tmp_path / "summary.json").write_text(json.dumps({"total": 4, "valid": 4, "candidates": candidates}))
    s = load_set(tmp_path, "gen", brep=True)
    assert (s.valid, s.total, s.raw) == (4, 4, (7, 10))
    assert s.valid_share == pytest.approx(0.7)
    if s.brep_valid is not None:  # the B-rep pass rate of the kept parts, times the valid share
        assert s.valid_brep == pytest.approx(100 * s.brep_valid / 4 * 0.7)


def test_a_mesh_folder_keeps_the_closed_meshes(tmp_path):
    trimesh.creation.box((1, 1, 1)).export(tmp_path / "a.stl")
    trimesh.creation.icosphere().export(tmp_path / "b.obj")
    open_mesh = trimesh.creation.box((1, 1, 1))
    open_mesh.update_faces(np.arange(len(open_mesh.faces)) > 0)
    open_mesh.export(tmp_path / "c.stl")
    s = load_set(tmp_path)
    assert (s.valid, s.total, s.models) == (2, 3, None)


def test_one_piece_is_the_share_of_valid_parts_that_are_one_solid_overall_and_for_multi_extrusion_parts():
    single = model_of((box((-1, -1, -1), (1, 1, 0)), full_sketch()))
    joined = model_of((box((-1, -1, -1), (1, 1, 0)), full_sketch()),
                      (box((-0.5, -0.5, 0), (0.5, 0.5, 1)), full_sketch()))
    apart = model_of((box((-1, -1, -1), (-0.5, 1, 1)), full_sketch()), (box((0.5, -1, -1), (1, 1, 1)), full_sketch()))
    s = models_set("set", [single, joined, apart, apart])
    assert s.pieces == [1, 1, 2, 2]
    assert s.one_piece() == pytest.approx(50.0)
    assert s.one_piece(multi=True) == pytest.approx(100 / 3)
    assert models_set("singles", [single]).one_piece(multi=True) is None  # no multi-extrusion part to count


def test_a_mesh_folder_counts_the_pieces_of_its_meshes(tmp_path):
    trimesh.creation.box((1, 1, 1)).export(tmp_path / "a.stl")
    two = trimesh.util.concatenate([trimesh.creation.box((1, 1, 1)),
                                    trimesh.creation.box((1, 1, 1)).apply_translation((3, 0, 0))])
    two.export(tmp_path / "b.stl")
    s = load_set(tmp_path)
    assert s.pieces == [1, 2] and s.one_piece() == pytest.approx(50.0)
    assert s.one_piece(multi=True) is None  # meshes do not say how many extrusions they had


def test_resampling_the_training_set_is_never_novel_and_random_boxes_use_its_sketches(parts):
    train = parts[:10]
    keys = {model_key(m) for m in train}
    assert all(model_key(m) in keys for m in resample_baseline(train, 20, seed=0))
    sketches = {id(e.sketch) for m in train for e in m.extrusions}
    for m in random_boxes_baseline(train, 20, seed=0):
        assert m.extrusions[0].box.op.value == "union"
        assert all(id(e.sketch) in sketches for e in m.extrusions)
        assert all(-1 <= c <= 1 for e in m.extrusions for c in (*e.box.min, *e.box.max))
    assert [len(m) for m in random_boxes_baseline(train, 5, 1)] == [len(m) for m in random_boxes_baseline(train, 5, 1)]


def test_recad_evaluate_writes_the_table_and_its_protocol(tmp_path, parts, capsys):
    gen, ref, train = tmp_path / "gen", tmp_path / "ref", tmp_path / "train"
    for folder, chosen in ((gen, parts[:6]), (ref, parts[6:14]), (train, parts[:3] + parts[14:20])):
        folder.mkdir()
        for i, m in enumerate(chosen):
            save(m, folder / f"{i}.recad.json")
    out = tmp_path / "eval.json"
    code = main(["evaluate", "--generated", f"mine={gen}", "--reference", str(ref), "--reference", f"again={ref}",
                 "--train", str(train), "--baselines", "--points", "200", "--runs", "2", "--n-ref", "5",
                 "--json", str(out)])
    assert code == 0
    result = json.loads(out.read_text())
    rows = result["tables"][0]["rows"]
    assert [r["method"] for r in rows] == ["mine", "resample training set (ceiling)",
                                           "random boxes + training sketches (floor)"]
    assert rows[0]["Novel"] == pytest.approx(50.0)  # 3 of the 6 are training parts
    assert rows[1]["Novel"] == 0.0
    assert result["protocol"]["points"] == 200 and result["protocol"]["runs"] == 2
    assert [t["reference"]["name"] for t in result["tables"]] == ["ref", "again"]
    text = capsys.readouterr().out
    assert text.count("| mine |") == 2 and "| OnePiece % | OnePiece multi-ext. % |" in text
    expected = models_set("mine", parts[:6])
    assert rows[0]["OnePiece"] == pytest.approx(expected.one_piece())
    assert rows[0]["OnePiece_multi"] == pytest.approx(expected.one_piece(multi=True))
    reference = result["tables"][0]["reference"]
    assert reference["OnePiece"] == pytest.approx(models_set("ref", parts[6:14]).one_piece())


def test_recad_evaluate_refuses_missing_inputs(tmp_path, capsys):
    assert main(["evaluate", "--reference", str(tmp_path)]) == 2
    assert main(["evaluate", "--generated", str(tmp_path / "nope"), "--reference", str(tmp_path)]) == 2
    assert main(["evaluate", "--generated", str(tmp_path), "--reference", str(tmp_path), "--baselines"]) == 2
    assert capsys.readouterr().err.count("recad: error:") == 3


def test_recad_evaluate_can_generate_the_models_it_evaluates(tmp_path, parts):
    ref = tmp_path / "ref"
    ref.mkdir()
    for i, m in enumerate(parts[:6]):
        save(m, ref / f"{i}.recad.json")
    gen, out = tmp_path / "gen", tmp_path / "eval.json"
    code = main(["evaluate", "--generate", "4", "--steps", "1", "--box-steps", "2", "--generate-out", str(gen),
                 "--reference", str(ref),
                 "--points", "100", "--runs", "1", "--brep-limit", "2", "--json", str(out)])
    assert code == 0
    summary = json.loads((gen / "summary.json").read_text())
    row = json.loads(out.read_text())["tables"][0]["rows"][0]
    assert row["method"] == f"RECAD {defaults.MODEL} (retrieval, 1 steps, 2 box steps)" and row["models"] == 4
    # the B-rep check looked at the first two models only (when OCP is there to look)
    assert row["Valid_brep_checked"] == (None if ocp_problem() else 2)
    c = summary["candidates"]
    assert row["Valid"] == pytest.approx(100 * (c["drawn"] - c["invalid"]) / c["drawn"])


def test_recad_bench_evaluate_times_the_protocol_on_procedural_parts(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "evaluate", "--count", "10", "--n-ref", "6", "--runs", "2", "--points", "100",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "evaluation protocol: 10 generated vs 6 references" in text and "hardware:" in text
    result = json.loads(out.read_text())
    assert (result["generated"], result["reference"], len(result["runs"])) == (10, 6, 2)
    assert result["protocol"]["points"] == 100 and result["hardware"]["device"] == "cpu"
    for run in result["runs"]:
        assert run["exact_pairs"] <= run["all_pairs"] == 10 * 6
        assert {"sampling", "fields", "estimates", "exact", "total"} <= run.keys()


# --- design folds ------------------------------------------------------------------------

#: Fusion 360 Gallery designs and their folds of 2 (CRC-32 mod 2): 0, 1, 1, 0.
FUSION_DESIGNS = {"101202_01069b8f": 3, "100221_4d7b66c4": 4, "107055_0500fdd1": 2, "118000_0a1b2c3d": 1}


def fusion_names() -> list[str]:
    """Part file names of FUSION_DESIGNS, as the Fusion 360 import writes them (design_NNNN)."""
    return [f"{design}_{part:04d}.recad.json" for design, parts in FUSION_DESIGNS.items() for part in range(parts)]


def save_set(folder, models, names=None) -> None:
    folder.mkdir()
    for i, m in enumerate(models):
        save(m, folder / (names[i] if names else f"{i}.recad.json"))


def without_times(value):
    """A result with its timings and hardware left out (they differ between two runs of the same protocol)."""
    if isinstance(value, dict):
        return {k: without_times(v) for k, v in value.items() if k not in ("seconds", "seconds_clouds", "hardware")}
    return [without_times(v) for v in value] if isinstance(value, list) else value


def test_the_design_of_a_file_is_its_name_less_the_suffix_and_the_last_part_number():
    assert design_of("100221_4d7b66c4_0003.recad.json") == "100221_4d7b66c4"
    assert design_of("data/fusion360/test/100221_4d7b66c4_0017.recad.json") == "100221_4d7b66c4"
    assert design_of("100221_4d7b66c4_0003") == "100221_4d7b66c4"  # a model's id (no file)
    assert design_of("100221_4d7b66c4_0003.stl") == design_of("100221_4d7b66c4_0004.OBJ") == "100221_4d7b66c4"
    assert design_of("00000007.recad.json") == "00000007"  # DeepCAD's names: no part number, each its own design
    assert design_of("bracket.ply") == "bracket"
    assert design_of("bracket_v2.3mf") == "bracket_v2"  # a last component that is not a number stays
    assert design_of("_0003.stl") == "_0003"  # a part number with no design before it is a design
    assert design_of("100221_4d7b66c4_0003.txt") == "100221_4d7b66c4_0003.txt"  # not a model or mesh suffix


def test_a_designs_fold_is_its_crc32_modulo_k_whatever_the_set_and_its_order():
    designs = [f"{100000 + 37 * i}_{i:08x}" for i in range(40)]
    assert [fold_of(d, 5) for d in designs] == [zlib.crc32(d.encode()) % 5 for d in designs]
    names = [f"{d}_{part:04d}.recad.json" for d in designs for part in range(3)]
    shuffled = [str(n) for n in np.random.default_rng(0).permutation(names)]

    def fold_by_name(some: list[str]) -> dict[str, int]:
        return {some[i]: k for k, members in enumerate(design_folds(some, 5)) for i in members}

    assert fold_by_name(names) == fold_by_name(shuffled)
    assert fold_by_name(names[::7]).items() <= fold_by_name(names).items()  # a part keeps its fold in a smaller set
    assert set(fold_by_name(names).values()) == set(range(5))


def test_every_part_is_in_exactly_one_fold_and_a_designs_parts_in_the_same_one():
    names = [f"{100000 + i}_{i:08x}_{part:04d}.{ext}" for i in range(25) for part in range(1 + i % 4)
             for ext in ("recad.json", "stl")]
    for k in (2, 3, 4, 7):
        folds = design_folds(names, k)
        assert sorted(np.concatenate(folds).tolist()) == list(range(len(names)))
        folds_of_design: dict[str, set[int]] = {}
        for fold, members in enumerate(folds):
            for i in members:
                folds_of_design.setdefault(design_of(names[i]), set()).add(fold)
        assert len(folds_of_design) == 25 and all(len(f) == 1 for f in folds_of_design.values())


def test_one_fold_is_the_protocol_without_folds(tmp_path, parts):
    gen, ref = tmp_path / "gen", tmp_path / "ref"
    save_set(gen, parts[:6])
    save_set(ref, parts[6:16], fusion_names())
    results = []
    for extra in ([], ["--folds", "1"]):
        out = tmp_path / f"eval{len(extra)}.json"
        assert main(["evaluate", "--generated", str(gen), "--reference", str(ref), "--points", "100", "--runs", "2",
                     "--n-ref", "5", "--json", str(out), *extra]) == 0
        results.append(json.loads(out.read_text()))
    assert without_times(results[0]) == without_times(results[1])
    row = results[1]["tables"][0]["rows"][0]
    assert "folds" not in results[1]["protocol"] and "folds" not in row
    assert [r["reference"] for r in row["runs"]] == [5, 5] and "fold" not in row["runs"][0]


def test_with_two_folds_every_run_is_measured_against_each_designs_fold(tmp_path, parts, capsys):
    gen, ref, out = tmp_path / "gen", tmp_path / "ref", tmp_path / "eval.json"
    save_set(gen, parts[:6])
    save_set(ref, parts[6:16], fusion_names())
    sizes = [sum(n for d, n in FUSION_DESIGNS.items() if fold_of(d, 2) == k) for k in (0, 1)]
    assert sizes == [4, 6]  # fold 1 is over --n-ref, fold 0 not
    assert main(["evaluate", "--generated", f"mine={gen}", "--reference", str(ref), "--folds", "2", "--points", "100",
                 "--runs", "2", "--n-ref", "5", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    table = result["tables"][0]
    row = table["rows"][0]
    assert result["protocol"]["folds"] == 2
    assert [f["fold"] for f in row["folds"]] == [0, 1]
    assert [f["references"] for f in row["folds"]] == sizes and sum(sizes) == table["reference"]["valid"] == 10
    assert [(r["run"], r["fold"], r["reference"]) for r in row["runs"]] == [(0, 0, 4), (0, 1, 5), (1, 0, 4), (1, 1, 5)]
    assert all(r["generated"] == 6 for r in row["runs"])  # every generated part against each fold
    for metric in ("COV", "MMD", "JSD"):
        values = [v for fold in row["folds"] for v in fold[metric]]
        assert len(values) == 4
        assert row[metric] == pytest.approx(np.mean(values)) and row[metric + "_sd"] == pytest.approx(np.std(values))
    assert row["folds"][0]["COV"] == [r["COV"] for r in row["runs"] if r["fold"] == 0]
    expected = models_set("mine", parts[:6])  # the reference-free figures are the set's, folds or not
    assert row["Valid"] == pytest.approx(100 * expected.valid_share)
    assert row["OnePiece"] == pytest.approx(expected.one_piece()) and row["Unique"] == 100.0
    text = capsys.readouterr().out
    assert "2 run(s) x 2 design folds" in text and "vs ref fold 1:" in text
    assert (f"| mine | {row['COV']:.2f} ± {row['COV_sd']:.2f} | {row['MMD']:.3f} ± {row['MMD_sd']:.3f} | "
            f"{row['JSD']:.3f} ± {row['JSD_sd']:.3f} |") in text


def test_a_design_fold_without_a_valid_reference_is_an_error_that_names_it(tmp_path, parts, capsys):
    gen, ref = tmp_path / "gen", tmp_path / "ref"
    save_set(gen, parts[:3])
    save_set(ref, parts[3:7], [f"100221_4d7b66c4_{i:04d}.recad.json" for i in range(4)])  # one design
    empty = 1 - fold_of("100221_4d7b66c4", 2)
    assert main(["evaluate", "--generated", str(gen), "--reference", f"one={ref}", "--folds", "2",
                 "--points", "100", "--runs", "1"]) == 2
    err = capsys.readouterr().err
    assert f"recad: error: reference one: design fold {empty} of folds 0-1 has no valid reference" in err
