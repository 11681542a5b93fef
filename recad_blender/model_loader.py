"""The model, loaded on first use (the networks' sessions take a moment, torch's import longer
where the torch backend runs them) and kept for the session."""

from __future__ import annotations

import os

from ..recad_core.errors import RecadFileError
from ..recad_core.extras import require
from ..recad_core.generation import bundled
from ..recad_core.generation.backend import resolve_backend
from .preferences import Settings

_loaded: dict[tuple, object] = {}


def pipeline(settings: Settings):
    """The RecadPipeline for these settings' weights folder, else their bundled model, on their
    device and backend, with their CPU threads; a change of any of them loads the new one."""
    threads = settings.threads or os.cpu_count() or 1
    folder = settings.weights or str(bundled.installed_folder(settings.model))
    if resolve_backend(settings.backend, settings.device) == "torch":
        require("torch", "the torch backend")
        import torch

        torch.set_num_threads(threads)
        if settings.device == "cuda" and not torch.cuda.is_available():
            raise RecadFileError("device CUDA was chosen in the RECAD preferences, but torch sees no CUDA GPU")
    key = (folder, settings.device, settings.backend, threads)
    if key not in _loaded:
        from ..recad_core.generation.pipeline import RecadPipeline

        _loaded.clear()  # one model in memory at a time
        _loaded[key] = RecadPipeline.from_pretrained(folder, device=settings.device, backend=settings.backend,
                                                     threads=threads)
    return _loaded[key]


def forget() -> None:
    """Drop the loaded model (on unregister, so a disabled extension frees its memory)."""
    _loaded.clear()
