"""Sketch retrieval: the training sketches' VAE latents with their vector loops. A generated
latent takes its nearest neighbour's loops (Euclidean, as the paper), so the solid gets
clean curves instead of traced pixels.

On disk: `latents.safetensors` (tensor "latents", float32 (M, 48)) and `sketches.jsonl.gz`
(M lines, each one `Sketch.to_dict()` as JSON, same order). Nothing is unpickled. A line is
parsed when its sketch is first retrieved: parsing all of them (tens of thousands of
entries) was most of a model's load, which is the wait before Blender's first generation.
"""

from __future__ import annotations

import gzip
import json
import zlib
from pathlib import Path

import numpy as np
from safetensors import SafetensorError
from safetensors.numpy import load_file
from safetensors.numpy import save as safetensors_bytes

from ..errors import RecadFileError, ValidationError
from ..fileio import write_atomic
from ..part.sketch import Sketch

LATENTS_FILE, SKETCHES_FILE = "latents.safetensors", "sketches.jsonl.gz"
#: What databases saved before 2026-12-24 hold instead: one JSON list, parsed whole on load.
LIST_FILE = "sketches.json.gz"


class SketchRetrieval:
    def __init__(self, latents: np.ndarray, sketches: list[dict | bytes], *,
                 source: str = "retrieval database") -> None:
        """`latents` (M, 48), one per sketch (any array; a CPU tensor too); each sketch a
        `Sketch.to_dict()`, or its JSON line as read from the file (parsed when first used);
        `source` names where the sketches came from in the error about a malformed one."""
        latents = np.asarray(latents)
        if not isinstance(sketches, list) or not all(isinstance(s, (dict, bytes)) for s in sketches):
            raise ValidationError("retrieval sketches must be a list of sketch objects")
        if latents.ndim != 2 or latents.shape[0] != len(sketches) or not sketches:
            raise ValidationError(f"retrieval database needs M latents for M sketches, got "
                                  f"{tuple(latents.shape)} and {len(sketches)}")
        if not np.issubdtype(latents.dtype, np.number) or np.iscomplexobj(latents) or not np.isfinite(latents).all():
            raise ValidationError("retrieval latents must be finite real numbers")
        self.latents = latents.astype(np.float32)
        self._entries = sketches
        self._source = source
        self._cache: dict[int, Sketch] = {}

    def __len__(self) -> int:
        return len(self._entries)

    def nearest(self, latents: np.ndarray, k: int = 1) -> np.ndarray:
        """Indices (K, k) of the k nearest database latents to each row of `latents` (K, ...),
        nearest first."""
        query = np.asarray(latents, np.float64).reshape(len(latents), -1)
        base = self.latents.astype(np.float64)
        squared = (query ** 2).sum(1)[:, None] - 2 * query @ base.T + (base ** 2).sum(1)[None, :]
        k = min(k, len(self))
        near = np.argpartition(squared, k - 1, axis=1)[:, :k] if k < len(self) else np.tile(np.arange(len(self)),
                                                                                              (len(query), 1))
        order = np.lexsort((near, np.take_along_axis(squared, near, 1)), axis=1)
        return np.take_along_axis(near, order, 1)

    def sketch(self, index: int) -> Sketch:
        """Entry `index` as a Sketch (parsed on first use); a malformed entry is a RecadFileError."""
        if index not in self._cache:
            try:
                self._cache[index] = Sketch.from_dict(self._entry(index))
            except ValidationError as exc:
                raise RecadFileError(f"{self._source}: sketch {index}: {exc}") from None
        return self._cache[index]

    def _entry(self, index: int) -> dict:
        entry = self._entries[index]
        if isinstance(entry, dict):
            return entry
        entry = _json(entry, f"{self._source}: sketch {index}")
        if not isinstance(entry, dict):
            raise RecadFileError(f"{self._source}: sketch {index}: not a sketch object")
        return entry

    def save(self, folder: str | Path) -> None:
        folder = Path(folder)
        write_atomic(folder / LATENTS_FILE, safetensors_bytes({"latents": np.ascontiguousarray(self.latents)}))
        lines = [e if isinstance(e, bytes) else json.dumps(e, separators=(",", ":")).encode("utf-8")
                 for e in self._entries]
        write_atomic(folder / SKETCHES_FILE, gzip.compress(b"".join(line + b"\n" for line in lines), mtime=0))

    @classmethod
    def load(cls, folder: str | Path) -> "SketchRetrieval":
        folder = Path(folder)
        latents_path, sketches_path = folder / LATENTS_FILE, folder / SKETCHES_FILE
        if not sketches_path.exists() and (folder / LIST_FILE).is_file():
            sketches_path = folder / LIST_FILE
        for path in (latents_path, sketches_path):
            if not path.is_file():
                raise RecadFileError(f"retrieval database incomplete: {path} is missing")
        try:
            tensors = load_file(str(latents_path))
        except (SafetensorError, OSError) as exc:
            raise RecadFileError(f"{latents_path}: not a readable safetensors file ({exc})") from None
        if "latents" not in tensors:
            raise RecadFileError(f"{latents_path}: no tensor named 'latents'")
        try:
            text = gzip.decompress(sketches_path.read_bytes())
        except (OSError, EOFError, zlib.error) as exc:  # BadGzipFile is an OSError
            raise RecadFileError(f"{sketches_path}: not a readable gzip file ({exc})") from None
        if sketches_path.name == LIST_FILE:
            entries = _json(text, str(sketches_path))
            if not isinstance(entries, list):
                raise RecadFileError(f"{sketches_path}: not a list of sketches")
        else:
            entries = text.split(b"\n")
            if entries[-1] == b"":  # the last line's end
                entries.pop()
        latents = tensors["latents"]
        try:
            return cls(latents, entries, source=str(sketches_path))
        except ValidationError as exc:
            raise RecadFileError(f"retrieval database in {folder}: {exc}") from None


def _json(text: bytes, where: str):
    try:
        return json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecadFileError(f"{where}: not readable JSON ({exc})") from None
    except RecursionError:
        raise RecadFileError(f"{where}: not readable JSON (nested too deeply)") from None
