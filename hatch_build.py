"""Build hook: the source checkout's git commit, recorded in the wheel (``_build_commit.txt``).

``pip install .`` copies the package into site-packages, away from the checkout's ``.git``; the run
manifest (:func:`funnel_mj.outputs.run_folder.git_commit`) then reads the commit recorded here. A build from
an sdist or a folder without git records nothing and the manifest says ``"unknown"``.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


def _git(root: str, *args: str) -> str:
    try:
        out = subprocess.run(
            ["git", "-C", root, *args], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


class CustomBuildHook(BuildHookInterface):  # type: ignore[type-arg]
    """Adds ``funnel_mj/_build_commit.txt`` (``<sha>`` or ``<sha>-dirty``) to the wheel."""

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        commit = _git(self.root, "rev-parse", "HEAD")
        if len(commit) != 40:
            return
        if _git(self.root, "status", "--porcelain", "--untracked-files=no"):
            commit += "-dirty"
        folder = Path(tempfile.mkdtemp(prefix="funnel_mj-build-"))
        (folder / "_build_commit.txt").write_text(commit + "\n")
        build_data["force_include"][str(folder / "_build_commit.txt")] = (
            "funnel_mj/_build_commit.txt"
        )
