"""The networks and RecadPipeline's own contracts: shapes, determinism, bit-exact save/load,
per-model noise, the padding encoding, and refusal of broken weights."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
torch = pytest.importorskip("torch", reason="needs the torch extra (pip install 'recad[torch]')")

from recad_core.generation import bundled
from recad_core.generation import encoding as enc
from recad_core.part.boxes import Direction, Op
from recad_core.errors import RecadFileError, ValidationError
from recad_core.generation.networks.box_denoiser import BoxDenoiser
from recad_core.generation.networks.sketch_denoiser import SketchDenoiser
from recad_core.generation.networks.sketch_vae import build_sketch_vae, decode_values, encode_mean
from recad_core.generation.networks.torch_networks import TorchNetworks
from recad_core.generation.onnx_networks import OnnxNetworks
from recad_core.generation.sampling import sample
from recad_core.generation.schedulers import TRAIN_CONFIG, Schedule, make, read_schedule
from recad_core.part.model import Normalization
from recad_core.options import Conditioning, Mode, Sampler, Sampling, parse_guidance
from recad_core.geometry.pieces import piece_count
from recad_core.generation.assembly import take_slots
from recad_core.generation.pipeline import INDEX_FILE, RecadPipeline
from recad_core.part.recad_json import dumps
from recad_core.generation.retrieval import SketchRetrieval
from recad_core.part.sketch import Sketch
from recad_core.geometry.solid import build_solid
from recad_core.data.synth.generate import synth_model

from helpers import box, perfect_denoiser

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
    return RecadPipeline(TorchNetworks(vae, boxes, sketches), retrieval)


def test_the_networks_map_shapes_as_the_paper_says():
    vae, boxes, sketches = tiny_parts()
    raster = torch.zeros(5, 1, 32, 32)
    z = encode_mean(vae, raster)
    assert z.shape == (5, 3, 4, 4)  # downsampling 8, depth 3
    assert decode_values(vae, z).shape == (5, 32, 32)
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


def outcome(drawn) -> str:
    """A generated model as text, or the reason there is none."""
    return dumps(drawn.model) if drawn.model else drawn.candidate.reason


def test_save_and_load_round_trip_bit_exactly(pipeline, tmp_path):
    pipeline.save_pretrained(tmp_path / "p")
    again = RecadPipeline.from_pretrained(tmp_path / "p", backend="torch")
    assert isinstance(RecadPipeline.from_pretrained(tmp_path / "p", backend="onnx").networks, OnnxNetworks)
    for part in ("vae", "box_denoiser", "sketch_denoiser"):
        mine, theirs = getattr(pipeline.networks, part).state_dict(), getattr(again.networks, part).state_dict()
        assert list(mine) == list(theirs), part
        for name in mine:
            assert torch.equal(mine[name], theirs[name]), name
    assert np.array_equal(pipeline.retrieval.latents, again.retrieval.latents)
    fast = Sampling(steps=2, box_steps=2)
    first = [outcome(d) for d in pipeline.generate(count=3, seed=2, sampling=fast)]
    assert any(d.model for d in pipeline.generate(count=3, seed=2, sampling=fast))
    assert first == [outcome(d) for d in again.generate(count=3, seed=2, sampling=fast)]
    assert np.array_equal(again.schedule.alphas_cumprod, pipeline.schedule.alphas_cumprod)


def test_a_missing_or_truncated_weights_file_is_a_clear_error(pipeline, tmp_path):
    pipeline.save_pretrained(tmp_path / "p")
    broken = tmp_path / "broken"
    shutil.copytree(tmp_path / "p", broken)
    weights = broken / "sketch_denoiser" / "diffusion_pytorch_model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(RecadFileError, match="sketch_denoiser"):
        RecadPipeline.from_pretrained(broken, backend="torch")
    (broken / "vae" / "config.json").unlink()
    with pytest.raises(RecadFileError, match="vae"):
        RecadPipeline.from_pretrained(broken, backend="torch")
    with pytest.raises(RecadFileError, match="no such pipeline"):
        RecadPipeline.from_pretrained(tmp_path / "nowhere")


def test_a_model_does_not_depend_on_the_batch_it_shares(pipeline):
    together = pipeline.generate(count=4, seed=5, sampling=Sampling(steps=2, box_steps=2, batch_size=4))
    for i, a in enumerate(together):
        b = pipeline.generate(count=1, seed=5, sampling=Sampling(steps=2, box_steps=2), start=i)[0]
        assert a.candidate.reason == b.candidate.reason
        assert (a.model is None) == (b.model is None)
        if a.model is not None:  # same model up to float rounding of a batched forward pass
            assert len(a.model.extrusions) == len(b.model.extrusions)
            for x, y in zip(a.model.extrusions, b.model.extrusions):
                np.testing.assert_allclose(x.box.min, y.box.min, atol=1e-5)
                np.testing.assert_allclose(x.box.max, y.box.max, atol=1e-5)
                assert np.array_equal(x.sketch.raster, y.sketch.raster)
    assert any(d.model for d in together)  # the comparison above compared models, not only reasons


def test_sampling_with_everything_known_returns_the_known_values():
    known = np.random.default_rng(0).standard_normal((2, 3, 6)).astype(np.float32)
    out = sample(lambda x, t: np.zeros_like(x), known.shape, [np.random.default_rng(i) for i in range(2)],
                 kind="pndm", steps=3, schedule=Schedule.from_config(TRAIN_CONFIG), known=known,
                 known_mask=np.ones((2, 3, 1), bool))
    assert np.array_equal(out, known)


def test_a_denoiser_of_centres_and_log_sizes_samples_finite_boxes_and_keeps_given_ones_exactly(pipeline):
    plate = np.array([-1, -1, -1, 1, 1, -0.8], np.float32)
    space = enc.box_space_of(enc.CENTRE_LOG_SIZE, np.stack([plate, [-0.2, -0.2, -0.8, 0.2, 0.2, 1]]))
    torch.manual_seed(0)
    boxes = BoxDenoiser(n_max=4, width=16, layers=1, heads=2, feedforward=16, guidance_histogram=HIST, box_space=space)
    nets = pipeline.networks
    logsize = RecadPipeline(TorchNetworks(nets.vae, boxes, nets.sketch_denoiser), pipeline.retrieval,
                            schedule=pipeline.schedule)
    sources = [[0, 1, 2, 1], [2, 0, 1, 0]]
    guide = np.array([[enc.guidance_vector(Direction.Z, Op.UNION)] * 4] * 2, np.float32)
    known = np.zeros((2, 4, 6), np.float32)
    mask = np.zeros((2, 4, 1), bool)
    for b, source in enumerate(sources):
        for slot, i in enumerate(source):
            if i == 0:
                known[b, slot], mask[b, slot] = plate, True
    coords = logsize._sample_coords(guide, sources, Sampling(steps=5, box_steps=5), [np.random.default_rng(b) for b in range(2)],
                                    known=known, mask=mask, n_given=1)
    assert np.array_equal(coords[mask[..., 0]], known[mask[..., 0]])
    assert np.isfinite(coords).all() and (coords[..., 3:] > coords[..., :3]).all()


def test_samplers_refuse_unknown_kinds_and_zero_steps():
    schedule = Schedule.from_config(TRAIN_CONFIG)
    with pytest.raises(ValidationError, match="unknown sampler"):
        make("euler", 10, schedule)
    with pytest.raises(ValidationError, match="must be 1 to"):
        make("pndm", 0, schedule)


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
        pipeline.generate(count=1, sampling=Sampling(guidance=parse_guidance(",".join(["z:union"] * 5))))


def test_a_number_of_extrusions_draws_kinds_from_training_parts_of_that_size(pipeline):
    drawn = [pipeline._guidance_set(np.random.default_rng(i), exactly=2) for i in range(20)]
    assert {tuple(d) for d in drawn} == {((Direction.Z, Op.UNION), (Direction.X, Op.SUBTRACT)),
                                         ((Direction.Y, Op.UNION), (Direction.Y, Op.UNION))}
    assert len(pipeline.generate(count=3, seed=2, sampling=Sampling(steps=2, box_steps=2),
                                 conditioning=Conditioning(extrusions=2))) == 3
    with pytest.raises(ValidationError, match="exactly 3"):
        pipeline.generate(count=1, conditioning=Conditioning(extrusions=3))
    with pytest.raises(ValidationError, match="1 to 4"):
        pipeline.generate(count=1, conditioning=Conditioning(extrusions=5))


# --- options as values -------------------------------------------------------------------

def test_the_boxes_take_box_steps_and_the_sketches_take_steps(pipeline, monkeypatch):
    timesteps = {"box_eps": set(), "sketch_eps": set()}  # each network's, over every call (DDIM: one a step)
    for name, seen in timesteps.items():
        network = getattr(pipeline.networks, name)
        monkeypatch.setattr(pipeline.networks, name,
                            lambda x, c, t, network=network, seen=seen: seen.update(t.tolist()) or network(x, c, t))
    pipeline.generate(count=2, seed=0, sampling=Sampling(steps=2, box_steps=5, sampler="ddim"))
    assert len(timesteps["box_eps"]) == 5 and len(timesteps["sketch_eps"]) == 2


def test_sampling_options_round_trip_and_refuse_bad_values():
    sampling = Sampling(steps=7, box_steps=9, sampler="ddpm", mode="contour",
                        guidance=parse_guidance("z:union,x:subtract"), batch_size=3, allow_pieces=True,
                        max_candidates=2, connect=0.5, align=0.05)
    assert sampling.sampler is Sampler.DDPM and sampling.mode is Mode.CONTOUR
    data = sampling.to_dict()
    assert data == {"steps": 7, "box_steps": 9, "sampler": "ddpm", "mode": "contour",
                    "guidance": "z:union,x:subtract", "batch_size": 3, "device": "cpu", "allow_pieces": True,
                    "max_candidates": 2, "connect": 0.5, "align": 0.05}
    assert Sampling.from_dict(json.loads(json.dumps(data))) == sampling
    assert Sampling.from_dict({}) == Sampling()
    for bad in ({"steps": 0}, {"steps": "5"}, {"box_steps": 0}, {"box_steps": 2.5}, {"sampler": "euler"},
                {"mode": "vector"}, {"batch_size": -1},
                {"guidance": "x:subtract"}, {"guidance": 3}, {"allow_pieces": "yes"}, {"max_candidates": 0},
                {"connect": 1.5}, {"connect": -0.1}, {"connect": "1"}, {"connect": True}, {"align": -0.01},
                {"align": 2}, {"align": False}):
        with pytest.raises(ValidationError):
            Sampling.from_dict(bad)


def test_conditioning_round_trips_and_takes_one_condition():
    model = synth_model(0, 3)
    boxes = tuple(e.box for e in model.extrusions)
    for conditioning in (Conditioning(), Conditioning(extrusions=2),
                         Conditioning(boxes=boxes, normalization=Normalization(2.0, (1.0, 0.0, -1.0)))):
        assert Conditioning.from_dict(json.loads(json.dumps(conditioning.to_dict()))) == conditioning
    completion = Conditioning(complete=model)
    assert completion.normalization == model.normalization and completion.denormalize
    again = Conditioning.from_dict(json.loads(json.dumps(completion.to_dict())))
    assert dumps(again.complete) == dumps(model) and again.to_dict() == completion.to_dict()
    with pytest.raises(ValidationError, match="not boxes and complete"):
        Conditioning(boxes=boxes, complete=model)
    with pytest.raises(ValidationError, match="first box must be a union"):
        Conditioning(boxes=(box(op="subtract"), box()))


def test_the_pipeline_refuses_options_it_cannot_sample(pipeline):
    with pytest.raises(ValidationError, match="guidance fixes the extrusions"):
        pipeline.generate(count=1, sampling=Sampling(guidance=parse_guidance("z:union")),
                          conditioning=Conditioning(extrusions=1))
    with pytest.raises(ValidationError, match="device cuda"):
        pipeline.generate(count=1, sampling=Sampling(device="cuda"))


# --- a saved pipeline describes itself -----------------------------------------------------

def test_a_saved_pipeline_has_an_index_and_its_noise_schedule(pipeline, tmp_path):
    pipeline.save_pretrained(tmp_path / "p")
    index = json.loads((tmp_path / "p" / INDEX_FILE).read_text())
    assert index["format"] == "recad-pipeline" and index["version"] == 1 and index["n_max"] == 4
    assert {name: (tmp_path / "p" / folder).is_dir() for name, folder in index["components"].items()} == {
        "vae": True, "box_denoiser": True, "sketch_denoiser": True, "scheduler": True, "retrieval": True}
    config = json.loads((tmp_path / "p" / "scheduler" / "scheduler_config.json").read_text())
    assert config["_class_name"] == "DDPMScheduler" and config["beta_schedule"] == "squaredcos_cap_v2"
    # the schedule is read from the folder, not from code constants: another one samples otherwise
    config["beta_schedule"] = "linear"
    (tmp_path / "p" / "scheduler" / "scheduler_config.json").write_text(json.dumps(config))
    other = RecadPipeline.from_pretrained(tmp_path / "p")
    assert other.schedule.config["beta_schedule"] == "linear"
    fast = Sampling(steps=2, box_steps=2, mode="contour")
    assert ([outcome(d) for d in other.generate(count=4, seed=1, sampling=fast)]
            != [outcome(d) for d in pipeline.generate(count=4, seed=1, sampling=fast)])


@pytest.mark.parametrize("case", ["no index", "foreign folder", "old version", "component gone", "n_max differs",
                                  "schedule broken", "box space broken"])
def test_an_old_or_foreign_folder_is_a_clear_error(pipeline, tmp_path, case):
    root = tmp_path / "p"
    pipeline.save_pretrained(root)
    index_path = root / INDEX_FILE
    index = json.loads(index_path.read_text())
    expected = {"no index": f"no {INDEX_FILE}", "foreign folder": "none of vae", "old version": "version 0",
                "component gone": "scheduler", "n_max differs": "n_max 9", "schedule broken": "noise schedule",
                "box space broken": "box_space"}[case]
    if case == "no index":
        index_path.unlink()  # a folder saved before the index existed
    elif case == "foreign folder":
        root = tmp_path / "elsewhere"
        root.mkdir()
        (root / "model.bin").write_bytes(b"\0")
    elif case == "old version":
        index_path.write_text(json.dumps({**index, "version": 0}))
    elif case == "component gone":
        shutil.rmtree(root / "scheduler")
    elif case == "n_max differs":
        index_path.write_text(json.dumps({**index, "n_max": 9}))
    elif case == "schedule broken":
        (root / "scheduler" / "scheduler_config.json").write_text('{"_class_name": "DDPMScheduler", '
                                                                  '"beta_schedule": "wiggly"}')
    elif case == "box space broken":
        config_path = root / "box_denoiser" / "config.json"
        config_path.write_text(json.dumps({**json.loads(config_path.read_text()), "box_space": {"kind": "polar"}}))
    with pytest.raises(RecadFileError, match=expected):
        RecadPipeline.from_pretrained(root)


@pytest.mark.parametrize("name", bundled.NAMES)
def test_each_installed_bundled_model_describes_itself(name):
    if not bundled.model(name).installed:
        pytest.skip(f"the bundled model {name} is not installed in {bundled.model(name).folder}")
    root = bundled.model(name).folder
    index = json.loads((root / INDEX_FILE).read_text())
    assert index["n_max"] == json.loads((root / "box_denoiser" / "config.json").read_text())["n_max"]
    assert all((root / folder).is_dir() for folder in index["components"].values())
    assert read_schedule(root / index["components"]["scheduler"]).num_train_timesteps == 1000


class ApartLayout(torch.nn.Module):
    """A box denoiser whose every prediction is the same layout: small boxes in a row along x, 0.29 apart."""

    def __init__(self, schedule, config):
        super().__init__()
        self.config = config
        x = np.linspace(-1, 1, 2 * config.n_max)
        layout = np.array([[x[2 * k], -0.1, -0.1, x[2 * k + 1], 0.1, 0.1] for k in range(config.n_max)], np.float32)
        self.eps = perfect_denoiser(layout, schedule)

    def forward(self, coords, guide, timestep):
        return torch.from_numpy(self.eps(coords.numpy(), timestep.numpy()))


def test_connected_sampling_lays_out_union_boxes_that_hold_together(pipeline):
    """With `connect`, the union boxes a model is built from (each item's first slot) touch
    even when the denoiser lays them out apart; the padding copies and the cuts are free."""
    from recad_core.geometry.pieces import union_groups

    nets = pipeline.networks
    apart = RecadPipeline(TorchNetworks(nets.vae, ApartLayout(pipeline.schedule, nets.box_denoiser.config),
                                        nets.sketch_denoiser), pipeline.retrieval, schedule=pipeline.schedule)
    items = [(Direction.Z, Op.UNION), (Direction.X, Op.UNION), (Direction.Y, Op.UNION), (Direction.Z, Op.SUBTRACT)]
    sources = [[int(i) for i in np.random.default_rng(b).permutation(4)] for b in range(8)]
    guide = np.array([[enc.guidance_vector(*items[i]) for i in src] for src in sources], np.float32)

    def union_group_counts(connect: float) -> set[int]:
        rngs = [np.random.default_rng(b) for b in range(8)]
        coords = apart._sample_coords(guide, sources, Sampling(steps=5, box_steps=5, connect=connect), rngs)
        return {len(union_groups([enc.decode_box(c, g, 1e-3) for c, g in zip(coords[b], guide[b])]))
                for b in range(8)}

    assert union_group_counts(0.0) == {3}
    assert union_group_counts(1.0) == {1}


def _slots(*boxes_and_kinds):
    coords = np.array([[*lo, *hi] for (lo, hi), _ in boxes_and_kinds], np.float32)
    guide = np.array([enc.guidance_vector(*kind) for _, kind in boxes_and_kinds])
    return coords, guide


PLATE, BOSS, RIB = ((-1, -1, -1), (1, 1, -0.5)), ((-0.2, -0.2, -0.5), (0.2, 0.2, 0.5)), ((-1, -0.1, -0.5), (1, 0.1, 0))
Z_UNION, X_SUBTRACT = (Direction.Z, Op.UNION), (Direction.X, Op.SUBTRACT)


def test_every_direction_and_op_has_its_own_slot_kind():
    kinds = [(d, o) for d in enc.DIRECTIONS for o in enc.OPS]
    guide = np.stack([enc.guidance_vector(d, o) for d, o in kinds])
    numbers = enc.slot_kinds(guide).tolist()
    assert len(set(numbers)) == len(kinds)
    assert enc.slot_kinds(guide[None]).tolist() == [numbers]  # batched: the same per slot
    assert {n: enc.guidance_of(g) for n, g in zip(numbers, guide)} == dict(zip(numbers, kinds))


def test_two_items_of_one_kind_take_two_different_boxes_even_where_their_first_slots_are_copies():
    """The networks see two z-union items as four z-union slots; the part has the two boxes
    among them, whichever item's slot they came out in."""
    coords, guide = _slots((PLATE, Z_UNION), (PLATE, Z_UNION), (PLATE, Z_UNION), (BOSS, Z_UNION))
    taken = take_slots(coords, guide, [0, 1, 0, 1], 0, lambda slot: slot)
    assert [slot for slot, _ in taken] == [0, 3]


def test_an_item_takes_the_box_most_of_its_slots_agree_on():
    coords, guide = _slots((BOSS, Z_UNION), (PLATE, Z_UNION), (PLATE, Z_UNION), (RIB, Z_UNION))
    assert [slot for slot, _ in take_slots(coords, guide, [0, 0, 0, 0], 0, lambda slot: slot)] == [1]


def test_each_kind_is_taken_from_its_own_slots_and_an_unusable_box_gives_way_to_the_next():
    coords, guide = _slots((PLATE, Z_UNION), (PLATE, Z_UNION), (BOSS, Z_UNION), (RIB, X_SUBTRACT))
    unusable = {0, 1}  # the plate's slots cannot be built: the boss is the union item's box
    taken = take_slots(coords, guide, [0, 0, 0, 1], 0, lambda slot: None if slot in unusable else f"built {slot}")
    assert taken == [(2, "built 2"), (3, "built 3")]


def test_item_frames_are_each_item_s_first_slot_in_slot_order():
    assert list(enc.first_slots(np.array([2, 0, 2, 1, 0, 0]))) == [0, 1, 3]
    assert list(enc.first_slots(np.array([0, 0, 0, 0]))) == [0]


def item_frames_pipeline(pipeline) -> RecadPipeline:
    """The tiny pipeline with a sketch denoiser that takes one frame per extrusion."""
    vae, boxes, _ = tiny_parts()
    sketches = SketchDenoiser(cond_dim=16, own_box_channels=2, block_channels=(8, 16), head_dim=8, groups=4,
                              item_frames=True)
    return RecadPipeline(TorchNetworks(vae, boxes, sketches), pipeline.retrieval, schedule=pipeline.schedule)


def test_an_item_frames_pipeline_samples_the_sketches_of_the_extrusions_only(pipeline):
    """Each model's sketches are sampled for the slots its extrusions are built from, one a
    item: a two-item model costs two frames, not N_max, and is built of those slots."""
    items = item_frames_pipeline(pipeline)
    seen = {}  # frames -> the rows sampled together with that many (one group per count)
    sketch_eps = items.networks.sketch_eps
    items.networks.sketch_eps = lambda x, b, t: seen.update({x.shape[1]: x.shape[0]}) or sketch_eps(x, b, t)
    guidance = [(Direction.Z, Op.UNION), (Direction.X, Op.SUBTRACT)]
    drawn = items.generate(count=6, seed=1, sampling=Sampling(steps=2, box_steps=2, guidance=guidance))
    assert sum(seen.values()) == 6 and max(seen) <= 2
    built = [d.model for d in drawn if d.model is not None]
    assert built and all(len(m.extrusions) <= 2 for m in built)
    assert max(len(m.extrusions) for m in built) == 2


def test_item_frames_take_the_slot_each_item_is_built_from_and_given_items_first(pipeline):
    coords, guide = _slots((PLATE, Z_UNION), (BOSS, Z_UNION), (BOSS, Z_UNION), (PLATE, Z_UNION))
    items = item_frames_pipeline(pipeline)
    assert items._frames(coords[None], guide[None], [[0, 1, 1, 0]], 0) == [[0, 1]]
    assert items._frames(coords[None], guide[None], [[1, 0, 0, 1]], 1) == [[0, 1]]  # item 0 given: its first slot
    assert pipeline._frames(coords[None], guide[None], [[0, 1, 1, 0]], 0) == [[0, 1, 2, 3]]  # every slot


def test_given_items_keep_their_slots_and_only_new_items_are_taken():
    coords, guide = _slots((PLATE, Z_UNION), (BOSS, Z_UNION), (BOSS, Z_UNION), (PLATE, Z_UNION))
    assert [slot for slot, _ in take_slots(coords, guide, [0, 1, 1, 0], 1, lambda slot: slot)] == [1]


def test_a_one_extrusion_part_in_pieces_takes_a_near_sketch_that_holds_it_together(pipeline):
    two_strips = np.zeros((32, 32), bool)
    two_strips[:, :8] = two_strips[:, 24:] = True
    # the two-strip sketch is the nearest to every latent, the full one the next
    retrieval = SketchRetrieval(np.stack([np.zeros(48), np.full(48, 1e3)]),
                                [Sketch(two_strips).to_dict(), Sketch(np.ones((32, 32), bool)).to_dict()])
    database = RecadPipeline(pipeline.networks, retrieval, schedule=pipeline.schedule)
    guidance = parse_guidance("z:union")
    for connect, pieces, near in ((0.0, 2, None), (1.0, 1, [0])):
        made = [g.model for g in database.generate(count=6, sampling=Sampling(steps=2, box_steps=2, guidance=guidance,
                                                                              connect=connect))
                if g.model is not None]
        assert made and {piece_count(build_solid(m).manifold) for m in made} == {pieces}
        assert {str(m.provenance.get("near_sketches")) for m in made} == {str(near)}  # which sketch was swapped


def test_in_contour_mode_the_near_sketches_are_the_training_latents_decoded(pipeline):
    """A contour-mode part stays made of decoded rasters; retrieval takes the database's own sketches."""
    indices = [3, 0]
    decoded = pipeline.networks.decode(pipeline.retrieval.latents[indices].reshape(2, 3, 4, 4))
    contour = pipeline.near_sketches(indices, Mode.CONTOUR)
    assert [s.raster.tolist() for s in contour] == [r.tolist() for r in decoded if r.any()]
    assert list(pipeline.near_sketches(indices, Mode.RETRIEVAL)) == [pipeline.retrieval.sketch(i) for i in indices]
