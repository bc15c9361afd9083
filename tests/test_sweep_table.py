"""``funnel-mj sweep-table``: rows from finished sweeps, failure causes that add up."""

from __future__ import annotations

from pathlib import Path

import pytest

from funnel_mj.errors import FunnelMjError
from funnel_mj.sweeps.run import make_plan, run_sweep
from funnel_mj.sweeps.table import format_rows, pass_by_bins, sweep_row

VARY = ["payload_mass_kg=uniform(12,15)", "payload_offset_m=ball(0.3)", "friction_scale=3.0"]


def test_rows_of_a_saturating_sweep(tmp_path: Path) -> None:
    rows = []
    for name in ("manutec_r3_fc_sat", "manutec_r3_fc_mimo"):
        out = tmp_path / name
        run_sweep(make_plan(name, 6, VARY, seed=1), out)
        rows.append(sweep_row(out))
    sat, plain = rows
    for r in rows:  # every plant is counted once: passed or one failure cause
        fails = r["failed_at_limit"] + r["failed_below_limit"] + r["failed_diverged"]
        assert r["passed"] + fails == r["n"] == 6
    # heavy payloads at ×3 friction: both leave the customer funnel, and the rows say so; for the
    # plain FC its own funnel is the customer funnel
    assert sat["customer_left"] > 0 and plain["customer_left"] == plain["funnel_left"] > 0
    assert "manutec_r3_fc_sat" in format_rows(rows)
    bins = pass_by_bins(tmp_path / "manutec_r3_fc_sat", "payload_mass_kg", [12.0, 13.5, 15.0])
    assert sum(n for n, _ in bins) == 6  # every plant in one bin (12–15 kg drawn)
    assert sum(n * rate for n, rate in bins if n) == pytest.approx(sat["passed"])


def test_not_a_sweep_folder(tmp_path: Path) -> None:
    with pytest.raises(FunnelMjError, match="no finished sweep"):
        sweep_row(tmp_path)


def test_a_servo_sweep_is_one_line_and_json_bins_are_one_document(tmp_path: Path) -> None:
    import json

    from click.testing import CliRunner

    from funnel_mj.cli import main

    servo = tmp_path / "servo"
    run_sweep(make_plan("two_mass_fc", 2, [], overrides=["timing.duration_s=0.2"]), servo)
    res = CliRunner().invoke(main, ["sweep-table", str(servo)])
    assert res.exit_code == 2  # not a traceback: the command compares arm sweeps
    assert "is a two-mass servo sweep (two_mass_fc); sweep-table compares arm sweeps" in res.output
    arm = tmp_path / "arm"
    run_sweep(
        make_plan("manutec_r3_fc_mimo", 2, VARY[:1], overrides=["timing.duration_s=0.2"]), arm
    )
    res = CliRunner().invoke(
        main, ["sweep-table", str(arm), "--json", "--bins", "payload_mass_kg=12,15"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)  # one JSON document, no Markdown after it
    assert doc["rows"][0]["n"] == 2 and doc["bins"][0]["plants"] == 2
