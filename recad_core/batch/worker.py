"""What samples a run's batches away from the process that writes its files: the pipeline a
worker loads (`Loader`), the worker that holds it (`BatchWorker`) and what it sends back of
each outcome (`shipped`). Ray's actors (`ray_run`) and this machine's worker processes
(`processes`) are both made of these.

A worker samples a batch whole, its rounds of candidates included, and judges each candidate
there, because the judge (the validity check, the one-piece rule, the file bytes in the asked
format, and for a part in pieces the near-sketch swaps of assembly) decides which models the
next round draws again: the geometry cannot leave the sampling loop without changing the
batches, and so the models. What leaves it is what comes after: each model and its file's
bytes (not the solids); the driver alone writes files and the progress file, with the single
run's code (`generate._RunState`), so resume and the files are the single run's.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace

from ..generation.assembly import Generated
from ..generation.bundled import installed_folder
from ..generation.judge import Verdict
from ..generation.pipeline import Drawn, RecadPipeline
from .generate import Job


@dataclass(frozen=True)
class Loader:
    """What each worker loads: the bundled model `model` (found in the worker's own install),
    else the pipeline folder `weights` (at this path wherever the worker runs), on `device`,
    its networks run by `backend`."""

    model: str | None
    weights: str | None
    device: str
    backend: str

    def __call__(self, threads: int) -> RecadPipeline:
        """The pipeline, its networks on `threads` threads (ONNX Runtime's; torch's, which are
        process-wide, when torch runs them)."""
        folder = self.weights if self.model is None else installed_folder(self.model)
        pipeline = RecadPipeline.from_pretrained(folder, device=self.device, backend=self.backend, threads=threads)
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(threads)
        return pipeline


def shipped(drawn: Drawn) -> Drawn:
    """What the driver needs of an outcome: the model, its file's bytes and the counts, without
    the built solids (manifold3d's objects do not pickle, and the driver has no use for them)."""
    v, candidate = drawn.verdict, drawn.candidate
    return replace(drawn, verdict=Verdict(v.model, data=v.data, reason=v.reason, detail=v.detail),
                   candidate=Generated(candidate.model, candidate.reason))


class BatchWorker:
    """One worker: the pipeline, loaded once, its networks on `threads` threads."""

    def __init__(self, loader: Loader, threads: int):
        self.pipeline = loader(threads)

    def sample(self, job: Job, start: int) -> tuple[list[Drawn], dict[str, float]]:
        drawn, seconds = job.sample(self.pipeline, start)
        return [shipped(d) for d in drawn], seconds
