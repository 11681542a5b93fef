"""`recad generate --shard K/N` and `recad merge-shards`: N shards written into one folder are
the single run's files byte for byte, summary.json included once merged, and a shard resumes
on its own (on the bundled procedural model, in ONNX Runtime: no torch needed)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from recad_core.cli import main

#: 22 models in 6 batches of 4 (the last of 2); with one candidate each, models 0, 2, 3, 4 and 11 of
#: seed 0 get no part, so failures and the candidates' records are merged too.
RUN = ("--model", "procedural", "--count", "22", "--seed", "0", "--steps", "2", "--box-steps", "2", "--batch-size", "4",
       "--max-candidates", "1")
#: What differs between two runs of the same options, and so is the one file no two runs share.
RUN_FACTS = "run.json"


def generate(capsys, out: Path, *extra: str, shard: str | None = None) -> dict:
    """Run `recad generate` on RUN (shard K/N of it) into `out`; its run facts (run.json, or
    the shard's run.K-of-N.json)."""
    rc = main(["generate", *RUN, "--out", str(out), *extra, *(["--shard", shard] if shard else [])])
    err = capsys.readouterr().err
    assert rc == 0, err
    name = f"run.{shard.replace('/', '-of-')}.json" if shard else RUN_FACTS
    return json.loads((out / name).read_text())


def files_of(out: Path) -> dict[str, bytes]:
    """Every file a run leaves in `out` but its run facts: the parts, summary.json and the
    progress file."""
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.name != RUN_FACTS}


def run_facts(out: Path) -> dict:
    """What a whole run in `out` records in its run.json."""
    return json.loads((out / RUN_FACTS).read_text())


def generate_in_own_process(out: Path, *extra: str) -> None:
    """`python -m recad_core generate` on RUN into `out`, in a process of its own, as a user runs it."""
    done = subprocess.run([sys.executable, "-m", "recad_core", "generate", *RUN, "--out", str(out), *extra],
                          cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]


def assert_usage_error(rc: int, err: str) -> None:
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("recad: error: "), err


def single_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The files of the single run of RUN."""
    out = tmp_path_factory.mktemp("single")
    assert main(["generate", *RUN, "--out", str(out)]) == 0
    made = files_of(out)
    assert "2.recad.json" not in made and "5.recad.json" in made  # a failure, and parts beside it
    return made


@pytest.fixture(scope="module")
def single(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    return single_run(tmp_path_factory)


def shard_files(k: int, n: int) -> set[str]:
    return {f".progress.{k}-of-{n}.json", f"summary.{k}-of-{n}.json", f"run.{k}-of-{n}.json"}


def test_three_shards_in_one_folder_are_the_single_run_file_for_file(capsys, single, tmp_path: Path) -> None:
    out = tmp_path / "shards"
    third = generate(capsys, out, shard="3/3")
    assert (third["shard"], third["batches_sampled"], third["merged_shards"]) == ("3/3", 2, False)
    assert sorted(p.name for p in out.iterdir() if p.name[0].isdigit()) == sorted(
        f"{i}.{ext}" for i in (8, 9, 10, 20, 21) for ext in ("recad.json", "stl"))  # batches 2 and 5; 11 fails
    generate(capsys, out, shard="1/3")
    assert not (out / "summary.json").exists()  # shard 2 is not done
    last = generate(capsys, out, shard="2/3")
    assert last["merged_shards"] is True  # the last to finish wrote the whole run's summary
    made = files_of(out)
    own = {name for k in (1, 2, 3) for name in shard_files(k, 3)}
    assert made.keys() - own == single.keys() - {".progress.json"}
    assert all(made[name] == single[name] for name in single if name != ".progress.json")
    shard_summary = json.loads(made["summary.1-of-3.json"])
    assert shard_summary["total"] == 8 and shard_summary["options"]["count"] == 22
    assert "seconds" not in json.loads(made["summary.json"])


def test_shards_run_apart_and_copied_together_are_merged_by_merge_shards(capsys, single, tmp_path: Path) -> None:
    apart = {k: tmp_path / f"machine{k}" for k in (1, 2, 3)}
    for k, out in apart.items():
        assert generate(capsys, out, shard=f"{k}/3")["merged_shards"] is False
    together = tmp_path / "together"
    for k in (1, 3):
        shutil.copytree(apart[k], together, dirs_exist_ok=True)
    assert main(["merge-shards", str(together)]) == 2
    err = capsys.readouterr().err
    assert_usage_error(2, err)
    assert "shard 2/3 not finished" in err
    shutil.copytree(apart[2], together, dirs_exist_ok=True)
    assert main(["merge-shards", str(together)]) == 0
    assert "merged 3 shards: 17 of 22 models valid" in capsys.readouterr().out
    assert (together / "summary.json").read_bytes() == single["summary.json"]


def test_shards_of_other_options_are_not_merged(capsys, tmp_path: Path) -> None:
    out = tmp_path / "mixed"
    generate(capsys, out, "--count", "8", shard="1/2")
    rc = main(["generate", *RUN, "--count", "8", "--seed", "1", "--out", str(out), "--shard", "2/2"])
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert rc == 2 and last.endswith("shard 2/2 ran with other options than the first (seed 0 -> 1)"), last
    assert not (out / "summary.json").exists()


def test_a_shard_resumes_alone(capsys, single, tmp_path: Path) -> None:
    out = tmp_path / "shard"
    generate(capsys, out, shard="2/3")
    (out / "17.stl").unlink()  # batch 4
    again = generate(capsys, out, "--resume", shard="2/3")
    assert (again["batches_sampled"], again["skipped"]) == (1, 7)
    assert (out / "17.stl").read_bytes() == single["17.stl"]


def test_models_written_after_the_last_progress_save_are_made_again_on_resume(capsys, single,
                                                                           tmp_path: Path) -> None:
    """A run killed outright saved its progress last at some batch; the files written since are
    not counted done (their candidates are not recorded), so they are sampled again, to the same
    bytes and the same summary."""
    out = tmp_path / "killed"
    out.mkdir()
    for name, data in single.items():
        (out / name).write_bytes(data)
    progress = json.loads(single[".progress.json"])
    saved = {str(i) for i in range(8)}  # batches 0 and 1 were saved
    progress["valid"] = [i for i in progress["valid"] if str(i) in saved]
    progress["failed"] = {i: v for i, v in progress["failed"].items() if i in saved}
    progress["candidates"] = {i: v for i, v in progress["candidates"].items() if i in saved}
    (out / ".progress.json").write_text(json.dumps(progress))
    again = generate(capsys, out, "--resume")
    assert (again["batches_sampled"], again["skipped"]) == (4, 8)
    assert files_of(out) == single


@pytest.mark.parametrize("spec", ["0/3", "4/3", "a/b", "3", "1/0"])
def test_a_bad_shard_is_a_usage_error(capsys, tmp_path: Path, spec: str) -> None:
    rc = main(["generate", *RUN, "--out", str(tmp_path / "out"), "--shard", spec])
    err = capsys.readouterr().err
    assert_usage_error(rc, err)
    assert "argument --shard: a shard is K/N with 1 <= K <= N" in err
    assert not (tmp_path / "out").exists()
