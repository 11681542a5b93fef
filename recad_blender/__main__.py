"""`python -m recad_blender generate ...` (run from the repository root): the batch command
for machines with the bpy module but no Blender binary. It enables this source tree as a
development extension (the way Blender loads an extension from a local repository) and calls
the same handler `blender --command recad` dispatches to."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

REPO_MODULE = "recad_source"


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory(prefix="recad-blender-") as scratch:
        # Blender's user folders (config, extension repositories) stay out of ~/.config
        os.environ.setdefault("BLENDER_USER_RESOURCES", str(Path(scratch) / "user"))
        import bpy  # first: Blender's own modules (addon_utils) become importable with it
        import addon_utils

        repo = Path(scratch) / "repo"
        repo.mkdir()
        (repo / "recad").symlink_to(Path(__file__).resolve().parent.parent, target_is_directory=True)
        bpy.context.preferences.extensions.repos.new(name=REPO_MODULE, module=REPO_MODULE,
                                                     custom_directory=str(repo), source="USER")
        errors: list[BaseException] = []
        module = addon_utils.enable(f"bl_ext.{REPO_MODULE}.recad", default_set=True, handle_error=errors.append)
        if module is None:
            print(f"error: the RECAD extension did not enable: {errors[0] if errors else 'unknown reason'}",
                  file=sys.stderr)
            return 1
        return module.cli_main(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
