"""`recad generate --workers W`: a run's batches sampled by W processes on this machine, each
loading the pipeline once and running its networks on one thread (`ProcessBatches`, the
`batches` of `generate.run_generate`).

Why processes: the networks are too small to use a second core (ONNX Runtime sampled the
sketches of 512 parts in 5.48 s on one thread and 5.37 s on two, 2026-12-24), and the
geometry is Python that holds the GIL, so whole batches side by side are what fills the
cores. Each process is a `worker.BatchWorker`, as a Ray actor is, and this process alone
writes the files; a batch's outcomes do not depend on the process or its thread count, so
the files are the single run's byte for byte.

Processes are spawned (not forked: ONNX Runtime's and OpenMP's thread pools do not survive a
fork, and spawn is what Windows and macOS have). A worker that dies (killed, out of memory)
stops the run with a `WorkerDied` error; what was written stays, and `--resume` makes the rest.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

from ..errors import RecadError
from ..generation.pipeline import Drawn
from .generate import Job
from .worker import BatchWorker, Loader

#: The threads each worker runs its networks on (see the module docstring).
THREADS = 1
#: Batches handed out per worker ahead of the one it samples, so none waits for the driver
#: while at most this many finished batches wait in memory for it.
AHEAD = 1

_worker: BatchWorker | None = None  # this worker process's pipeline, loaded by _load


class WorkerDied(RecadError):
    """A worker process ended before its batch was done."""


def _load(loader: Loader) -> None:
    """Each worker's start: Ctrl-C stops the driver, which ends the pool, not the workers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    global _worker
    _worker = BatchWorker(loader, THREADS)


def _sample(job: Job, start: int) -> tuple[list[Drawn], dict[str, float]]:
    return _worker.sample(job, start)


class ProcessBatches:
    """A run's batches sampled by worker processes (`start`), given back as they are done."""

    def __init__(self, pool: ProcessPoolExecutor, workers: int):
        self._pool, self.workers = pool, workers

    @classmethod
    @contextmanager
    def start(cls, loader: Loader, workers: int) -> Iterator["ProcessBatches"]:
        """`workers` processes, each loading `loader`'s pipeline; they end with the block (on an
        error or Ctrl-C, once the batches they are sampling are done: the rest are dropped)."""
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_load,
                                   initargs=(loader,))
        try:
            yield cls(pool, workers)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def __call__(self, starts: list[int], job: Job) -> Iterator[tuple[list[Drawn], dict[str, float]]]:
        queue = iter(starts)
        running: set[Future] = set()

        def hand_out() -> None:
            while len(running) < self.workers * (1 + AHEAD):
                start = next(queue, None)
                if start is None:
                    return
                running.add(self._pool.submit(_sample, job, start))

        hand_out()
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                running.remove(future)
                try:
                    outcome = future.result()
                except BrokenProcessPool as exc:
                    raise WorkerDied(f"a worker process ended before its batch was done (killed, or out of memory: "
                                     f"{exc}); what was written is kept, and --resume makes the rest") from None
                hand_out()
                yield outcome
