"""The onnx backend: the bundled models' networks as ONNX graphs in ONNX Runtime give torch's
outputs and the same parts, without torch or diffusers; a graph that is missing, stale or
corrupt is an error that names `recad export onnx`; the committed graphs are what the export
writes from the committed weights."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
torch = pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")
from diffusers.models.embeddings import Timesteps
from safetensors.numpy import load_file, save_file

from recad_core.cli import main
from recad_core.commands.generate import read_boxes
from recad_core.errors import RecadFileError, ValidationError
from recad_core.generation import bundled
from recad_core.generation.backend import resolve_backend
from recad_core.generation.judge import Judge
from recad_core.generation.networks import box_float64
from recad_core.generation.networks.onnx_export import export_onnx, graph_bytes
from recad_core.generation.networks.sketch_vae import decode_values
from recad_core.generation.networks.torch_networks import TorchNetworks
from recad_core.generation.onnx_networks import (BOX_SETS_PER_RUN, GRAPHS, OnnxNetworks, export_command, index_entry,
                                                  sha256)
from recad_core.generation.pipeline import INDEX_FILE, NETWORKS, RecadPipeline, read_index
from recad_core.options import Conditioning, Sampling

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "examples" / "table_boxes.json"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module", params=bundled.NAMES)
def both(request) -> tuple[OnnxNetworks, TorchNetworks]:
    """A bundled model's networks on both backends."""
    root = bundled.installed_folder(request.param)
    index = read_index(root)
    return (OnnxNetworks.load(root, index.folders, index.onnx),
            TorchNetworks.load(**{name: index.folders[name] for name in NETWORKS}))


def random_inputs(batch: int, n: int, rng: np.random.Generator) -> dict[str, tuple[np.ndarray, ...]]:
    """Inputs of each graph as the sampler gives them: noise, boxes in [-1, 1] with one-hot
    guidance, timesteps of the training schedule, binary rasters."""
    guide = np.concatenate([np.eye(3)[rng.integers(0, 3, (batch, n))], np.eye(2)[rng.integers(0, 2, (batch, n))]], -1)
    coords = rng.uniform(-1, 1, (batch, n, 6))
    t = rng.integers(0, 1000, batch)
    f32 = np.float32
    return {"box_denoiser": (rng.standard_normal((batch, n, 6), f32), guide.astype(f32), t),
            "sketch_denoiser": (rng.standard_normal((batch, n, 3, 4, 4), f32),
                                np.concatenate([coords, guide], -1).astype(f32), t),
            "vae_decoder": (rng.standard_normal((batch * n, 3, 4, 4), f32),),
            "vae_encoder": (rng.random((batch * n, 32, 32)) < 0.4,)}


@pytest.mark.parametrize("batch", [1, 7])
def test_each_graph_gives_torch_s_output_within_1e_4(both, batch: int) -> None:
    onnx, torch_nets = both
    inputs = random_inputs(batch, onnx.n_max, np.random.default_rng(batch))
    pairs = {"box_denoiser": (onnx.box_eps, torch_nets.box_eps),
             "sketch_denoiser": (onnx.sketch_eps, torch_nets.sketch_eps),
             "vae_decoder": (lambda z: onnx.sessions["vae_decoder"].run(None, {"latents": z})[0],
                             lambda z: decode_values(torch_nets.vae, torch.as_tensor(z)).numpy()),
             "vae_encoder": (onnx.encode, torch_nets.encode)}
    assert set(pairs) == set(GRAPHS)
    for name, (theirs, ours) in pairs.items():
        a, b = theirs(*inputs[name]), ours(*inputs[name])
        assert a.shape == b.shape and a.dtype == np.float32, name
        assert np.abs(a - b).max() <= 1e-4, name


@pytest.mark.parametrize("frames", [1, 2, 5])
def test_the_sketch_graph_takes_any_number_of_frames(both, frames: int) -> None:
    """A sketch denoiser with item_frames sees as many frames as a part has extrusions."""
    onnx, torch_nets = both
    x, boxes, t = random_inputs(3, frames, np.random.default_rng(frames))["sketch_denoiser"]
    a, b = onnx.sketch_eps(x, boxes, t), torch_nets.sketch_eps(x, boxes, t)
    assert a.shape == (3, frames, 3, 4, 4) and np.abs(a - b).max() <= 1e-4


def test_the_box_denoiser_s_predictions_are_the_same_float32_numbers_on_both_backends(both) -> None:
    """Both run it in float64 (`box_float64`), so rounding to float32 hides their difference:
    in float32 they differed by about 2e-6, which ten sampling steps made 1e-5 in the boxes."""
    onnx, torch_nets = both
    x, guide, t = random_inputs(256, onnx.n_max, np.random.default_rng(3))["box_denoiser"]
    a, b = onnx.box_eps(x, guide, t), torch_nets.box_eps(x, guide, t)
    assert np.abs(a - b).max() <= 1e-6 and np.mean(a == b) >= 0.999
    with torch.no_grad():  # and the float64 copy is the trained float32 network
        float32 = torch_nets.box_denoiser(*(torch.as_tensor(v) for v in (x, guide, t))).numpy()
    assert np.abs(float32 - b).max() <= 1e-4


def test_a_batch_of_more_box_sets_than_one_run_takes_gives_each_set_its_own_numbers(both) -> None:
    onnx, _ = both
    x, guide, t = random_inputs(2 * BOX_SETS_PER_RUN + 3, onnx.n_max, np.random.default_rng(5))["box_denoiser"]
    alone = np.concatenate([onnx.box_eps(x[i:i + 1], guide[i:i + 1], t[i:i + 1]) for i in range(len(x))])
    assert np.array_equal(onnx.box_eps(x, guide, t), alone)


def test_a_float32_box_graph_exported_before_the_float64_ones_still_runs(copied: Path) -> None:
    nets = RecadPipeline.from_pretrained(copied, backend="torch").networks
    g = torch.Generator().manual_seed(0)
    inputs = (torch.randn(2, nets.n_max, 6, generator=g), torch.randn(2, nets.n_max, 5, generator=g),
              torch.tensor([10, 500]))
    (copied / "onnx" / "box_denoiser.onnx").write_bytes(graph_bytes("box_denoiser", nets.box_denoiser, inputs))
    index = json.loads((copied / INDEX_FILE).read_text())
    index["onnx"]["box_denoiser"] = index_entry(copied, "box_denoiser",
                                                copied / "box_denoiser" / "diffusion_pytorch_model.safetensors")
    (copied / INDEX_FILE).write_text(json.dumps(index))
    onnx = RecadPipeline.from_pretrained(copied, backend="onnx").networks
    x, guide, t = random_inputs(7, nets.n_max, np.random.default_rng(4))["box_denoiser"]
    assert onnx.input_types["box_denoiser"]["x"] is np.float32
    assert np.abs(onnx.box_eps(x, guide, t) - nets.box_eps(x, guide, t)).max() <= 1e-4


def test_erf_without_erf_is_erf_far_below_float32_rounding() -> None:
    z = np.linspace(-10, 10, 400_001)
    exact = np.array([math.erf(v) for v in z])
    assert np.abs(box_float64.erf(torch.as_tensor(z)).numpy() - exact).max() <= 1e-10
    x = torch.linspace(-20, 20, 100_001, dtype=torch.float64)
    assert torch.allclose(box_float64.Gelu()(x), torch.nn.functional.gelu(x), rtol=0, atol=1e-11)


def test_the_float64_sinusoid_is_diffusers_timestep_embedding() -> None:
    t = torch.arange(1000)
    for channels, flip, shift in ((128, True, 0), (33, False, 1)):
        theirs = Timesteps(channels, flip_sin_to_cos=flip, downscale_freq_shift=shift)
        ours = box_float64.Sinusoid(theirs)(t)
        assert ours.dtype == torch.float64 and ours.shape == (1000, channels)
        assert torch.allclose(ours.float(), theirs(t), rtol=0, atol=2e-4)  # float32 angles up to 999 rad


def test_the_float64_copy_leaves_the_trained_network_as_it_was(both) -> None:
    _, torch_nets = both
    assert next(torch_nets.box_denoiser.parameters()).dtype == torch.float32
    assert next(torch_nets.box_float64.parameters()).dtype == torch.float64
    assert all(isinstance(layer.activation, box_float64.Gelu) for layer in torch_nets.box_float64.encoder.layers)
    assert not any(isinstance(m, box_float64.Gelu) for m in torch_nets.box_denoiser.modules())


def test_the_configs_facts_are_torch_s(both) -> None:
    onnx, torch_nets = both
    assert (onnx.n_max, onnx.latent_scale, onnx.guidance_histogram, onnx.box_space, onnx.device) == (
        torch_nets.n_max, torch_nets.latent_scale, torch_nets.guidance_histogram, torch_nets.box_space, "cpu")


# --- the same parts --------------------------------------------------------------------------

def same_extrusions(a, b) -> bool:
    """Same ops and directions, boxes within 1e-6, the same sketches."""
    if a is None or b is None or len(a.extrusions) != len(b.extrusions):
        return False
    for x, y in zip(a.extrusions, b.extrusions):
        if (x.box.direction, x.box.op) != (y.box.direction, y.box.op):
            return False
        if not (np.allclose(x.box.min, y.box.min, rtol=0, atol=1e-6)
                and np.allclose(x.box.max, y.box.max, rtol=0, atol=1e-6)):
            return False
        if x.sketch.to_dict() != y.sketch.to_dict():
            return False
    return True


@pytest.fixture(scope="module")
def backends() -> dict[str, RecadPipeline]:
    return {name: RecadPipeline.from_pretrained(backend=name) for name in ("onnx", "torch")}


@pytest.mark.parametrize("conditioning, mode, count", [
    (Conditioning(), "retrieval", 16),
    (Conditioning(), "contour", 16),  # the decoded rasters themselves
    (read_boxes(TABLE), "retrieval", 8),
], ids=["noise", "noise, contours", "table boxes"])
def test_the_onnx_backend_makes_the_torch_backend_s_parts(backends, conditioning: Conditioning, mode: str,
                                                           count: int) -> None:
    sampling = Sampling(mode=mode)
    judge = Judge.of(sampling, conditioning)
    drawn = {name: pipeline.generate(count=count, seed=0, sampling=sampling, conditioning=conditioning, judge=judge)
             for name, pipeline in backends.items()}
    assert all(d.verdict.accepted for ds in drawn.values() for d in ds)  # every part valid on both
    same = sum(same_extrusions(a.model, b.model) for a, b in zip(drawn["onnx"], drawn["torch"]))
    assert same == count, f"{same} of {count} the same"


def test_auto_is_onnx_on_the_cpu_and_torch_on_cuda() -> None:
    assert resolve_backend("auto", "cpu") == "onnx" and resolve_backend("auto", "cuda") == "torch"
    assert resolve_backend("torch", "cpu") == "torch"
    with pytest.raises(ValidationError, match="onnx backend runs on the CPU"):
        resolve_backend("onnx", "cuda")
    assert isinstance(RecadPipeline.from_pretrained().networks, OnnxNetworks)


def test_the_command_line_says_which_backend_sampled(capsys, tmp_path: Path) -> None:
    quick = ["--count", "1", "--steps", "2", "--box-steps", "2", "--format", "json"]
    for backend in ("onnx", "torch"):
        assert main(["generate", "--backend", backend, "--out", str(tmp_path / backend), *quick]) == 0
        assert json.loads((tmp_path / backend / "summary.json").read_text())["options"]["backend"] == backend
    assert main(["generate", "--backend", "onnx", "--device", "cuda", "--out", str(tmp_path / "x"), *quick]) == 2
    assert "onnx backend runs on the CPU" in capsys.readouterr().err and not (tmp_path / "x").exists()


# --- missing, stale and corrupt graphs --------------------------------------------------------

@pytest.fixture
def copied(tmp_path: Path) -> Path:
    """The procedural model's folder, copied (graphs and index as committed)."""
    root = tmp_path / "procedural"
    shutil.copytree(bundled.model("procedural").folder, root)
    return root


def test_a_missing_graph_names_the_export_command(copied: Path) -> None:
    (copied / "onnx" / "sketch_denoiser.onnx").unlink()
    with pytest.raises(RecadFileError, match=r"sketch_denoiser\.onnx: missing .*`recad export onnx --weights "):
        RecadPipeline.from_pretrained(copied, backend="onnx")
    RecadPipeline.from_pretrained(copied, backend="torch")  # torch needs no graph


def test_an_index_without_graphs_still_loads_for_torch_and_names_the_export_for_onnx(copied: Path) -> None:
    index = json.loads((copied / INDEX_FILE).read_text())
    del index["onnx"]  # as saved before the graphs existed
    (copied / INDEX_FILE).write_text(json.dumps(index))
    assert isinstance(RecadPipeline.from_pretrained(copied, backend="torch").networks, TorchNetworks)
    with pytest.raises(RecadFileError, match=f"no ONNX graph .*`recad export onnx --weights {copied}`"):
        RecadPipeline.from_pretrained(copied, backend="onnx")


def test_a_graph_exported_from_other_weights_is_stale_and_names_the_export_command(copied: Path) -> None:
    weights = copied / "box_denoiser" / "diffusion_pytorch_model.safetensors"
    tensors = load_file(weights)
    name = sorted(tensors)[0]
    tensors[name] = tensors[name] + 1  # retrained, not re-exported
    save_file(tensors, weights)
    with pytest.raises(RecadFileError, match=r"box_denoiser\.onnx is stale.*`recad export onnx --weights "):
        RecadPipeline.from_pretrained(copied, backend="onnx")
    export_onnx(copied)
    RecadPipeline.from_pretrained(copied, backend="onnx")


def test_a_corrupt_graph_is_an_error_naming_the_file(copied: Path) -> None:
    graph = copied / "onnx" / "vae_decoder.onnx"
    graph.write_bytes(b"not a graph")
    index = json.loads((copied / INDEX_FILE).read_text())
    with pytest.raises(RecadFileError, match=r"vae_decoder\.onnx: not the file its index lists"):
        RecadPipeline.from_pretrained(copied, backend="onnx")
    index["onnx"]["vae_decoder"]["sha256"] = sha256(graph.read_bytes())  # listed as it is
    (copied / INDEX_FILE).write_text(json.dumps(index))
    with pytest.raises(RecadFileError, match=r"vae_decoder\.onnx: ONNX Runtime cannot load it"):
        RecadPipeline.from_pretrained(copied, backend="onnx")


def test_a_bundled_model_s_graphs_are_made_by_naming_it(capsys, copied: Path, tmp_path: Path) -> None:
    assert export_command(bundled.model("fusion360").folder) == "recad export onnx --model fusion360"
    (copied / "onnx" / "box_denoiser.onnx").unlink()
    rc = main(["generate", "--weights", str(copied), "--count", "1", "--format", "json", "--out", str(tmp_path / "o")])
    err = " ".join(capsys.readouterr().err.split())
    assert rc == 2 and f"recad export onnx --weights {copied}" in err and "Traceback" not in err


# --- without torch ---------------------------------------------------------------------------

_WITHOUT_TORCH = """
import importlib.abc, sys

class NoTorch(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "diffusers"):
            raise ImportError(f"the onnx backend must not import {name}")
        return None

sys.meta_path.insert(0, NoTorch())
from recad_core.cli import main
status = main(["generate", "--backend", "onnx", "--count", "2", "--steps", "2", "--box-steps", "2", "--format", "json",
               "--out", sys.argv[1]])
print(status, "torch" in sys.modules, "diffusers" in sys.modules)
"""


def test_the_onnx_backend_generates_with_torch_and_diffusers_unimportable(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-c", _WITHOUT_TORCH, str(tmp_path / "out")], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split()[-3:] == ["0", "False", "False"]
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["valid"] == 2


# --- the committed graphs --------------------------------------------------------------------

@pytest.mark.parametrize("name", bundled.NAMES)
def test_exporting_the_committed_weights_again_gives_the_committed_graphs(name: str, tmp_path: Path) -> None:
    committed = bundled.model(name).folder
    listed = json.loads((committed / INDEX_FILE).read_text())["onnx"]
    for graph, entry in listed.items():  # recorded from the weights committed beside them
        assert entry["source_sha256"] == sha256((committed / entry["source"]).read_bytes()), graph
    root = tmp_path / name
    shutil.copytree(committed, root, ignore=shutil.ignore_patterns("onnx"))
    assert export_onnx(root) == listed
    for graph, entry in listed.items():
        assert (root / entry["file"]).read_bytes() == (committed / entry["file"]).read_bytes(), graph
