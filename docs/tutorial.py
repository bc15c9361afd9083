# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Tutorial: the paper's robot experiment from Python
#
# The Manutec r3 arm under one MIMO funnel controller with PI (the paper's §4.6), one parameter
# changed, a plot of both runs, and a sweep over 20 randomised plants. Open it as a notebook with
# `jupytext --to notebook docs/tutorial.py`, or run it as a script: `python docs/tutorial.py`
# (the figure goes to `tutorial_errors.png` in the working folder, or to `$TUTORIAL_OUT`).

# %%
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
import numpy as np

from funnel_mj import load_scenario, simulate, sweep

# %% [markdown]
# ## 1. The paper's experiment
#
# `load_scenario` takes a packaged name (or a TOML path); `simulate` runs it once. The metrics
# print with their units; `passed` says whether every bound of the scenario held.

# %%
paper = simulate(load_scenario("manutec_r3_fc_mimo"))
print(paper.metrics)

# %% [markdown]
# ## 2. One parameter changed
#
# Overrides are the `--set` items of the command line. Ψ scales the funnel gain α = Ψ/(∂F − ‖e‖);
# the paper uses 10 A. Halve it, and see whether the arm still holds its 0.5° bounds.

# %%
softer = simulate(load_scenario("manutec_r3_fc_mimo", ["controller.psi=5.0"]))
for name, run in (("Ψ = 10 A", paper), ("Ψ = 5 A", softer)):
    m = run.metrics
    print(
        f"{name}: max motor error {max(m['max_abs_error_motor_deg']):.3f} deg, "
        f"peak current {max(m['peak_input']):.2f} A, passed {m.passed}"
    )

# %% [markdown]
# With Ψ = 5 A the gain rises too late: axis 1 starts to oscillate after about 1 s and the run
# fails its bounds; the plot below shows it.
#
# ## 3. A plot
#
# Traces are arrays per signal, one column per joint; `traces.units` names each signal's unit
# (`funnel_mj.traces_table(traces)` gives the same as a pyarrow Table with a unit on every column).

# %%
units = paper.traces.units
fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
for ax, (name, run) in zip(axes, (("Ψ = 10 A", paper), ("Ψ = 5 A", softer)), strict=True):
    tr = run.traces
    err_deg = np.degrees(tr["tracking/error_motor"])  # [rad] → [deg]
    ax.plot(tr.time, err_deg, lw=0.8, label=tr.channels["tracking/error_motor"])
    ax.axhline(0.5, color="k", ls="--", lw=0.6)
    ax.axhline(-0.5, color="k", ls="--", lw=0.6)
    ax.set_title(f"{name}: passed {run.metrics.passed}", fontsize=9)
    ax.set_ylabel("motor error [deg]")
axes[0].legend(ncol=6, fontsize=7, loc="upper right")
axes[-1].set_xlabel("time [s]")
fig.suptitle(f"motor-side errors (traces in {units['tracking/error_motor']}), bound ±0.5°")
fig.tight_layout()
out = Path(os.environ.get("TUTORIAL_OUT", ".")) / "tutorial_errors.png"
fig.savefig(out, dpi=110)
print(f"wrote {out}")

# %% [markdown]
# ## 4. A sweep over 20 randomised plants
#
# Payload 0–15 kg within 0.3 m of the flange, spring stiffness ×0.5–2 per axis; the gains stay
# those of the nominal scenario. Each plant runs through the same engine as a single run.

# %%
family = sweep(
    "manutec_r3_fc_mimo",
    20,
    vary=[
        "payload_mass_kg=uniform(0,15)",
        "payload_offset_m=ball(0.3)",
        "stiffness_scale[*]=uniform(0.5,2)",
    ],
    seed=1,
)
print(family)
print(f"pass rate {100 * family.pass_rate:.0f} %")
heavy = family.rows["payload_mass_kg"] > 10.0
print(f"plants with more than 10 kg: {int(heavy.sum())}, of which passed:", end=" ")
print(int(family.rows["passed"][heavy].sum()))
