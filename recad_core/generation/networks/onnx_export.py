"""The networks exported as the ONNX graphs `onnx_networks` runs: `recad export onnx`, and
`recad train` and `RecadPipeline.save_pretrained` once a pipeline folder is complete.

torch's TorchScript exporter (`dynamo=False`) writes them: torch.export, behind the default
exporter, cannot give diffusers' 3D UNet a dynamic batch (it stops at a guard
`batch < 32/3`). Each graph has a dynamic batch axis (the sketch denoiser a frame axis too) and opset
`onnx_networks.OPSET`, and is traced on fixed inputs, so the same torch writes the same
bytes. Needs the `onnx` package (the exporter serializes through it).
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ...fileio import write_atomic
from ...part.sketch import MODEL_RESOLUTION
from ..encoding import BOX_DIMS, COORDS, GUIDES
from ..onnx_networks import GRAPHS, ONNX_DIR, OPSET, WEIGHTS_FILE, index_entry
from ..pipeline import NETWORKS, read_index, write_index
from .sketch_denoiser import LATENT_CHANNELS, LATENT_SIZE
from .sketch_vae import decode_values, encode_mean
from .torch_networks import TorchNetworks


class _Call(nn.Module):
    """fn(module, *inputs) as a module, for the exporter to trace (the VAE's two halves)."""

    def __init__(self, module: nn.Module, fn: Callable[..., torch.Tensor]):
        super().__init__()
        self.module, self.fn = module, fn

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return self.fn(self.module, *inputs)


def _traced(networks: TorchNetworks) -> dict[str, tuple[nn.Module, tuple[torch.Tensor, ...]]]:
    """Each graph's module and the fixed inputs it is traced with (a batch of 2: a batch of 1
    could be taken for a constant, and 3 frames for the sketch denoiser, whose frame axis is
    free too); the box denoiser's is its float64 copy."""
    g = torch.Generator().manual_seed(0)
    n, t = networks.n_max, torch.tensor([10, 500])
    latent = (LATENT_CHANNELS, LATENT_SIZE, LATENT_SIZE)
    return {
        "box_denoiser": (networks.box_float64, (torch.randn(2, n, COORDS, generator=g, dtype=torch.float64),
                                                torch.randn(2, n, GUIDES, generator=g, dtype=torch.float64), t)),
        "sketch_denoiser": (networks.sketch_denoiser, (torch.randn(2, 3, *latent, generator=g),
                                                       torch.randn(2, 3, BOX_DIMS, generator=g), t)),
        "vae_decoder": (_Call(networks.vae, decode_values), (torch.randn(2, *latent, generator=g),)),
        "vae_encoder": (_Call(networks.vae, encode_mean),
                        (torch.rand(2, 1, MODEL_RESOLUTION, MODEL_RESOLUTION, generator=g),)),
    }


@contextmanager
def _exporting():
    """No gradients, and no fused transformer fast path (aten::_transformer_encoder_layer_fwd
    has no ONNX form); the exporter's notes that it is the legacy one, and the tracer's that
    a shape check became a constant, are silenced."""
    fast = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.filterwarnings("ignore", message=".*legacy TorchScript-based ONNX export")
            warnings.filterwarnings("ignore", message="The feature will be removed")
            warnings.filterwarnings("ignore", message="Constant folding - Only steps=1")
            yield
    finally:
        torch.backends.mha.set_fastpath_enabled(fast)


def _float32_stored(data: bytes) -> bytes:
    """The graph `data` with each float64 weight that float32 holds exactly (all of a float64
    copy of float32 weights) stored as float32 and cast back in the graph: half the file, and
    ONNX Runtime folds the casts once, when it loads the graph."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load_from_string(data)
    casts = []
    for tensor in model.graph.initializer:
        if tensor.data_type != onnx.TensorProto.DOUBLE:
            continue
        values = numpy_helper.to_array(tensor)
        if not np.array_equal(values.astype(np.float32).astype(np.float64), values):
            continue
        stored = f"{tensor.name}.float32"
        tensor.CopyFrom(numpy_helper.from_array(values.astype(np.float32), stored))
        casts.append(onnx.helper.make_node("Cast", [stored], [stored[:-len(".float32")]], to=onnx.TensorProto.DOUBLE))
    if not casts:
        return data
    nodes = casts + list(model.graph.node)
    del model.graph.node[:]
    model.graph.node.extend(nodes)
    return model.SerializeToString()


def graph_bytes(name: str, module: nn.Module, inputs: tuple[torch.Tensor, ...]) -> bytes:
    """The ONNX graph `name` (`onnx_networks.GRAPHS`) of `module`, traced on `inputs`."""
    graph = GRAPHS[name]
    buffer = io.BytesIO()
    with _exporting():
        torch.onnx.export(module.eval(), inputs, buffer, dynamo=False, opset_version=OPSET,
                          input_names=list(graph.inputs), output_names=[graph.output],
                          dynamic_axes={axis: {0: "batch", **({1: "frames"} if axis in graph.framed else {})}
                                        for axis in (*graph.inputs, graph.output)})
    return _float32_stored(buffer.getvalue())


def export_onnx(root: str | Path, *, networks: TorchNetworks | None = None) -> dict[str, dict]:
    """Every graph of the pipeline folder `root`, from the safetensors it holds (or from
    `networks`, those it was just saved from), into root/onnx/, and their entries into its
    index; returns the entries."""
    root = Path(root)
    index = read_index(root)
    if networks is None:
        networks = TorchNetworks.load(**{name: index.folders[name] for name in NETWORKS}, device="cpu")
    entries = {}
    for name, (module, inputs) in _traced(networks).items():
        write_atomic(root / ONNX_DIR / f"{name}.onnx", graph_bytes(name, module, inputs))
        entries[name] = index_entry(root, name, index.folders[GRAPHS[name].component] / WEIGHTS_FILE)
    components = {name: folder.relative_to(root).as_posix() for name, folder in index.folders.items()}
    write_index(root, index.n_max, components=components, onnx=entries)
    return entries
