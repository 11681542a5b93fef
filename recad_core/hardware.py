"""Facts about the machine a measurement ran on, recorded beside every benchmark figure."""

from __future__ import annotations

import os
import platform

#: Where RECAD's networks can run.
DEVICES = ("cpu", "cuda")


def hardware() -> dict:
    """CPU count, platform and Python version (no torch: the geometry benchmarks need none)."""
    return {"cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()}


def usable_cpus() -> int:
    """The CPUs this process may run on: its affinity where the platform says, else all."""
    if hasattr(os, "process_cpu_count"):  # Python 3.13
        return os.process_cpu_count() or 1
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def device_hardware(device: str) -> dict:
    """`hardware()` plus the device and, on CUDA, the GPU's name (torch is imported only then)."""
    facts = {**hardware(), "device": device}
    if device.startswith("cuda"):
        import torch

        facts["gpu"] = torch.cuda.get_device_name(torch.device(device))
    return facts


def describe(facts: dict) -> str:
    """One line for the end of a benchmark table."""
    text = f"hardware: {facts['cpu_count']} CPUs, {facts['platform']}, Python {facts['python']}"
    if "device" in facts:
        text += f", on {facts['device']}" + (f" ({facts['gpu']})" if "gpu" in facts else "")
    if "backend" in facts:
        text += f", networks in {facts['backend']} {facts['version']} ({facts['threads']} threads)"
    return text
