"""`recad generate --ray`: a run's batches sampled on Ray, by a pool of sampling actors that
each load the pipeline once (`RayBatches`, the `batches` of `generate.run_generate`).

Each actor is a `worker.BatchWorker`: it samples and judges a batch whole and sends back the
models and their files' bytes, which this process alone writes (see `worker`).

A killed actor is restarted and its batch sampled again (`max_restarts`, `max_task_retries`):
a batch is a pure function of its options, so the retry gives the same outcomes and comes
back once. A killed driver loses what it had not written; `--resume` samples only that.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

from ..errors import ValidationError
from ..extras import require
from ..generation.pipeline import Drawn
from .generate import Job
from .worker import BatchWorker, Loader

#: A batch whose worker dies this many times more is a bug, not a lost node: its error is
#: raised. Actors themselves are restarted without limit (nodes come and go on a long run).
TASK_RETRIES = 3
#: The CPUs each sampling actor holds, and so the threads its networks run on: parallel
#: batches use the cores better than threads inside these small networks do.
ACTOR_CPUS = 1


class RayBatches:
    """A run's batches sampled by Ray actors (`start`), given back as they are done."""

    def __init__(self, actors: list):
        from ray.util import ActorPool

        self.actors = actors
        self._pool = ActorPool(actors)

    @classmethod
    @contextmanager
    def start(cls, loader: Loader, *, address: str | None = None,
              workers: int | None = None) -> Iterator["RayBatches"]:
        """`workers` actors (default: as many as the cluster has CPUs, or GPUs for CUDA, for
        them) on the Ray cluster at `address`, or without one on a local Ray started here
        (with CPUs for `workers`, by default this machine's), or on the Ray this process already
        joined. Each holds ACTOR_CPUS CPUs and runs its networks on as many threads (ONNX
        Runtime's; OpenMP's Ray sets to the CPUs an actor holds), so the actors do not
        oversubscribe the cores. The actors, and a Ray started here, end with the block."""
        require("ray", "--ray")
        import ray

        started = not ray.is_initialized()
        if started and address:
            ray.init(address=address, logging_level=logging.WARNING)
        elif started:
            cpus = workers * ACTOR_CPUS if workers else os.cpu_count()
            # "local": a Ray of its own, not a cluster that `ray start` left running here
            ray.init(address="local", num_cpus=cpus, include_dashboard=False, logging_level=logging.WARNING)
        actors = []
        try:
            gpu = loader.device == "cuda"
            held = ray.cluster_resources()
            count = workers or int(held.get("GPU", 0) if gpu else held.get("CPU", 0) // ACTOR_CPUS)
            if count < 1:
                raise ValidationError(f"the Ray cluster has no {'GPU' if gpu else 'CPU'} for a sampling actor")
            actor = ray.remote(BatchWorker).options(num_cpus=ACTOR_CPUS, num_gpus=int(gpu), max_restarts=-1,
                                                max_task_retries=TASK_RETRIES)
            actors = [actor.remote(loader, ACTOR_CPUS) for _ in range(count)]
            yield cls(actors)
        finally:
            for handle in actors:
                ray.kill(handle)
            if started:
                ray.shutdown()

    def __call__(self, starts: list[int], job: Job) -> Iterator[tuple[list[Drawn], dict[str, float]]]:
        import ray

        shared = ray.put(job)  # sent once, not with every batch
        return self._pool.map_unordered(lambda actor, start: actor.sample.remote(shared, start), starts)
