"""`recad generate --ray`: on a local Ray of 2 CPUs, the run's batches sampled by two actors
give the single run's files byte for byte (progress file and summary included); a worker
killed mid-run costs nothing but its batch's time, and a run stopped mid-way and resumed
redoes only what is missing. Without the ray extra, --ray names it."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from test_shards import RUN, files_of, generate_in_own_process, run_facts, single_run

from recad_core import extras
from recad_core.batch import generate as batch_generate
from recad_core.batch.ray_run import RayBatches
from recad_core.cli import main

#: Two actors, on this module's Ray (`local_ray`) or on the one the command starts.
ON_RAY = ("--ray", "--workers", "2")


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray of 2 CPUs in this process, which `recad generate --ray` then joins."""
    ray = pytest.importorskip("ray", reason="needs the ray extra (pip install 'recad[ray]')")
    ray.init(num_cpus=2, include_dashboard=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def single(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    return single_run(tmp_path_factory)


def test_the_command_starts_a_local_ray_and_makes_the_single_runs_files(single, tmp_path: Path) -> None:
    """In a process of its own, as a user runs it."""
    pytest.importorskip("ray", reason="needs the ray extra (pip install 'recad[ray]')")
    out = tmp_path / "ray"
    generate_in_own_process(out, *ON_RAY)
    assert files_of(out) == single
    assert run_facts(out)["batches_sampled"] == 6


def test_a_worker_killed_mid_run_loses_nothing_and_duplicates_nothing(capsys, local_ray, single,
                                                                      tmp_path: Path, monkeypatch) -> None:
    sample, written = RayBatches.__call__, Counter()

    def killing(self, starts, job):
        for k, batch in enumerate(sample(self, starts, job)):
            if k == 1:  # both actors are busy with the next batches: one dies with its batch
                local_ray.kill(self.actors[0], no_restart=False)
            yield batch

    write = batch_generate._RunState.write

    def counted(self, outcome, out, fmt):
        written[outcome.index] += 1
        write(self, outcome, out, fmt)

    monkeypatch.setattr(RayBatches, "__call__", killing)
    monkeypatch.setattr(batch_generate._RunState, "write", counted)
    out = tmp_path / "killed"
    assert main(["generate", *RUN, "--out", str(out), *ON_RAY]) == 0, capsys.readouterr().err
    assert files_of(out) == single
    assert written == Counter(range(22)) and run_facts(out)["batches_sampled"] == 6


def test_a_run_stopped_mid_way_and_resumed_redoes_only_what_is_missing(capsys, local_ray, single,
                                                                       tmp_path: Path, monkeypatch) -> None:
    sample = RayBatches.__call__

    def stopped(self, starts, job):
        for k, batch in enumerate(sample(self, starts, job)):
            if k == 2:
                raise KeyboardInterrupt  # the driver stops with two batches written, four in flight or queued
            yield batch

    monkeypatch.setattr(RayBatches, "__call__", stopped)
    out = tmp_path / "stopped"
    assert main(["generate", *RUN, "--out", str(out), *ON_RAY]) == 130
    assert "recad: interrupted" in capsys.readouterr().err
    progress = json.loads((out / ".progress.json").read_text())
    done = set(progress["valid"]) | {int(i) for i in progress["failed"]}
    assert len(done) == 8 and not (out / "summary.json").exists()
    monkeypatch.setattr(RayBatches, "__call__", sample)
    assert main(["generate", *RUN, "--out", str(out), *ON_RAY, "--resume"]) == 0, capsys.readouterr().err
    assert files_of(out) == single
    assert (run_facts(out)["skipped"], run_facts(out)["batches_sampled"]) == (8, 4)


def test_without_the_ray_extra_ray_says_which_extra_to_install(capsys, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(extras.EXTRAS, "ray", ("recad_no_such_module",))
    assert main(["generate", *RUN, "--out", str(tmp_path / "out"), "--ray"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == ("recad: error: --ray needs the ray extra (recad_no_such_module not installed): "
                           "pip install 'recad[ray]'")
    assert not (tmp_path / "out").exists()
