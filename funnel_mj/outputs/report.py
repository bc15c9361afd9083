"""Static figures of finished runs, modelled on the paper's Fig. 5 (arm) and Fig. 6 (two-mass).

The only module importing matplotlib (Agg backend); run folders are read by
:mod:`funnel_mj.outputs.report_runs`. Arm runs share one figure, one column each; two-mass runs
are overlaid. Every PNG carries its layout as JSON in the text chunk ``funnel_mj:layout`` so tests
and tools can check a figure without looking at pixels (``docs/report.md``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .._atomic import atomic_path
from ..errors import FunnelMjError
from .report_runs import (
    _ARM_ROWS,
    _KINDS,
    RunFolder,
    accuracy,
    bound_deg,
    column_title,
    display_name,
    figure_name,
    load_run,
    load_steps,
    mixed_robots,
    scenario_of,
)

LAYOUT_KEY = "funnel_mj:layout"


def _checks(fig: Figure) -> dict[str, Any]:
    """What a reviewer looks at, measured on the drawn figure (stored in the layout chunk).

    ``ylabel_overlap``: two y-labels' boxes intersect; ``legend_over_axes``: a legend box
    intersects a panel; ``ylims``: each visible panel's y-limits, row by row.
    """
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    axes = [ax for ax in fig.axes if ax.get_visible()]
    labels = [ax.yaxis.label.get_window_extent(renderer) for ax in axes if ax.get_ylabel()]
    overlap = any(a.overlaps(b) for i, a in enumerate(labels) for b in labels[i + 1 :])
    legends = [lg.get_window_extent(renderer) for lg in fig.legends]
    legends += [lg.get_window_extent(renderer) for ax in axes if (lg := ax.get_legend())]
    boxes = [ax.get_window_extent(renderer) for ax in axes]
    over = any(lg.overlaps(b) for lg in legends for b in boxes)
    return {"ylabel_overlap": overlap, "legend_over_axes": over}


def _save(fig: Figure, path: Path, layout: dict[str, Any]) -> Path:
    try:
        layout = layout | _checks(fig)
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110, metadata={LAYOUT_KEY: json.dumps(layout)})
    finally:
        plt.close(fig)
    return path


def _colour(j: int) -> str:
    return f"C{j % 10}"


# joints: the tab10 colours without red (C3), which the scenario's bound lines use
_JOINT_COLOURS = ("C0", "C1", "C2", "C4", "C5", "C9", "C6", "C8", "C7")


def _joint_colour(j: int) -> str:
    return _JOINT_COLOURS[j % len(_JOINT_COLOURS)]


def _hband(ax: Axes, y: float, style: dict[str, Any], text: str) -> None:
    """Lines at ±y with a label at the right end of the upper one."""
    ax.axhline(y, **style)
    ax.axhline(-y, **style)
    ax.annotate(text, (1.0, y), xycoords=("axes fraction", "data"), xytext=(-3, -2),
                textcoords="offset points", ha="right", va="top", fontsize="x-small",
                color=style.get("color", "k"))  # fmt: skip


_MU: dict[str, Any] = {"color": "k", "ls": "--", "lw": 0.9}
_BOUND: dict[str, Any] = {"color": "tab:red", "ls": "-.", "lw": 1.0}
_EDGE: dict[str, Any] = {"color": "0.35", "ls": "--", "lw": 0.9}
_CUSTOMER: dict[str, Any] = {"color": "tab:red", "ls": ":", "lw": 1.0}  # ∂F_des, not widened
_TUBE: dict[str, Any] = {"color": "0.35", "ls": (0, (6, 1.5, 1, 1.5)), "lw": 0.9}
# the reference on top of the joint's line, black dots: visible where q follows it closely
_REF: dict[str, Any] = {"color": "k", "ls": (0, (1, 2.5)), "lw": 1.1, "zorder": 3}


def _same_columns(x: np.ndarray) -> bool:
    """True when every column of ``x`` equals the first (SISO funnels with one boundary)."""
    return x.shape[1] > 1 and bool(np.array_equal(x, np.repeat(x[:, :1], x.shape[1], axis=1)))


def _arm_panel(ax: Axes, row: str, run: RunFolder) -> bool:
    """Draw one panel; False when the run has nothing for this row (the panel is hidden)."""
    tr, t = run.traces, run.traces.time
    deg = np.degrees  # the paper's robot figures are in degrees (gains stay SI: A/rad)
    if not run.has(*_ARM_ROWS[row]):
        return False
    if row == "positions":
        q = next(n for n in ("tracking/position_link", "tracking/position_motor") if n in tr)
        for j in range(tr[q].shape[1]):
            ax.plot(t, deg(tr[q][:, j]), color=_joint_colour(j), lw=1.4)
            if "tracking/reference" in tr:
                ax.plot(t, deg(tr["tracking/reference"][:, j]), **_REF)
        ax.set_ylabel(f"{q.split('_')[-1]} angle $q$ [deg]")
    elif row == "position errors":
        e = next(n for n in ("tracking/error_motor", "tracking/error_link") if n in tr)
        for j in range(tr[e].shape[1]):
            ax.plot(t, deg(tr[e][:, j]), color=_joint_colour(j), lw=1.0)
        mu, bound = accuracy(run), bound_deg(run)
        if bound is not None:
            _hband(ax, bound, _BOUND, f"±bound {bound:g}°")
        if mu is not None and (bound is None or not np.isclose(deg(mu), bound)):
            _hband(ax, deg(mu), _MU, f"±μ {deg(mu):g}°")
        elif mu is not None:  # μ equals the bound: one line, both names
            ax.texts[-1].set_text(f"±μ = ±bound {bound:g}°")
        ax.set_ylabel(f"{e.split('_')[-1]} error $q^* - q$ [deg]")
    elif row == "auxiliary errors":
        err, chans = tr["funnel/error"], tr.channels["funnel/error"]
        keep = [j for j, c in enumerate(chans) if c != "norm"]
        for j in keep:
            ax.plot(t, deg(err[:, j]), color=_joint_colour(j), lw=1.0)
        upper = tr.signals.get("funnel/boundary_upper")
        lower = tr.signals.get("funnel/boundary_lower", None if upper is None else -upper)
        if upper is not None and lower is not None:
            scalar = upper.shape[1] == 1
            if scalar and len(keep) > 1:
                ax.plot(t, deg(np.linalg.norm(err[:, keep], axis=1)), color="k", lw=1.3)
                k = len(t) // 3
                at = (t[k], deg(np.linalg.norm(err[k, keep])))
                ax.annotate("‖e‖", at, xytext=(0, 4), textcoords="offset points", fontsize="small")
            erc = run.summary["controller"] == "erc"
            one = _same_columns(upper) and _same_columns(lower)  # SISO: one boundary for all
            for j in range(1 if one else upper.shape[1]):
                ax.plot(t, deg(upper[:, j]), **(_TUBE if erc else _EDGE))
                ax.plot(t, deg(lower[:, j]), **(_TUBE if erc else _EDGE))
            cust = tr.signals.get("funnel/boundary_customer")
            for j in range(0 if cust is None else cust.shape[1]):  # ∂F_des under the widening
                assert cust is not None
                ax.plot(t, deg(cust[:, j]), **_CUSTOMER)
                ax.plot(t, -deg(cust[:, j]), **_CUSTOMER)
            if cust is not None:
                ax.annotate("customer ±∂F_des", (t[-1], -deg(float(cust[-1].max()))),
                            xytext=(-3, -9), textcoords="offset points", ha="right",
                            fontsize="x-small", color="tab:red")  # fmt: skip
            text = "tube ±ψ(t)" if erc else "±∂F(t)"
            ax.annotate(text + (", same for all joints" if one else ""),
                        (t[-1], deg(float(upper[-1].max()))), xytext=(-3, 3),
                        textcoords="offset points", ha="right", fontsize="x-small",
                        color="0.35")  # fmt: skip
        ax.set_ylabel("aux. error $e$ [deg]")
    else:
        gain = tr["funnel/gain"]
        for j in range(gain.shape[1]):
            g = gain[:, j]  # SI: A/rad (the paper's degree convention is α·π/180)
            ax.plot(t, g, color=_joint_colour(j) if gain.shape[1] > 1 else "k", lw=1.0)
        ax.set_ylabel(r"gain $\alpha(t)$ [A/rad]")
    return True


def _arm_figure(runs: list[RunFolder], path: Path, warning: str | None) -> Path:
    rows = [r for r, names in _ARM_ROWS.items() if any(run.has(*names) for run in runs)]
    fig, axes = plt.subplots(
        len(rows), len(runs), figsize=(4.6 * len(runs) + 0.8, 2.2 * len(rows) + 0.9),
        squeeze=False, sharex="col", layout="constrained",
    )  # fmt: skip
    for c, run in enumerate(runs):
        axes[0, c].set_title(column_title(run), fontsize="medium")
        for r, row in enumerate(rows):
            if not _arm_panel(axes[r, c], row, run):
                axes[r, c].set_visible(False)
                continue
            axes[r, c].grid(True, lw=0.3)
        bottom = max(r for r in range(len(rows)) if axes[r, c].get_visible())
        axes[bottom, c].set_xlabel("t [s]")
        axes[bottom, c].tick_params(labelbottom=True)  # a column cut short keeps its time axis
    for r in range(len(rows)):  # one y-scale per row: columns compare at a glance
        shown = [ax for ax in axes[r] if ax.get_visible()]
        lo = min(ax.get_ylim()[0] for ax in shown)
        hi = max(ax.get_ylim()[1] for ax in shown)
        if rows[r] == "gains":  # gains over more than two decades: log scale, or one is flat
            g = np.concatenate([ln.get_ydata() for ax in shown for ln in ax.get_lines()])
            g = g[np.isfinite(g) & (g > 0)]
            if g.size and g.max() > 100 * g.min():
                lo, hi = 0.8 * float(g.min()), 1.25 * float(g.max())
                for ax in shown:
                    ax.set_yscale("log")
        for ax in shown:
            ax.set_ylim(lo, hi)
            if ax is not shown[0]:
                ax.set_ylabel("")
    chans = next(run.traces.channels[n] for run in runs for n in ("tracking/position_link",
                 "tracking/position_motor") if n in run.traces)  # fmt: skip
    handles = [
        Line2D([], [], color=_joint_colour(j), lw=1.4, label=ch) for j, ch in enumerate(chans)
    ]
    handles.append(Line2D([], [], color="k", ls=_REF["ls"], lw=_REF["lw"], label="reference $q^*$"))
    bounds = [(accuracy(run), bound_deg(run)) for run in runs]
    if any(b is not None for _, b in bounds):
        handles.append(Line2D([], [], **_BOUND, label="scenario bound"))
    if any(m is not None and (b is None or not np.isclose(np.degrees(m), b)) for m, b in bounds):
        handles.append(Line2D([], [], **_MU, label="±μ (final accuracy)"))
    edged = [run for run in runs if run.has("funnel/boundary_upper")]
    if any(run.summary["controller"] != "erc" for run in edged):
        per_joint = [run.traces["funnel/boundary_upper"] for run in edged
                     if run.traces["funnel/boundary_upper"].shape[1] > 1]  # fmt: skip
        one = bool(per_joint) and all(_same_columns(b) for b in per_joint)
        label = "funnel ±∂F" + (" (SISO: same for all joints)" if one else "")
        handles.append(Line2D([], [], **_EDGE, label=label))
    if any(run.summary["controller"] == "erc" for run in edged):
        handles.append(Line2D([], [], **_TUBE, label="ERC tube ±ψ"))
    fig.legend(handles=handles, loc="outside upper center", ncol=min(len(handles), 6),
               fontsize="small", frameon=False)  # fmt: skip
    if warning is not None:
        fig.suptitle(f"Warning: {warning}", color="tab:red", fontsize="medium")
    visible = [ax for ax in fig.axes if ax.get_visible()]
    layout = {
        "panels": len(visible), "rows": rows, "runs": [display_name(run) for run in runs],
        "ylims": [[list(ax.get_ylim()) for ax in axes[r] if ax.get_visible()]
                  for r in range(len(rows))],
        "panel_labels": [[[x.get_text() for x in ax.texts] if ax.get_visible() else None
                          for ax in axes[r]] for r in range(len(rows))],
        "legend": [h.get_label() for h in handles],
        "titles": [column_title(run) for run in runs], "warning": warning,
    }  # fmt: skip
    return _save(fig, path, layout)


_SMOOTH_S = 0.01  # [s] moving-mean window of the LQ torque's overlay


def _moving_mean(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Centred moving mean over ``_SMOOTH_S`` (edges: the nearest sample repeated)."""
    from scipy.ndimage import uniform_filter1d

    dt = float(np.median(np.diff(t))) if t.size > 1 else _SMOOTH_S
    return uniform_filter1d(x, size=max(1, round(_SMOOTH_S / dt)), mode="nearest")


def _torque_limit(run: RunFolder) -> float | None:
    """The scenario's ``plant.torque_limit_nm`` [N·m], or None."""
    lim = scenario_of(run).get("plant", {}).get("torque_limit_nm")
    return float(lim) if isinstance(lim, int | float) else None


_SERVO_LABELS = (r"$\omega_L$ [rad/s]", r"$M_M$ [N·m]", r"$\omega^* - \omega_L$ [rad/s]",
                 r"aux. error $e'$ [rad/s]")  # fmt: skip


def _servo_figure(runs: list[RunFolder], path: Path) -> Path:
    fig, axes = plt.subplots(4, 1, figsize=(8.5, 9.5), sharex=True, layout="constrained")
    handles: list[Line2D] = []
    # the noisy LQ torque is drawn first and lighter, so the funnel laws stay visible on top
    order = sorted(range(len(runs)), key=lambda i: runs[i].summary["controller"] != "lq")
    ref_drawn, extra = False, []
    for i in order:
        run = runs[i]
        tr, t, c = run.traces, run.traces.time, _colour(i)
        lq = run.summary["controller"] == "lq"
        style: dict[str, Any] = {"color": c, "lw": 0.8 if lq else 1.2, "alpha": 0.55 if lq else 1}
        style["zorder"] = 1 if lq else 3
        if "servo/speed_load" in tr:
            axes[0].plot(t, tr["servo/speed_load"][:, 0], **style)
            if "servo/reference" in tr:
                err = tr["servo/reference"][:, 0] - tr["servo/speed_load"][:, 0]
                axes[2].plot(t, err, **style)
        if "servo/reference" in tr and not ref_drawn:
            axes[0].plot(t, tr["servo/reference"][:, 0], "k--", lw=1.0, zorder=4)
            ref_drawn = True
        u = next((n for n in ("input/applied", "input/command") if n in tr), None)
        if u is not None and lq:  # raw: light and thin; its moving mean on top
            axes[1].plot(t, tr[u][:, 0], color=c, lw=0.4, alpha=0.3, zorder=1)
            axes[1].plot(t, _moving_mean(t, tr[u][:, 0]), color=c, lw=1.1, zorder=2)
            ms = f"{_SMOOTH_S * 1e3:g} ms"
            label = f"{display_name(run)} torque: raw (light), {ms} mean"
            extra.append(Line2D([], [], color=c, lw=0.6, alpha=0.4, label=label))
        elif u is not None:
            axes[1].plot(t, tr[u][:, 0], **style)
        if "funnel/error" in tr and "funnel/boundary_upper" in tr:
            erc = run.summary["controller"] == "erc"
            edge: dict[str, Any] = {"color": c, "lw": 0.9, "ls": _TUBE["ls"] if erc else ":"}
            axes[3].plot(t, tr["funnel/error"][:, 0], **style)
            axes[3].plot(t, tr["funnel/boundary_upper"][:, 0], **edge)
            axes[3].plot(t, tr["funnel/boundary_lower"][:, 0], **edge)
            what = "tube" if erc else "funnel ±∂F"
            extra.append(Line2D([], [], **edge, label=f"{display_name(run)}: {what}"))
        handles.append(Line2D([], [], color=c, lw=1.4, label=display_name(run)))
    handles = [handles[order.index(i)] for i in range(len(runs))]
    handles.append(Line2D([], [], color="k", ls="--", lw=1.0, label=r"reference $\omega^*$"))
    handles += extra
    limits = sorted({lim for lim in map(_torque_limit, runs) if lim is not None})
    for lim in limits:
        _hband(axes[1], lim, _BOUND, f"±{lim:g} N·m limit")
    if limits:
        text = ", ".join(f"±{lim:g}" for lim in limits)
        handles.append(Line2D([], [], **_BOUND, label=f"torque limit {text} N·m"))
    steps = next((s for s in (load_steps(r) for r in runs) if s), [])
    for ts, m in steps:
        for ax in axes:
            ax.axvline(ts, color="tab:purple", lw=0.9, ls=(0, (4, 2)), zorder=0)
        axes[0].annotate(f"load step $M_L$ = {m:g} N·m", (ts, 1.0),
                         xycoords=("data", "axes fraction"), xytext=(3, -3),
                         textcoords="offset points", va="top", fontsize="x-small",
                         color="tab:purple")  # fmt: skip
    if steps:
        handles.append(
            Line2D([], [], color="tab:purple", lw=0.9, ls=(0, (4, 2)), label="load step")
        )
    for ax, label in zip(axes, _SERVO_LABELS, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    fig.align_ylabels(axes)
    axes[0].set_title("Two-mass servo: load speed, torque, error and auxiliary error")
    fig.legend(handles=handles, loc="outside upper center", ncol=3, fontsize="small",
               frameon=False)  # fmt: skip
    axes[-1].set_xlabel("t [s]")
    rows = ["load speed vs reference", "motor torque", "error", "auxiliary error in funnel"]
    layout = {
        "panels": len(fig.axes), "rows": rows, "runs": [display_name(run) for run in runs],
        "load_steps": steps, "legend": [h.get_label() for h in handles],
        "draw_order": [display_name(runs[i]) for i in order],
        "ylabels": [ax.get_ylabel() for ax in axes], "torque_limits_nm": limits,
    }  # fmt: skip
    return _save(fig, path, layout)


_RATE_ERROR = {"arm": ("max_abs_error_motor_deg", "max motor-side error [°]"),
               "two_mass": ("iae_load_rad", "IAE load speed [rad]")}  # fmt: skip


def _rate_figure(sweeps: list[Path], path: Path) -> Path:
    """Error and gain against the control period, one line per sweep over ``control_every``."""
    from .columnar import read_sweep_table

    loaded = []
    for folder in sweeps:
        table, _ = read_sweep_table(folder / "sweep.parquet")
        if "control_every" not in table:
            raise FunnelMjError(f"report: sweep {folder} does not vary control_every")
        summ = json.loads((folder / "summary.json").read_text())
        kind = "arm" if "max_abs_error_motor_deg" in table else "two_mass"
        loaded.append((summ["scenario"], kind, table, summ.get("bounds", {})))
    kinds = [k for k in _KINDS if any(x[1] == k for x in loaded)]
    fig, axes = plt.subplots(
        2, len(kinds), figsize=(6.5 * len(kinds), 6.5), squeeze=False, layout="constrained"
    )
    for c, kind in enumerate(kinds):
        key, label = _RATE_ERROR[kind]
        lines = [x for x in loaded if x[1] == kind]
        limits = {x[3].get(key, {}).get("limit") for x in lines} - {None}
        if len(limits) == 1:  # one shared bound (the arm's 0.5°): draw it
            axes[0, c].axhline(limits.pop(), color="0.4", ls="--", lw=0.8, label="bound")
        for i, (name, _, t, _) in enumerate(lines):
            order = np.argsort(t["control_period_s"])
            ms = np.asarray(t["control_period_s"])[order] * 1e3
            ok = np.asarray(t["passed"])[order]
            for r, col in enumerate((key, "max_gain")):
                y = np.asarray(t[col], dtype=float)[order]
                if not np.any(np.isfinite(y)):
                    continue
                ax = axes[r, c]
                ax.plot(ms, y, "-", color=_colour(i), lw=1.0, label=name)
                ax.plot(ms[ok], y[ok], "o", color=_colour(i), ms=4)
                ax.plot(ms[~ok], y[~ok], "o", mfc="none", color=_colour(i), ms=5)
        axes[0, c].set_ylabel(label)
        axes[1, c].set_ylabel("peak gain [law's unit, e.g. A/rad]")
        axes[0, c].set_title(f"{kind}: filled = all bounds hold, open = a bound fails")
        for r in range(2):
            axes[r, c].set_xscale("log", base=2)
            axes[r, c].xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            axes[r, c].set_yscale("log")
            axes[r, c].grid(True, lw=0.3)
            axes[r, c].set_xlabel("control period [ms]")
        axes[0, c].legend(fontsize="small")
    layout = {"panels": len(fig.axes), "rows": ["error", "gain"], "runs": [x[0] for x in loaded]}
    return _save(fig, path, layout)


def _acc92_figure(runs: list[RunFolder], path: Path) -> Path:
    """ACC benchmark: x2 with the ±band after the settling deadline, commanded u with ±1."""
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True, layout="constrained")
    for i, run in enumerate(runs):
        tr, t, c = run.traces, run.traces.time, _colour(i)
        m = run.summary["metrics"]
        lab = f"{run.summary['scenario']} (Ts {m['settling_time_s']:.1f} s)"
        axes[0].plot(t, tr["acc92/x2"][:, 0], color=c, lw=1.1, label=lab)
        axes[1].plot(t, tr["input/command"][:, 0], color=c, lw=1.0, label=run.summary["scenario"])
    t_end = max(float(r.traces.time[-1]) for r in runs)
    spec = runs[0].summary["bounds"].get("settling_time_s", {"limit": 15.0})
    t_s, band = float(spec["limit"]), 0.1  # the benchmark's band (bounds.settle_band default)
    label = f"±{band:g} after {t_s:g} s"
    axes[0].fill_between([t_s, t_end], -band, band, color="0.85", zorder=0, label=label)
    axes[1].axhline(1.0, color="k", ls="--", lw=0.8)
    axes[1].axhline(-1.0, color="k", ls="--", lw=0.8, label="|u| ≤ 1")
    for ax, label in zip(axes, ("x2 [m]", "commanded u [N]"), strict=True):
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize="x-small", loc="upper right")
    axes[0].set_title("ACC benchmark (Wie & Bernstein 1992): unit impulse on mass 2")
    axes[-1].set_xlabel("t [s]")
    rows = ["x2 vs the settling band", "commanded force"]
    layout = {"panels": len(fig.axes), "rows": rows, "runs": [run.title for run in runs]}
    return _save(fig, path, layout)


def write_report(
    run_dirs: list[Path], out_dir: Path, warn: Callable[[str], None] | None = None
) -> list[Path]:
    """Draw the comparison figures of the given runs.

    Arm runs share one figure, one column per run (e.g. MIMO and SISO side by side), rows:
    positions with references, position errors with ±μ (``summary["funnel"]["mu_rad"]``),
    auxiliary errors inside ±∂F, gains. Two-mass runs (e.g. FC, ERC, LQ) are overlaid in one
    figure: load speed vs reference, motor torque, speed error.

    Args:
        run_dirs: run folders, each with ``traces.parquet`` and ``summary.json``.
        out_dir: where the PNGs go (created if missing); each is written atomically.
        warn: called with each warning, e.g. different robots side by side (also drawn in red
            above the figure).

    Sweep folders over ``control_every`` (``sweep.parquet``) give ``control_rate.png``: error
    and peak gain against the control period (log–log), filled markers where every bound holds.

    Returns:
        The PNG paths written: ``arm__<run>+<run>….png``, ``two_mass__<run>+….png`` and/or
        ``acc92__<run>+….png`` (ACC benchmark runs overlaid: x2 against the settling band, u)
        (:func:`figure_name`; ``<run>`` is each run folder's name) and/or ``control_rate.png``.

    Raises:
        FunnelMjError: no folders, or a folder lacks its files or summary keys.
    """
    if not run_dirs:
        raise FunnelMjError("report: no run folders given")
    sweeps = [Path(d) for d in run_dirs if (Path(d) / "sweep.parquet").is_file()]
    runs = [load_run(Path(d)) for d in run_dirs if Path(d) not in sweeps]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if sweeps:
        written.append(_rate_figure(sweeps, out / "control_rate.png"))
    if arm := [r for r in runs if r.summary["kind"] == "arm"]:
        warning = mixed_robots(arm)
        if warning is not None and warn is not None:
            warn(warning)
        written.append(_arm_figure(arm, out / figure_name("arm", arm), warning))
    if servo := [r for r in runs if r.summary["kind"] == "two_mass"]:
        written.append(_servo_figure(servo, out / figure_name("two_mass", servo)))
    if acc := [r for r in runs if r.summary["kind"] == "acc92"]:
        written.append(_acc92_figure(acc, out / figure_name("acc92", acc)))
    return written
