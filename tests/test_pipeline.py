"""The networks and RecadPipeline's own contracts: shapes, determinism, bit-exact save/load,
per-model noise, the padding encoding, and refusal of broken weights."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from recad_core import encoding as enc
from recad_core.boxes import Direction, Op
from recad_core.diffusion import make_sampler, sample, train_scheduler
from recad_core.errors import RecadFileError, ValidationError
from recad_core.models.box_denoiser import BoxDenoiser
from recad_core.models.sketch_denoiser import SketchDenoiser
from recad_core.models.sketch_vae import build_sketch_vae, decode_raster, encode_mean
from recad_core.options import Conditioning, Sampling, parse_guidance
from recad_core.pipeline import RecadPipeline
from recad_core.recad_json import dumps
from recad_core.retrieval import SketchRetrieval
from recad_core.synth.generate import synth_model

pytestmark = pytest.mark.usefixtures("one_torch_thread")

HIST = [[3, [["z", "union"]]], [2, [["z", "union"], ["x", "subtract"]]], [1, [["y", "union"], ["y", "union"]]]]


def tiny_parts(seed: int = 0):
    torch.manual_seed(seed)
    vae = build_sketch_vae((8, 8, 8, 8), 4)
    boxes = BoxDenoiser(n_max=4, width=16, layers=1, heads=2, feedforward=16, guidance_histogram=HIST)
    sketches = SketchDenoiser(cond_dim=16, own_box_channels=2, block_channels=(8, 16), head_dim=8, groups=4)
    return vae, boxes, sketches


@pytest.fixture(scope="module")
def pipeline():
    vae, boxes, sketches = tiny_parts()
    train = [synth_model(0, i) for i in range(8)]
    rasters = np.stack([e.sketch.raster for m in train for e in m.extrusions])
    latents = encode_mean(vae, torch.as_tensor(rasters, dtype=torch.float32)[:, None]).reshape(len(rasters), -1)
    retrieval = SketchRetrieval(latents, [e.sketch.to_dict() for m in train for e in m.extrusions])
    return RecadPipeline(vae, boxes, sketches, retrieval)


def test_the_networks_map_shapes_as_the_paper_says():
    vae, boxes, sketches = tiny_parts()
    raster = torch.zeros(5, 1, 32, 32)
    z = encode_mean(vae, raster)
    assert z.shape == (5, 3, 4, 4)  # downsampling 8, depth 3
    assert decode_raster(vae, z).shape == (5, 32, 32)
    t = torch.tensor([0, 999])
    assert boxes(torch.randn(2, 4, 6), torch.randn(2, 4, 5), t).shape == (2, 4, 6)
    assert sketches(torch.randn(2, 4, 3, 4, 4), torch.randn(2, 4, 11), t).shape == (2, 4, 3, 4, 4)


def test_the_box_denoiser_treats_boxes_as_a_set():
    _, boxes, _ = tiny_parts()
    x, g, t = torch.randn(1, 4, 6), torch.randn(1, 4, 5), torch.tensor([10])
    perm = torch.tensor([2, 0, 3, 1])
    torch.testing.assert_close(boxes(x, g, t)[:, perm], boxes(x[:, perm], g[:, perm], t), rtol=1e-5, atol=1e-6)


def test_each_sketch_frame_sees_its_own_box():
    _, _, sketches = tiny_parts()
    x, e, t = torch.randn(1, 4, 3, 4, 4), torch.randn(1, 4, 11), torch.tensor([10])
    swapped = e.clone()
    swapped[0, [0, 1]] = e[0, [1, 0]]  # same set of boxes, other box per frame
    assert not torch.allclose(sketches(x, e, t), sketches(x, swapped, t))


def test_networks_are_deterministic_for_a_seed():
    a, b = tiny_parts(3), tiny_parts(3)
    for x, y in zip(a, b):
        for (name, p), q in zip(x.state_dict().items(), y.state_dict().values()):
            assert torch.equal(p, q), name


def test_save_and_load_round_trip_bit_exactly(pipeline, tmp_path):
    pipeline.save_pretrained(tmp_path / "p")
    again = RecadPipeline.from_pretrained(tmp_path / "p")
    for mine, theirs in ((pipeline.vae, again.vae), (pipeline.box_denoiser, again.box_denoiser),
                         (pipeline.sketch_denoiser, again.sketch_denoiser)):
        for (name, p), q in zip(mine.state_dict().items(), theirs.state_dict().values()):
            assert torch.equal(p, q), name
    assert torch.equal(pipeline.retrieval.latents, again.retrieval.latents)
    fast = Sampling(steps=2)
    first = [dumps(g.model) for g in pipeline.generate(3, seed=2, sampling=fast) if g.model]
    assert first == [dumps(g.model) for g in again.generate(3, seed=2, sampling=fast) if g.model]
    assert torch.equal(again.schedule.alphas_cumprod, pipeline.schedule.alphas_cumprod)


def test_a_missing_or_truncated_weights_file_is_a_clear_error(pipeline, tmp_path):
    pipeline.save_pretrained(tmp_path / "p")
    broken = tmp_path / "broken"
    shutil.copytree(tmp_path / "p", broken)
    weights = broken / "sketch_denoiser" / "diffusion_pytorch_model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(RecadFileError, match="sketch_denoiser"):
        RecadPipeline.from_pretrained(broken)
    (broken / "vae" / "config.json").unlink()
    with pytest.raises(RecadFileError, match="vae"):
        RecadPipeline.from_pretrained(broken)
    with pytest.raises(RecadFileError, match="no such pipeline"):
        RecadPipeline.from_pretrained(tmp_path / "nowhere")


def test_a_model_does_not_depend_on_the_batch_it_shares(pipeline):
    together = pipeline.generate(4, seed=5, sampling=Sampling(steps=2, batch_size=4))
    alone = pipeline.generate(1, seed=5, sampling=Sampling(steps=2), start=2)
    a, b = together[2], alone[0]
    assert a.reason == b.reason
    if a.model is not None:  # same model up to float rounding of a batched forward pass
        for x, y in zip(a.model.extrusions, b.model.extrusions):
            np.testing.assert_allclose(x.box.min, y.box.min, atol=1e-5)


def test_sampling_with_everything_known_returns_the_known_values():
    known = torch.randn(2, 3, 6)
    out = sample(lambda x, t: torch.zeros_like(x), known.shape, [torch.Generator().manual_seed(i) for i in range(2)],
                 kind="pndm", steps=3, schedule=train_scheduler(), known=known,
                 known_mask=torch.ones(2, 3, 1, dtype=torch.bool))
    assert torch.equal(out, known)


def test_samplers_refuse_unknown_kinds_and_zero_steps():
    with pytest.raises(ValueError, match="unknown sampler"):
        make_sampler("euler", 10, train_scheduler())
    with pytest.raises(ValueError, match="at least 1"):
        make_sampler("pndm", 0, train_scheduler())


def test_padding_copies_extrusions_and_keeps_every_one():
    model = synth_model(0, 3)
    arrays = enc.encode_model(model, 6, np.random.default_rng(0))
    assert arrays["coords"].shape == (6, 6) and arrays["raster"].shape == (6, 32, 32)
    assert set(arrays["source"]) == set(range(len(model)))
    for slot, i in enumerate(arrays["source"]):
        np.testing.assert_array_equal(arrays["coords"][slot], enc.box_coords(model.extrusions[i].box))
    with pytest.raises(ValueError, match="N_max"):
        enc.encode_model(model, len(model) - 1, np.random.default_rng(0)) if len(model) > 1 else \
            enc.encode_model(model, 0, np.random.default_rng(0))


def test_guidance_text_parses_and_rejects_garbage():
    assert parse_guidance("z:union, x:SUBTRACT") == ((Direction.Z, Op.UNION), (Direction.X, Op.SUBTRACT))
    for bad in ("", "z", "w:union", "z:intersect", "x:subtract"):
        with pytest.raises(ValidationError):
            parse_guidance(bad)


def test_asking_for_more_extrusions_than_the_model_holds_is_refused(pipeline):
    with pytest.raises(ValidationError, match="at most 4"):
        pipeline.generate(1, sampling=Sampling(guidance=parse_guidance(",".join(["z:union"] * 5))))


def test_a_number_of_extrusions_draws_kinds_from_training_parts_of_that_size(pipeline):
    drawn = [pipeline._guidance_set(np.random.default_rng(i), exactly=2) for i in range(20)]
    assert {tuple(d) for d in drawn} == {((Direction.Z, Op.UNION), (Direction.X, Op.SUBTRACT)),
                                         ((Direction.Y, Op.UNION), (Direction.Y, Op.UNION))}
    assert len(pipeline.generate(3, seed=2, sampling=Sampling(steps=2), conditioning=Conditioning(extrusions=2))) == 3
    with pytest.raises(ValidationError, match="exactly 3"):
        pipeline.generate(1, conditioning=Conditioning(extrusions=3))
    with pytest.raises(ValidationError, match="1 to 4"):
        pipeline.generate(1, conditioning=Conditioning(extrusions=5))
