"""RecadPipeline: the sketch VAE, the two denoisers and the retrieval database, and the one
entry point that composes them (unconditional, guided, box-conditional and completion),
plus sketch interpolation.

Stage 1 samples box coordinates E_c given the guidance E_g; stage 2 samples the latent
sketches given the boxes E = E_c || E_g; sketches come back from the VAE decoder and, by
default, take their nearest training sketch's vector loops (`mode="retrieval"`), else the
decoded raster's contours (`mode="contour"`). A model's padding copies are collapsed, and
its Booleans are built unions first, then subtracts.

Saved layout (`save_pretrained` / `from_pretrained`): `vae/`, `box_denoiser/`,
`sketch_denoiser/` (diffusers configs + safetensors) and `retrieval/`. Loading never
unpickles; a missing or corrupt file is a RecadFileError that names it.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from . import encoding as enc
from .boxes import Direction, ExtrusionBox, Op
from .diffusion import sample
from .errors import RecadFileError, ValidationError
from .model import CADModel, Extrusion, Normalization
from .retrieval import SketchRetrieval
from .sketch import Sketch

#: The bundled model, shipped inside the package.
BUNDLED = Path(__file__).resolve().parent / "weights"
MODES = ("retrieval", "contour")
#: Two sampled slots with the same direction and op whose corners differ by less than this
#: (normalized units, the model spans 2) are one extrusion and its padding copy.
DUPLICATE_TOLERANCE = 0.05
#: A sampled box thinner than this along any axis is degenerate and dropped.
MIN_BOX_SIZE = 0.01


@dataclass(frozen=True)
class Generated:
    """One generated model, or why there is none."""

    model: CADModel | None
    reason: str | None = None


def parse_guidance(text: str) -> list[tuple[Direction, Op]]:
    """'z:union,z:subtract,x:union' -> [(z, union), (z, subtract), (x, union)]."""
    out = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        try:
            d, o = item.split(":")
            out.append((Direction(d.strip().lower()), Op(o.strip().lower())))
        except ValueError:
            raise ValidationError(f"guidance item {item!r} is not direction:op (e.g. z:union)") from None
    if not out:
        raise ValidationError("guidance is empty")
    if out[0][1] is not Op.UNION and all(o is Op.SUBTRACT for _, o in out):
        raise ValidationError("guidance needs at least one union")
    return out


def _load_part(cls, folder: Path):
    if not (folder / "config.json").is_file():
        raise RecadFileError(f"{folder}: missing config.json (not a trained RECAD component)")
    try:
        return cls.from_pretrained(str(folder), use_safetensors=True, low_cpu_mem_usage=False)
    except Exception as exc:  # diffusers raises OSError, ValueError, safetensors errors ...
        raise RecadFileError(f"{folder}: cannot load weights ({type(exc).__name__}: {exc})") from None


class RecadPipeline:
    def __init__(self, vae, box_denoiser, sketch_denoiser, retrieval: SketchRetrieval, device: str = "cpu"):
        self.vae = vae.to(device).eval()
        self.box_denoiser = box_denoiser.to(device).eval()
        self.sketch_denoiser = sketch_denoiser.to(device).eval()
        self.retrieval = retrieval
        self.device = device
        #: Seconds spent per stage ("boxes", "sketches", "decode") by generate(), summed over calls.
        self.timings: Counter = Counter()
        self.n_max = int(box_denoiser.config.n_max)
        hist = box_denoiser.config.guidance_histogram or []
        self._guidance_sets = [[(Direction(d), Op(o)) for d, o in items] for _, items in hist]
        counts = np.array([c for c, _ in hist], float)
        self._guidance_p = counts / counts.sum() if len(counts) else counts

    # --- loading -----------------------------------------------------------------------

    @classmethod
    def from_pretrained(cls, path: str | Path | None = None, device: str = "cpu") -> "RecadPipeline":
        """Load a saved pipeline; with no path, the bundled model (no network)."""
        from diffusers import AutoencoderKL

        from .models.box_denoiser import BoxDenoiser
        from .models.sketch_denoiser import SketchDenoiser

        root = Path(path) if path is not None else BUNDLED
        if not root.is_dir():
            raise RecadFileError(f"{root}: no such pipeline folder")
        return cls(_load_part(AutoencoderKL, root / "vae"), _load_part(BoxDenoiser, root / "box_denoiser"),
                   _load_part(SketchDenoiser, root / "sketch_denoiser"), SketchRetrieval.load(root / "retrieval"),
                   device)

    def save_pretrained(self, path: str | Path) -> None:
        root = Path(path)
        self.vae.save_pretrained(str(root / "vae"))
        self.box_denoiser.save_pretrained(str(root / "box_denoiser"))
        self.sketch_denoiser.save_pretrained(str(root / "sketch_denoiser"))
        self.retrieval.save(root / "retrieval")

    # --- the pieces ---------------------------------------------------------------------

    def _guidance_set(self, rng: np.random.Generator, at_least: int = 1,
                      exactly: int | None = None) -> list[tuple[Direction, Op]]:
        """A (direction, op) set drawn from the training histogram (with at least, or exactly, n items)."""
        ok = [i for i, s in enumerate(self._guidance_sets) if (len(s) == exactly if exactly else len(s) >= at_least)]
        if not ok:
            wanted = f"exactly {exactly}" if exactly else f"{at_least} or more"
            raise ValidationError(f"the model never saw a part with {wanted} extrusions")
        p = self._guidance_p[ok] / self._guidance_p[ok].sum()
        return list(self._guidance_sets[ok[int(rng.choice(len(ok), p=p))]])

    def _sample_coords(self, guide: torch.Tensor, steps: int, sampler: str, generators: list[torch.Generator],
                       known: torch.Tensor | None = None, mask: torch.Tensor | None = None) -> torch.Tensor:
        def eps(x, t):
            return self.box_denoiser(x.to(self.device), guide.to(self.device), t.to(self.device)).cpu()

        return sample(eps, (guide.shape[0], self.n_max, enc.COORDS), sampler, steps, generators, known, mask)

    def _sample_latents(self, boxes: torch.Tensor, steps: int, sampler: str, generators: list[torch.Generator],
                        known: torch.Tensor | None = None, mask: torch.Tensor | None = None) -> torch.Tensor:
        def eps(x, t):
            return self.sketch_denoiser(x.to(self.device), boxes.to(self.device), t.to(self.device)).cpu()

        scale = float(self.sketch_denoiser.config.latent_scale)
        shape = (boxes.shape[0], self.n_max, 3, 4, 4)
        known = None if known is None else known / scale
        return sample(eps, shape, sampler, steps, generators, known, mask) * scale

    @torch.no_grad()
    def encode_sketches(self, rasters: np.ndarray) -> torch.Tensor:
        """VAE posterior means (K, 3, 4, 4) of boolean rasters (K, 32, 32)."""
        from .models.sketch_vae import encode_mean

        x = torch.as_tensor(np.asarray(rasters, np.float32))[:, None].to(self.device)
        return encode_mean(self.vae, x).cpu()

    @torch.no_grad()
    def decode_sketches(self, latents: torch.Tensor, mode: str) -> list[Sketch | None]:
        """Sketches of latents (K, 3, 4, 4): the nearest training sketch, or the decoded raster
        (None where it is empty)."""
        if mode == "retrieval":
            return [self.retrieval.sketch(int(i)) for i in self.retrieval.nearest(latents)]
        from .models.sketch_vae import decode_raster

        rasters = decode_raster(self.vae, latents.to(self.device)).cpu().numpy()
        return [Sketch(r) if r.any() else None for r in rasters]

    # --- generation ---------------------------------------------------------------------

    def generate(self, count: int, seed: int = 0, steps: int = 25, sampler: str = "pndm",
                 mode: str = "retrieval", guidance: list[tuple[Direction, Op]] | None = None,
                 boxes: list[ExtrusionBox] | None = None, normalization: Normalization | None = None,
                 complete: CADModel | None = None, batch_size: int = 256, start: int = 0,
                 extrusions: int | None = None) -> list[Generated]:
        """Models start .. start+count-1 of `seed`. With `guidance` the number and kinds of
        extrusions are given; with `extrusions` only their number (the kinds are drawn from
        the training parts with that many); with `boxes` (normalized, plus the normalization back to the
        user's units) only sketches are generated; with `complete` the given extrusions are
        kept and more are added. Model i draws its noise from (seed, i) alone."""
        if mode not in MODES:
            raise ValidationError(f"unknown sketch mode {mode!r}; choose retrieval or contour")
        given = boxes if boxes is not None else guidance
        if given is not None and len(given) > self.n_max:
            raise ValidationError(f"{len(given)} extrusions asked for, this model handles at most {self.n_max}")
        if extrusions is not None and not 1 <= extrusions <= self.n_max:
            raise ValidationError(f"{extrusions} extrusions asked for; this model makes 1 to {self.n_max}")
        if complete is not None and len(complete) >= self.n_max:
            raise ValidationError(f"the partial model already has {len(complete)} extrusions (at most {self.n_max})")
        if complete is not None and normalization is None:
            normalization = complete.normalization
        results: list[Generated] = []
        for first in range(start, start + count, batch_size):
            indices = list(range(first, min(first + batch_size, start + count)))
            results += self._batch(indices, seed, steps, sampler, mode, guidance, boxes, normalization, complete,
                                   extrusions)
        return results

    def _items(self, rng: np.random.Generator, guidance, boxes, fixed, extrusions) -> list[tuple[Direction, Op]]:
        """The (direction, op) of each extrusion of one model: given, or drawn from the histogram."""
        if boxes is not None:
            return [(x.direction, x.op) for x in boxes]
        if guidance is not None:
            return list(guidance)
        if not fixed:
            return self._guidance_set(rng, exactly=extrusions)
        items = [(e.box.direction, e.box.op) for e in fixed]
        drawn = self._guidance_set(rng, len(fixed) + 1)  # a whole part with more extrusions
        extra = list(drawn)
        for item in items:
            if item in extra:
                extra.remove(item)
        return items + extra[: len(drawn) - len(fixed)]  # the new ones: at least one

    def _batch(self, indices, seed, steps, sampler, mode, guidance, boxes, normalization, complete, extrusions):
        n = len(indices)
        rngs = [np.random.default_rng([seed, i]) for i in indices]
        generators = [torch.Generator().manual_seed(int(r.integers(2**62))) for r in rngs]
        fixed = [] if complete is None else list(complete.extrusions)
        given = fixed or boxes or []
        sources, guides = [], []
        known_coords = np.zeros((n, self.n_max, enc.COORDS), np.float32)
        known = np.zeros((n, self.n_max), bool)
        for b, rng in enumerate(rngs):
            items = self._items(rng, guidance, boxes, fixed, extrusions)
            source = [int(i) for i in enc.padded_sources(len(items), self.n_max, rng)]
            sources.append(source)
            guides.append([enc.guidance_vector(*items[i]) for i in source])
            for slot, i in enumerate(source):
                if i < len(given):
                    known_coords[b, slot] = enc.box_coords(given[i] if boxes is not None else given[i].box)
                    known[b, slot] = True
        guide = torch.as_tensor(np.asarray(guides, np.float32))
        clock = time.perf_counter()
        if boxes is not None:
            coords = torch.as_tensor(known_coords)
        else:
            mask = torch.as_tensor(known)[..., None] if fixed else None
            coords = self._sample_coords(guide, steps, sampler, generators,
                                         torch.as_tensor(known_coords) if fixed else None, mask)
        clock = self._lap("boxes", clock)
        known_latents = mask = None
        if fixed:
            fixed_latents = self.encode_sketches(np.stack([e.sketch.raster for e in fixed]))
            known_latents = torch.zeros((n, self.n_max, 3, 4, 4))
            for b, source in enumerate(sources):
                for slot, i in enumerate(source):
                    if i < len(fixed):
                        known_latents[b, slot] = fixed_latents[i]
            mask = torch.as_tensor(known)[..., None, None, None]
        latents = self._sample_latents(torch.cat([coords, guide], dim=-1), steps, sampler, generators,
                                       known_latents, mask)
        clock = self._lap("sketches", clock)
        sketches = self.decode_sketches(latents.reshape(-1, 3, 4, 4), mode)
        out = [self._assemble(coords[b].numpy(), guide[b].numpy(), sketches[b * self.n_max:(b + 1) * self.n_max],
                              sources[b], given, normalization, seed, i)
               for b, i in enumerate(indices)]
        self._lap("decode", clock)
        return out

    def _lap(self, stage: str, since: float) -> float:
        now = time.perf_counter()
        self.timings[stage] += now - since
        return now

    def _assemble(self, coords, guide, sketches, source, given, normalization, seed, index) -> Generated:
        """A CADModel from one sampled set. `given` items (whole extrusions when completing, boxes
        when box-conditional) keep their order and values; each sampled item takes the first of
        its slots (the others are padding copies) with a usable box and sketch; two sampled
        items that came out as the same box are one. Sampled items follow, unions first."""
        extrusions = []
        for i, item in enumerate(given):
            if isinstance(item, Extrusion):
                extrusions.append(item)
                continue
            slot = source.index(i)
            if sketches[slot] is None:
                return Generated(None, "empty sketch")
            extrusions.append(Extrusion(item, sketches[slot]))
        chosen = []
        for i in sorted(set(source) - set(range(len(given)))):
            for slot in (s for s, src in enumerate(source) if src == i):
                box = enc.decode_box(coords[slot], guide[slot], MIN_BOX_SIZE)
                if box is not None and sketches[slot] is not None:
                    chosen.append((slot, box))
                    break
        kept = enc.collapse_duplicates(np.array([coords[s] for s, _ in chosen]).reshape(-1, enc.COORDS),
                                       np.array([guide[s] for s, _ in chosen]).reshape(-1, enc.GUIDES),
                                       DUPLICATE_TOLERANCE)
        new = [chosen[k] for k in kept]
        new.sort(key=lambda sb: sb[1].op is Op.SUBTRACT)  # stable: unions first, then cuts
        extrusions += [Extrusion(box, sketches[slot]) for slot, box in new]
        if given and isinstance(given[0], Extrusion) and not new:
            return Generated(None, "nothing added")
        if not extrusions or extrusions[0].box.op is not Op.UNION:
            return Generated(None, "no union box")
        provenance = {"source": "recad.generate", "seed": seed, "index": index}
        return Generated(CADModel(tuple(extrusions), normalization or Normalization(), provenance, f"{index:06d}"))

    # --- interpolation ------------------------------------------------------------------

    def interpolate(self, a: Sketch, b: Sketch, count: int, mode: str = "contour") -> list[Sketch | None]:
        """`count` sketches from a to b along the straight line between their latents."""
        za, zb = self.encode_sketches(np.stack([a.raster, b.raster]))
        ts = torch.linspace(0.0, 1.0, count)[:, None, None, None]
        return self.decode_sketches(za * (1 - ts) + zb * ts, mode)
