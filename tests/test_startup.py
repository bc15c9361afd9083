"""Start-up: ``funnel-mj --help`` and ``list`` import none of the heavy packages.

A subprocess runs the command as ``funnel-mj`` would and then lists ``sys.modules``; the check
is on what gets imported, not on a timing (the start-up times are README "Speed" figures).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("numba", "pyarrow", "rerun", "matplotlib", "scipy", "dask")

_PROBE = """
import json, sys
from funnel_mj.cli import main
try:
    main.main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
else:
    code = 0
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def _modules_after(*args: str) -> tuple[int, set[str], str]:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, *args], capture_output=True, text=True, check=False
    )
    last = out.stdout.strip().splitlines()[-1]
    res = json.loads(last)
    return res["code"], set(res["modules"]), out.stdout


@pytest.mark.parametrize("args", [("--help",), ("list",)])
def test_help_and_list_import_no_heavy_package(args: tuple[str, ...]) -> None:
    code, modules, stdout = _modules_after(*args)
    assert code == 0, stdout
    loaded = sorted(m for m in modules if m.split(".")[0] in HEAVY)
    assert not loaded, f"funnel-mj {' '.join(args)} imported {loaded[:10]}"
    # the probe is live: the command really ran (its output is there)
    assert ("manutec_r3_fc_mimo" if args == ("list",) else "Usage:") in stdout


def test_probe_sees_a_heavy_import(tmp_path: Path) -> None:
    """The check can fail: ``run`` of a scenario does import numba (the compiled loop)."""
    code, modules, stdout = _modules_after(
        "run", "manutec_r3_fc_mimo", "--set", "timing.duration_s=0.01", "--no-record",
        "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert code == 0, stdout
    assert "numba" in modules
