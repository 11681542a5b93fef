"""RecadPipeline: the sketch VAE, the two denoisers, their noise schedule and the retrieval
database, and the one keyword-only `generate` call that composes them (unconditional, guided,
box-conditional and completion), drawing candidates until the judge accepts one, plus sketch
interpolation.

Stage 1 samples box coordinates E_c given the guidance E_g; stage 2 samples the latent
sketches given the boxes E = E_c || E_g; sketches come back from the VAE decoder and, by
default, take their nearest training sketch's vector loops (`Mode.RETRIEVAL`), else the
decoded raster's contours (`Mode.CONTOUR`). Each sampled set becomes a part in `assembly`;
whether it is kept is the `judge.Judge`'s call.

Candidate k of model n draws its noise from (seed, n, k) alone (candidate 0 from (seed, n)).

Saved layout (`save_pretrained` / `from_pretrained`): the index `recad_pipeline.json`
(format version, `n_max`, each component's folder and, where exported, each ONNX graph with
its checksums: `onnx_networks`), `vae/`, `box_denoiser/`, `sketch_denoiser/` (diffusers
configs + safetensors), `scheduler/` (the diffusers config of the noise schedule the
denoisers were trained on), `retrieval/` and `onnx/` (the networks' ONNX graphs). An index
without "onnx" (saved before the graphs existed) still loads for the torch backend. Loading
never unpickles; a missing or corrupt file, or a folder without the index, is a
RecadFileError that names it.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import RecadFileError, ValidationError
from ..extras import require
from ..fileio import write_atomic
from ..options import Conditioning, Mode, Sampling
from ..part.boxes import Direction, ExtrusionBox, Op
from ..part.model import CADModel, Extrusion
from ..part.recad_json import read_json
from ..part.sketch import Sketch
from . import encoding as enc
from .align import align_axes
from .assembly import MIN_BOX_SIZE, SOURCE, Generated, SampledSet, assemble, take_slots
from .bundled import INDEX_FILE, installed_folder
from .backend import Networks, resolve_backend
from .connect import pull_together, sketch_choices
from .judge import Verdict
from .retrieval import SketchRetrieval
from .sampling import sample, steer
from .schedulers import TRAIN_CONFIG, Schedule, read_schedule, write_schedule

#: The version of the layout a saved pipeline's index (bundled.INDEX_FILE) describes.
FORMAT = "recad-pipeline"
FORMAT_VERSION = 1
#: Component -> its folder in a saved pipeline (the index records them; these are what we write).
COMPONENTS = {"vae": "vae", "box_denoiser": "box_denoiser", "sketch_denoiser": "sketch_denoiser",
              "scheduler": "scheduler", "retrieval": "retrieval"}
#: The components that are networks (what `TorchNetworks.load` and `save_pretrained` take).
NETWORKS = ("vae", "box_denoiser", "sketch_denoiser")
#: The stages generate() times, in order (RecadPipeline.timings keys): sampling the boxes, the
#: latent sketches, decoding and assembling them, and judging the candidates.
STAGES = ("boxes", "sketches", "decode", "geometry")

#: judge(candidate) -> Verdict (`judge.Judge` is the one a run uses).
JudgeFunction = Callable[[Generated], Verdict]


@dataclass
class Drawn:
    """One model's outcome of `RecadPipeline.generate`: the verdict on its last candidate
    (the kept one when accepted), that candidate, how many were drawn, and the reasons of
    every candidate the judge turned away."""

    index: int
    verdict: Verdict
    candidate: Generated
    candidates: int
    dropped: Counter = field(default_factory=Counter)

    @property
    def model(self) -> CADModel | None:
        """The kept model, or None."""
        return self.candidate.model if self.verdict.accepted else None


def first_candidate(candidate: Generated) -> Verdict:
    """What `generate` keeps without a judge: each model's first candidate, as it came."""
    return Verdict(candidate.model) if candidate.model is not None else Verdict(reason=candidate.reason)


def candidate_rng(seed: int, index: int, candidate: int) -> np.random.Generator:
    """The noise stream of candidate `candidate` of model `index`."""
    return np.random.default_rng([seed, index] if candidate == 0 else [seed, index, candidate])


@dataclass(frozen=True)
class Index:
    """What a pipeline folder's index says: each component's folder, n_max and, by graph
    name, the ONNX graphs exported from its networks (empty when there are none)."""

    folders: dict[str, Path]
    n_max: int
    onnx: dict


def write_index(root: str | Path, n_max: int, *, components: dict[str, str] = COMPONENTS,
                onnx: dict | None = None) -> None:
    """The index that makes `root` a pipeline folder `from_pretrained` accepts; `onnx` lists
    its ONNX graphs (`onnx_networks.index_entry`), left out when there are none."""
    index = {"format": FORMAT, "version": FORMAT_VERSION, "n_max": int(n_max), "components": dict(components)}
    if onnx:
        index["onnx"] = onnx
    write_atomic(Path(root) / INDEX_FILE, json.dumps(index, indent=2) + "\n")


def read_index(root: Path) -> Index:
    """A pipeline folder's index; an old or foreign folder is a RecadFileError naming what is
    missing."""
    path = root / INDEX_FILE
    if not path.is_file():
        present = [name for name in COMPONENTS if (root / name).is_dir()]
        why = (f"it has {', '.join(present)} but no {INDEX_FILE} (saved by an older RECAD, or not a complete "
               f"pipeline): re-run the training stages into it, or save it with RecadPipeline.save_pretrained"
               if present else f"no {INDEX_FILE} and none of {', '.join(COMPONENTS)}")
        raise RecadFileError(f"{root}: not a RECAD pipeline folder ({why})")
    index = read_json(path, "pipeline index ")
    if not isinstance(index, dict) or index.get("format") != FORMAT:
        raise RecadFileError(f"{path}: not a RECAD pipeline index (no \"format\": \"{FORMAT}\")")
    if index.get("version") != FORMAT_VERSION:
        raise RecadFileError(f"{path}: pipeline format version {index.get('version')!r}; this RECAD reads "
                             f"version {FORMAT_VERSION}")
    components = index.get("components")
    if not isinstance(components, dict):
        raise RecadFileError(f"{path}: \"components\" must be an object of component folders")
    missing = [name for name in COMPONENTS if not isinstance(components.get(name), str)]
    if missing:
        raise RecadFileError(f"{path}: no folder given for {', '.join(missing)}")
    folders = {name: root / components[name] for name in COMPONENTS}
    absent = [f"{name} ({folder})" for name, folder in folders.items() if not folder.is_dir()]
    if absent:
        raise RecadFileError(f"{root}: missing component folder(s): {', '.join(absent)}")
    if not isinstance(index.get("n_max"), int):
        raise RecadFileError(f"{path}: \"n_max\" must be an integer")
    onnx = index.get("onnx", {})
    if not isinstance(onnx, dict):
        raise RecadFileError(f"{path}: \"onnx\" must be an object of ONNX graphs")
    return Index(folders, index["n_max"], onnx)


class RecadPipeline:
    def __init__(self, networks: Networks, retrieval: SketchRetrieval, *, schedule: Schedule | None = None):
        """`schedule` is the noise schedule the denoisers were trained on (default: the
        schedule of new training runs, `schedulers.TRAIN_CONFIG`)."""
        self.networks = networks
        self.retrieval = retrieval
        self.schedule = schedule if schedule is not None else Schedule.from_config(TRAIN_CONFIG)
        self.device = networks.device
        #: Seconds spent per stage (`STAGES`) by generate(), summed over calls.
        self.timings: Counter = Counter()
        self.n_max = networks.n_max
        hist = networks.guidance_histogram
        self._guidance_sets = [[(Direction(d), Op(o)) for d, o in items] for _, items in hist]
        counts = np.array([c for c, _ in hist], float)
        self._guidance_p = counts / counts.sum() if len(counts) else counts

    # --- loading -----------------------------------------------------------------------

    @classmethod
    def from_pretrained(cls, path: str | Path | None = None, *, device: str = defaults.DEVICE,
                        backend: str = defaults.BACKEND, threads: int = 0) -> "RecadPipeline":
        """Load a saved pipeline; with no path, the default bundled model (`defaults.MODEL`; no
        network). `backend` (`backend.BACKENDS`) chooses what runs the networks; `threads` is
        ONNX Runtime's intra-op threads (0: one per physical core; torch's are process-wide,
        `torch.set_num_threads`)."""
        root = Path(path) if path is not None else installed_folder(defaults.MODEL)
        if not root.is_dir():
            raise RecadFileError(f"{root}: no such pipeline folder")
        index = read_index(root)
        if resolve_backend(backend, device) == "onnx":
            from .onnx_networks import OnnxNetworks

            networks = OnnxNetworks.load(root, index.folders, index.onnx, threads=threads)
        else:
            require("torch", "the torch backend")
            from .networks.torch_networks import TorchNetworks

            networks = TorchNetworks.load(**{name: index.folders[name] for name in NETWORKS}, device=device)
        if networks.n_max != index.n_max:
            raise RecadFileError(f"{root / INDEX_FILE}: n_max {index.n_max}, but the box denoiser has "
                                 f"{networks.n_max} slots")
        return cls(networks, SketchRetrieval.load(index.folders["retrieval"]),
                   schedule=read_schedule(index.folders["scheduler"]))

    def save_pretrained(self, path: str | Path) -> None:
        """Every component, then the index (so a half-written folder does not load), then the
        networks' ONNX graphs and their entries in the index. Needs the torch networks."""
        require("torch", "saving a pipeline")
        from .networks.onnx_export import export_onnx

        root = Path(path)
        self.networks.save_pretrained(**{name: root / COMPONENTS[name] for name in NETWORKS})
        (root / COMPONENTS["scheduler"]).mkdir(parents=True, exist_ok=True)
        write_schedule(self.schedule, root / COMPONENTS["scheduler"])
        self.retrieval.save(root / COMPONENTS["retrieval"])
        write_index(root, self.n_max)
        export_onnx(root, networks=self.networks if self.device == "cpu" else None)  # traced on the CPU

    # --- the pieces ---------------------------------------------------------------------

    def _guidance_choices(self, at_least: int = 1, exactly: int | None = None) -> list[int]:
        """Indices of the training histogram's (direction, op) sets with at least, or exactly, n items."""
        ok = [i for i, s in enumerate(self._guidance_sets) if (len(s) == exactly if exactly else len(s) >= at_least)]
        if not ok:
            wanted = f"exactly {exactly}" if exactly else f"{at_least} or more"
            raise ValidationError(f"the model never saw a part with {wanted} extrusions")
        return ok

    def _guidance_set(self, rng: np.random.Generator, at_least: int = 1,
                      exactly: int | None = None) -> list[tuple[Direction, Op]]:
        """A (direction, op) set drawn from the training histogram (with at least, or exactly, n items)."""
        ok = self._guidance_choices(at_least, exactly)
        p = self._guidance_p[ok] / self._guidance_p[ok].sum()
        return list(self._guidance_sets[ok[int(rng.choice(len(ok), p=p))]])

    def _sample_coords(self, guide: np.ndarray, sources: list[list[int]], sampling: Sampling,
                       rngs: list[np.random.Generator], *, known: np.ndarray | None = None,
                       mask: np.ndarray | None = None, n_given: int = 0) -> np.ndarray:
        """Boxes (B, N, 6) for the slots' guides; with `sampling.connect`, the union slots that
        `assembly.assemble` takes of the boxes predicted so far (`take_slots`), and each given
        item's first slot, are pulled into contact as they are denoised; with `sampling.align`,
        the sampled boxes near a larger one's axis are put on it first (`align_axes`)."""
        movable = ~mask[..., 0] if mask is not None else np.ones(guide.shape[:2], bool)
        is_union = guide[..., 3 + enc.OPS.index(Op.UNION)] > 0.5
        # a set with one union item has nothing to pull together
        several = [len({i for slot, i in enumerate(src) if is_union[b, slot]}) > 1 for b, src in enumerate(sources)]

        def unions(x0: np.ndarray) -> np.ndarray:
            taken = np.zeros(guide.shape[:2], bool)
            for b, source in enumerate(sources):
                if not several[b]:
                    continue
                slots = [source.index(i) for i in range(n_given)]
                slots += [slot for slot, _ in take_slots(x0[b], guide[b], source, n_given, lambda s: s)]
                for slot in slots:
                    taken[b, slot] = bool(is_union[b, slot])
            return taken

        space = self.networks.box_space

        def connected(z0: np.ndarray) -> np.ndarray:
            return enc.moved_on_corners(
                z0, guide, lambda x0: pull_together(x0, unions(x0), movable, strength=sampling.connect), space)

        def eps(x: np.ndarray, t: np.ndarray) -> np.ndarray:
            e = self.networks.box_eps(x, guide, t)
            return steer(e, x, t, self.schedule, connected) if sampling.connect > 0 else e

        z = sample(eps, (guide.shape[0], self.n_max, enc.COORDS), rngs, kind=sampling.sampler, steps=sampling.box_steps,
                   schedule=self.schedule, known=None if known is None else enc.to_box_space(known, guide, space),
                   known_mask=mask)
        coords = enc.from_box_space(z, guide, space)
        if known is not None:  # given boxes come out exactly as given, not through the round trip
            coords = np.where(mask, known, coords)
        if sampling.align > 0:
            coords = align_axes(coords, guide, movable, sampling.align)
        if sampling.connect == 0:
            return coords
        return pull_together(coords, unions(coords), movable, strength=1.0)

    def _frames(self, coords: np.ndarray, guide: np.ndarray, sources: list[list[int]], n_given: int) -> list[list[int]]:
        """The slots each model's sketches are sampled for: every slot, or, for a sketch
        denoiser with item_frames, one per extrusion the part can be built of (each given
        item's first slot and the slots `take_slots` takes for the new items by their boxes
        alone), in slot order."""
        if not self.networks.item_frames:
            return [list(range(self.n_max))] * len(sources)
        frames = []
        for b, source in enumerate(sources):
            def box(slot: int, b: int = b) -> int | None:
                return slot if enc.decode_box(coords[b, slot], guide[b, slot], MIN_BOX_SIZE) is not None else None

            new = take_slots(coords[b], guide[b], source, n_given, box)
            frames.append(sorted([source.index(i) for i in range(n_given)] + [slot for slot, _ in new]))
        return frames

    def _sample_latents(self, boxes: np.ndarray, frames: list[list[int]], sampling: Sampling,
                        rngs: list[np.random.Generator], *, known: np.ndarray | None = None,
                        mask: np.ndarray | None = None) -> np.ndarray:
        """Latent sketches (B, N, 3, 4, 4) of the slots `frames` names (zeros elsewhere), the
        models with as many frames sampled together."""
        scale = np.float32(self.networks.latent_scale)
        latents = np.zeros((boxes.shape[0], self.n_max, 3, 4, 4), np.float32)
        for count in sorted({len(f) for f in frames} - {0}):  # no frame: every sampled box is degenerate
            rows = np.array([b for b, f in enumerate(frames) if len(f) == count])
            slots = np.array([frames[b] for b in rows])

            framed = enc.take_frames(boxes, rows, slots)

            def eps(x: np.ndarray, t: np.ndarray) -> np.ndarray:
                return self.networks.sketch_eps(x, framed, t)

            given = None if known is None else enc.take_frames(known, rows, slots) / scale
            x = sample(eps, (len(rows), count, 3, 4, 4), [rngs[b] for b in rows], kind=sampling.sampler,
                       steps=sampling.steps, schedule=self.schedule, known=given,
                       known_mask=None if mask is None else enc.take_frames(mask, rows, slots))
            latents[rows[:, None], slots] = x * scale
        return latents

    def encode_sketches(self, rasters: np.ndarray) -> np.ndarray:
        """VAE posterior means (K, 3, 4, 4) of boolean rasters (K, 32, 32)."""
        return self.networks.encode(rasters)

    def decode_sketches(self, latents: np.ndarray, mode: Mode) -> list[Sketch | None]:
        """Sketches of latents (K, 3, 4, 4): the nearest training sketch, or the decoded raster
        (None where it is empty)."""
        if Mode(mode) is Mode.RETRIEVAL:
            return [self.retrieval.sketch(int(i)) for i in self.retrieval.nearest(latents)[:, 0]]
        return [Sketch(r) if r.any() else None for r in self.networks.decode(latents)]

    # --- generation ---------------------------------------------------------------------

    def check_options(self, sampling: Sampling, conditioning: Conditioning) -> None:
        """Raise a ValidationError when this model cannot sample with these options."""
        if sampling.device != self.device:
            raise ValidationError(f"the options ask for device {sampling.device}, the pipeline is loaded on "
                                  f"{self.device}")
        if sampling.guidance is not None and (conditioning.boxes is not None or conditioning.complete is not None
                                              or conditioning.extrusions is not None):
            raise ValidationError("guidance fixes the extrusions itself: give it without boxes, a partial model "
                                  "or a number of extrusions")
        given = conditioning.boxes if conditioning.boxes is not None else sampling.guidance
        if given is not None and len(given) > self.n_max:
            raise ValidationError(f"{len(given)} extrusions asked for, this model handles at most {self.n_max}")
        n = conditioning.extrusions
        if n is not None and not 1 <= n <= self.n_max:
            raise ValidationError(f"{n} extrusions asked for; this model makes 1 to {self.n_max}")
        if n is not None:
            self._guidance_choices(exactly=n)
        if conditioning.complete is not None:
            if len(conditioning.complete) >= self.n_max:
                raise ValidationError(f"the partial model already has {len(conditioning.complete)} extrusions "
                                      f"(at most {self.n_max})")
            self._guidance_choices(at_least=len(conditioning.complete) + 1)

    def generate(self, *, count: int, start: int = 0, seed: int = defaults.SEED, sampling: Sampling = Sampling(),
                 conditioning: Conditioning = Conditioning(), judge: JudgeFunction | None = None) -> list[Drawn]:
        """Models start .. start+count-1 of `seed`, in batches of `sampling.batch_size`. Each
        batch samples candidate 0 of all its models, then candidate 1 of those the judge
        turned away, and so on, up to `sampling.max_candidates`; without a judge, each model
        is its first candidate as it came (`first_candidate`). A model's outcome depends on
        (seed, its index) and its batch alone, so a batch sampled again gives it again.

        With `sampling.guidance` the number and kinds of extrusions are given; `conditioning`
        gives their number only (the kinds are drawn from the training parts with that many),
        or the boxes (only sketches are sampled), or a partial model whose extrusions are
        kept and added to."""
        self.check_options(sampling, conditioning)
        rounds = sampling.max_candidates if judge is not None else 1
        judge = judge or first_candidate
        out: list[Drawn] = []
        for first in range(start, start + count, sampling.batch_size):
            indices = range(first, min(first + sampling.batch_size, start + count))
            batch: dict[int, Drawn] = {}
            pending = list(indices)
            for candidate in range(rounds):
                if not pending:
                    break
                made = self._batch(pending, seed=seed, sampling=sampling, conditioning=conditioning,
                                   candidate=candidate)
                clock = time.perf_counter()
                again = []
                for i, generated in zip(pending, made):
                    drawn = batch.setdefault(i, Drawn(i, Verdict(), generated, 0))
                    drawn.verdict, drawn.candidate, drawn.candidates = judge(generated), generated, candidate + 1
                    if not drawn.verdict.accepted:
                        drawn.dropped[drawn.verdict.reason] += 1
                        again.append(i)
                self._lap("geometry", clock)
                pending = again
            out += [batch[i] for i in indices]
        return out

    def _items(self, rng: np.random.Generator, sampling: Sampling, conditioning: Conditioning,
               fixed: tuple[Extrusion, ...]) -> list[tuple[Direction, Op]]:
        """The (direction, op) of each extrusion of one model: given, or drawn from the histogram."""
        if conditioning.boxes is not None:
            return [(x.direction, x.op) for x in conditioning.boxes]
        if sampling.guidance is not None:
            return list(sampling.guidance)
        if not fixed:
            return self._guidance_set(rng, exactly=conditioning.extrusions)
        items = [(e.box.direction, e.box.op) for e in fixed]
        drawn = self._guidance_set(rng, len(fixed) + 1)  # a whole part with more extrusions
        extra = list(drawn)
        for item in items:
            if item in extra:
                extra.remove(item)
        return items + extra[: len(drawn) - len(fixed)]  # the new ones: at least one

    def _slots(self, rngs: list[np.random.Generator], sampling: Sampling, conditioning: Conditioning,
               given: tuple[ExtrusionBox, ...]) -> tuple[list[list[int]], np.ndarray, np.ndarray, np.ndarray]:
        """Each model's slots: the item each slot stands for (padded by duplication), the
        slots' guidance (B, N, 5), and the coordinates (B, N, 6) of the slots whose box is
        given, with their mask (B, N)."""
        fixed = () if conditioning.complete is None else conditioning.complete.extrusions
        sources, guides = [], []
        known_coords = np.zeros((len(rngs), self.n_max, enc.COORDS), np.float32)
        known = np.zeros((len(rngs), self.n_max), bool)
        for b, rng in enumerate(rngs):
            items = self._items(rng, sampling, conditioning, fixed)
            source = [int(i) for i in enc.padded_sources(len(items), self.n_max, rng)]
            sources.append(source)
            guides.append([enc.guidance_vector(*items[i]) for i in source])
            for slot, i in enumerate(source):
                if i < len(given):
                    known_coords[b, slot] = enc.box_coords(given[i])
                    known[b, slot] = True
        return sources, np.asarray(guides, np.float32), known_coords, known

    def _batch(self, indices: list[int], *, seed: int, sampling: Sampling, conditioning: Conditioning,
               candidate: int) -> list[Generated]:
        """Candidate `candidate` of each of models `indices`, sampled as one batch."""
        boxes = conditioning.boxes
        fixed = () if conditioning.complete is None else conditioning.complete.extrusions
        rngs = [candidate_rng(seed, i, candidate) for i in indices]
        # the boxes whose coordinates are known: a layout's, or the kept extrusions'
        sources, guide, known_coords, known = self._slots(rngs, sampling, conditioning,
                                                          boxes or tuple(e.box for e in fixed))
        clock = time.perf_counter()
        if boxes is not None:
            coords = known_coords
        else:
            mask = known[..., None] if fixed else None
            coords = self._sample_coords(guide, sources, sampling, rngs, mask=mask, n_given=len(fixed),
                                         known=known_coords if fixed else None)
        clock = self._lap("boxes", clock)
        known_latents = mask = None
        if fixed:
            fixed_latents = self.encode_sketches(np.stack([e.sketch.raster for e in fixed]))
            known_latents = np.zeros((len(indices), self.n_max, 3, 4, 4), np.float32)
            for b, source in enumerate(sources):
                for slot, i in enumerate(source):
                    if i < len(fixed):
                        known_latents[b, slot] = fixed_latents[i]
            mask = known[..., None, None, None]
        frames = self._frames(coords, guide, sources, len(boxes or fixed))
        latents = self._sample_latents(np.concatenate([coords, guide], axis=-1), frames, sampling, rngs,
                                       known=known_latents, mask=mask)
        clock = self._lap("sketches", clock)
        framed = [b * self.n_max + slot for b, f in enumerate(frames) for slot in f]
        sketches, choices = [None] * latents.shape[0] * self.n_max, [[]] * latents.shape[0] * self.n_max
        if framed:
            choice_count = sketch_choices(candidate, given_boxes=boxes is not None)
            for k, sketch, near_ones in zip(framed, *self._sketches_and_choices(latents.reshape(-1, 3, 4, 4)[framed],
                                                                               sampling, choice_count)):
                sketches[k], choices[k] = sketch, near_ones
        rows = [slice(b * self.n_max, (b + 1) * self.n_max) for b in range(len(indices))]

        def near(entries: list[int]) -> Iterator[Sketch]:
            return self.near_sketches(entries, sampling.mode)

        out = [assemble(SampledSet(coords[b], guide[b], sources[b], sketches[rows[b]], choices[rows[b]]),
                        near=near, boxes=boxes or (), kept=fixed, normalization=conditioning.normalization,
                        provenance={"source": SOURCE, "seed": seed, "index": i, "candidate": candidate},
                        leave_out=sampling.allow_pieces)
               for b, i in enumerate(indices)]
        self._lap("decode", clock)
        return out

    def _sketches_and_choices(self, latents: np.ndarray, sampling: Sampling,
                              choices: int) -> tuple[list[Sketch | None], list[list[int]]]:
        """Each latent's sketch (`decode_sketches`) and, where a part in pieces may take others
        (with `connect`), the database indices of the near ones it may take instead
        (`near_sketches`), `choices` in all with its own (`sketch_choices`): in retrieval mode
        its next-nearest training sketches, in contour mode its nearest training latents."""
        mode = Mode(sampling.mode)
        if sampling.connect == 0:
            return self.decode_sketches(latents, mode), [[]] * len(latents)
        ranked = self.retrieval.nearest(latents, choices).tolist()
        if mode is Mode.RETRIEVAL:
            return [self.retrieval.sketch(r[0]) for r in ranked], [r[1:] for r in ranked]
        return self.decode_sketches(latents, mode), [r[:-1] for r in ranked]

    def near_sketches(self, indices: list[int], mode: Mode) -> Iterator[Sketch]:
        """Retrieval database entries as sketches of `mode`: their vector loops, each read as it
        is taken, or the contours of their latents' decoded rasters (so a contour-mode part
        stays made of decoded rasters); empty decodings are left out."""
        if Mode(mode) is Mode.RETRIEVAL or not indices:
            return (self.retrieval.sketch(j) for j in indices)
        latents = self.retrieval.latents[indices].reshape(len(indices), 3, 4, 4)
        return (s for s in self.decode_sketches(latents, mode) if s is not None)

    def _lap(self, stage: str, since: float) -> float:
        now = time.perf_counter()
        self.timings[stage] += now - since
        return now

    # --- interpolation ------------------------------------------------------------------

    def interpolate(self, a: Sketch, b: Sketch, count: int, *,
                    mode: Mode = Mode(defaults.INTERPOLATE_MODE)) -> list[Sketch | None]:
        """`count` sketches from a to b along the straight line between their latents."""
        za, zb = self.encode_sketches(np.stack([a.raster, b.raster]))
        ts = np.linspace(0.0, 1.0, count, dtype=np.float32)[:, None, None, None]
        return self.decode_sketches(za * (1 - ts) + zb * ts, mode)
