"""The bundled models chosen by name: `--model NAME` (or `--weights DIR`, not both) on the
commands that sample, `recad models`, and the terms each model is used under, shown where a
user chooses it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from recad_core.generation import bundled

from recad_core import defaults
from recad_core.cli import main
from recad_core.errors import RecadFileError, ValidationError
from recad_core.generation.pipeline import RecadPipeline
from recad_core.part.recad_json import save

from helpers import box, full_sketch, model_of

SHARED_LICENCE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fusion360_build123d" / "LICENSE.md"
#: One model, two steps, meshes left out: the real bundled model, quickly.
QUICK = ("--count", "1", "--steps", "2", "--box-steps", "2", "--format", "json")


def run(capsys: pytest.CaptureFixture, *argv: str | Path) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, " ".join(captured.err.split())


def assert_usage_error(rc: int, err: str) -> None:
    assert rc == 2 and err.startswith("recad: error: ") and "Traceback" not in err, err


@pytest.fixture
def weights_root(monkeypatch, tmp_path: Path) -> Path:
    """A bundled-weights folder with neither model installed; fusion360 has its real NOTICE."""
    root = tmp_path / "weights"
    for name in bundled.NAMES:
        (root / name).mkdir(parents=True)
    shutil.copy(bundled.WEIGHTS / "fusion360" / bundled.NOTICE_FILE, root / "fusion360")
    monkeypatch.setattr(bundled, "WEIGHTS", root)
    return root


# --- names and folders -----------------------------------------------------------------

def test_each_name_is_its_folder_under_the_bundled_weights_and_the_default_is_installed() -> None:
    assert bundled.NAMES == ("procedural", "fusion360")
    for name in bundled.NAMES:
        assert bundled.model(name).folder == bundled.WEIGHTS / name
    assert defaults.MODEL in bundled.NAMES
    assert bundled.installed_folder(defaults.MODEL) == bundled.WEIGHTS / defaults.MODEL


def test_an_unknown_name_is_an_error_listing_the_names(capsys, tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="procedural, fusion360"):
        bundled.model("deepcad")
    rc, _, err = run(capsys, "generate", "--model", "deepcad", "--out", tmp_path / "out", *QUICK)
    assert_usage_error(rc, err)
    assert "'deepcad'" in err and "procedural" in err and "fusion360" in err
    assert not (tmp_path / "out").exists()


def sampling_commands(tmp_path: Path) -> dict[str, list]:
    """Each command that samples, called so that loading the model is the next thing it does."""
    part = tmp_path / "part.recad.json"
    save(model_of((box(), full_sketch())), part)
    return {"generate": ["generate", "--out", tmp_path / "out", *QUICK],
            "interpolate": ["interpolate", part, part, "--out", tmp_path / "out"],
            "evaluate --generate": ["evaluate", "--generate", "1", "--generate-out", tmp_path / "out",
                                    "--reference", tmp_path]}


@pytest.mark.parametrize("command", ["generate", "interpolate", "evaluate --generate"])
def test_a_model_not_installed_is_an_error_saying_how_to_get_it(capsys, weights_root: Path, tmp_path: Path,
                                                                 command: str) -> None:
    rc, _, err = run(capsys, *sampling_commands(tmp_path)[command], "--model", "fusion360")
    assert_usage_error(rc, err)
    assert f"'fusion360' is not installed (no recad_pipeline.json in {weights_root / 'fusion360'})" in err
    assert "docs/model.md" in err and "--weights DIR" in err


def test_without_a_name_the_default_model_is_loaded_and_its_absence_says_how_to_train(capsys, weights_root: Path,
                                                                                      tmp_path: Path) -> None:
    with pytest.raises(RecadFileError, match=f"'{defaults.MODEL}' is not installed"):
        RecadPipeline.from_pretrained()
    rc, _, err = run(capsys, "generate", "--out", tmp_path / "out", *QUICK)
    assert_usage_error(rc, err)
    assert f"'{defaults.MODEL}' is not installed" in err and "bash scripts/train_bundled.sh" in err


def test_an_installed_model_that_is_incomplete_is_an_error_naming_what_is_missing(capsys, weights_root: Path,
                                                                                 tmp_path: Path) -> None:
    (weights_root / "procedural" / "recad_pipeline.json").write_text("{}")
    rc, _, err = run(capsys, "generate", "--model", "procedural", "--out", tmp_path / "out", *QUICK)
    assert_usage_error(rc, err)
    assert "'procedural' is incomplete" in err and "not a RECAD pipeline index" in err


def test_model_and_weights_are_one_choice(capsys, tmp_path: Path) -> None:
    rc, _, err = run(capsys, "generate", "--model", "procedural", "--weights", tmp_path, "--out", tmp_path / "o",
                     *QUICK)
    assert_usage_error(rc, err)
    assert "--weights" in err and "not allowed with argument --model" in err


@pytest.mark.usefixtures("one_torch_thread")
def test_a_named_model_samples_and_the_summary_records_it(capsys, tmp_path: Path) -> None:
    rc, _, err = run(capsys, "generate", "--model", defaults.MODEL, "--out", tmp_path / "out", *QUICK)
    assert rc == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["options"]["weights"] == f"bundled:{defaults.MODEL}"


# --- the terms, where a user chooses ----------------------------------------------------

def test_the_fusion360_folder_carries_the_dataset_licence_and_a_notice() -> None:
    folder = bundled.WEIGHTS / "fusion360"
    notice = (folder / "NOTICE").read_text()
    first = notice.splitlines()[0]
    assert first.startswith("Non-commercial research only") and "Fusion 360 Gallery Dataset" in first
    assert "https://github.com/AutodeskAILab/Fusion360GalleryDataset" in notice and "Willis" in notice
    assert "Fusion 360 Gallery Dataset License" in (folder / "LICENSE").read_text()
    assert bundled.model("fusion360").licence == first
    assert not (bundled.WEIGHTS / "procedural" / "NOTICE").exists()
    assert "project's licence" in bundled.model("procedural").licence


def test_the_fusion360_licence_is_the_dataset_s_own_text() -> None:
    if not SHARED_LICENCE.is_file():
        pytest.skip(f"the Fusion 360 data's licence is not here ({SHARED_LICENCE}): ../shared is absent")
    assert (bundled.WEIGHTS / "fusion360" / "LICENSE").read_text() == SHARED_LICENCE.read_text()


def test_any_pipeline_folder_s_notice_is_its_first_line(tmp_path: Path) -> None:
    assert bundled.notice(tmp_path) is None
    (tmp_path / "NOTICE").write_text("Research only: derived from someone's parts.\n\nThe long version.\n")
    assert bundled.notice(tmp_path) == "Research only: derived from someone's parts."


def test_the_listing_shows_each_model_installed_or_not_with_its_licence(capsys, weights_root: Path) -> None:
    (weights_root / "procedural" / "recad_pipeline.json").write_text("{}")
    rc, out, _ = run(capsys, "models")
    assert rc == 0
    lines = out.splitlines()
    marks = {name: " (default)" if name == defaults.MODEL else "" for name in ("procedural", "fusion360")}
    assert lines[0] == f"procedural{marks['procedural']}: installed in {weights_root / 'procedural'}"
    absent = f"fusion360{marks['fusion360']}: not installed in {weights_root / 'fusion360'}"
    assert absent in lines
    fusion = lines[lines.index(absent):]
    assert fusion[2] == f"  licence: {(weights_root / 'fusion360' / 'NOTICE').read_text().splitlines()[0]}"
    assert fusion[3].startswith("  to install: ")
    assert lines[-1] == f"default {defaults.MODEL}: {defaults.MODEL_REASON}"


@pytest.mark.parametrize("command", [["generate"], ["interpolate"], ["evaluate"]])
def test_help_names_the_default_why_and_the_fusion360_terms(capsys, command: list[str]) -> None:
    rc, out, _ = run(capsys, *command, "--help")
    text = " ".join(out.split())
    assert rc == 0
    assert f"Default {defaults.MODEL}: {' '.join(defaults.MODEL_REASON.split())}." in text
    assert "fusion360: Non-commercial research only" in text
