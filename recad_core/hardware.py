"""Facts about the machine a measurement ran on, recorded beside every benchmark figure."""

from __future__ import annotations

import os
import platform

#: Where RECAD's networks can run.
DEVICES = ("cpu", "cuda")


def hardware() -> dict:
    """CPU count, platform and Python version (no torch: the geometry benchmarks need none)."""
    return {"cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()}


def torch_hardware(device: str) -> dict:
    """`hardware()` plus torch's version, its threads, the device and, on CUDA, the GPU's name."""
    import torch

    facts = {**hardware(), "torch": torch.__version__, "torch_threads": torch.get_num_threads(), "device": device}
    if device.startswith("cuda"):
        facts["gpu"] = torch.cuda.get_device_name(torch.device(device))
    return facts


def describe(facts: dict) -> str:
    """One line for the end of a benchmark table."""
    text = f"hardware: {facts['cpu_count']} CPUs, {facts['platform']}, Python {facts['python']}"
    if "torch" in facts:
        device = facts["device"] + (f" ({facts['gpu']})" if "gpu" in facts else "")
        text += f", torch {facts['torch']} on {device}"
    return text
