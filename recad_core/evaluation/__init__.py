"""Evaluation and benchmarks: the metric maths (`metrics`), the protocol behind
`recad evaluate` (`evaluate`) and every benchmark behind `recad bench` (`bench`).

May import: the base modules, `options`, `part`, `geometry`, `data` and `generation`.
Never `batch` or `commands`.
"""
