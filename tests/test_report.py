"""Report figures from run folders, and the Parquet round trip they read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from matplotlib.axes import Axes
from matplotlib.colors import same_color
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from PIL import Image

from funnel_mj.engine.traces import Traces
from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs import report
from funnel_mj.outputs.columnar import traces_from_parquet, write_traces_parquet
from funnel_mj.outputs.report import LAYOUT_KEY, write_report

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
    layout["input/applied"] = ["u"]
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
    noise = {"FC": 0.5, "ERC": 0.5, "LQ": 5.0}[controller]  # LQ's torque: the noisiest [N·m]
    rng = np.random.default_rng(1)
    tr.signals["input/applied"][:, 0] = 2.0 + noise * rng.standard_normal(n)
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
    from funnel_mj.sweeps.run import make_plan, run_sweep, summarize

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


# -- what a reviewer sees, asserted on the drawn matplotlib objects ---------------------------
@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """The figures ``write_report`` draws, kept after it saves (and closes) them."""
    figs: list[Figure] = []
    save = report._save

    def keep(fig: Figure, path: Path, layout: dict[str, object]) -> Path:
        figs.append(fig)
        return save(fig, path, layout)

    monkeypatch.setattr(report, "_save", keep)
    return figs


def _with_toml(folder: Path, text: str) -> Path:
    (folder / "scenario.toml").write_text(text)
    return folder


def _dashed(ax: Axes) -> list[Line2D]:
    return [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]


def test_arm_columns_name_robot_and_controller(
    arm_pair: list[Path], tmp_path: Path, drawn: list[Figure]
) -> None:
    for f in arm_pair:
        _with_toml(f, '[model]\nname = "manutec_r3"\n')
    warnings: list[str] = []
    write_report(arm_pair, tmp_path / "fig", warn=warnings.append)
    (fig,) = drawn
    titles = [ax.get_title() for ax in fig.axes[:2]]  # row 0, one panel per column
    assert titles == ["Manutec r3 — FC MIMO", "Manutec r3 — FC SISO"]
    assert warnings == [] and fig.get_suptitle() == ""  # one robot: no warning


def test_arm_figure_warns_when_robots_differ(
    arm_pair: list[Path], tmp_path: Path, drawn: list[Figure]
) -> None:
    _with_toml(arm_pair[0], '[model]\nname = "manutec_r3"\n')
    _with_toml(arm_pair[1], '[model]\nurdf = "ur5"\n')
    warnings: list[str] = []
    write_report(arm_pair, tmp_path / "fig", warn=warnings.append)
    (fig,) = drawn
    assert len(warnings) == 1 and "different robots" in warnings[0], warnings
    assert "mimo: Manutec r3" in warnings[0] and "siso: ur5" in warnings[0]
    assert "different robots" in fig.get_suptitle()  # in the figure, not only on the console
    assert fig.axes[1].get_title() == "ur5 — FC SISO"


def test_arm_reference_colours_and_one_siso_boundary(
    arm_pair: list[Path], tmp_path: Path, drawn: list[Figure]
) -> None:
    write_report(arm_pair, tmp_path / "fig")
    (fig,) = drawn
    axes = np.asarray(fig.axes).reshape(4, 2)  # rows × columns, in subplot order
    pos = axes[0, 0].get_lines()
    refs = [ln for ln in pos if same_color(ln.get_color(), "k")]
    joints = [ln for ln in pos if ln not in refs]
    assert len(refs) == len(joints) == 6
    # q* is drawn over its joint's line (both follow each other within a fraction of a degree)
    assert min(r.get_zorder() for r in refs) > max(j.get_zorder() for j in joints)
    bound = Line2D([], [], **report._BOUND).get_color()
    assert not any(same_color(j.get_color(), bound) for j in joints)  # no joint in bound red
    # SISO with one boundary for all six joints: one ± pair, not six stacked ones
    assert len(_dashed(axes[2, 1])) == 2
    assert any("same for all joints" in t.get_text() for t in axes[2, 1].texts)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "funnel ±∂F (SISO: same for all joints)" in legend, legend
    assert len(_dashed(axes[2, 0])) == 2  # MIMO: its one scalar boundary


def test_servo_figure_labels_limit_and_legend(
    servo_trio: list[Path], tmp_path: Path, drawn: list[Figure]
) -> None:
    for f, c in zip(servo_trio, ("funnel_siso", "erc", "lq"), strict=True):
        s = json.loads((f / "summary.json").read_text())
        (f / "summary.json").write_text(json.dumps(s | {"controller": c}))
        _with_toml(f, "[plant]\ntorque_limit_nm = 22.0\n")
    write_report(servo_trio, tmp_path / "fig")
    (fig,) = drawn
    speed, torque, _, aux = fig.axes
    assert speed.get_ylabel() == r"$\omega_L$ [rad/s]"  # mathtext, not ω_L in plain text
    assert torque.get_ylabel() == r"$M_M$ [N·m]"
    # the ±22 N·m limit is drawn across the torque panel and named in the legend
    flat = {float(ln.get_ydata()[0]) for ln in torque.get_lines() if len(set(ln.get_ydata())) == 1}
    assert {22.0, -22.0} <= flat
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "torque limit ±22 N·m" in legend, legend
    # FC's funnel and ERC's tube: one legend entry each, in their own line styles
    assert "FC SISO: funnel ±∂F" in legend and "ERC SISO: tube" in legend
    styles = {ln.get_linestyle() for ln in aux.get_lines()} - {"-"}
    assert len(styles) == 2, styles
    # LQ's noisy torque: a light thin raw line under its moving mean, said in the legend
    lq = [ln for ln in torque.get_lines() if same_color(ln.get_color(), "C2")]
    raw, mean = lq
    assert raw.get_alpha() is not None and raw.get_alpha() <= 0.3 and raw.get_linewidth() < 0.5
    assert mean.get_alpha() is None and np.ptp(mean.get_ydata()) <= np.ptp(raw.get_ydata())
    assert any("raw (light)" in x and "ms mean" in x for x in legend), legend
