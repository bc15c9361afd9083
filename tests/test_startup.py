"""Start-up: ``funnel-mj --help`` and ``list`` import none of the heavy packages.

A subprocess runs the command as ``funnel-mj`` would and then lists ``sys.modules``; the check
is on what gets imported, not on a timing (the start-up times are README "Speed" figures).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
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


def test_a_run_compiles_only_its_own_law_and_a_second_process_loads_it(tmp_path: Path) -> None:
    """A P-PI run in a fresh numba cache compiles (and caches) no other law's sample kernel; a
    second process on that cache compiles nothing (numba's cache log reports no save)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), NUMBA_DEBUG_CACHE="1")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    cmd = [
        sys.executable, "-c", _PROBE, "run", "manutec_r3_ppi", "--set", "timing.duration_s=0.01",
        "--no-record", "--out", str(tmp_path / "run"),
    ]  # fmt: skip
    first = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
    assert json.loads(first.stdout.strip().splitlines()[-1])["code"] == 0, first.stderr[-2000:]
    cached = sorted(p.name for p in (tmp_path / "numba").rglob("*.nbi"))
    # the check is live: P-PI's step and the axis plants' hooks are there
    assert any("baseline_step._ppi" in n for n in cached), cached
    assert any("axis_kind._measure" in n for n in cached), cached
    others = (
        "funnel_step._fc", "erc_step._erc", "lqi", "baseline_step._pid", "servo_kind._",
        "state_kind._",
    )  # fmt: skip
    assert not [n for n in cached if any(o in n for o in others)], cached
    second = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
    log = second.stdout + second.stderr
    assert "data loaded" in log and "run_steps" in log, log[-2000:]
    assert "data saved" not in log, [ln for ln in log.splitlines() if "saved" in ln]
