"""Fixtures shared by every test module; builders live in `helpers.py`."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20250101)


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tiny networks gain nothing from intra-op threads, and on a busy 2-core machine two
    spinning OpenMP threads make each step many times slower; restored afterwards. Without
    torch (the base install) there is nothing to limit: ONNX Runtime's threads are set per
    session."""
    try:
        import torch
    except ImportError:
        yield
        return

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
