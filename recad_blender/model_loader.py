"""The model, loaded on first use (torch and the weights are heavy) and kept for the session."""

from __future__ import annotations

import os

from ..recad_core.generation import bundled
from ..recad_core.errors import RecadFileError
from .preferences import Settings

_loaded: dict[tuple[str, str], object] = {}


def pipeline(settings: Settings):
    """The RecadPipeline for these settings' weights folder, else their bundled model, on their device;
    a change of any of them loads the new one."""
    import torch

    torch.set_num_threads(settings.threads or os.cpu_count() or 1)
    key = (settings.weights or str(bundled.installed_folder(settings.model)), settings.device)
    if key not in _loaded:
        from ..recad_core.generation.pipeline import RecadPipeline

        if settings.device == "cuda" and not torch.cuda.is_available():
            raise RecadFileError("device CUDA was chosen in the RECAD preferences, but torch sees no CUDA GPU")
        _loaded.clear()  # one model in memory at a time
        _loaded[key] = RecadPipeline.from_pretrained(key[0], device=settings.device)
    return _loaded[key]


def forget() -> None:
    """Drop the loaded model (on unregister, so a disabled extension frees its memory)."""
    _loaded.clear()
