"""Duplicate detection: the identity of a model as prior work defines it (boxes quantized to
6 bits, as HNC-CAD / SkexGen quantize their sequences, plus the sketch's identity, here its
32x32 raster). Two models with the same key are the same part for training and for the
Novel / Unique metrics; exact copies are the special case of equal floats."""

from __future__ import annotations

import hashlib

import numpy as np

from .model import CADModel

#: Bits per box coordinate: [-1, 1] is cut into 2**QUANT_BITS levels.
QUANT_BITS = 6


def quantize(values, bits: int = QUANT_BITS) -> np.ndarray:
    levels = (1 << bits) - 1
    return np.clip(np.round((np.asarray(values, float) + 1.0) / 2.0 * levels), 0, levels).astype(np.uint8)


def model_key(model: CADModel, bits: int = QUANT_BITS) -> str:
    """Hex digest of the ordered (quantized box, direction, op, raster) of every extrusion."""
    h = hashlib.blake2b(digest_size=16)
    for ext in model.extrusions:
        box = ext.box
        h.update(quantize([*box.min, *box.max], bits).tobytes())
        h.update(f"{box.direction.value}{box.op.value}".encode())
        h.update(np.packbits(ext.sketch.raster).tobytes())
    return h.hexdigest()
