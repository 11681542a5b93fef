"""Which stage of a model keeps it from real parts (docs/results.md#where-the-gap-is).

    .venv/bin/python scripts/diagnose_stages.py pieces [--model NAME | --weights DIR] [--count N] [--seed S]
    .venv/bin/python scripts/diagnose_stages.py real-boxes --train DIR --out DIR [--model NAME | --weights DIR] [--count N]
    .venv/bin/python scripts/diagnose_stages.py completion --reference DIR --out DIR [--rotate] [--model NAME | --weights DIR]

`pieces`: the first candidates of N models from noise (no rule, as --allow-pieces), and for
each multi-extrusion part that falls into pieces the first cause that holds: its union boxes
are apart; its union extrusions alone are in pieces (the union sketches do not meet); else
a cut severs it.

`real-boxes`: the sketch stage alone. The boxes of N training parts, drawn as the resample
ceiling draws them (`evaluate.resample_baseline`, same seed), get sketches from the model
(first candidate, no rule), written as *.recad.json to --out for `recad evaluate`. Every
model gets the same boxes and noise, so two models' outputs differ by their sketch stage alone.

`completion`: the box stage where a user lays out the first box. Each part of --reference
with 2 to n_max extrusions (as drawn, or with --rotate under one of the 24 symmetries of
`augment.SYMMETRIES`, drawn per part) goes to --out/reference, and its first extrusion,
completed by the model under the one-piece rule, to --out/completed, for `recad evaluate
--generated OUT/completed --reference OUT/reference`. Real parts come in the orientation their
designer drew them in; --rotate asks whether a model completes them as well in any other.
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from recad_core import defaults

from recad_core.part import recad_json
from recad_core.part.boxes import Op
from recad_core.generation.bundled import installed_folder
from recad_core.generation.judge import Judge
from recad_core.evaluation.evaluate import resample_baseline
from recad_core.part.model import CADModel
from recad_core.options import Conditioning, Sampling
from recad_core.geometry.pieces import piece_count, union_groups
from recad_core.generation.pipeline import RecadPipeline
from recad_core.geometry.solid import build_solid
from recad_core.training.augment import SYMMETRIES, transform_model
from recad_core.training.data import load_training_data


def pieces_cause(model: CADModel) -> str | None:
    """Why a multi-extrusion model is in pieces (None when it is one piece or does not build)."""
    solid = build_solid(model)
    if not solid.valid or piece_count(solid.manifold) == 1:
        return None
    if len(union_groups([e.box for e in model.extrusions])) > 1:
        return "union boxes apart"
    unions = build_solid(replace(model, extrusions=tuple(e for e in model.extrusions if e.box.op is Op.UNION)))
    return "union sketches do not meet" if piece_count(unions.manifold) > 1 else "a cut severs it"


def pieces(pipeline: RecadPipeline, count: int, seed: int) -> None:
    causes, multi = Counter(), 0
    for generated in pipeline.generate(count=count, seed=seed, sampling=Sampling()):
        if generated.model is None or len(generated.model.extrusions) < 2:
            continue
        multi += 1
        cause = pieces_cause(generated.model)
        causes[cause or "one piece (or invalid)"] += 1
    print(f"{multi} multi-extrusion parts of {count}:")
    for cause, n in causes.most_common():
        print(f"  {cause}: {n} ({100 * n / multi:.1f}%)")


def real_boxes(pipeline: RecadPipeline, train: Path, out: Path, count: int, seed: int) -> None:
    models = load_training_data(train, pipeline.n_max).models
    out.mkdir(parents=True, exist_ok=True)
    made = 0
    for i, model in enumerate(resample_baseline(models, count, seed)):
        boxes = tuple(e.box for e in model.extrusions)
        generated = pipeline.generate(count=1, seed=seed, start=i, conditioning=Conditioning(boxes=boxes))[0]
        if generated.model is not None:
            recad_json.save(generated.model, out / f"{i:06d}.recad.json")
            made += 1
    print(f"{made} of {count} written to {out}")


def completion(pipeline: RecadPipeline, reference: Path, out: Path, rotate: bool, seed: int) -> None:
    rng = np.random.default_rng(seed)
    (out / "reference").mkdir(parents=True, exist_ok=True)
    (out / "completed").mkdir(parents=True, exist_ok=True)
    asked = kept = 0
    for path in sorted(reference.glob("*.recad.json")):
        model = recad_json.load(path)
        symmetry = SYMMETRIES[rng.integers(len(SYMMETRIES))]  # one per file, skipped or not
        if not 2 <= len(model) <= pipeline.n_max:
            continue
        if rotate:
            model = transform_model(model, symmetry)
        recad_json.save(model, out / "reference" / path.name)
        given = Conditioning(complete=replace(model, extrusions=model.extrusions[:1]))
        drawn = pipeline.generate(count=1, seed=seed, start=asked, conditioning=given,
                                  judge=Judge.of(Sampling(), given))[0]
        if drawn.verdict.accepted:
            recad_json.save(drawn.candidate.model, out / "completed" / path.name)
            kept += 1
        asked += 1
    print(f"{kept} of {asked} parts completed under the one-piece rule, in {out / 'completed'}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["pieces", "real-boxes", "completion"])
    chosen = p.add_mutually_exclusive_group()
    chosen.add_argument("--model", default=defaults.MODEL, help=f"a bundled model ({defaults.MODEL})")
    chosen.add_argument("--weights", type=Path, help="a pipeline folder instead (e.g. a training run's --out)")
    p.add_argument("--count", type=int, default=400)
    p.add_argument("--seed", type=int, default=defaults.SEED)
    p.add_argument("--train", type=Path, help="real-boxes: the training split")
    p.add_argument("--out", type=Path, help="real-boxes, completion: where the models go")
    p.add_argument("--reference", type=Path, help="completion: the real parts (e.g. the val split)")
    p.add_argument("--rotate", action="store_true", help="completion: each part under a random symmetry")
    args = p.parse_args()
    pipeline = RecadPipeline.from_pretrained(args.weights or installed_folder(args.model))
    if args.what == "pieces":
        pieces(pipeline, args.count, args.seed)
    elif args.what == "completion":
        if args.reference is None or args.out is None:
            p.error("completion needs --reference and --out")
        completion(pipeline, args.reference, args.out, args.rotate, args.seed)
    elif args.train is None or args.out is None:
        p.error("real-boxes needs --train and --out")
    else:
        real_boxes(pipeline, args.train, args.out, args.count, args.seed)


if __name__ == "__main__":
    main()
