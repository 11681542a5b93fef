"""The recad package's optional extras: the modules each brings, and the one error a feature
raises when its extra is not installed, naming the pip command that installs it. The base
install generates, completes, meshes and evaluates on ONNX Runtime without any of them."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable

from .errors import RecadError

#: extra -> the top-level modules it installs (pyproject.toml's optional-dependencies).
EXTRAS = {
    "torch": ("torch", "diffusers", "onnx"),  # training, ONNX export, the torch backend and CUDA
    "step": ("OCP",),  # STEP export with true arcs
    "fusion360": ("scipy",),  # the Fusion 360 importer's exact B-splines
    "ray": ("ray",),  # recad generate --ray
}


class MissingExtra(RecadError):
    """A feature needs an optional extra that is not installed."""


def install_hint(extra: str) -> str:
    return f"pip install 'recad[{extra}]'"


def unfound(modules: Iterable[str]) -> list[str]:
    """The top-level `modules` that cannot be found, looked up without importing them."""
    out = []
    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):  # a broken install counts as missing
            found = False
        if not found:
            out.append(module)
    return out


def missing(extra: str) -> list[str]:
    """The modules of `extra` that cannot be found (empty when it is installed)."""
    return unfound(EXTRAS[extra])


def require(extra: str, feature: str) -> None:
    """Raise MissingExtra when `feature` (a phrase: "training", "--backend torch") cannot run."""
    absent = missing(extra)
    if absent:
        raise MissingExtra(f"{feature} needs the {extra} extra ({', '.join(absent)} not installed): "
                           f"{install_hint(extra)}")
