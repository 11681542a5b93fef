"""The batch runners behind the commands, side by side: `generate` (recad generate, its
shards and recad merge-shards), `ray_run` (recad generate --ray: the same run's batches
sampled on Ray actors, the files still written by `generate`), `mesh` (recad mesh) and
`interpolate` (recad interpolate). Each writes files atomically, counts what it could not
make by the reason `validity.check_part` gives, and returns (and writes) a summary; none of
them imports argparse.

May import: everything in recad_core below the commands (`part`, `geometry`, `data`,
`generation`, `options` and the base modules). Never `commands`, `training` or `evaluation`.
"""
