"""Train / validation / test splits by design, so no design leaks from training into test.

A Fusion 360 Gallery id is `<design>_<body>`, the design being its first two fields
(`100221_4d7b66c4_0003` -> `100221_4d7b66c4`); every body of a design goes to one split.
By default the split comes from a hash of the design alone, so it stays put when files
are added; an explicit table (`{"train": [...], "val": [...], "test": [...]}`, listing ids
or designs) can be given instead.
"""

from __future__ import annotations

import hashlib

from ...defaults import FUSION_SPLIT_FRACTIONS
from ...errors import ValidationError
from ..splits import check_fractions


def design_of(model_id: str) -> str:
    return "_".join(model_id.split("_")[:2])


def hashed_split(model_id: str, fractions=FUSION_SPLIT_FRACTIONS) -> str:
    """The split of the id's design: SHA-256 of the design as a number in [0, 1)."""
    train, val, _ = check_fractions(fractions)
    digest = hashlib.sha256(design_of(model_id).encode("utf-8")).digest()
    u = int.from_bytes(digest[:8], "big") / 2.0 ** 64
    return "train" if u < train else "val" if u < train + val else "test"


class SplitTable:
    """An explicit split table: each entry an id or a whole design."""

    def __init__(self, table) -> None:
        if not isinstance(table, dict) or not all(isinstance(k, str) and isinstance(v, list) for k, v in table.items()):
            raise ValidationError('a split table is an object of id lists, like {"train": [...], "test": [...]}')
        self.by_entry: dict[str, str] = {}
        designs: dict[str, str] = {}
        for name, entries in table.items():
            for entry in entries:
                if not isinstance(entry, str):
                    raise ValidationError(f"split {name!r}: entries must be id strings, got {entry!r}")
                if self.by_entry.get(entry, name) != name:
                    raise ValidationError(f"{entry} is in both {self.by_entry[entry]!r} and {name!r}")
                other = designs.setdefault(design_of(entry), name)
                if other != name:
                    raise ValidationError(f"design {design_of(entry)} is in both {other!r} and {name!r}: "
                                          f"its bodies must share one split")
                self.by_entry[entry] = name

    def split_of(self, model_id: str) -> str | None:
        """The id's split, by the id itself or by its design; None when it is not listed."""
        return self.by_entry.get(model_id, self.by_entry.get(design_of(model_id)))
