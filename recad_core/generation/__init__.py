"""The model and generation with it: the networks' arrays (`encoding`), the networks behind
one interface (`backend`) as torch modules (`networks/`) or ONNX Runtime sessions
(`onnx_networks`), noise and sampling (`diffusion`), the retrieval database (`retrieval`), the
bundled models by name (`bundled`), pulling and holding parts together (`connect`),
`RecadPipeline` (`pipeline`), which loads them all and runs one generate call, and sketch
interpolation with it (`interpolation`).

May import: the base modules, `options`, `part` and `geometry`. Never `data`, `training`,
`evaluation`, `batch` or `commands`. torch is imported only by the modules that run the
networks, so this package's own import stays light.
"""
