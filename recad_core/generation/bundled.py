"""The models that ship inside the package, chosen by name (`--model NAME`, the Blender Model
preference): each one's folder under `weights/`, what it learned from, and the terms it may be
used under, which a user sees wherever they choose it.

A model folder's `NOTICE`, when it has one, states those terms; its first line is what the
help, `recad models` and the Blender preference show. The fusion360 model's weights and
retrieval database are derived from the Fusion 360 Gallery Dataset and carry its licence
(`NOTICE` and `LICENSE` in its folder); a model without a NOTICE is under the project's licence.

Light (no torch): the command-line parser and the Blender preferences read it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import defaults
from ..errors import RecadFileError, ValidationError

#: The folder that holds one folder per bundled model.
WEIGHTS = Path(__file__).resolve().parent.parent / "weights"
#: The index file of a saved pipeline (the layout is `pipeline.py`'s; defined here so that
#: telling whether a model is installed needs no torch).
INDEX_FILE = "recad_pipeline.json"
#: The file in a pipeline folder that states the terms its weights are used under.
NOTICE_FILE = "NOTICE"
#: The terms of a model whose folder has no NOTICE.
PROJECT_LICENCE = "the project's licence (LICENSE at the repository root)"


@dataclass(frozen=True)
class BundledModel:
    """One bundled model: its name is its folder's name under WEIGHTS."""

    name: str
    #: What it was trained on, for the listing.
    trained_on: str
    #: How a user gets it when it is not installed.
    how_to_install: str

    @property
    def folder(self) -> Path:
        return WEIGHTS / self.name

    @property
    def installed(self) -> bool:
        return (self.folder / INDEX_FILE).is_file()

    @property
    def licence(self) -> str:
        return notice(self.folder) or PROJECT_LICENCE


#: The bundled models, by name, in the order they are listed.
MODELS = {model.name: model for model in (
    BundledModel("procedural", "procedurally generated parts (recad data synth)",
                 "train it with `bash scripts/train_bundled.sh procedural` (docs/model.md)"),
    BundledModel("fusion360", "the train split of the imported Fusion 360 Gallery parts (docs/fusion360.md)",
                 "train it on the Fusion 360 Gallery parts with `bash scripts/train_bundled.sh fusion360` "
                 "(docs/model.md, docs/fusion360.md)"),
)}
NAMES = tuple(MODELS)


def choosing_help() -> str:
    """What a user reads where they choose a model: the default and why, and each model's terms."""
    terms = " ".join(f"{m.name}: {m.licence.rstrip('.')}." for m in MODELS.values())
    return f"Default {defaults.MODEL}: {defaults.MODEL_REASON}. {terms}"


def notice(folder: str | Path) -> str | None:
    """The first line of a pipeline folder's NOTICE (the terms in one line), or None without one."""
    path = Path(folder) / NOTICE_FILE
    if not path.is_file():
        return None
    try:
        with path.open(encoding="utf-8") as file:
            first = file.readline().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise RecadFileError(f"{path}: cannot read the model's notice ({exc})") from None
    return first or f"see {path}"


def model(name: str) -> BundledModel:
    """The bundled model of this name; an unknown name is a ValidationError listing the names."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValidationError(f"no bundled model {name!r}; the bundled models are {', '.join(NAMES)}") from None


def installed_folder(name: str) -> Path:
    """The folder of an installed bundled model; one not installed is a RecadFileError saying how
    to get it."""
    chosen = model(name)
    if not chosen.installed:
        raise RecadFileError(f"the bundled model {name!r} is not installed (no {INDEX_FILE} in {chosen.folder}): "
                             f"{chosen.how_to_install}, or pass --weights DIR")
    return chosen.folder
