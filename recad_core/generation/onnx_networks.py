"""The networks as ONNX graphs run by ONNX Runtime on the CPU: `backend.Networks` without
torch or diffusers, for installs that have neither (Blender 5.1+, `pip install` without torch).

A pipeline folder keeps its graphs in `onnx/`, one per network (`GRAPHS`), made from its
safetensors by `recad export onnx` (`networks.onnx_export`, the torch side). Its index lists
each graph with the sha256 of the file and of the safetensors it was exported from, so a
graph that is missing, or was exported from other weights than the folder now holds, is a
RecadFileError that names the command to run, never a silently different model. The facts
the pipeline needs (n_max, latent_scale, item_frames, the guidance histogram) come from the
components' config.json files, as plain JSON.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime as ort
from onnxruntime.capi import onnxruntime_pybind11_state as ort_errors

from ..errors import RecadFileError
from ..part.recad_json import read_json
from . import bundled
from .backend import rasters_of
from .encoding import is_box_space

#: The folder of a pipeline that holds the graphs.
ONNX_DIR = "onnx"
#: A component's weights file (diffusers' SAFETENSORS_WEIGHTS_NAME).
WEIGHTS_FILE = "diffusion_pytorch_model.safetensors"
#: The ONNX opset of every graph: fixed, so that the same torch exports the same bytes.
OPSET = 17
#: ONNX input type -> the numpy type fed to it.
_INPUT_TYPES = {"tensor(float)": np.float32, "tensor(double)": np.float64, "tensor(int64)": np.int64}
#: The errors ONNX Runtime raises for a model file it cannot load.
_LOAD_ERRORS = (ort_errors.Fail, ort_errors.InvalidArgument, ort_errors.NoSuchFile, ort_errors.InvalidProtobuf,
                ort_errors.InvalidGraph, ort_errors.NotImplemented, ort_errors.RuntimeException)


@dataclass(frozen=True)
class Graph:
    """One exported network: the component whose weights it holds, its inputs (the first
    axis of each is the batch), its output, the ONNX Runtime fusions its session leaves out,
    and which arrays have a frame axis."""

    component: str
    inputs: tuple[str, ...]
    output: str
    disabled_fusions: tuple[str, ...] = ()
    #: The inputs and output whose axis 1 is the frames, of any number (`SketchDenoiser`'s item_frames).
    framed: tuple[str, ...] = ()


#: Graph name (its file is onnx/<name>.onnx) -> what it is. The box denoiser is a float64
#: graph (`networks.box_float64`), and ONNX Runtime's fused SiLU (QuickGelu) is float32 only.
GRAPHS = {
    "box_denoiser": Graph("box_denoiser", ("x", "guide", "t"), "eps", ("QuickGeluFusion",)),
    "sketch_denoiser": Graph("sketch_denoiser", ("x", "boxes", "t"), "eps", framed=("x", "boxes", "eps")),
    "vae_decoder": Graph("vae", ("latents",), "decoded"),
    "vae_encoder": Graph("vae", ("rasters",), "mean"),
}


#: The box denoiser runs a batch in runs of at most this many sets: its GELU is dozens of
#: elementwise float64 passes (`networks.box_float64`), which go faster on activations that
#: stay in a core's cache. Runs of 128 took 4% less time than runs of 256, and runs of 64 no
#: less than 128 (two processes side by side, 2026-12-25, docs/benchmarks.md).
BOX_SETS_PER_RUN = 128


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def export_command(root: Path) -> str:
    """The command that (re)writes the graphs of the pipeline folder `root`."""
    for name, model in bundled.MODELS.items():
        if root.resolve() == model.folder.resolve():
            return f"recad export onnx --model {name}"
    return f"recad export onnx --weights {root}"


def index_entry(root: Path, name: str, source: Path) -> dict:
    """What the index records of graph `name`, written from the weights file `source`: both
    paths relative to `root`, and both files' sha256."""
    graph = root / ONNX_DIR / f"{name}.onnx"
    return {"file": graph.relative_to(root).as_posix(), "sha256": sha256(graph.read_bytes()),
            "source": source.relative_to(root).as_posix(), "source_sha256": sha256(source.read_bytes())}


def _read(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise RecadFileError(f"{path}: no such file ({what})") from None
    except OSError as exc:
        raise RecadFileError(f"{path}: cannot read {what} ({exc})") from None


def checked_graph(root: Path, name: str, entry: object) -> bytes:
    """The bytes of graph `name` once its index entry, its file and its source weights agree;
    a graph that is missing or stale is a RecadFileError naming the export command."""
    remedy = f"run `{export_command(root)}` (or use --backend torch)"
    if not isinstance(entry, dict) or not all(isinstance(entry.get(k), str) for k in
                                              ("file", "sha256", "source", "source_sha256")):
        raise RecadFileError(f"{root}: no ONNX graph of the {name} in its index: {remedy}")
    path, source = root / entry["file"], root / entry["source"]
    if not path.is_file():
        raise RecadFileError(f"{path}: missing ONNX graph of the {name}: {remedy}")
    if sha256(_read(source, "the weights an ONNX graph was exported from")) != entry["source_sha256"]:
        raise RecadFileError(f"{path} is stale: it was exported from other weights than {source} holds now: "
                             f"{remedy}")
    data = _read(path, f"the ONNX graph of the {name}")
    if sha256(data) != entry["sha256"]:
        raise RecadFileError(f"{path}: not the file its index lists (sha256 differs): {remedy}")
    return data


def session_options(threads: int = 0) -> ort.SessionOptions:
    """Every graph optimization ONNX Runtime has (fusions, constant folding, layouts) and
    `threads` intra-op threads (0: ONNX Runtime's default, one per physical core)."""
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.intra_op_num_threads = threads
    options.log_severity_level = 3  # errors only: its warnings are about graph rewrites, not the user's input
    return options


def _session(path: Path, data: bytes, options: ort.SessionOptions, graph: Graph) -> ort.InferenceSession:
    try:
        return ort.InferenceSession(data, sess_options=options, providers=["CPUExecutionProvider"],
                                    disabled_optimizers=list(graph.disabled_fusions))
    except _LOAD_ERRORS as exc:
        raise RecadFileError(f"{path}: ONNX Runtime cannot load it ({type(exc).__name__}: {exc})") from None


def _input_types(name: str, session: ort.InferenceSession) -> dict[str, type]:
    """Input name -> numpy type of graph `name`'s session; a graph with other inputs than
    `GRAPHS` names is a RecadFileError."""
    types = {i.name: _INPUT_TYPES.get(i.type) for i in session.get_inputs()}
    if set(types) != set(GRAPHS[name].inputs) or None in types.values():
        raise RecadFileError(f"the ONNX graph of the {name} takes {sorted(types)}, expected "
                             f"{list(GRAPHS[name].inputs)} (float, double or int64)")
    return types


def _config(folder: Path, what: str) -> dict:
    config = read_json(folder / "config.json", f"{what} config ")
    if not isinstance(config, dict):
        raise RecadFileError(f"{folder / 'config.json'}: not a JSON object")
    return config


class OnnxNetworks:
    """The sketch VAE's decoder and encoder and the two denoisers as ONNX Runtime sessions on
    the CPU, with the facts of the pipeline's configs."""

    device = "cpu"

    def __init__(self, sessions: dict[str, ort.InferenceSession], *, n_max: int, latent_scale: float,
                 guidance_histogram: list, item_frames: bool = False, box_space: dict | None = None,
                 threads: int = 0):
        self.sessions = sessions
        self.input_types = {name: _input_types(name, session) for name, session in sessions.items()}
        self.threads = threads
        self.n_max = n_max
        self.latent_scale = latent_scale
        self.item_frames = item_frames
        self.guidance_histogram = guidance_histogram
        self.box_space = box_space

    @classmethod
    def load(cls, root: Path, folders: dict[str, Path], entries: dict, *, threads: int = 0) -> "OnnxNetworks":
        """The graphs `entries` (the index's "onnx") lists in the pipeline folder `root`, whose
        components are in `folders`; `threads` as in `session_options`."""
        boxes = _config(folders["box_denoiser"], "box denoiser")
        sketches = _config(folders["sketch_denoiser"], "sketch denoiser")
        n_max, scale, histogram = boxes.get("n_max"), sketches.get("latent_scale"), boxes.get("guidance_histogram")
        item_frames = sketches.get("item_frames", False)  # saved before the option: N_max slots
        box_space = boxes.get("box_space")  # saved before the option: corners
        if not isinstance(n_max, int) or not isinstance(scale, (int, float)) or not isinstance(
                histogram, (list, type(None))) or not isinstance(item_frames, bool) or not is_box_space(box_space):
            raise RecadFileError(f"{root}: the denoisers' configs need n_max (an integer), latent_scale (a number), "
                                 f"guidance_histogram (a list or null), item_frames (true or false, if given) "
                                 f"and box_space (null or a box space entry, if given)")
        options = session_options(threads)
        sessions = {name: _session(root / ONNX_DIR / f"{name}.onnx", checked_graph(root, name, entries.get(name)),
                                   options, graph) for name, graph in GRAPHS.items()}
        return cls(sessions, n_max=n_max, latent_scale=float(scale), guidance_histogram=histogram or [],
                   item_frames=item_frames, box_space=box_space, threads=threads)

    def _run(self, name: str, *arrays: np.ndarray) -> np.ndarray:
        """Graph `name` on `arrays`, each given in the type its input declares (a box denoiser
        exported before the float64 graphs takes float32), as float32."""
        graph, types = GRAPHS[name], self.input_types[name]
        feeds = {i: np.ascontiguousarray(a, types[i]) for i, a in zip(graph.inputs, arrays)}
        return self.sessions[name].run([graph.output], feeds)[0].astype(np.float32, copy=False)

    def box_eps(self, x: np.ndarray, guide: np.ndarray, t: np.ndarray) -> np.ndarray:
        """In runs of at most `BOX_SETS_PER_RUN` sets (each set's noise is computed on its own,
        so the numbers are the same as in one run)."""
        runs = (slice(i, i + BOX_SETS_PER_RUN) for i in range(0, len(x), BOX_SETS_PER_RUN))
        return np.concatenate([self._run("box_denoiser", x[run], guide[run], t[run]) for run in runs])

    def sketch_eps(self, x: np.ndarray, boxes: np.ndarray, t: np.ndarray) -> np.ndarray:
        return self._run("sketch_denoiser", x, boxes, t)

    def decode(self, latents: np.ndarray) -> np.ndarray:
        return rasters_of(self._run("vae_decoder", latents))

    def encode(self, rasters: np.ndarray) -> np.ndarray:
        return self._run("vae_encoder", np.asarray(rasters)[:, None])

    def runtime(self) -> dict:
        return {"backend": "onnx", "version": ort.__version__, "device": self.device,
                "threads": self.threads or "default (one per physical core)"}
