"""Train / validation / test splits: their names and the one rule for their fractions,
shared by `recad data synth --split` and the Fusion 360 importer."""

from __future__ import annotations

import math

from ..errors import ValidationError

SPLITS = ("train", "val", "test")


def check_fractions(fractions) -> tuple[float, float, float]:
    """Three non-negative fractions summing to 1, as floats; ValidationError otherwise."""
    try:
        values = tuple(float(f) for f in fractions)
    except (TypeError, ValueError):
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) and v >= 0 for v in values) or abs(sum(values) - 1.0) > 1e-6:
        raise ValidationError(f"expected three train/val/test fractions summing to 1, got {fractions!r}")
    return values
