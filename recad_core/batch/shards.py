"""Shards of a generation run: which aligned batches shard K of N makes, and the names of its
own bookkeeping files. Light (no geometry, no networks), so the option parsers use it too."""

from __future__ import annotations

import re
from typing import NamedTuple

from ..errors import ValidationError


def batch_indices(start: int, count: int, batch_size: int) -> range:
    """The indices of the aligned batch that starts at `start`."""
    return range(start, min(start + batch_size, count))


class Shard(NamedTuple):
    """Shard `index` of `of` (1-based) of a run: its aligned batches j with j % of == index - 1.
    Shard 1/1 is the whole run. A value (a tuple), so the extension's copy of the core and the
    installed one compare equal."""

    index: int = 1
    of: int = 1

    @classmethod
    def parse(cls, text: str) -> "Shard":
        """K/N, 1 <= K <= N."""
        match = re.fullmatch(r"(\d+)/(\d+)", text.strip(), re.ASCII)
        if not match or not 1 <= int(match[1]) <= int(match[2]):
            raise ValidationError(f"a shard is K/N with 1 <= K <= N (shard K of N), like 2/8; got {text!r}")
        return cls(int(match[1]), int(match[2]))

    def __str__(self) -> str:
        return f"{self.index}/{self.of}"

    def starts(self, count: int, batch_size: int) -> range:
        """The first index of each of its batches."""
        return range((self.index - 1) * batch_size, count, self.of * batch_size)

    def indices(self, count: int, batch_size: int) -> list[int]:
        return [i for start in self.starts(count, batch_size) for i in batch_indices(start, count, batch_size)]

    def file(self, name: str) -> str:
        """The shard's own copy of a bookkeeping file: summary.json -> summary.2-of-3.json (the
        name itself for the whole run)."""
        if self.of == 1:
            return name
        stem, _, suffix = name.rpartition(".")
        return f"{stem}.{self.index}-of-{self.of}.{suffix}"
