"""Ctrl-C / SIGTERM on real runs: exit 130, no ``.tmp``, no abort, only complete files.

Each case starts ``funnel-mj`` in a subprocess and signals it while it simulates or at several
points of its write phase (found by watching the output folder appear). Before the fix an
interrupted run exited 1 ("Aborted!"), left folders without ``summary.json`` and sometimes
``.recording.rrd.<id>.tmp``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

ROOT = Path(__file__).parents[1]
CLI = [sys.executable, "-c", "from funnel_mj.cli import main; main()"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
COMPLETE = {"manifest.json", "recording.rrd", "scenario.toml", "summary.json", "traces.parquet"}


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*CLI, *args], cwd=cwd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _check_folder(out: Path) -> None:
    """Nothing, or only complete valid files; never a temporary."""
    if not out.exists():
        return
    names = {p.name for p in out.iterdir()}
    assert not [n for n in names if n.endswith(".tmp")], names
    assert names in (set(), COMPLETE), names  # summary.json is written last
    if names:
        json.loads((out / "summary.json").read_text())
        json.loads((out / "manifest.json").read_text())
        assert pq.read_table(out / "traces.parquet").num_rows > 0
        assert (out / "recording.rrd").stat().st_size > 0


# the write phase of this run takes ~0.5–1 s here; delays from the folder's appearance
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay_s", [0.0, 0.15, 0.4])
def test_interrupt_during_write_phase(sig: int, delay_s: float, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _start(["run", "manutec_r3_fc_mimo", "--set", "timing.duration_s=1.0",
                   "--out", str(out)], tmp_path)  # fmt: skip
    deadline = time.monotonic() + 120
    while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    time.sleep(delay_s)
    alive = proc.poll() is None
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=120)
    assert "terminate called" not in err and "Traceback" not in err, err
    assert alive or delay_s > 0, "the write phase was over before the first signal"
    if delay_s == 0.0:  # the folder has just appeared: the signal lands in the write phase
        assert proc.returncode == 130, err
    elif proc.returncode != 130:  # the signal came after the run had finished: its own code
        assert proc.returncode in (0, 1) and "wrote" in stdout, (proc.returncode, err)
    _check_folder(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nothing outside --out
    if proc.returncode == 130:  # the message says what the folder holds
        complete = out.exists() and any(out.iterdir())
        said = f"interrupted after the run: {out}/ is complete" in err
        assert said == complete, (complete, err)
        assert complete or f"interrupted: nothing written to {out}/" in err, err


def _wait_for(proc: subprocess.Popen[str], text: str, timeout_s: float = 120.0) -> list[str]:
    """Read stderr in a thread until ``text`` (a progress bar) shows; returns the live buffer."""
    buf: list[str] = []

    def pump() -> None:
        assert proc.stderr is not None
        while ch := proc.stderr.read(1):
            buf.append(ch)

    threading.Thread(target=pump, daemon=True).start()
    deadline = time.monotonic() + timeout_s
    while text not in "".join(buf) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    return buf


@pytest.mark.parametrize("command", ["run", "compare", "sweep"])
def test_interrupt_while_simulating_exits_130_and_writes_nothing(
    command: str, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    long = tmp_path / "long.toml"  # compare has no --set: a 300 s copy of two_mass_fc
    long.write_text(
        (ROOT / "scenarios" / "two_mass_fc.toml")
        .read_text()
        .replace("duration_s = 3.0", "duration_s = 300.0\ncontrol_every = 5")
    )
    args = {
        "run": ["run", str(long), "--no-record", "--out", str(out)],
        "compare": ["compare", str(long), "two_mass_lq", "--allow-differences"],
        "sweep": ["sweep", "two_mass_fc", "--n", "4000", "--chunk", "4000", "--out", str(out)],
    }[command]
    proc = _start(args, tmp_path)
    buf = _wait_for(proc, "%|")  # the progress bar: simulating
    time.sleep(0.5)
    assert proc.poll() is None, "".join(buf)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    time.sleep(0.1)
    err = "".join(buf)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "terminate called" not in err, err
    if command == "run":
        assert not out.exists()
    if command == "sweep":  # at most the resumable manifest: no chunk, no temporary
        names = {p.name for p in out.rglob("*") if p.is_file()}
        assert names <= {"sweep.json"}, names


def test_a_signal_after_the_folder_is_complete_says_it_is_complete(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C while the run table prints (the folder is written): exit 130 and a message that the
    folder is complete, not a bare "interrupted" or "nothing written"."""
    from click.testing import CliRunner

    from funnel_mj.cli import main, runs

    def interrupted_table(summ: object) -> str:
        raise KeyboardInterrupt  # what the signal handler raises at this point

    monkeypatch.setattr(runs, "_table", interrupted_table)
    out = tmp_path / "run"
    args = ["run", "manutec_r3_fc_mimo", "--set", "timing.duration_s=0.05", "--no-record"]
    res = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert res.exit_code == 130, res.output
    assert f"interrupted after the run: {out}/ is complete" in res.output, res.output
    assert (out / "summary.json").exists()
