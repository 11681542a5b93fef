"""Timings of the Blender extension with the bpy module (the numbers in the README):

- register(): enabling the installed extension in a fresh process (cold imports), median of N;
- recad.generate_from_boxes on the 5-box table layout (examples/table_boxes.json): the first call (loads the model) and
  the median of warm calls;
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


def child_generate(runs: int) -> dict:
    import bpy
    import addon_utils  # importable once bpy is

    addon_utils.enable(PKG, default_set=True)
    sys.modules[PKG].recad_blender.command.add_boxes_from_json(bpy.context, ROOT / "examples" / "table_boxes.json")
    times = []
    for _ in range(runs + 1):
        clock = time.perf_counter()
        assert bpy.ops.recad.generate_from_boxes() == {"FINISHED"}
        times.append(time.perf_counter() - clock)
    return {"first_call_s": times[0], "warm_median_s": statistics.median(times[1:])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--child", choices=("register", "generate"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        out = child_register() if args.child == "register" else child_generate(args.runs)
        print(json.dumps(out))
        return 0
    sys.path.insert(0, str(ROOT / "scripts"))
    from build_extension import build

    user = tempfile.mkdtemp(prefix="recad-bench-")
    env = {**os.environ, "BLENDER_USER_RESOURCES": user}
    zip_path = build(Path(user) / "dist", wheels=False)
    install = ("import bpy; bpy.ops.extensions.package_install_files(filepath=%r, repo='user_default', "
               "enable_on_install=False)" % str(zip_path))
    subprocess.run([sys.executable, "-c", install], env=env, check=True, capture_output=True)

    def child(kind: str) -> dict:
        done = subprocess.run([sys.executable, __file__, "--child", kind, "--runs", str(args.runs)], env=env,
                              capture_output=True, text=True, check=True)
        return json.loads(done.stdout.strip().splitlines()[-1])

    registers = [child("register") for _ in range(args.runs)]
    generate = child("generate")
    result = {"register_median_s": statistics.median(r["register_s"] for r in registers),
              "register_imports_torch": any(r["torch_imported"] for r in registers),
              "generate_from_boxes_first_s": generate["first_call_s"],
              "generate_from_boxes_warm_median_s": generate["warm_median_s"],
              "zip_nowheels_mib": zip_path.stat().st_size / 2**20, "cpus": os.cpu_count()}
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
