"""Which references make up MMD: each generated set's MMD over all references, over those
that are one piece and over those in pieces (docs/results.md#where-the-gap-is).

    .venv/bin/python scripts/mmd_by_reference.py --reference data/fusion360/test DIR [DIR ...]

MMD is a mean over references of the distance to the nearest generated part, so a few
references that no generated part comes near weigh on it: with the one-piece rule, the
references that are themselves in pieces. Every valid part of each set, one draw of surface
samples (`--seed`), the same search as `recad evaluate`.
"""

from __future__ import annotations

import argparse

import numpy as np

from recad_core import defaults
from recad_core.evaluation.evaluate import Clouds, Protocol, load_set, nearest_matches, sample_clouds


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("generated", nargs="+", help="folders of generated *.recad.json files")
    p.add_argument("--reference", required=True, help="a folder of reference *.recad.json or mesh files")
    p.add_argument("--points", type=int, default=defaults.EVAL_POINTS)
    p.add_argument("--seed", type=int, default=defaults.SEED)
    args = p.parse_args()
    protocol = Protocol(points=args.points, seed=args.seed)

    def clouds(meshes) -> Clouds:
        return Clouds(sample_clouds(meshes, protocol.points, protocol.seed, protocol.center), protocol.device)

    reference = load_set(args.reference)
    in_pieces = np.array(reference.pieces) > 1
    refs = clouds(reference.meshes)
    print(f"{args.reference}: {len(in_pieces)} valid references, {int(in_pieces.sum())} in pieces")
    for folder in args.generated:
        generated = load_set(folder)
        nearest = 100 * np.asarray(nearest_matches(clouds(generated.meshes), refs).col_min)
        print(f"{folder} ({generated.valid} valid): MMD x100 {nearest.mean():.3f}; one-piece references "
              f"{nearest[~in_pieces].mean():.3f}; references in pieces {nearest[in_pieces].mean():.3f}, "
              f"{100 * nearest[in_pieces].sum() / nearest.sum():.1f}% of the sum")


if __name__ == "__main__":
    main()
