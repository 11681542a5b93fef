"""Timings of the Blender extension with the bpy module (the numbers in docs/blender.md), each run
with one thread (OMP_NUM_THREADS=1):

- register(): enabling the installed extension in a fresh process (cold imports), median of N;
- recad.generate_from_boxes on the 5-box table layout (examples/table_boxes.json), with each
  backend in its own fresh process: the cold first generation (enabling the extension, then the
  first call, which loads the model: ONNX Runtime's sessions, or torch's import and modules),
  the first call alone, and the median of warm calls;
- recad.edit_sketch (canvas, image at the paint resolution, Texture Paint) and
  recad.apply_sketch_edit (contours of a painted disc, the extrusion and the result rebuilt and
  checked) on the table top: warm (after one untimed round), median of N rounds, 1 thread;
- the size of the zip without wheels (the full zip's size is printed by the build).

    .venv/bin/python scripts/bench_blender.py [--runs 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PKG = "bl_ext.user_default.recad"


def child_register() -> dict:
    import bpy
    import addon_utils  # importable once bpy is

    clock = time.perf_counter()
    addon_utils.enable(PKG, default_set=True)
    seconds = time.perf_counter() - clock
    assert PKG in bpy.context.preferences.addons
    return {"register_s": seconds, "torch_imported": "torch" in sys.modules}


def child_generate(runs: int, backend: str) -> dict:
    import bpy
    import addon_utils  # importable once bpy is

    layout = ROOT / "examples" / "table_boxes.json"
    clock = time.perf_counter()
    addon_utils.enable(PKG, default_set=True)
    enabled = time.perf_counter() - clock
    bpy.context.preferences.addons[PKG].preferences.backend = backend.upper()
    sys.modules[PKG].recad_blender.command.add_boxes_from_json(bpy.context, layout)
    times = []
    for _ in range(runs + 1):
        clock = time.perf_counter()
        assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
        times.append(time.perf_counter() - clock)
    return {"cold_s": enabled + times[0], "first_call_s": times[0], "warm_median_s": statistics.median(times[1:]),
            "torch_imported": "torch" in sys.modules}


def child_sketch(runs: int) -> dict:
    import bpy
    import addon_utils  # importable once bpy is
    import cv2
    import numpy as np

    cv2.setNumThreads(1)
    addon_utils.enable(PKG, default_set=True)
    sys.modules[PKG].recad_blender.command.add_boxes_from_json(bpy.context, ROOT / "examples" / "table_boxes.json")
    assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
    result = next(o for o in bpy.data.objects if o.recad.role == "RESULT")
    top = next(c for c in result.children if c.recad.order == 0)
    edit, apply = [], []
    for k in range(runs + 1):
        clock = time.perf_counter()
        assert bpy.ops.recad.edit_sketch(extrusion=top.name) == {"FINISHED"}
        edit.append(time.perf_counter() - clock)
        image = top.recad.sketch
        w, h = image.size
        yy, xx = np.mgrid[0:h, 0:w]
        px = np.ones((h, w, 4), np.float32)
        px[(xx - w * (0.3 + 0.08 * k)) ** 2 + (yy - h / 2) ** 2 < (0.1 * w) ** 2, :3] = 0.0  # a hole, moved each round
        image.pixels.foreach_set(px.ravel())
        clock = time.perf_counter()
        assert bpy.ops.recad.apply_sketch_edit() == {"FINISHED"}
        apply.append(time.perf_counter() - clock)
        assert bpy.ops.recad.finish_sketch_edit() == {"FINISHED"}
    return {"edit_sketch_warm_median_s": statistics.median(edit[1:]),
            "apply_sketch_edit_warm_median_s": statistics.median(apply[1:]), "image": [w, h]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--backends", nargs="+", default=["onnx", "torch"], choices=["onnx", "torch"],
                        help="the backends whose generation is timed (default both)")
    parser.add_argument("--child", choices=sorted(CHILDREN), help=argparse.SUPPRESS)
    parser.add_argument("--backend", default="onnx", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(CHILDREN[args.child](args)))
        return 0
    sys.path.insert(0, str(ROOT / "scripts"))
    from build_extension import build

    user = tempfile.mkdtemp(prefix="recad-bench-")
    env = {**os.environ, "BLENDER_USER_RESOURCES": user, "OMP_NUM_THREADS": "1"}
    zip_path = build(Path(user) / "dist", wheels=False)
    install = ("import bpy; bpy.ops.extensions.package_install_files(filepath=%r, repo='user_default', "
               "enable_on_install=False)" % str(zip_path))
    subprocess.run([sys.executable, "-c", install], env=env, check=True, capture_output=True)

    def child(kind: str, backend: str = "onnx") -> dict:
        done = subprocess.run([sys.executable, __file__, "--child", kind, "--runs", str(args.runs), "--backend",
                               backend], env=env, capture_output=True, text=True, check=True)
        return json.loads(done.stdout.strip().splitlines()[-1])

    registers = [child("register") for _ in range(args.runs)]
    generate = {backend: child("generate", backend) for backend in args.backends}
    sketch = child("sketch")
    result = {"register_median_s": statistics.median(r["register_s"] for r in registers),
              "register_imports_torch": any(r["torch_imported"] for r in registers),
              "generate_from_boxes": generate,
              "edit_sketch_warm_median_s": sketch["edit_sketch_warm_median_s"],
              "apply_sketch_edit_warm_median_s": sketch["apply_sketch_edit_warm_median_s"],
              "sketch_image_px": sketch["image"],
              "zip_nowheels_mib": zip_path.stat().st_size / 2**20, "cpus": os.cpu_count()}
    print(json.dumps(result, indent=2))
    return 0


CHILDREN = {"register": lambda args: child_register(), "generate": lambda args: child_generate(args.runs, args.backend),
            "sketch": lambda args: child_sketch(args.runs)}

if __name__ == "__main__":
    sys.exit(main())
