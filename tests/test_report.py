"""Report figures from run folders, and the Parquet round trip they read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from PIL import Image

from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs.columnar import traces_from_parquet, write_traces_parquet
from funnel_mj.outputs.report import LAYOUT_KEY, write_report
from funnel_mj.outputs.traces import Traces

JOINTS = [f"q{i}" for i in range(1, 7)]


def arm_run(mimo: bool, n: int = 400) -> Traces:
    """A decaying tracking error inside an exponential funnel, 6 joints."""
    t = np.arange(n) * 5e-3
    ref = np.sin(t[:, None] + np.arange(6))
    e = 0.2 * np.exp(-3 * t)[:, None] * np.cos(5 * t[:, None] + np.arange(6))
    psi = (0.5 * np.exp(-2 * t) + 0.02)[:, None]
    bound = ["psi"] if mimo else JOINTS
    layout = {
        **{f"tracking/{s}": JOINTS for s in ("reference", "position_motor", "position_link")},
        **{f"tracking/{s}": JOINTS for s in ("error_motor", "error_link")},
        "funnel/error": JOINTS,
        "funnel/boundary_upper": bound,
        "funnel/boundary_lower": bound,
        "funnel/gain": ["k"] if mimo else JOINTS,
    }
    tr = Traces.allocate(n, layout)
    tr.time[:], tr.step[:] = t, 5 * np.arange(n)
    b = psi if mimo else np.repeat(psi, 6, 1)
    for name, value in {
        "tracking/reference": ref,
        "tracking/position_motor": ref - e,
        "tracking/position_link": ref - 1.1 * e,
        "tracking/error_motor": e,
        "tracking/error_link": 1.1 * e,
        "funnel/error": e,
        "funnel/boundary_upper": b,
        "funnel/boundary_lower": -b,
        "funnel/gain": 1.0
        / (b - (np.linalg.norm(e, axis=1, keepdims=True) if mimo else np.abs(e))),
    }.items():
        tr.signals[name][:] = value
    return tr


def servo_run(controller: str, n: int = 300) -> Traces:
    t = np.arange(n) * 1e-3
    ref = np.where(t > 0.05, 10.0, 0.0)
    lag = {"FC": 0.02, "ERC": 0.01, "LQ": 0.04}[controller]
    load = ref * (1 - np.exp(-np.maximum(t - 0.05, 0) / lag))
    layout: dict[str, list[str]] = {
        f"servo/{s}": ["w"] for s in ("reference", "speed_load", "speed_motor", "twist")
    }
    layout["input/saturated"] = ["u"]
    layout["servo/load_torque"] = ["m"]
    if controller != "LQ":
        layout |= {f"funnel/{s}": ["e"] for s in ("error", "boundary_upper", "boundary_lower")}
    if controller == "ERC":
        layout |= {"funnel/error_reference": ["e"], "funnel/psi": ["e"]}
    tr = Traces.allocate(n, layout)
    tr.time[:], tr.step[:] = t, np.arange(n)
    for name, arr in tr.signals.items():
        arr[:, 0] = {"servo/reference": ref, "servo/speed_load": load}.get(name, ref - load)
    tr.signals["servo/load_torque"][:, 0] = np.where(t >= 0.15, 5.0, 0.0)  # a load step
    if "funnel/boundary_upper" in tr:
        tr.signals["funnel/boundary_upper"][:, 0] = 12 * np.exp(-20 * t) + 0.5
        tr.signals["funnel/boundary_lower"][:, 0] = -tr.signals["funnel/boundary_upper"][:, 0]
    return tr


def run_folder(root: Path, name: str, traces: Traces, summary: dict[str, object]) -> Path:
    folder = root / name
    write_traces_parquet(traces, folder / "traces.parquet")
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def layout_of(png: Path) -> dict[str, object]:
    """The layout JSON the report stores in the PNG's text chunk."""
    with Image.open(png) as im:
        assert im.format == "PNG" and im.width > 100 and im.height > 100
        return dict(json.loads(im.info[LAYOUT_KEY]))


@pytest.fixture
def arm_pair(tmp_path: Path) -> list[Path]:
    funnel = {"mu_rad": np.deg2rad(0.5)}
    return [
        run_folder(tmp_path, "mimo", arm_run(True), {
            "scenario": "arm_fc", "kind": "arm", "controller": "FC MIMO", "funnel": funnel}),
        run_folder(tmp_path, "siso", arm_run(False), {
            "scenario": "arm_fc", "kind": "arm", "controller": "FC SISO", "funnel": funnel}),
    ]  # fmt: skip


@pytest.fixture
def servo_trio(tmp_path: Path) -> list[Path]:
    return [
        run_folder(
            tmp_path, c, servo_run(c), {"scenario": "servo", "kind": "two_mass", "controller": c}
        )
        for c in ("FC", "ERC", "LQ")
    ]


def test_arm_pair_side_by_side(arm_pair: list[Path], tmp_path: Path) -> None:
    (png,) = write_report(arm_pair, tmp_path / "fig")
    assert png == tmp_path / "fig" / "arm__mimo+siso.png" and png.stat().st_size > 10_000
    layout = layout_of(png)
    assert layout["panels"] == 8  # 4 rows (positions, errors ±μ, aux errors ±∂F, gains) × 2 runs
    assert layout["rows"] == ["positions", "position errors", "auxiliary errors", "gains"]
    assert layout["runs"] == ["FC MIMO", "FC SISO"]
    assert sorted(p.name for p in png.parent.iterdir()) == ["arm__mimo+siso.png"]  # no temp left


def test_servo_trio_overlaid(servo_trio: list[Path], tmp_path: Path) -> None:
    (png,) = write_report(servo_trio, tmp_path / "fig")
    assert png.name == "two_mass__FC+ERC+LQ.png" and png.stat().st_size > 10_000
    layout = layout_of(png)
    assert layout["panels"] == 4
    assert layout["rows"] == [
        "load speed vs reference",
        "motor torque",
        "error",
        "auxiliary error in funnel",
    ]
    assert layout["runs"] == ["FC", "ERC", "LQ"]


def test_mixed_runs_give_both_figures(
    arm_pair: list[Path], servo_trio: list[Path], tmp_path: Path
) -> None:
    pngs = write_report([*arm_pair, *servo_trio], tmp_path / "both")
    assert [p.name for p in pngs] == ["arm__mimo+siso.png", "two_mass__FC+ERC+LQ.png"]


def test_reports_of_other_runs_do_not_overwrite(
    arm_pair: list[Path], servo_trio: list[Path], tmp_path: Path
) -> None:
    # before: every report wrote arm_tracking.png / two_mass_comparison.png into runs/report
    first = write_report(arm_pair, tmp_path / "rep")
    second = write_report(arm_pair[:1], tmp_path / "rep")
    third = write_report(servo_trio[1:], tmp_path / "rep")
    names = {p.name for p in (*first, *second, *third)}
    assert len(names) == 3 and all(p.is_file() for p in (*first, *second, *third))


def test_report_errors_name_the_problem(tmp_path: Path, arm_pair: list[Path]) -> None:
    with pytest.raises(FunnelMjError, match="no run folders"):
        write_report([], tmp_path)
    with pytest.raises(FunnelMjError, match=r"has no summary\.json"):
        write_report([tmp_path / "missing"], tmp_path)
    (arm_pair[0] / "summary.json").write_text(json.dumps({"scenario": "x", "kind": "arm"}))
    with pytest.raises(FunnelMjError, match=r"lacks keys \['controller'\]"):
        write_report(arm_pair, tmp_path)


def test_parquet_round_trip_is_exact(tmp_path: Path) -> None:
    tr = arm_run(False)
    tr.signals["funnel/gain"][7, 2] = np.nan  # NaN (an unfilled row) survives too
    tr.signals["odd[name]"] = np.arange(len(tr), dtype=float)[:, None] * np.pi
    tr.channels["odd[name]"] = ["c[0]"]
    path = write_traces_parquet(tr, tmp_path / "t.parquet")
    back = traces_from_parquet(path)
    assert back.channels == tr.channels and list(back.signals) == list(tr.signals)
    np.testing.assert_array_equal(back.time, tr.time)
    np.testing.assert_array_equal(back.step, tr.step)
    assert back.step.dtype == np.int64
    for name, arr in tr.items():
        np.testing.assert_array_equal(back[name], arr)  # bit-exact float64, NaN == NaN
    assert pq.read_schema(path).names[:3] == ["time_s", "step", "tracking/reference[q1]"]


def test_parquet_without_layout_metadata_parses_column_names(tmp_path: Path) -> None:
    tr = servo_run("FC")
    pq.write_table(pa.table(tr.columns()), tmp_path / "plain.parquet")  # as another tool would
    back = traces_from_parquet(tmp_path / "plain.parquet")
    assert back.channels == tr.channels
    np.testing.assert_array_equal(back.step, np.arange(len(tr)))  # no step column: 0 … n-1
    np.testing.assert_array_equal(back["servo/speed_load"], tr["servo/speed_load"])
    pq.write_table(pa.table({"time_s": [0.0], "bad": [1.0]}), tmp_path / "bad.parquet")
    with pytest.raises(FunnelMjError, match=r"column 'bad' is not 'name\[channel\]'"):
        traces_from_parquet(tmp_path / "bad.parquet")


def test_control_rate_figure_from_sweeps_over_control_every(tmp_path: Path) -> None:
    from funnel_mj.sweep.run import make_plan, run_sweep, summarize

    folders = []
    for name in ("manutec_r3_fc_mimo", "manutec_r3_ppi"):
        plan = make_plan(name, 2, ["control_every=grid(1,4)"], overrides=["timing.duration_s=0.1"])
        out = tmp_path / name
        table = run_sweep(plan, out)
        assert table is not None
        (out / "summary.json").write_text(json.dumps(summarize(table, plan.scenario)))
        folders.append(out)
    (png,) = write_report(folders, tmp_path / "fig")
    assert png.name == "control_rate.png"
    lay = layout_of(png)
    assert lay["rows"] == ["error", "gain"] and lay["runs"] == [
        "manutec_r3_fc_mimo",
        "manutec_r3_ppi",
    ]
    with pytest.raises(FunnelMjError, match="does not vary control_every"):
        plan = make_plan("manutec_r3_ppi", 1, [], overrides=["timing.duration_s=0.05"])
        run_sweep(plan, tmp_path / "plain")
        (tmp_path / "plain" / "summary.json").write_text(json.dumps({"scenario": "x"}))
        write_report([tmp_path / "plain"], tmp_path / "fig2")


def _ppi_run() -> Traces:
    """An arm run without funnel signals (the P-PI cascade records no aux. error or gain)."""
    full = arm_run(False)
    keep = [n for n in full.signals if n.startswith("tracking/")]
    tr = Traces.allocate(len(full), {n: full.channels[n] for n in keep})
    tr.time[:], tr.step[:] = full.time, full.step
    for n in keep:
        tr.signals[n][:] = 3.0 * full.signals[n]  # larger errors than the funnel run
    return tr


def test_arm_figure_for_a_reviewer(arm_pair: list[Path], tmp_path: Path) -> None:
    bounds = {"max_abs_error_motor_deg": {"value": 0.3, "limit": 0.5, "ok": True}}
    ppi = run_folder(tmp_path, "ppi", _ppi_run(), {
        "scenario": "arm_ppi", "kind": "arm", "controller": "ppi", "bounds": bounds})  # fmt: skip
    for f in arm_pair:  # the scenario's bound on every column, next to the funnel's μ
        s = json.loads((f / "summary.json").read_text())
        (f / "summary.json").write_text(json.dumps(s | {"bounds": bounds}))
    (png,) = write_report([*arm_pair, ppi], tmp_path / "fig")
    layout = layout_of(png)
    assert layout["runs"] == ["FC MIMO", "FC SISO", "P-PI cascade (RobotR3)"]  # no internal names
    assert layout["panels"] == 4 + 4 + 2  # P-PI: no empty aux.-error or gain panels
    for row in layout["ylims"]:  # type: ignore[union-attr]
        assert all(lim == row[0] for lim in row), row  # one y-scale per row
    errors = layout["panel_labels"][1]  # type: ignore[index]
    assert all(any("bound 0.5°" in x for x in labels) for labels in errors), errors
    assert any("±∂F" in x for x in layout["panel_labels"][2][0])  # type: ignore[index]
    assert {"q1", "q6", "scenario bound"} <= set(layout["legend"])  # type: ignore[arg-type]
    assert layout["legend_over_axes"] is False and layout["ylabel_overlap"] is False


def test_servo_figure_for_a_reviewer(servo_trio: list[Path], tmp_path: Path) -> None:
    for f, c in zip(servo_trio, ("funnel_siso", "erc", "lq"), strict=True):
        s = json.loads((f / "summary.json").read_text())
        (f / "summary.json").write_text(json.dumps(s | {"controller": c}))
    (png,) = write_report(servo_trio, tmp_path / "fig")
    layout = layout_of(png)
    assert layout["ylabel_overlap"] is False  # before: panels 3 and 4 overlapped
    assert layout["legend_over_axes"] is False  # before: legends covered the data
    assert layout["load_steps"] == [[0.15, 5.0]]  # the load step is marked
    assert layout["draw_order"][0] == "LQ + integral action"  # noisy LQ behind FC and ERC
    assert "load step" in layout["legend"]  # type: ignore[operator]
