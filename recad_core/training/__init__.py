"""Training the RECAD networks: data in memory (`data`), one seeded, resumable loop for
every stage (`loop`) and the four stages (`stages`); the `recad train` command is
`commands/train.py` and its defaults are `defaults.TRAIN_*`.

This package's own import stays light (no torch) so the CLI can register `train` at
start-up; `data`, `loop` and `stages` import torch.

May import: the base modules, `options`, `part`, `geometry`, `data` and `generation`.
Never `evaluation`, `batch` or `commands`.
"""

from ..errors import RecadError

STAGES = ("vae", "boxes", "sketches", "retrieval")


class TrainingError(RecadError):
    """A training run that cannot go as asked: no usable data, a stage that needs an
    earlier one, a checkpoint made with other settings, a device that is not there."""
