"""`recad generate --workers W` on this machine: two worker processes make the single run's
files byte for byte (progress file and summary included); a worker that dies stops the run
with an error that says what to do, keeps what was written, and --resume makes the rest.
Without --workers, a run of fewer than defaults.PARALLEL_FROM models stays in this process."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
from test_shards import RUN, files_of, generate_in_own_process, run_facts, single_run

from recad_core import defaults
from recad_core.batch import processes
from recad_core.batch.processes import ProcessBatches
from recad_core.cli import build_parser, main
from recad_core.commands.generate import workers_of
from recad_core.options import sampling_of

TWO = ("--workers", "2")


@pytest.fixture(scope="module")
def single(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    return single_run(tmp_path_factory)


def test_two_worker_processes_make_the_single_runs_files(single, tmp_path: Path) -> None:
    """In a process of its own, as a user runs it."""
    out = tmp_path / "two"
    generate_in_own_process(out, *TWO)
    assert files_of(out) == single
    assert run_facts(out)["batches_sampled"] == 6


def test_a_worker_that_dies_stops_the_run_and_resume_makes_the_rest(capsys, single, tmp_path: Path,
                                                                    monkeypatch) -> None:
    sample = ProcessBatches.__call__

    def killing(self, starts, job):
        for k, batch in enumerate(sample(self, starts, job)):
            if k == 1:  # the workers are busy with the next batches: one is killed
                os.kill(next(iter(self._pool._processes)), signal.SIGKILL)
            yield batch

    monkeypatch.setattr(ProcessBatches, "__call__", killing)
    out = tmp_path / "killed"
    assert main(["generate", *RUN, "--out", str(out), *TWO]) == 2
    err = capsys.readouterr().err
    assert "recad: error: a worker process ended before its batch was done" in err and "--resume" in err
    progress = json.loads((out / ".progress.json").read_text())
    written = set(progress["valid"]) | {int(i) for i in progress["failed"]}
    assert written and len(written) < 22 and not (out / "summary.json").exists()
    assert all((out / f"{i}.recad.json").read_bytes() == single[f"{i}.recad.json"] for i in progress["valid"])
    monkeypatch.setattr(ProcessBatches, "__call__", sample)
    assert main(["generate", *RUN, "--out", str(out), *TWO, "--resume"]) == 0, capsys.readouterr().err
    assert files_of(out) == single
    assert run_facts(out)["skipped"] == len(written)


def workers(*argv: str) -> int:
    args = build_parser().parse_args(["generate", "--out", "unused", *argv])
    return workers_of(args, sampling_of(args))


def test_without_workers_a_small_run_stays_in_this_process_and_a_large_one_uses_the_cpus(monkeypatch) -> None:
    monkeypatch.setattr("recad_core.commands.generate.usable_cpus", lambda: 4)
    large = str(defaults.PARALLEL_FROM)
    assert workers("--count", str(defaults.PARALLEL_FROM - 1)) == 1
    assert workers("--count", large, "--batch-size", "64") == 4
    assert workers("--count", large) == 2  # no more workers than batches
    assert workers("--count", large, "--batch-size", "64", "--shard", "2/4") == 1  # this shard: 128 models
    assert workers("--count", large, "--workers", "3") == 3
    assert workers("--count", "1", "--workers", "3") == 3


def test_a_run_without_workers_samples_in_this_process(capsys, tmp_path: Path, monkeypatch) -> None:
    def refused(*args, **kwargs):
        raise AssertionError("a worker process was started")

    monkeypatch.setattr(processes, "ProcessBatches", refused)
    assert main(["generate", *RUN, "--out", str(tmp_path / "here")]) == 0, capsys.readouterr().err
