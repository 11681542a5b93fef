"""Python 3.13, the Python of Blender 5.1 and later, which this machine's Debian 12 lacks: in
a Debian 13 root (scripts/debian13.sh) the extension's headless tests and the core's tests pass
on bpy 5.3.1 and numpy 2, and a real `blender` executable (Debian's 4.3.2, on Python 3.13)
installs the Linux zip, with its cp313 wheels, and runs the batch command. The root is made on
first use (about four minutes, about 5 GB outside the repository) and reused; where the machine
cannot make it (not root, no apt, no network) these tests skip."""

from __future__ import annotations

import json
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh

pytestmark = [pytest.mark.slow, pytest.mark.network]

ROOT = Path(__file__).resolve().parents[1]
#: scripts/debian13.sh's exit status where this machine cannot make the root.
CANNOT = 77
#: What the root's pytest leaves out: the zip builds and the base install (they test what is
#: built and installed for 3.11, with the wheels they download), and this module. The tests
#: marked slow stay out too (a minute more for the same code at a larger scale).
NOT_IN_ROOT = ("test_extension_build.py", "test_base_install.py", "test_python313.py")
#: The extension's headless tests, none of which may skip there.
EXTENSION_TESTS = ("test_blender_batch", "test_blender_canvas", "test_blender_conventions", "test_blender_extension",
                   "test_blender_operators", "test_step_blender")
TABLE_SIZE = [120.0, 80.0, 75.0]  # examples/table_boxes.json, in centimetres


def in_root(script: str, out: Path, timeout: float = 1800) -> subprocess.CompletedProcess:
    """`script` run by bash in the root, in the repository, with `out` at /out."""
    return subprocess.run(["bash", str(ROOT / "scripts" / "debian13.sh"), "bash", "-euo", "pipefail", "-c", script],
                          env={**os.environ, "RECAD_DEBIAN13_OUT": str(out)}, capture_output=True, text=True,
                          timeout=timeout)


def ok(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 0, f"exit {done.returncode}\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    """/out in the root: the root made or reused, skipped where this machine cannot."""
    out = tmp_path_factory.mktemp("python313")
    done = in_root("true", out)
    if done.returncode == CANNOT:
        pytest.skip(done.stderr.strip().splitlines()[-1])
    ok(done)
    return out


def host(path: str, out: Path) -> Path:
    """A path the root's commands wrote under /out, on this machine."""
    return out / Path(path).relative_to("/out")


def test_the_root_has_python_313_bpy_5_3_numpy_2_and_a_blender_on_python_313_with_numpy_2(out):
    venv = ok(in_root("/opt/v313/bin/python -c 'import sys, bpy, numpy; "
                      "print(*sys.version_info[:2], bpy.app.version_string, numpy.__version__)'", out)).split()
    assert venv[:3] == ["3", "13", "5.3.1"] and venv[3].startswith("2.")
    real = ok(in_root("blender --background --python-exit-code 1 --python-expr 'import sys, numpy; "
                      "print(\"python\", *sys.version_info[:2], \"numpy\", numpy.__version__)'", out))
    assert "Blender 4.3" in real and "python 3 13 numpy 2." in real


def test_the_extension_and_core_tests_pass_on_python_313(out):
    ignore = " ".join(f"--ignore=tests/{name}" for name in NOT_IN_ROOT)
    done = in_root(f"/opt/v313/bin/python -m pytest -q -p no:cacheprovider -m 'not slow' --junitxml=/out/junit.xml "
                   f"{ignore} tests", out)
    assert (out / "junit.xml").is_file(), f"exit {done.returncode}\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}"
    suite = ET.parse(out / "junit.xml").getroot().find("testsuite")
    counts = {key: int(suite.get(key)) for key in ("tests", "failures", "errors", "skipped")}
    assert (done.returncode, counts["failures"], counts["errors"]) == (0, 0, 0), done.stdout[-6000:]
    assert counts["tests"] - counts["skipped"] > 900
    extension = [case for case in suite.iter("testcase")  # tests.<module>; a skipped module's is empty
                 if case.get("classname").rpartition(".")[2] in EXTENSION_TESTS]
    assert len(extension) > 40 and not [c.get("name") for c in extension if c.find("skipped") is not None]


#: The zip a user downloads for Linux (cp311 and cp313 wheels), installed by Blender's own
#: command; Blender installs the wheels of its Python. numpy is Blender's own (Debian's package).
INSTALL = """
export BLENDER_USER_RESOURCES=/out/user
/opt/v313/bin/python scripts/build_extension.py --platform linux-x64 --out /out/dist
blender --background --command extension install-file -r user_default -e /out/dist/*.zip
"""


@pytest.fixture(scope="module")
def blender(out):
    """Runs a script in the root whose `blender` has the extension installed and enabled."""
    ok(in_root(INSTALL, out))
    return lambda script: ok(in_root(f"export BLENDER_USER_RESOURCES=/out/user\n{script}", out))


def test_the_real_blender_installs_the_zip_s_cp313_wheels(blender, out):
    installed = out / "user" / "extensions" / ".local" / "lib" / "python3.13" / "site-packages"
    assert list((installed / "onnxruntime" / "capi").glob("*.cpython-313-x86_64-linux-gnu.so"))
    assert list(installed.glob("manifold3d.cpython-313-*.so"))


def valid_tables(summary: dict, out: Path) -> None:
    """Each file is one watertight piece as large as the table's boxes."""
    for name in summary["files"]:
        mesh = trimesh.load(host(name, out), force="mesh")
        mesh.merge_vertices()
        assert mesh.is_watertight and mesh.body_count == 1, name
        np.testing.assert_allclose(mesh.extents, TABLE_SIZE, atol=0.5)


def test_a_real_blender_fills_the_boxes_of_a_json_layout(blender, out):
    blender("blender --background --command recad generate --boxes examples/table_boxes.json --count 4 "
            "--out /out/tables")
    summary = json.loads((out / "tables" / "summary.json").read_text())
    assert summary["made"] == 4 and summary["from_boxes"] and len(summary["files"]) == 4
    valid_tables(summary, out)
    assert host(summary["blend"], out).read_bytes().startswith(b"BLENDER")
    assert host(summary["preview"], out).stat().st_size > 0


#: A layout made with the box operator, as a user does it in the viewport, and saved.
LAYOUT = """
import json, bpy
for box in json.load(open("examples/table_boxes.json")):
    centre = [(a + b) / 2 for a, b in zip(box["min"], box["max"])]
    size = [b - a for a, b in zip(box["min"], box["max"])]
    assert bpy.ops.recad.add_extrusion_box(location=centre, size=size, direction=box["direction"].upper(),
                                           op=box["op"].upper()) == {"FINISHED"}
bpy.ops.wm.save_as_mainfile(filepath="/out/layout.blend")
"""


def test_a_real_blender_fills_the_boxes_of_a_saved_layout_made_with_its_operator(blender, out):
    (out / "layout.py").write_text(LAYOUT)
    blender("blender --background --python-exit-code 1 --python /out/layout.py\n"
            "blender --background /out/layout.blend --command recad generate --from-boxes --count 2 --no-preview "
            "--out /out/layout")
    summary = json.loads((out / "layout" / "summary.json").read_text())
    assert summary["made"] == 2 and summary["from_boxes"] and summary["preview"] is None
    valid_tables(summary, out)
    assert (out / "layout" / "results.blend").read_bytes().startswith(b"BLENDER")
