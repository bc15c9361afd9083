"""Regenerate the result numbers shown in README.md and docs/: run, record, render.

    python docs/results/regenerate.py                 # run every result: docs/results/*.json,
                                                      # then re-render every block
    python docs/results/regenerate.py --only paper_robot
    python docs/results/regenerate.py --render        # only re-render, from the JSON files
    python docs/results/regenerate.py --constraints   # write constraints.txt from this environment

Each ``docs/results/NAME.json`` holds the commands that produced it, their parsed output and the
versions (python, mujoco, numpy, numba, funnel_mj, git commit) it ran on. A Markdown file shows a
result as a block between ``<!-- results:NAME -->`` (or ``<!-- results:NAME:VIEW -->``) and
``<!-- /results -->``; the block is rendered from the JSON by :data:`VIEWS`, and
``tests/test_docs.py`` fails when a block differs from what its JSON renders to. The
benchmark's heat maps (:data:`FIGURES`) are drawn from their JSON at every render.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import json
import math
import os
import platform
import re
import shlex
import shutil
import statistics
import subprocess
import sys
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any, NamedTuple

ROOT = Path(__file__).resolve().parents[2]
HERE = ROOT / "docs" / "results"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]

PAPER = ["manutec_r3_fc_mimo", "manutec_r3_fc_siso", "manutec_r3_erc_siso", "manutec_r3_ppi"]
SERVO = ["two_mass_fc", "two_mass_erc", "two_mass_lq"]
DEVIATED = ["plant.theta_a=0.666", "plant.c=500.0"]  # load inertia ×2, stiffness ×0.5
NO_AW = ["controller.anti_windup=false"]
# the paper arm run with a 10× finer physics step, the control period (0.5 ms) unchanged
FINE_STEP = ["model.timestep_s=0.00005", "timing.control_every=10"]


# the folders of runs and sweeps a result reads its JSON from (gitignored)
RUNS = "runs/results"


class Step(NamedTuple):
    """A command that writes its JSON to ``reads`` (relative to the repository root) instead of
    printing it; for a sweep, ``columns`` of its ``sweep.parquet`` are kept in the result too.
    ``reads = "stdout"``: the command prints text, kept as ``{"stdout": …}``."""

    argv: list[str]
    reads: str
    columns: tuple[str, ...] = ()


Command = list[str] | Step  # a command that prints JSON, or one that writes a JSON file


def compare(names: list[str], sets: list[str] = ()) -> list[str]:  # type: ignore[assignment]
    """The ``funnel-mj compare … --json`` command line of ``names`` with ``--set`` items."""
    return ["funnel-mj", "compare", *names, *(f"--set={s}" for s in sets), "--json"]


def run(name: str, out: str, sets: list[str] = ()) -> Step:  # type: ignore[assignment]
    """``funnel-mj run NAME --no-record --out OUT``, read from its ``summary.json``."""
    argv = ["funnel-mj", "run", name, *(f"--set={s}" for s in sets), "--no-record"]
    return Step([*argv, f"--out={RUNS}/{out}"], f"{RUNS}/{out}/summary.json")


def sweep(
    name: str,
    out: str,
    n: int,
    vary: list[str],
    sets: list[str] = (),  # type: ignore[assignment]
    seed: int | None = None,
    columns: tuple[str, ...] = (),
) -> Step:
    """``funnel-mj sweep NAME …``, read from its ``summary.json`` and ``columns`` of its rows."""
    argv = ["funnel-mj", "sweep", name, f"--n={n}"]
    argv += [f"--seed={seed}"] if seed is not None else []
    argv += [f"--vary={v}" for v in vary] + [f"--set={s}" for s in sets]
    argv += [f"--out={RUNS}/{out}", "--no-progress"]
    return Step(argv, f"{RUNS}/{out}/summary.json", columns)


# result name → {run label: command}
RESULTS: dict[str, dict[str, Command]] = {
    "paper_robot": {"settle": compare(PAPER), "rest": compare(PAPER, ["init.mode=rest"])},
    "two_mass": {
        "nominal": compare(SERVO),
        "deviated": compare(SERVO, DEVIATED),
        "nominal_no_aw": compare(SERVO, NO_AW),
        "deviated_no_aw": compare(SERVO, [*DEVIATED, *NO_AW]),
    },
    "msl_fullrobot": {"steady_state": compare(["msl_fullrobot_ppi", "msl_fullrobot_fc_mimo"])},
    "timestep": {
        "dt_0.5ms": compare(PAPER),
        "dt_0.05ms": compare(PAPER, FINE_STEP),
    },
    "timestep_two_mass": {
        "dt_0.5ms": compare(SERVO),
        "dt_0.05ms": compare(SERVO, FINE_STEP),
    },
}

# the robustness families (docs/robustness.md): payload, springs and friction per axis; the servo's
# inertia ratio, shaft stiffness and backlash
VARY_ARM = [
    "payload_mass_kg=uniform(0,15)",
    "payload_offset_m=ball(0.3)",
    "stiffness_scale[*]=uniform(0.5,2)",
    "friction_scale[*]=uniform(0.5,3)",
]
VARY_SERVO = ["theta_a_scale=uniform(0.5,4)", "c_scale=uniform(0.5,2)", "a_bl=uniform(0,0.05)"]
ARM_COLUMNS = (
    "passed",
    "failed",
    "max_abs_error_motor_deg",
    "max_abs_error_link_deg",
    "peak_input",
    "funnel_violations",
    "customer_funnel_violations",
    "payload_mass_kg",
)
SERVO_COLUMNS = ("passed", "theta_a_scale", "iae_load_rad")
ARM_FAMILY = ["manutec_r3_fc_mimo", "manutec_r3_fc_siso", "manutec_r3_ppi"]
CT_FAMILY = {  # label → (scenario, --set items)
    "fc_mimo": ("manutec_r3_fc_mimo", []),
    "fc_siso": ("manutec_r3_fc_siso", []),
    "fc_sat": ("manutec_r3_fc_sat", []),
    "ppi": ("manutec_r3_ppi", []),
    "ct": ("manutec_r3_ct", []),
    "ct_payload": ("manutec_r3_ct_payload", []),
    "ct_0.8": ("manutec_r3_ct", ["controller.model_error=0.8"]),
    "ct_1.2": ("manutec_r3_ct", ["controller.model_error=1.2"]),
}
CT_N = 100  # plants of the computed-torque comparison (its Python-law sweeps are the slow ones)

RESULTS.update(
    {
        "robustness_arm": {
            s: sweep(s, f"robustness/{s}", 1000, VARY_ARM, seed=1, columns=ARM_COLUMNS)
            for s in ARM_FAMILY
        },
        "robustness_ct": {
            label: sweep(s, f"robustness_ct/{label}", CT_N, VARY_ARM, sets, 1, ARM_COLUMNS)
            for label, (s, sets) in CT_FAMILY.items()
        },
        "robustness_two_mass": {
            s: sweep(s, f"robustness/{s}", 1000, VARY_SERVO, seed=1, columns=SERVO_COLUMNS)
            for s in SERVO
        },
        "timestep_ct": {
            "dt_0.5ms": compare(["manutec_r3_fc_sat", "manutec_r3_ct", "manutec_r3_ct_payload"]),
            "dt_0.05ms": compare(
                ["manutec_r3_fc_sat", "manutec_r3_ct", "manutec_r3_ct_payload"], FINE_STEP
            ),
        },
    }
)

ACC = ["acc92_fc", "acc92_fc_obs", "acc92_bir21", "acc92_lq", "acc92_lqg", "acc92_lmi"]
ACC_N = 100  # plants per acc92 law
# the acc92 runs with a 10× finer physics step (1 ms), the control period (10 ms) unchanged
ACC_FINE_STEP = ["model.timestep_s=0.001", "timing.control_every=10"]
RESULTS.update(
    {
        "acc92": {"nominal": compare(ACC)},
        "acc92_family": {
            s: sweep(
                s,
                f"acc92/{s}",
                ACC_N,
                ["k=uniform(0.5,2)"],
                seed=0,
                columns=("passed", "k", "peak_abs_input"),
            )
            for s in ACC
        },
        "acc92_cases": {
            "lqg_r2": run("acc92_lqg", "acc92/lqg_r2", ["controller.r=2.0"]),
            "lq_r1": run("acc92_lq", "acc92/lq_r1", ["controller.r=1.0"]),
            "bir21_k0.7": run("acc92_bir21", "acc92/bir21_k0.7", ["plant.k=0.7"]),
            "fc_impulse2": run(
                "acc92_fc", "acc92/fc_impulse2", ["plant.impulse=2", "controller.boundary.f0=6"]
            ),
            "lq_impulse2": run("acc92_lq", "acc92/lq_impulse2", ["plant.impulse=2"]),
            "stable_k": Step(["python", "-m", "funnel_mj.analysis.acc92_stability"], "stdout"),
        },
        "timestep_acc92": {
            "dt_10ms": compare(ACC),
            "dt_1ms": compare(ACC, ACC_FINE_STEP),
        },
    }
)

# docs/sampling.md: every scenario once at each control period (control_every physics steps)
RATE_SCENARIOS = [
    "manutec_r3_fc_mimo",
    "manutec_r3_fc_siso",
    "manutec_r3_erc_siso",
    "manutec_r3_fc_sampled",
    "manutec_r3_fc_reldeg2",
    "manutec_r3_ppi",
    "two_mass_fc",
    "two_mass_erc",
    "two_mass_lq",
]
RATE_GRID = [1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64]
RATE_METRICS = (
    "max_abs_error_motor_deg",
    "max_abs_error_link_deg",
    "max_gain",
    "funnel_violations",
    "iae_load_rad",
    "max_abs_error_load_settled_rad_s",
)
RATE_COLUMNS = ("control_every", "passed", "failed", "reason", *RATE_METRICS)
RATE_COLUMNS += tuple(f"ok_{m}" for m in RATE_METRICS)
RESULTS.update(
    {
        "sampling": {
            s: sweep(
                s,
                f"rate/{s}",
                len(RATE_GRID),
                [f"control_every=grid({','.join(map(str, RATE_GRID))})"],
                columns=RATE_COLUMNS,
            )
            for s in RATE_SCENARIOS
        },
        "sampling_bound": {"fc_sampled": run("manutec_r3_fc_sampled", "rate/fc_sampled_run")},
    }
)

RESULTS["benchmark_quick"] = {
    "quick": [
        "funnel-mj",
        "benchmark",
        "--suite=quick",
        "--json",
        "--no-progress",
        f"--out={RUNS}/benchmark_quick",
    ]
}

# the full suite: every law of the full suite on every task, the suite's own family sizes
RESULTS["benchmark_full"] = {
    "full": [
        "funnel-mj",
        "benchmark",
        "--suite=full",
        "--json",
        "--no-progress",
        f"--out={RUNS}/benchmark_full",
    ]
}

RESULTS["speed"] = {"bench": ["funnel-mj", "bench", "--mujoco-only", "--json"]}

# docs/funnel_family.md: BIR21 and the sampled-data FC, single runs and noise comparisons
R2 = "manutec_r3_fc_reldeg2"
SAMPLED = "manutec_r3_fc_sampled"
SERVO_R2 = "docs/two_mass_fc_reldeg2.toml"
NOISE = {
    "0 / 0": [],
    "1e-4 / 1e-2": ["sensors.pos.noise_std=1e-4", "sensors.vel.noise_std=1e-2"],
    "5e-4 / 5e-2": ["sensors.pos.noise_std=5e-4", "sensors.vel.noise_std=5e-2"],
}
RESULTS.update(
    {
        "funnel_family_runs": {
            "r2_mimo": run(R2, "family/r2_mimo"),
            "r2_siso": run(R2, "family/r2_siso", ["controller.mode=siso"]),
            "r2_small_gain": run(R2, "family/r2_small_gain", ["controller.gain_a=3.0"]),
            "r2_seconds": run(
                R2, "family/r2_seconds", ["init.mode=rest", "controller.time_unit_s=1.0"]
            ),
            "sampled": run(SAMPLED, "family/sampled"),
            "sampled_small_beta": run(SAMPLED, "family/sampled_b45", ["controller.beta_a=4.5"]),
            "sampled_margin1": run(SAMPLED, "family/sampled_m1", ["controller.bound_margin=1.0"]),
            "sampled_rest": run(SAMPLED, "family/sampled_rest", ["init.mode=rest"]),
            "sampled_rest_t0.1": run(
                SAMPLED, "family/sampled_rest_t01", ["init.mode=rest", "controller.time_unit_s=0.1"]
            ),
            "sampled_rest_t1": run(
                SAMPLED, "family/sampled_rest_t1", ["init.mode=rest", "controller.time_unit_s=1.0"]
            ),
            "sampled_mimo": run(SAMPLED, "family/sampled_mimo", ["controller.mode=mimo"]),
            "bir21_acc92_k0.7": run("acc92_bir21", "family/bir21_k07", ["plant.k=0.7"]),
        },
        "funnel_family_servo": {
            "servo_r2": run(SERVO_R2, "family/servo_r2"),
            **{
                f"servo_r2_{i}": run(SERVO_R2, f"family/servo_r2_{i}", sets)
                for i, sets in enumerate(
                    [
                        ["controller.gain_a=1.0"],
                        ["controller.gain_a=20.0"],
                        ["controller.time_unit_s=0.01"],
                        ["controller.time_unit_s=0.2"],
                        ["controller.boundary.f_inf_rad_s=1.0", "controller.gain_a=2.0"],
                        ["controller.derivative_tc_s=0.002", "controller.time_unit_s=0.01"],
                        ["controller.boundary.t_e_s=0.3"],
                        ["plant.a_bl=0.0"],
                    ]
                )
            },
        },
        "funnel_family_noise": {
            **{
                f"mimo {n}": compare(["manutec_r3_fc_mimo", R2, "manutec_r3_fc_siso"], sets)
                for n, sets in NOISE.items()
            },
            **{
                f"siso {n}": [
                    *compare([R2, SAMPLED], ["controller.mode=siso", *sets]),
                    "--allow-differences",
                ]
                for n, sets in NOISE.items()
            },
        },
        "timestep_funnel_family": {
            "dt_0.5ms": compare([R2, "manutec_r3_fc_mimo"]),
            "dt_0.05ms": compare([R2, "manutec_r3_fc_mimo"], FINE_STEP),
        },
    }
)

# docs/disturbances.md: FC MIMO + PI against the P-PI cascade, one override per case
DIST_CASES = {  # label → (case as the page names it, --set items)
    "none": ("none", []),
    "payload": (
        "payload 5 kg at 0.1 m, picked up at 0.05 s¹",
        ['disturbance=[{kind="payload", t_s=0.05, mass_kg=5.0, offset_m=[0.0, 0.0, 0.1]}]'],
    ),
    "impulse": (
        "impulse 500 N (−z) for 10 ms at 1.0 s²",
        ['disturbance=[{kind="impulse", t_s=1.0, duration_s=0.01, force_n=[0.0, 0.0, -500.0]}]'],
    ),
    "dropout": (
        "dropout 10 ms at 1.0 s³",
        ['disturbance=[{kind="dropout", t_s=1.0, duration_s=0.01}]'],
    ),
    "encoder": (
        "encoders: 4096 counts, speed from differences⁴",
        ["sensors.velocity='encoder_difference'", "sensors.encoder_counts_per_rev=4096"],
    ),
    "soft": ("soft joints, `plant.stiffness_scale=0.25`", ["plant.stiffness_scale=0.25"]),
    "inertia": ("`plant.inertia_scale=3.0`", ["plant.inertia_scale=3.0"]),
}
DROPOUTS_S = [0.005, 0.02, 0.05]
RESULTS.update(
    {
        "disturbances": {
            label: compare(["manutec_r3_fc_mimo", "manutec_r3_ppi"], sets)
            for label, (_, sets) in DIST_CASES.items()
        }
        | {
            f"dropout_{d * 1000:g}ms": compare(
                ["manutec_r3_fc_mimo", "manutec_r3_ppi"],
                [f'disturbance=[{{kind="dropout", t_s=1.0, duration_s={d}}}]'],
            )
            for d in DROPOUTS_S
        },
    }
)

RESULTS["handover"] = {
    f"{s} {rule}": run(s, f"handover/{s}_{rule}", [f"init.handover={rule}"])
    for s in ("manutec_r3_fc_mimo", "manutec_r3_fc_reldeg2")
    for rule in ("restart", "continuous")
}

# docs/saturation.md
CT_OMEGAS = [30, 50, 80, 100, 120, 200, 300, 500]
SOFT = ["plant.stiffness_scale=0.5", "plant.friction_scale=3", "plant.payload_mass_kg=5"]
RESULTS.update(
    {
        "saturation": {
            "slide_fc_sat": run("slide_fc_sat", "saturation/slide_fc_sat"),
            "slide_fc": run("slide_fc", "saturation/slide_fc"),
            "feasibility": ["funnel-mj", "feasibility", "manutec_r3_fc_sat", "--json"],
        },
        # reads the sweeps of robustness_ct and robustness_arm: regenerate those first
        "saturation_sweeps": {
            "fc_sat": [
                "funnel-mj",
                "feasibility",
                "manutec_r3_fc_sat",
                f"--sweep={RUNS}/robustness_ct/fc_sat",
                "--json",
            ],
            "fc_mimo_1000": [
                "funnel-mj",
                "feasibility",
                "manutec_r3_fc_mimo",
                f"--sweep={RUNS}/robustness/manutec_r3_fc_mimo",
                "--json",
            ],
        },
        "ct_bandwidth": {
            f"{case} {w}": run(
                name, f"ct_bandwidth/{case}_{w}", [f"controller.omega_rad_s={w}", *sets]
            )
            for w in CT_OMEGAS
            for case, name, sets in (
                ("exact", "manutec_r3_ct", []),
                ("no_payload", "manutec_r3_ct_payload", []),
                ("soft", "manutec_r3_ct", SOFT),
            )
        },
    }
)


@functools.cache
def versions() -> dict[str, str]:
    """Versions of what the numbers depend on, and the git commit of this checkout (read once,
    before the first results file is written)."""
    out = {"python": platform.python_version()}
    for pkg in ("mujoco", "numpy", "numba", "funnel-mj"):
        out[pkg] = metadata.version(pkg)
    from funnel_mj.outputs.run_folder import git_commit

    out["git_commit"] = git_commit()
    if out["git_commit"].endswith("-dirty"):
        print("warning: tracked files differ from the commit; commit first", file=sys.stderr)
    return out


def machine() -> dict[str, Any]:
    """The machine a result ran on (load average: at the end of its runs)."""
    cpu = platform.processor()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        names = re.findall(r"^model name\s*:\s*(.+)$", cpuinfo.read_text(), re.M)
        cpu = names[0] if names else cpu
    return {
        "system": f"{platform.system()} {platform.release()} {platform.machine()}",
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def _run(cmd: Command) -> dict[str, Any]:
    argv = cmd.argv if isinstance(cmd, Step) else cmd
    text = isinstance(cmd, Step) and cmd.reads == "stdout"
    if isinstance(cmd, Step) and not text:  # a fresh folder: a sweep resumes from old chunks
        shutil.rmtree(ROOT / Path(cmd.reads).parent, ignore_errors=True)
    exe = sys.executable if argv[0] == "python" else str(Path(sys.executable).parent / argv[0])
    proc = subprocess.run([exe, *argv[1:]], capture_output=True, text=True, check=False, cwd=ROOT)
    if proc.returncode not in (0, 1):  # 1: a run failed its bounds (a result too)
        raise SystemExit(f"{shlex.join(argv)} exited {proc.returncode}:\n{proc.stderr}")
    if text:
        return {"stdout": proc.stdout}
    if not isinstance(cmd, Step):
        start = re.search(r"^[{\[]", proc.stdout, re.M)  # a line printed before the JSON
        if start is None:
            raise SystemExit(
                f"{shlex.join(argv)} printed no JSON (exit {proc.returncode}):\n"
                f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
            )
        return json.loads(proc.stdout[start.start() :])
    out = json.loads((ROOT / cmd.reads).read_text())
    if cmd.columns:
        from funnel_mj.outputs.columnar import read_sweep_table

        table, _ = read_sweep_table(ROOT / Path(cmd.reads).parent / "sweep.parquet")
        out["rows"] = {c: [_plain(x) for x in table[c]] for c in cmd.columns if c in table}
    return out


def _plain(x: Any) -> Any:
    """A JSON value of one table cell (numpy scalars as Python numbers, NaN as null)."""
    x = x.item() if hasattr(x, "item") else x
    return None if isinstance(x, float) and x != x else x


def regenerate(name: str) -> Path:
    """Run the commands of result ``name`` and write ``docs/results/NAME.json``."""
    runs: dict[str, dict[str, Any]] = {}
    for label, cmd in RESULTS[name].items():
        argv = cmd.argv if isinstance(cmd, Step) else cmd
        runs[label] = {"command": shlex.join(argv), "output": _run(cmd)}
    data = {"versions": versions(), "machine": machine(), "runs": runs}
    path = HERE / f"{name}.json"
    path.write_text(dumps(data))
    return path


def dumps(data: Any) -> str:
    """``data`` as indented JSON with each list of plain values on one line (a sweep's columns)."""
    flat: list[str] = []

    def mark(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: mark(v) for k, v in x.items()}
        if isinstance(x, list) and len(x) > 8 and not any(isinstance(v, dict | list) for v in x):
            flat.append(json.dumps(x))
            return f"\0{len(flat) - 1}\0"
        return [mark(v) for v in x] if isinstance(x, list) else x

    text = json.dumps(mark(data), indent=2)
    return re.sub(r'"\\u0000(\d+)\\u0000"', lambda m: flat[int(m.group(1))], text) + "\n"


# ---------------------------------------------------------------- rendering


def metric(out: dict[str, Any], key: str, scenario: str) -> float | None:
    """The worst-channel value of metric ``key`` (label without its unit) for ``scenario``."""
    for label, row in out["metrics"].items():
        if label.split(" [")[0] == key:
            return row.get(scenario)
    return None


def fmt(x: float | None, digits: int = 3) -> str:
    """``digits`` significant digits, no exponent for ordinary sizes; ``–`` for no value."""
    if x is None:
        return "–"
    if x == 0:
        return "0"
    if abs(x) >= 10**digits:
        return f"{x:.0f}"
    return f"{x:#.{digits}g}".rstrip(".") if abs(x) >= 1e-3 else f"{x:.2e}"


def count(x: float | None) -> str:
    """A count (samples, plants) that a table holds as a float."""
    return "–" if x is None else str(round(x))


def sci(x: float) -> str:
    """Two significant digits as a power of ten: 1.1·10⁶."""
    m, e = f"{x:.1e}".split("e")
    sup = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return f"{m}·10{str(int(e)).translate(sup)}"


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


PAPER_COLS = ["FC MIMO + PI", "FC SISO + PI", "ERC SISO + PI", "P-PI cascade (MSL gains)"]
PAPER_ROWS = [  # (label, metric key, digits)
    ("max motor-side error [°]", "max_abs_error_motor_deg", 3),
    ("max link-side error [°]", "max_abs_error_link_deg", 3),
    ("funnel (tube) violations", "funnel_violations", 3),
    ("peak gain α [A/rad]", "max_gain", 4),
    ("peak current [A] (limit 9 A)", "peak_input", 3),
    ("control energy ∫i² dt [A²·s]", "control_energy", 3),
]


def view_paper(data: dict[str, Any], run: str = "settle") -> str:
    out = data["runs"][run]["output"]
    rows = []
    for label, key, digits in PAPER_ROWS:
        cells = [fmt(metric(out, key, s), digits) for s in PAPER]
        if key in ("funnel_violations", "max_gain"):
            cells[-1] = "–"  # the cascade has no funnel
        rows.append([label, *cells])
    return _table(["metric (worst axis)", *PAPER_COLS], rows)


def view_paper_rest(data: dict[str, Any]) -> str:
    return view_paper(data, "rest")


def view_msl(data: dict[str, Any]) -> str:
    out = data["runs"]["steady_state"]["output"]
    rows = [
        ("max motor-side error [°]", "max_abs_error_motor_deg"),
        ("max link-side error [°]", "max_abs_error_link_deg"),
        ("IAE motor side [rad·s]", "iae_motor"),
        ("peak current [A]", "peak_input"),
        ("control energy ∫i² dt [A²·s]", "control_energy"),
    ]
    names = ["msl_fullrobot_ppi", "msl_fullrobot_fc_mimo"]
    body = [[label, *(fmt(metric(out, k, s)) for s in names)] for label, k in rows]
    head = ["metric (worst axis)", "P-PI cascade (MSL gains)", "FC MIMO + PI (paper gains)"]
    return _table(head, body)


def view_two_mass(data: dict[str, Any]) -> str:
    r = {k: v["output"] for k, v in data["runs"].items()}
    cols = [("nominal", s) for s in SERVO] + [("nominal_no_aw", s) for s in SERVO]
    head = ["IAE load speed [rad]", "FC + PI", "ERC + PI", "LQ + I"]
    head += ["FC + PI, no AW", "ERC + PI, no AW", "LQ + I, no AW"]

    def row(label: str, key: str, dev: bool) -> list[str]:
        cells = []
        for run, s in cols:
            run = run.replace("nominal", "deviated") if dev else run
            v = metric(r[run], key, s)
            cells.append("–" if key == "funnel_violations" and s == "two_mass_lq" else fmt(v))
        return [label, *cells]

    rows = [
        row("nominal", "iae_load_rad", False),
        row("deviated", "iae_load_rad", True),
        row("funnel violations, deviated", "funnel_violations", True),
        row("settled error, nominal [rad/s]", "max_abs_error_load_settled_rad_s", False),
    ]
    return _table(head, rows)


ACC_KEYS = ["settling_time_s", "peak_abs_input", "control_energy"]
SERVO_KEYS = ["iae_load_rad", "max_abs_error_load_settled_rad_s", "max_gain", "peak_input"]


def refinement(data: dict[str, Any]) -> list[tuple[str, str, float, float, float]]:
    """(scenario, metric, coarse, fine, relative change) for every metric the tables show."""
    coarse, fine = (r["output"] for r in data["runs"].values())
    names = coarse["scenarios"]
    if names[0].startswith("manutec"):
        keys = [k for _, k, _ in PAPER_ROWS]
    else:
        keys = ACC_KEYS if names[0].startswith("acc92") else SERVO_KEYS
    out = []
    for s in names:
        for key in keys:
            a, b = metric(coarse, key, s), metric(fine, key, s)
            if a is None or b is None or key == "funnel_violations":
                continue
            out.append((s, key, a, b, abs(b - a) / abs(a) if a else 0.0))
    return out


def _dt_label(run: str) -> str:
    """``dt_0.5ms`` → ``dt 0.5 ms``."""
    return run.replace("_", " ").replace("ms", " ms")


def view_timestep(data: dict[str, Any]) -> str:
    rows = [
        [f"`{s}`", k, fmt(a, 4), fmt(b, 4), f"{100 * rel:.2f} %"]
        for s, k, a, b, rel in refinement(data)
    ]
    worst = max(r[-1] for r in refinement(data))
    head = ["scenario", "metric", *(_dt_label(k) for k in data["runs"]), "change"]
    return _table(head, rows) + f"\n\nLargest change: {100 * worst:.2f} %."


def view_versions(data: dict[str, Any]) -> str:
    v = data["versions"]
    pairs = ", ".join(f"{k} {v[k]}" for k in ("python", "mujoco", "numpy", "numba", "funnel-mj"))
    cmds = "\n".join(f"    {r['command']}" for r in data["runs"].values())
    commit = v["git_commit"][:12] + ("-dirty" if v["git_commit"].endswith("-dirty") else "")
    return f"Measured with {pairs} (commit `{commit}`) by\n\n{cmds}"


# ---------------------------------------------------------------- sweeps (docs/robustness.md)

ARM_LIMIT_A = 9.0  # the Manutec scenarios' current limit [A]
ARM_NAMES = {
    "manutec_r3_fc_mimo": "FC MIMO + PI",
    "manutec_r3_fc_siso": "FC SISO + PI",
    "manutec_r3_ppi": "P-PI cascade (MSL gains)",
}
CT_NAMES = {  # label → (row name, what its model knows)
    "fc_mimo": ("FC MIMO + PI", "none"),
    "fc_siso": ("FC SISO + PI", "none"),
    "fc_sat": ("FC MIMO + PI, saturation-aware", "none"),
    "ppi": ("P-PI cascade (MSL gains)", "none"),
    "ct": ("CT, exact nominal model", "15 kg at the file's position"),
    "ct_payload": ("CT, payload unknown", "no payload"),
    "ct_0.8": ("CT, masses and inertias −20 %", "`model_error = 0.8`"),
    "ct_1.2": ("CT, masses and inertias +20 %", "`model_error = 1.2`"),
}
PAYLOAD_BINS = [0.0, 5.0, 10.0, 12.5, 15.0]


def _pct(k: int, n: int) -> str:
    return f"{100 * k / n:.1f} % ({k}/{n})"


def _pct_short(x: float) -> str:
    return "–" if x != x else f"{100 * x:.1f} %"


class Family:
    """One sweep of a results file: its summary and the kept columns of its rows."""

    def __init__(self, out: dict[str, Any]) -> None:
        self.summary = out
        self.rows = out["rows"]
        self.n = int(out["n"])
        self.passed = [bool(p) for p in self.rows["passed"]]

    def pct(self, key: str, q: str) -> float:
        """Percentile ``q`` ("50", "90", "99", "100") of metric ``key`` as the sweep printed it."""
        v = self.summary["percentiles"][key][q]
        return float("nan") if v is None else float(v)  # null: no finite value

    def col(self, key: str) -> list[float]:
        if key not in self.rows:  # a column the law's rows lack (no funnel)
            return [float("nan")] * self.n
        return [float("nan") if v is None else float(v) for v in self.rows[key]]

    def failing(self) -> list[int]:
        return [i for i, p in enumerate(self.passed) if not p]

    def at_limit(self, i: int) -> bool:
        return self.col("peak_input")[i] >= ARM_LIMIT_A * (1 - 1e-9)

    def causes(self) -> tuple[int, int, int]:
        """Failing plants: (at the current limit, below it, diverged)."""
        failed = [bool(f) for f in self.rows["failed"]]
        bad = [i for i in self.failing() if not failed[i]]
        at = sum(self.at_limit(i) for i in bad)
        return at, len(bad) - at, sum(failed)

    def left(self, key: str) -> int | None:
        """Plants with ``key`` > 0 (a funnel left); None for a law without a funnel."""
        v = self.col(key)
        return None if all(x != x for x in v) else sum(x > 0 for x in v)

    def by_bin(self, key: str, edges: list[float]) -> list[tuple[int, float]]:
        """(plants, pass rate) per bin ``edges[i] ≤ key < edges[i+1]`` (the last bin closed)."""
        x, out = self.col(key), []
        for j, (lo, hi) in enumerate(itertools.pairwise(edges)):
            last = j == len(edges) - 2
            sel = [p for v, p in zip(x, self.passed, strict=True) if lo <= v and (v < hi or last)]
            out.append((len(sel), sum(sel) / len(sel) if sel else float("nan")))
        return out


def _families(data: dict[str, Any]) -> dict[str, Family]:
    return {label: Family(r["output"]) for label, r in data["runs"].items()}


def view_robustness_arm(data: dict[str, Any]) -> str:
    rows = []
    for s, f in _families(data).items():
        err = " / ".join(
            fmt(f.pct("max_abs_error_motor_deg", q)) for q in ("50", "90", "99", "100")
        )
        left = f.left("funnel_violations")
        fails = f.failing()
        at = sum(f.at_limit(i) for i in fails)
        rows.append(
            [
                ARM_NAMES[s],
                _pct(sum(f.passed), f.n),
                err,
                "–" if left is None else str(left),
                f"{at}/{len(fails)}",
            ]
        )
    head = [
        "controller",
        "pass rate",
        "max motor error p50 / p90 / p99 / max [°]",
        "plants with a funnel violation",
        "failing plants at the 9 A limit",
    ]
    return _table(head, rows)


def _bins_table(fams: dict[str, Family], names: list[str]) -> str:
    cols = [f.by_bin("payload_mass_kg", PAYLOAD_BINS) for f in fams.values()]
    rows = []
    for j, (lo, hi) in enumerate(itertools.pairwise(PAYLOAD_BINS)):
        rows.append([f"{lo:g}–{hi:g}", str(cols[0][j][0]), *(_pct_short(c[j][1]) for c in cols)])
    return _table(["payload [kg]", "plants", *names], rows)


def view_robustness_arm_bins(data: dict[str, Any]) -> str:
    return _bins_table(_families(data), ["FC MIMO", "FC SISO", "P-PI cascade"])


def view_robustness_arm_findings(data: dict[str, Any]) -> str:
    fams = _families(data)
    mimo, siso, ppi = (fams[s] for s in ARM_FAMILY)
    rates = [100 * sum(f.passed) / f.n for f in (mimo, siso)]
    fc_fail = [i for f in (mimo, siso) for i in f.failing()]
    fc_sat = all(f.at_limit(i) for f in (mimo, siso) for i in f.failing())
    below10 = min(f.by_bin("payload_mass_kg", [0.0, 10.0, 15.0])[0][1] for f in (mimo, siso))
    ppi_fail = ppi.failing()
    ppi_sat = [i for i in ppi_fail if ppi.at_limit(i)]
    ppi_other = [i for i in ppi_fail if not ppi.at_limit(i)]
    mot, link, cur = (
        ppi.col(k) for k in ("max_abs_error_motor_deg", "max_abs_error_link_deg", "peak_input")
    )
    only_fc = len(set(mimo.failing()) - set(ppi_fail))
    only_ppi = len(set(ppi_fail) - set(mimo.failing()))
    both = len(set(ppi_fail) & set(mimo.failing()))
    worst = max(f.pct("max_abs_error_motor_deg", "100") for f in (mimo, siso, ppi))

    def rng(v: list[float], idx: list[int], unit: str, d: int = 2) -> str:
        lo, hi = min(v[i] for i in idx), max(v[i] for i in idx)
        return f"{lo:.{d}f}–{hi:.{d}f}{unit}"

    out = [
        f"* With unchanged gains and a model-free start, FC keeps both 0.5° bounds on "
        f"{min(rates):.1f}–{max(rates):.1f} % of the plants. Its median motor error is "
        f"{fmt(mimo.pct('max_abs_error_motor_deg', '50'))}° (MIMO), against the cascade's "
        f"{fmt(ppi.pct('max_abs_error_motor_deg', '50'))}°, and its 90th percentile is "
        f"{fmt(mimo.pct('max_abs_error_motor_deg', '90'))}° against "
        f"{fmt(ppi.pct('max_abs_error_motor_deg', '90'))}°.",
        (
            "* Every FC failure is a plant that drove a current to the 9 A limit"
            if fc_sat
            else f"* Of the {len(fc_fail)} FC failures, not all reached the 9 A limit"
        )
        + f": heavy payloads held away from the flange. The pass rate is ≥ "
        f"{100 * below10:.1f} % below 10 kg. The funnel guarantee assumes the input is not "
        "bounded, and here it is.",
        f"* The cascade fails {len(ppi_fail)} plants (FC MIMO {len(mimo.failing())}), not the "
        f"same ones. {len(ppi_sat)} of its failures saturate, like FC's.",
    ]
    if ppi_other:
        out[-1] += (
            f" The other {len(ppi_other)} keep every current below the limit "
            f"({rng(cur, ppi_other, ' A', 1)}): motor side {rng(mot, ppi_other, '°')}, link side "
            f"{rng(link, ppi_other, '°', 3)} against the 0.5° bound."
        )
    out[-1] += (
        f" FC MIMO fails {only_fc} plants that the cascade passes, and the cascade fails "
        f"{only_ppi} that FC passes; {both} fail under both."
    )
    out.append(
        f"* Once the input saturates the error grows large (up to {worst:.0f}°), because the PI "
        "integrator winds up. These scenarios keep the paper's setting, without anti-windup, for "
        "every controller."
    )
    return "\n".join(out)


def view_robustness_ct(data: dict[str, Any]) -> str:
    rows = []
    for label, f in _families(data).items():
        name, model = CT_NAMES[label]
        err = " / ".join(fmt(f.pct("max_abs_error_motor_deg", q)) for q in ("50", "90", "100"))
        left, cust = f.left("funnel_violations"), f.left("customer_funnel_violations")
        shown = "–" if cust is None else str(cust)
        if label == "fc_sat":
            shown += f" ({left})"
        at, below, div = f.causes()
        rows.append([name, model, _pct(sum(f.passed), f.n), err, shown, f"{at} / {below} / {div}"])
    head = [
        "controller",
        "model",
        "pass rate",
        "max motor error p50 / p90 / max [°]",
        "plants that left the customer funnel ∂F_des (its own, widened funnel)",
        "failing: at the 9 A limit / below it / diverged",
    ]
    return _table(head, rows)


def view_robustness_ct_bins(data: dict[str, Any]) -> str:
    names = ["FC MIMO", "FC SISO", "FC MIMO, saturation-aware", "P-PI", "CT exact"]
    names += ["CT payload unknown", "CT −20 %", "CT +20 %"]
    return _bins_table(_families(data), names)


def view_robustness_two_mass(data: dict[str, Any]) -> str:
    names = {
        "two_mass_fc": "FC + PI",
        "two_mass_erc": "ERC + PI",
        "two_mass_lq": "LQ, nominal design",
    }
    rows = []
    for s, f in _families(data).items():
        b = f.summary["bounds"]
        iae = b["iae_load_rad"]["limit"]
        settled = b["max_abs_error_load_settled_rad_s"]["limit"]
        fv = b.get("funnel_violations")

        def p3(key: str, f: Family = f) -> str:
            return " / ".join(f"{f.pct(key, q):.2f}" for q in ("50", "90", "100"))

        rows.append(
            [
                f"{names[s]} (bounds: IAE {iae:g}, settled {settled:g})",
                _pct_short(sum(f.passed) / f.n),
                "–" if fv is None else f"{fv['ok']}/{f.n}",
                f"{b['iae_load_rad']['ok']}/{f.n}",
                f"{b['max_abs_error_load_settled_rad_s']['ok']}/{f.n}",
                p3("iae_load_rad"),
                p3("max_abs_error_load_settled_rad_s"),
            ]
        )
    head = ["controller", "pass rate", "no funnel violation", "IAE ≤ bound"]
    head += ["settled error ≤ bound", "IAE p50 / p90 / max [rad]"]
    head += ["settled error p50 / p90 / max [rad/s]"]
    return _table(head, rows)


THETA_BINS = [0.5, 1.0, 1.5, 2.0, 3.0, 4.0]


def view_robustness_two_mass_bins(data: dict[str, Any]) -> str:
    fams = _families(data)
    cols = []
    for f in fams.values():
        x, iae = f.col("theta_a_scale"), f.col("iae_load_rad")
        col = []
        for j, (lo, hi) in enumerate(itertools.pairwise(THETA_BINS)):
            last = j == len(THETA_BINS) - 2
            sel = [i for i, v in enumerate(x) if lo <= v and (v < hi or last)]
            rate = sum(f.passed[i] for i in sel) / len(sel)
            col.append((len(sel), rate, statistics.median(iae[i] for i in sel)))
        cols.append(col)
    rows = []
    for j, (lo, hi) in enumerate(itertools.pairwise(THETA_BINS)):
        cells = [f"{_pct_short(c[j][1])} / {c[j][2]:.2f}" for c in cols]
        rows.append([f"{lo:g}–{hi:g}", str(cols[0][j][0]), *cells])
    head = ["Θ_A scale", "plants", "FC + PI: pass / IAE p50 [rad]"]
    head += ["ERC + PI: pass / IAE p50 [rad]", "LQ: pass / IAE p50 [rad]"]
    return _table(head, rows)


THETA_FEASIBLE = 1.53  # Θ_A scale above which the torque limit forbids the settle window


def view_robustness_two_mass_findings(data: dict[str, Any]) -> str:
    names = {"two_mass_fc": "FC", "two_mass_erc": "ERC", "two_mass_lq": "LQ"}
    fams = _families(data)
    rates = {}
    for s, f in fams.items():
        sel = [i for i, x in enumerate(f.col("theta_a_scale")) if x < THETA_FEASIBLE]
        rates[names[s]] = (len(sel), sum(f.passed[i] for i in sel) / len(sel))
    n = next(iter(rates.values()))[0]
    order = sorted(rates, key=lambda k: -rates[k][1])
    said = ", ".join(f"{k} {100 * rates[k][1]:.1f} %" for k in order)
    return f"* On the {n} plants with Θ_A below that, {said} pass."


def view_timestep_short(data: dict[str, Any]) -> str:
    """One sentence: the largest change of the shown metrics under the refined step."""
    s, k, a, b, rel = max(refinement(data), key=lambda r: r[-1])
    coarse, fine = data["runs"]
    names = ", ".join(f"`{n}`" for n in data["runs"][coarse]["output"]["scenarios"])
    parts = data["runs"][fine]["command"].split("--set=")[1:]
    sets = " ".join(f"--set {x.replace(' --json', '').strip()}" for x in parts)
    return (
        f"Refining the physics step from {coarse[3:-2]} ms to {fine[3:-2]} ms with the control "
        f"period unchanged (`{sets}`) moves the nominal-plant metrics of {names} by at most "
        f"{100 * rel:.2f} % (`{s}`, {k}: {fmt(a, 4)} → {fmt(b, 4)})."
    )


# ---------------------------------------------------------------- the ACC benchmark (docs/acc92.md)

ACC_READS = {
    "acc92_fc": "x1, x2, v1, v2",
    "acc92_fc_obs": "x2",
    "acc92_bir21": "x2, v2, a2",
    "acc92_lq": "x1, x2, v1, v2",
    "acc92_lqg": "x2",
    "acc92_lmi": "x2",
}


def view_acc92(data: dict[str, Any]) -> str:
    out = data["runs"]["nominal"]["output"]
    rows = [["spec", "x2", "≤ 15", "≤ 1", "small", "< 0", ""]]
    for s in ACC:
        ok = out["passed"][s]
        rows.append(
            [
                f"`{s}`",
                ACC_READS[s],
                f"{metric(out, 'settling_time_s', s):.2f}",
                fmt(metric(out, "peak_abs_input", s)),
                fmt(metric(out, "control_energy", s)),
                fmt(metric(out, "max_pole_real_1_s", s)),
                "pass (exit 0)" if ok else "fail (exit 1)",
            ]
        )
    head = ["scenario", "reads", "settling time [s]", "peak \\|u\\|", "∫u² dt"]
    head += ["max Re(pole) [1/s]", "verdict"]
    return _table(head, rows)


def _miss(b: dict[str, Any]) -> str:
    lo, hi = b["p_miss_95ci"]
    return f"{fmt(b['p_miss'])} ({fmt(lo, 2)}–{fmt(hi, 2)})"


def view_acc92_family(data: dict[str, Any]) -> str:
    rows = []
    for s, f in _families(data).items():
        b = f.summary["bounds"]
        ks = [k for k, p in zip(f.col("k"), f.passed, strict=True) if p]
        ts = f.pct("settling_time_s", "50")
        rows.append(
            [
                f"`{s}`",
                _miss(b["stable"]),
                _miss(b["settling_time_s"]),
                _miss(b["peak_abs_input"]),
                "not settled" if ts != ts or ts == float("inf") else f"{ts:.2f}",
                f"{min(ks):.2f}–{max(ks):.2f}" if ks else "none",
            ]
        )
    head = ["scenario", "P(unstable)", "P(Ts > 15 s)", "P(peak \\|u\\| > 1)", "Ts p50 [s]"]
    head += ["passing k"]
    return _table(head, rows)


def view_acc92_family_facts(data: dict[str, Any]) -> str:
    fams = _families(data)
    fc, bir = fams["acc92_fc"], fams["acc92_bir21"]
    over = sum(u > 1 for u in bir.col("peak_abs_input")) / bir.n
    rate = 100 * sum(fc.passed) / fc.n
    return (
        f"{bir.n} plants per law. `acc92_fc` meets all specs on {rate:.1f} % "
        f"of them, with a commanded |u| of at most {fc.pct('peak_abs_input', '100'):.2f}; "
        f"`acc92_bir21` commands |u| > 1 on {100 * over:.0f} % of them, up to "
        f"{sci(bir.pct('peak_abs_input', '100'))} N before the clip."
    )


def _m(data: dict[str, Any], run: str, key: str) -> Any:
    m = data["runs"][run]["output"]["metrics"][key]
    return m[0] if isinstance(m, list) else m


def view_acc92_cases(data: dict[str, Any]) -> str:
    r = data["runs"]
    fc = r["fc_impulse2"]["output"]
    bir = r["bir21_k0.7"]["output"]
    gain = fmt(_m(data, "fc_impulse2", "max_gain"))
    return "\n".join(
        [
            f"- `funnel-mj run acc92_lqg --set controller.r=2.0` (the LQ's weight on the LQG): "
            f"settling time {_m(data, 'lqg_r2', 'settling_time_s'):.1f} s, exit "
            f"{0 if r['lqg_r2']['output']['passed'] else 1}.",
            f"- `funnel-mj run acc92_lq --set controller.r=1.0` (the LQ with r = 1): commanded "
            f"|u| {fmt(_m(data, 'lq_r1', 'peak_abs_input'))}, exit "
            f"{0 if r['lq_r1']['output']['passed'] else 1}.",
            f"- `funnel-mj run acc92_bir21 --set plant.k=0.7`: "
            f"{bir['intermediate_exits']['any']} samples with some "
            f"‖e_k‖ ≥ 1 (`intermediate_exits`), exit {0 if bir['passed'] else 1}.",
            f"- `funnel-mj run acc92_fc --set plant.impulse=2 --set controller.boundary.f0=6`: "
            f"{fc['funnel_violations']} funnel violations, peak gain {gain}, "
            f"commanded |u| {fmt(_m(data, 'fc_impulse2', 'peak_abs_input'), 4)}, saturated "
            f"{_duty(fc['metrics'])} of the samples, settling time "
            f"{_m(data, 'fc_impulse2', 'settling_time_s'):.1f} s.",
            f"- `funnel-mj run acc92_lq --set plant.impulse=2`: settling time "
            f"{_m(data, 'lq_impulse2', 'settling_time_s'):.1f} s, commanded |u| "
            f"{fmt(_m(data, 'lq_impulse2', 'peak_abs_input'))}.",
        ]
    )


def view_acc92_stable_k(data: dict[str, Any]) -> str:
    lines = data["runs"]["stable_k"]["output"]["stdout"].splitlines()
    rows = [ln.split(None, 1) for ln in lines[1:] if ln.strip()]
    body = [[f"`{name}`", ks.replace("..", "–")] for name, ks in rows]
    return _table(["scenario", "stable k [N/m] (grid 0.30…3.00, step 0.01)"], body)


# ---------------------------------------------------------------- control rate (docs/sampling.md)

PHYSICS_STEP_S = 0.0005  # both plants' physics step in the rate sweeps [s]
RATE_NAMES = {
    "manutec_r3_fc_mimo": ("arm", "FC MIMO + PI"),
    "manutec_r3_fc_siso": ("arm", "FC SISO + PI"),
    "manutec_r3_erc_siso": ("arm", "ERC SISO + PI"),
    "manutec_r3_fc_sampled": ("arm", "sampled-data FC, per joint"),
    "manutec_r3_fc_reldeg2": ("arm", "BIR21 r = 2, MIMO"),
    "manutec_r3_ppi": ("arm", "P-PI cascade"),
    "two_mass_fc": ("two-mass", "FC + PI"),
    "two_mass_erc": ("two-mass", "ERC + PI"),
    "two_mass_lq": ("two-mass", "LQ + I"),
}
RATE_SHOWN = {  # metric → (label, unit, digits)
    "max_abs_error_motor_deg": ("motor", "°", 3),
    "max_abs_error_link_deg": ("link", "°", 3),
    "max_gain": ("gain", "", 4),
    "funnel_violations": ("violations", "", 3),
    "iae_load_rad": ("IAE", " rad", 3),
    "max_abs_error_load_settled_rad_s": ("settled error", " rad/s", 3),
}


def _ms(k: int) -> str:
    return f"{k * PHYSICS_STEP_S * 1000:g} ms"


def _rate_cells(rows: dict[str, list[Any]], i: int, keys: list[str]) -> str:
    out = []
    for key in keys:
        v = rows.get(key, [None] * (i + 1))[i]
        if v is None:
            continue
        label, unit, d = RATE_SHOWN[key]
        if key == "funnel_violations":
            out.append(f"{label} {int(v)}")
        elif key == "max_gain":
            if "max_abs_error_motor_deg" in rows:  # the arm's gain; the servo's is not shown
                out.append(f"{label} {fmt(float(v), d)} A/rad")
        else:
            out.append(f"{label} {fmt(float(v), d)}{unit}")
    return ", ".join(out)


def rate_edges(rows: dict[str, list[Any]]) -> tuple[int | None, int | None]:
    """(largest period every period up to which passes, the next period of the grid)."""
    order = sorted(range(len(rows["control_every"])), key=lambda i: rows["control_every"][i])
    last = None
    for i in order:
        if not rows["passed"][i]:
            return last, i
        last = i
    return last, None


def view_sampling(data: dict[str, Any]) -> str:
    body = []
    for s, r in data["runs"].items():
        rows = r["output"]["rows"]
        plant, name = RATE_NAMES[s]
        ok, bad = rate_edges(rows)
        shown = [k for k in RATE_SHOWN if k in rows and k != "funnel_violations"]
        if ok is None:
            holds, best = "none", "–"
        else:
            k = rows["control_every"][ok]
            holds, best = f"{k} steps = **{_ms(k)}**", _rate_cells(rows, ok, shown)
        if bad is None:
            first = "none on the grid"
        else:
            k = rows["control_every"][bad]
            broke = [m for m in RATE_SHOWN if rows.get(f"ok_{m}", [True] * (bad + 1))[bad] is False]
            if rows["failed"][bad]:
                first = f"{_ms(k)}: simulation failed ({rows['reason'][bad]})"
            else:
                first = f"{_ms(k)}: " + (_rate_cells(rows, bad, broke) or "a bound failed")
        body.append([plant, f"{name} (`{s}`)", holds, first, best])
    head = ["plant", "controller (scenario)", "holds up to", "first failure"]
    head += ["worst metric at the largest passing period"]
    return _table(head, body)


def view_sampling_bound(data: dict[str, Any]) -> str:
    sd = data["runs"]["fc_sampled"]["output"]["sampled_data"]
    tau, beta_c, beta = sd["tau_star_s"], sd["beta_certified_a"], sd["beta_a"]
    return (
        f"τ* = {tau:.3g} s = {tau * 1000:.3g} ms for `manutec_r3_fc_sampled` (with its "
        f"certified β* = {beta_c:.0f} A; the law runs with β = {beta:g} A), "
        f"{PHYSICS_STEP_S / tau:.3g}× shorter than the 0.5 ms physics step "
        "(`funnel-mj run manutec_r3_fc_sampled`, `summary.json` `sampled_data`)."
    )


# ---------------------------------------------------------------- benchmark (results/benchmark.md)

ARM_LAWS = ["fc_mimo", "erc_siso", "computed_torque", "pid_nominal", "pid_hand", "ppi", "pid_relay"]
SERVO_LAWS = ["two_mass_fc", "two_mass_erc", "two_mass_lq"]
ACC_LAWS = ["acc92_fc", "acc92_bir21", "acc92_fc_obs", "acc92_lq", "acc92_lqg", "acc92_lmi"]
BENCH_GROUPS: dict[str, tuple[list[str], list[str], tuple[str, ...]]] = {
    # group → (tasks, laws, what a cell shows besides the error)
    "arm": (["r3_paper_move", "r3_family"], ARM_LAWS, ()),
    "transfer": (["ur5_move", "panda_move", "z1_move"], ARM_LAWS, ()),
    "sensors": (
        ["r3_noisy_sensors", "r3_very_noisy_sensors", "r3_encoder"],
        ARM_LAWS,
        ("chatter",),
    ),
    "disturbances": (["r3_payload_pickup", "r3_impulse", "r3_dropout"], ARM_LAWS, ("link",)),
    "stress": (["r3_soft_joints", "r3_heavy_rotors", "r3_msl_path"], ARM_LAWS, ("link", "chatter")),
    "two_mass": (
        ["two_mass_nominal", "two_mass_deviated", "two_mass_family"],
        SERVO_LAWS,
        ("chatter",),
    ),
    "acc92": (["acc92_k_family"], ACC_LAWS, ()),
}


def _bench_cell(row: dict[str, Any] | None, extra: tuple[str, ...]) -> str:
    if row is None:
        return "–"
    deg = row["error"].startswith("max_abs_error_motor_deg")
    unit = "°" if deg else (" rad" if row["error"].startswith("iae") else " m")
    err = fmt(row["error_p50"]) + unit
    if row["n"] > 1:
        err = f"{fmt(row['error_p50'])} / {fmt(row['error_p90'])}{unit}"
    parts = [err]
    if "link" in extra and row.get("link_error_p90_deg") is not None:
        parts.append(f"link {fmt(row['link_error_p90_deg'])}°")
    if "chatter" in extra:
        parts.append(f"chatter {fmt(row['chatter_p50'], 2)} {'A' if deg else 'N·m'}")
    cell = ", ".join(parts)
    k = round(row["pass_rate"] * row["n"])
    if row["n"] > 1:
        return f"{cell}; passes {k}/{row['n']}"
    return cell if k == 1 else f"{cell} (fails)"


FULL_ARM_LAWS = ["fc_mimo", "fc_siso", "fc_sat", "fc_reldeg2", "fc_sampled", "erc_siso"]
FULL_ARM_LAWS += ARM_LAWS[2:]
FULL_GROUPS = {
    "arm": (["r3_paper_move", "r3_family"], FULL_ARM_LAWS, ("link",)),
    "transfer": (["ur5_move", "panda_move", "z1_move"], FULL_ARM_LAWS, ()),
    "sensors": (BENCH_GROUPS["sensors"][0], FULL_ARM_LAWS, ("chatter",)),
    "disturbances": (BENCH_GROUPS["disturbances"][0], FULL_ARM_LAWS, ("link",)),
    "stress": (BENCH_GROUPS["stress"][0], FULL_ARM_LAWS, ("link", "chatter")),
    "two_mass": BENCH_GROUPS["two_mass"],
    "acc92": BENCH_GROUPS["acc92"],
}


def view_benchmark(
    data: dict[str, Any], group: str, run: str = "quick", groups: Any = BENCH_GROUPS
) -> str:
    card = data["runs"][run]["output"]
    tasks, laws, extra = groups[group]
    by = {(r["task"], r["law"]): r for r in card["rows"]}
    tuning = {r["law"]: r["tuning"] for r in card["rows"]}
    laws = [law for law in laws if any((t, law) in by for t in tasks)]
    head = ["task", *(f"{law} ({tuning[law]})" for law in laws)]
    body = [[t, *(_bench_cell(by.get((t, law)), extra) for law in laws)] for t in tasks]
    return _table(head, body)


def view_benchmark_pid_nominal(data: dict[str, Any]) -> str:
    card = data["runs"]["quick"]["output"]
    rep = next(law for law in card["laws"] if law["name"] == "pid_nominal")["tuning_report"]
    r = rep["r3_paper_move"]
    wn, modes = r["omega_n_rad_s"], r["elastic_mode_rad_s"]
    elastic = [i for i, m in enumerate(modes) if m is not None]
    rigid = sorted({round(wn[i]) for i, m in enumerate(modes) if m is None})
    return (
        f"On the Manutec r3 this gives ω_n = {' / '.join(f'{wn[i]:.0f}' for i in elastic)} rad/s "
        f"on the elastic axes {elastic[0] + 1}–{elastic[-1] + 1} (modes "
        f"{' / '.join(f'{modes[i]:.0f}' for i in elastic)} rad/s) and "
        f"{' / '.join(map(str, rigid))} rad/s on the wrist (0.5 ms control period; the "
        "scorecard's `laws[].tuning_report`)."
    )


def view_benchmark_answer(data: dict[str, Any], run: str = "full") -> str:
    """Per tuning protocol, its best law on each family task (most plants passed, then the
    smaller median error) and on the single-plant arm tasks (most passed)."""
    card = data["runs"][run]["output"]
    tunings = ("spec", "nominal_model", "plant_trial")
    rows = card["rows"]
    units = {"max_abs_error_motor_deg": "°", "iae_load_rad": " rad"}

    def best(cands: list[dict[str, Any]]) -> str:
        if not cands:
            return "–"
        r = max(cands, key=lambda x: (x["pass_rate"], -(x["error_p50"] or math.inf)))
        unit = units.get(r["error"].split(" ")[0], " m")
        k = round(r["pass_rate"] * r["n"])
        return f"`{r['law']}` passes {k}/{r['n']}, median {fmt(r['error_p50'])}{unit}"

    body = []
    for task in card["family_plants"]:
        body.append([task, *(best([r for r in rows if r["task"] == task and r["tuning"] == t])
                             for t in tunings)])  # fmt: skip
    singles = sorted({r["task"] for r in rows if r["n"] == 1 and r["error"].endswith("[deg]")})
    cells = []
    for t in tunings:
        passed: dict[str, int] = {}
        for r in rows:
            if r["task"] in singles and r["tuning"] == t:
                passed[r["law"]] = passed.get(r["law"], 0) + int(r["pass_rate"] == 1.0)
        law = max(passed, key=lambda x: passed[x]) if passed else None
        cells.append("–" if law is None else f"`{law}` passes {passed[law]}/{len(singles)}")
    body.append(["arm tasks with one plant", *cells])
    return _table(["task", *(f"best `{t}` law" for t in tunings)], body)


def _bench_view(group: str) -> Callable[[dict[str, Any]], str]:
    return functools.partial(view_benchmark, group=group)


# ---------------------------------------------------------------- speed (results/speed.md)


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` → ``{"a.b": 1}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out |= _flat(v, key + ".")
        else:
            out[key] = v
    return out


def _speed(data: dict[str, Any]) -> dict[str, Any]:
    return data["runs"]["bench"]["output"]


def view_speed_verdicts(data: dict[str, Any]) -> str:
    out = _speed(data)
    flat = _flat({k: v for k, v in out.items() if k != "verdicts"})
    rows = []
    for name, v in out["verdicts"].items():
        got = flat.get(name)
        shown = fmt(got) if isinstance(got, int | float) else "–"
        rows.append([f"`{name}`", shown, v["target"], "met" if v["met"] else "missed"])
    return _table(["figure", "measured", "target", "verdict"], rows)


#: the figures of ``speed:where`` (docs/bench_mujoco.md), left out of ``speed:figures``
SPEED_WHERE = (
    "step_us_by_scenario", "replay_over_rollout_by_scenario", "law_share_by_scenario",
    "split_max_state_diff_by_scenario",
)  # fmt: skip


def view_speed_figures(data: dict[str, Any]) -> str:
    out = _speed(data)
    judged = set(out["verdicts"])
    flat = _flat({k: v for k, v in out.items() if k not in ("verdicts", *SPEED_WHERE)})
    rows = [
        [f"`{k}`", fmt(v) if isinstance(v, float) else str(v)]
        for k, v in flat.items()
        if k not in judged and isinstance(v, int | float) and not isinstance(v, bool)
    ]
    return _table(["figure", "measured"], rows)


def view_speed_summary(data: dict[str, Any]) -> str:
    """The README's speed lines: each ratio family as its range and how many meet the target."""
    out = _speed(data)
    verdicts = out.get("verdicts", {})
    rows = []
    families = (
        ("rollout", "arm scenarios, over `mujoco.rollout` of the same inputs"),
        ("replay", "two-mass servo, over the engine replaying its inputs"),
    )
    for kind, what in families:
        ratios = out.get(f"closed_loop_over_{kind}_by_scenario", {})
        if not ratios:
            continue
        keys = [f"closed_loop_over_{kind}_by_scenario.{k}" for k in ratios]
        met = sum(1 for k in keys if verdicts.get(k, {}).get("met"))
        judged = sum(1 for k in keys if k in verdicts)
        target = next((verdicts[k]["target"] for k in keys if k in verdicts), "—")
        score = f"{met} of {judged} {target}" if judged else "—"
        lo, hi = min(ratios.values()), max(ratios.values())
        rows.append([f"closed loop per step, {what}", f"{fmt(lo)}–{fmt(hi)}", score])
    singles = (
        ("sweep_over_rollout", "1024-plant sweep over 1024 rollouts"),
        ("ct_sweep_cpu_s", "CPU seconds of a 100-plant 2 s computed-torque sweep"),
    )
    for key, what in singles:
        if key in out:
            v = verdicts.get(key)
            score = "—" if v is None else f"{v['target']} {'met' if v['met'] else 'missed'}"
            rows.append([what, fmt(out[key]), score])
    return _table(["figure", "measured", "target"], rows)


def view_speed_mujoco(data: dict[str, Any]) -> str:
    out = _speed(data)
    verdicts = out.get("verdicts", {})
    rows = []
    for kind, diff in (("rollout", "rollout"), ("replay", "replay")):
        ratios = out.get(f"closed_loop_over_{kind}_by_scenario", {})
        diffs = out.get(f"{diff}_max_state_diff_by_scenario", {})
        for name, r in sorted(ratios.items(), key=lambda kv: kv[1]):
            v = verdicts.get(f"closed_loop_over_{kind}_by_scenario.{name}")
            target = "—" if v is None else f"{v['target']} {'met' if v['met'] else 'missed'}"
            d = diffs.get(name)
            rows.append([f"`{name}`", kind, fmt(r), "–" if d is None else fmt(d), target])
    head = ["scenario", "over", "ratio", "max state difference", "target"]
    return _table(head, rows)


def view_speed_where(data: dict[str, Any]) -> str:
    """Where an arm run's time per step goes: closed loop, engine replay, split steps, rollout."""
    out = _speed(data)
    us = out.get("step_us_by_scenario")
    if not us:
        return (
            "This results file has no `step_us_by_scenario`: "
            "`python docs/results/regenerate.py --only speed` measures it."
        )
    ratios = out["closed_loop_over_rollout_by_scenario"]
    rows = []
    for name in sorted(us, key=lambda k: ratios[k]):
        t = us[name]
        law = out["law_share_by_scenario"][name]
        rows.append(
            [f"`{name}`", *(fmt(t[k]) for k in ("closed", "replay", "split", "rollout")),
             fmt(out["replay_over_rollout_by_scenario"][name]), f"{100 * law:.0f} %"]
        )  # fmt: skip
    head = ["scenario", "closed loop [µs]", "engine replay [µs]", "split steps [µs]"]
    head += ["rollout [µs]", "replay / rollout", "law's share"]
    return _table(head, rows)


def view_machine(data: dict[str, Any]) -> str:
    m = data["machine"]
    load = m["load_average_1min"]
    return (
        f"Measured on {m['cpu']} ({m['cpus']} CPUs, {m['system']}), load average "
        f"{load:.1f} when the run ended. Every figure is a ratio or a time on this machine: "
        "it depends on the CPU and on what else runs beside it, and moves by tens of percent "
        "with the load. Compare ratios measured on one machine in one run only."
    )


# ---------------------------------------------------------------- single runs (funnel_family.md, …)


def _worst(v: Any) -> float | None:
    """The worst channel of a summary metric (a list per channel, or one number)."""
    if isinstance(v, list):
        vals = [abs(float(x)) for x in v if x is not None]
        return max(vals) if vals else None
    return None if v is None else float(v)


def _cmd(r: dict[str, Any]) -> str:
    """The run's command without the output options regenerate.py adds."""
    return re.sub(r" --no-record| --out=\S+| --json", "", r["command"])


def _duty(m: dict[str, Any]) -> str:
    """The worst channel's saturation duty of a summary (a fraction there), in %."""
    v = _worst(m.get("saturation_duty"))
    return "–" if v is None else f"{fmt(100 * v, 3)} %"


def _exit(out: dict[str, Any]) -> str:
    return "exit 0" if out["passed"] else "exit 1"


def view_arm_runs(data: dict[str, Any], labels: list[str] | None = None) -> str:
    rows = []
    for label, r in data["runs"].items():
        out = r["output"]
        if (labels is not None and label not in labels) or out.get("kind") not in (None, "arm"):
            continue
        m = out["metrics"]
        fv = out.get("funnel_violations")
        rows.append(
            [
                f"`{_cmd(r)}`",
                fmt(_worst(m.get("max_abs_error_motor_deg"))),
                fmt(_worst(m.get("max_abs_error_link_deg"))),
                "–" if fv is None else str(fv),
                _duty(m),
                _exit(out),
            ]
        )
    head = ["run", "max motor error [°]", "max link error [°]", "violations"]
    head += ["saturated samples (worst axis)", "verdict"]
    return _table(head, rows)


FAMILY_R2 = ["r2_mimo", "r2_siso", "r2_small_gain", "r2_seconds"]
FAMILY_SAMPLED = ["sampled", "sampled_small_beta"]


def view_family_r2(data: dict[str, Any]) -> str:
    return view_arm_runs(data, FAMILY_R2)


def view_family_sampled_runs(data: dict[str, Any]) -> str:
    return view_arm_runs(data, FAMILY_SAMPLED)


def view_family_tau(data: dict[str, Any]) -> str:
    rows = []
    for label, r in data["runs"].items():
        if not label.startswith("sampled") or label == "sampled_small_beta":
            continue
        out = r["output"]
        sd = out["sampled_data"]
        m = out["metrics"]
        res = f"{fmt(_worst(m.get('max_abs_error_motor_deg')))}°"
        fv = out.get("funnel_violations") or 0
        res += f", {fv} violations" if fv else ""
        res += ", pass" if out["passed"] else ", fail"
        sets = " ".join(f"`{x}`" for x in re.findall(r"--set=(\S+)", r["command"])) or "(scenario)"
        rows.append([sets, f"{sd['tau_star_s']:.3g}", f"{sd['beta_certified_a']:.3g}", res])
    return _table(["run", "τ* [s]", "β* [A]", "max motor error, verdict"], rows)


def view_family_sampled_bound(data: dict[str, Any]) -> str:
    out = data["runs"]["sampled"]["output"]
    sd = out["sampled_data"]
    return (
        f"`summary.json` → `sampled_data`: `tau_star_s` = {sd['tau_star_s']:.3g} s, "
        f"`control_period_s` = {sd['control_period_s']:g}, `control_every` = "
        f"{sd['control_every']}, `beta_certified_a` = {sd['beta_certified_a']:.0f} A, the "
        f"per-axis constants, and {len(sd['warnings'])} warnings (also in `warnings` and on the "
        f"terminal): the period exceeds τ* by a factor of "
        f"{sd['control_period_s'] / sd['tau_star_s']:.0f}, and β = {sd['beta_a']:g} A is below "
        f"the certified {sd['beta_certified_a']:.0f} A."
    )


def view_family_exits(data: dict[str, Any]) -> str:
    out = data["runs"]["bir21_acc92_k0.7"]["output"]
    ex = out["intermediate_exits"]
    per = ", ".join(f"{k.replace('e', 'e_')}: {v}" for k, v in ex.items() if k != "any")
    pairs = sum(v for k, v in ex.items() if k != "any")
    return (
        f"`funnel-mj run acc92_bir21 --set plant.k=0.7` has {out['funnel_violations']} funnel "
        f"violations and {ex['any']} samples with an intermediate exit ({per}; {pairs} "
        "sample-variable pairs)."
    )


def _servo_cells(out: dict[str, Any]) -> list[str]:
    m = out["metrics"]
    return [
        fmt(_worst(m.get("iae_load_rad"))),
        fmt(_worst(m.get("max_abs_error_load_settled_rad_s"))),
        str(out.get("funnel_violations")),
        _duty(m),
        _exit(out),
    ]


def view_family_servo(data: dict[str, Any]) -> str:
    rows = [[f"`{_cmd(r)}`", *_servo_cells(r["output"])] for r in data["runs"].values()]
    head = ["run", "IAE [rad]", "settled error [rad/s]", "violations", "saturated", "verdict"]
    return _table(head, rows)


def view_family_noise(data: dict[str, Any]) -> str:
    names = {
        "manutec_r3_fc_mimo": "Hackl FC MIMO + PI (`manutec_r3_fc_mimo`)",
        R2: "BIR21 r = 2, MIMO (`manutec_r3_fc_reldeg2`)",
        "manutec_r3_fc_siso": "Hackl FC SISO + PI (`manutec_r3_fc_siso`)",
        f"siso {R2}": "BIR21 r = 2, per joint",
        f"siso {SAMPLED}": "sampled-data FC, per joint, 2 ms (`manutec_r3_fc_sampled`)",
    }
    keys = [
        ("max_abs_error_motor_deg", 3),
        ("max_abs_error_link_deg", 3),
        ("funnel_violations", 3),
        ("max_gain", 4),
        ("peak_input", 3),
        ("saturation_duty", 2),
        ("input_step_rms", 3),
    ]
    rows: dict[str, list[list[str]]] = {k: [] for k in names}
    for label, r in data["runs"].items():
        group, noise = label.split(" ", 1)
        out = r["output"]
        for s in out["scenarios"]:
            key = f"siso {s}" if group == "siso" else s
            cells = [fmt(metric(out, k, s), d) for k, d in keys]
            cells[2] = count(metric(out, "funnel_violations", s))
            cells[5] += " %"
            rows[key].append([noise, *cells])
    body = []
    for key, name in names.items():
        for i, r in enumerate(rows[key]):
            body.append([name if i == 0 else "", *r])
    head = ["controller", "noise σ_pos [rad] / σ_vel [rad/s]", "max motor error [°]"]
    head += ["max link error [°]", "violations", "peak gain [A/rad]", "peak current [A]"]
    head += ["saturated samples", "input_step_rms [A]"]
    return _table(head, body)


# ---------------------------------------------------------------- disturbances (disturbances.md)

DIST_BOUND_DEG = 0.5  # the paper scenarios' motor- and link-side bound [°]


def view_disturbances(data: dict[str, Any]) -> str:
    fc, ppi = "manutec_r3_fc_mimo", "manutec_r3_ppi"
    rows = []
    for label, (case, _) in DIST_CASES.items():
        out = data["runs"][label]["output"]

        def ml(s: str, out: dict[str, Any] = out) -> str:
            a = metric(out, "max_abs_error_motor_deg", s)
            b = metric(out, "max_abs_error_link_deg", s)
            return f"{fmt(a)} / {fmt(b)}"

        steps = " / ".join(fmt(metric(out, "input_step_rms", s), 2) for s in (fc, ppi))
        ok = {s: out["passed"][s] for s in (fc, ppi)}
        verdict = (
            "both pass"
            if all(ok.values())
            else "both fail"
            if not any(ok.values())
            else ("FC passes, P-PI fails" if ok[fc] else "P-PI passes, FC fails")
        )
        rows.append([case, ml(fc), ml(ppi), steps, verdict])
    head = ["case (`--set`)", "FC motor / link error [°]", "P-PI motor / link error [°]"]
    head += ["FC / P-PI input step rms [A]", "bound 0.5°"]
    return _table(head, rows)


def view_disturbances_facts(data: dict[str, Any]) -> str:
    fc, ppi = "manutec_r3_fc_mimo", "manutec_r3_ppi"
    r = {k: v["output"] for k, v in data["runs"].items()}
    sat = metric(r["payload"], "saturation_duty", fc)
    sat0 = metric(r["none"], "saturation_duty", fc)
    d = r["dropout"]
    viol = metric(d, "funnel_violations", fc)
    enc_ppi = metric(r["encoder"], "input_step_rms", ppi)
    lines = [
        f"- **Pick-up.** For FC the payload costs {fmt(sat, 2)} % of samples at the current "
        f"limit (worst axis), against {fmt(sat0, 2)} % without it.",
        f"- **Encoders.** Encoder quantisation with difference speeds raises FC's input chatter "
        f"from {fmt(metric(r['none'], 'input_step_rms', fc), 2)} to "
        f"{fmt(metric(r['encoder'], 'input_step_rms', fc), 2)} A rms step; P-PI, whose speed "
        f"loop amplifies the quanta, goes to {fmt(enc_ppi, 2)} A.",
        f"- **Dropout.** During the 10 ms hold the measured error grows against the moving "
        f"reference, and the funnel gain runs up to {sci(metric(d, 'max_gain', fc))} A/rad. The "
        f"current saturates for {fmt(metric(d, 'saturation_duty', fc), 2)} % of the samples "
        f"(worst axis). The error leaves the funnel for {count(viol)} samples and the worst link "
        f"error is {fmt(metric(d, 'max_abs_error_link_deg', fc))}°. The same dropout at other "
        "lengths (FC / P-PI, worst link error):",
    ]
    for dur in DROPOUTS_S:
        o = r[f"dropout_{dur * 1000:g}ms"]
        v = metric(o, "funnel_violations", fc)
        lines.append(
            f"  - {dur * 1000:g} ms: {fmt(metric(o, 'max_abs_error_link_deg', fc))}° / "
            f"{fmt(metric(o, 'max_abs_error_link_deg', ppi))}°, FC {count(v)} samples outside "
            "the funnel;"
        )
    lines[-1] = lines[-1].rstrip(";") + "."
    return "\n".join(lines)


# ---------------------------------------------------------------- handover (handover.md)


def _ratio(jump: list[float], step: list[float]) -> float:
    """The largest |jump| / |settle_step| over the channels (channels with a step)."""
    return max(abs(j) / abs(st) for j, st in zip(jump, step, strict=True) if st)


def view_handover(data: dict[str, Any]) -> str:
    rows = []
    for label, r in data["runs"].items():
        s, rule = label.split()
        h = r["output"]["init"]["handover"]
        g, c = h["gain"], h["command"]
        gi = max(range(len(g["jump"])), key=lambda i: abs(g["jump"][i]))
        cells = [f"{fmt(g['last_settle'][gi], 5)} → {fmt(g['first_run'][gi], 5)}"]
        for axis in (1, 2):  # axes 2 and 3
            a, b = c["last_settle"][axis], c["first_run"][axis]
            cells.append(f"{fmt(a, 4)} → {fmt(b, 4)}")
        ratios = f"{fmt(_ratio(g['jump'], g['settle_step']))}; "
        ratios += fmt(_ratio(c["jump"], c["settle_step"]))
        rows.append([f"`{s}`", rule, *cells, ratios, _exit(r["output"])])
    head = ["scenario", "rule", "gain α [A/rad]", "axis 2 command [A]", "axis 3 command [A]"]
    head += ["largest \\|jump\\| / \\|settle_step\\| (gain; command)", "verdict"]
    return _table(head, rows)


# ---------------------------------------------------------------- saturation (saturation.md)


def view_slide(data: dict[str, Any]) -> str:
    rows = []
    for name in ("slide_fc_sat", "slide_fc"):
        out = data["runs"][name]["output"]
        cf, m = out["customer_funnel"], out["metrics"]
        rows.append(
            [
                f"`funnel-mj run {name}`",
                str(out["funnel_violations"]),
                str(cf["violations"]),
                fmt(cf["time_outside_s"], 4),
                fmt(cf["worst_ratio"], 4),
                fmt(cf["last_outside_s"], 4),
                f"{fmt(_worst(m['max_abs_error_m']))}, final {fmt(_worst(m['final_abs_error_m']))}",
                fmt(
                    out["max_gain"]
                    if not isinstance(out["max_gain"], list)
                    else _worst(out["max_gain"])
                ),
            ]
        )
    head = ["run", "funnel_violations", "customer_funnel_violations", "time outside ∂F_des [s]"]
    head += ["worst ‖e‖/∂F_des", "last outside [s]", "max error [m]", "peak gain [N/m]"]
    return _table(head, rows)


def view_feasibility(data: dict[str, Any]) -> str:
    f = data["runs"]["feasibility"]["output"]
    need = " ".join(f"{x:.3f}" for x in f["needed_current_a"])
    lim = " ".join(f"{x:.3f}" for x in f["current_limit_a"])
    verdict = "feasible" if f["feasible"] else "infeasible"
    return (
        "```\n$ funnel-mj feasibility manutec_r3_fc_sat\n"
        f"  needed |i*| per axis [A]   {need}\n"
        f"  current limit [A]          {lim}\n"
        f"  {verdict}: worst axis {f['worst_axis']} needs {f['needed_over_limit']:.3f} x limit\n"
        f"  reference move {f['reference_duration_s']:.3f} s; shortest admissible move of the "
        f"same shape {f['shortest_admissible_duration_s']:.3f} s\n```"
    )


def _feas_sentence(sw: dict[str, Any], law: str) -> str:
    ratios = sw["needed_over_limit_of_failed"]
    feasible_failed = [x for x in ratios if x <= 1.0] if ratios else []
    k = sw["feasible_but_failed"]
    out = (
        f"{sw['predicted_infeasible']} plants are predicted infeasible; "
        f"{sw['infeasible_and_failed']} of them fail {law} and {sw['infeasible_but_passed']} "
        f"pass; {k} failing {'plant is' if k == 1 else 'plants are'} predicted feasible"
    )
    if feasible_failed:
        lo, hi = min(feasible_failed), max(feasible_failed)
        need = f"{lo:.3f}" if lo == hi else f"{lo:.3f}–{hi:.3f}"
        out += f" ({'it needs' if k == 1 else 'they need'} {need} × the limit by the estimate)"
    return out + "."


def view_feasibility_sweeps(data: dict[str, Any]) -> str:
    r = {k: v["output"]["sweep"] for k, v in data["runs"].items()}
    return (
        f"On the first {r['fc_sat']['n']} plants of the family "
        f"(`{_cmd(data['runs']['fc_sat'])}`), "
        + _feas_sentence(r["fc_sat"], "the saturation-aware FC")
        + f" On the 1000 plants of [Robustness](robustness.md) "
        f"(`{_cmd(data['runs']['fc_mimo_1000'])}`), " + _feas_sentence(r["fc_mimo_1000"], "FC MIMO")
    )


def view_ct_bandwidth(data: dict[str, Any]) -> str:
    rows = []
    for w in CT_OMEGAS:
        cells, peaks = [], []
        for case in ("exact", "no_payload", "soft"):
            out = data["runs"][f"{case} {w}"]["output"]
            m = out["metrics"]
            cells.append(fmt(_worst(m["max_abs_error_motor_deg"])))
            peaks.append(_worst(m["peak_input"]) or 0.0)
        peak = max(peaks)
        at = peak >= ARM_LIMIT_A * (1 - 1e-9)
        rows.append([str(w), *cells, f"{fmt(peak)} A" + (" (limit)" if at else "")])
    head = ["ω [rad/s]", "exact model", "model without the 15 kg", "soft plant, exact model"]
    head += ["largest peak current"]
    return _table(head, rows)


def view_saturation_sweep(data: dict[str, Any]) -> str:
    fams = _families(data)
    rows = []
    for label, name in (
        ("fc_sat", "saturation-aware FC"),
        ("fc_mimo", "plain FC `manutec_r3_fc_mimo`"),
    ):
        f = fams[label]
        err = " / ".join(fmt(f.pct("max_abs_error_motor_deg", q)) for q in ("50", "90", "100"))
        left, cust = f.left("funnel_violations"), f.left("customer_funnel_violations")
        at, _, _ = f.causes()
        rows.append([name, f"{sum(f.passed)}/{f.n}", err, str(left), str(cust), str(at)])
    sat, plain = fams["fc_sat"], fams["fc_mimo"]
    same = sat.failing() == plain.failing()
    head = ["", "pass rate", "max motor error p50 / p90 / max [°]", "left its own funnel"]
    head += ["left the customer funnel", "failing at the 9 A limit"]
    note = "the same plants fail under both" if same else "the failing plants differ"
    return _table(head, rows) + f"\n\nFailing plants: {note}."


VIEWS: dict[str, Callable[[dict[str, Any]], str]] = {
    "paper_robot": view_paper,
    "paper_robot:rest": view_paper_rest,
    "paper_robot:versions": view_versions,
    "msl_fullrobot": view_msl,
    "msl_fullrobot:versions": view_versions,
    "two_mass": view_two_mass,
    "two_mass:versions": view_versions,
    "timestep": view_timestep,
    "timestep:versions": view_versions,
    "timestep_two_mass": view_timestep,
    "timestep_two_mass:versions": view_versions,
    "timestep_two_mass:short": view_timestep_short,
    "timestep:short": view_timestep_short,
    "timestep_ct": view_timestep,
    "timestep_ct:short": view_timestep_short,
    "timestep_ct:versions": view_versions,
    "robustness_arm": view_robustness_arm,
    "robustness_arm:bins": view_robustness_arm_bins,
    "robustness_arm:findings": view_robustness_arm_findings,
    "robustness_arm:versions": view_versions,
    "robustness_ct": view_robustness_ct,
    "robustness_ct:bins": view_robustness_ct_bins,
    "robustness_ct:versions": view_versions,
    "robustness_two_mass": view_robustness_two_mass,
    "robustness_two_mass:bins": view_robustness_two_mass_bins,
    "robustness_two_mass:versions": view_versions,
    "robustness_two_mass:findings": view_robustness_two_mass_findings,
    "acc92": view_acc92,
    "acc92:versions": view_versions,
    "acc92_family": view_acc92_family,
    "acc92_family:facts": view_acc92_family_facts,
    "acc92_family:versions": view_versions,
    "acc92_cases": view_acc92_cases,
    "acc92_cases:stable_k": view_acc92_stable_k,
    "acc92_cases:versions": view_versions,
    **{f"benchmark_quick:{g}": _bench_view(g) for g in BENCH_GROUPS},
    **{
        f"benchmark_full:{g}": functools.partial(
            view_benchmark, group=g, run="full", groups=FULL_GROUPS
        )
        for g in FULL_GROUPS
    },
    "benchmark_full:versions": view_versions,
    "benchmark_full:answer": view_benchmark_answer,
    "benchmark_quick:versions": view_versions,
    "benchmark_quick:pid_nominal": view_benchmark_pid_nominal,
    "speed:verdicts": view_speed_verdicts,
    "speed:figures": view_speed_figures,
    "speed:machine": view_machine,
    "speed:mujoco": view_speed_mujoco,
    "speed:where": view_speed_where,
    "speed:summary": view_speed_summary,
    "speed:versions": view_versions,
    "funnel_family_runs:r2": view_family_r2,
    "funnel_family_runs:sampled": view_family_sampled_runs,
    "funnel_family_runs:tau": view_family_tau,
    "funnel_family_runs:bound": view_family_sampled_bound,
    "funnel_family_runs:exits": view_family_exits,
    "funnel_family_runs:versions": view_versions,
    "funnel_family_servo": view_family_servo,
    "funnel_family_servo:versions": view_versions,
    "funnel_family_noise": view_family_noise,
    "funnel_family_noise:versions": view_versions,
    "timestep_funnel_family": view_timestep,
    "timestep_funnel_family:short": view_timestep_short,
    "timestep_funnel_family:versions": view_versions,
    "disturbances": view_disturbances,
    "disturbances:facts": view_disturbances_facts,
    "disturbances:versions": view_versions,
    "handover": view_handover,
    "handover:versions": view_versions,
    "saturation:slide": view_slide,
    "saturation:feasibility": view_feasibility,
    "saturation:versions": view_versions,
    "saturation_sweeps": view_feasibility_sweeps,
    "saturation_sweeps:versions": view_versions,
    "ct_bandwidth": view_ct_bandwidth,
    "ct_bandwidth:versions": view_versions,
    "robustness_ct:saturation": view_saturation_sweep,
    "sampling": view_sampling,
    "sampling:versions": view_versions,
    "sampling_bound": view_sampling_bound,
    "sampling_bound:versions": view_versions,
    "timestep_acc92": view_timestep,
    "timestep_acc92:short": view_timestep_short,
    "timestep_acc92:versions": view_versions,
}
BLOCK = re.compile(r"(<!-- results:([\w:.]+) -->\n)(.*?)(<!-- /results -->)", re.S)


def load(name: str) -> dict[str, Any]:
    """The JSON of result ``name``."""
    return json.loads((HERE / f"{name}.json").read_text())


def view_scenarios() -> str:
    """Every packaged scenario with its description and bounds (what ``funnel-mj list`` reads)."""
    from funnel_mj.scenario import load_raw, packaged_scenarios

    rows = []
    for name in packaged_scenarios():
        raw, _ = load_raw(name)
        bounds = raw.get("bounds", {})
        bounds = {k: v for k, v in bounds.items() if k not in ("settle_band", "settle_window_s")}
        shown = [
            f"{k} ≤ {v:g}"
            for k, v in bounds.items()
            if isinstance(v, int | float) and not isinstance(v, bool)
        ]
        shown += [f"{k} = {str(v).lower()}" for k, v in bounds.items() if isinstance(v, bool)]
        text = str(raw.get("description", "")).replace("|", "\\|")
        rows.append([f"`{name}`", text, ", ".join(shown)])
    return _table(["scenario", "what", "bounds (checked by `funnel-mj run`)"], rows)


def view_signals() -> str:
    """Every trace signal with its unit on each plant (``funnel_mj.engine.traces``)."""
    from funnel_mj.engine import traces as tr

    names = sorted({*tr._FIXED, *tr._BY_ROLE})
    plants = {"arm": "tracking", "two-mass servo": "servo", "acc92": "acc92"}
    own = set(plants.values())
    units = {
        p: tr.signal_units(n for n in names if n.split("/")[0] in (prefix, "funnel", "input"))
        for p, prefix in plants.items()
    }
    rows = []
    for n in names:
        cells = [units[p].get(n, "–") for p in plants]
        rows.append([f"`{n}`", *cells])
    assert all(n.split("/")[0] in {*own, "funnel", "input"} for n in names)
    return _table(["signal", *(f"unit on the {p}" for p in plants)], rows)


STATIC: dict[str, Callable[[], str]] = {"scenarios": view_scenarios, "signals": view_signals}


def render(view: str) -> str:
    """The Markdown of block ``view`` (``NAME`` or ``NAME:VIEW``) from its JSON file."""
    if view in STATIC:
        return STATIC[view]() + "\n"
    if view not in VIEWS:
        raise KeyError(f"results block {view!r}: no such view; known: {sorted(VIEWS)}")
    return VIEWS[view](load(view.split(":")[0])) + "\n"


def render_text(text: str) -> str:
    """``text`` with every results block re-rendered."""
    return BLOCK.sub(lambda m: m.group(1) + render(m.group(2)) + m.group(4), text)


def stale(pages: list[Path] = PAGES) -> list[str]:
    """``page: block`` for every block whose text differs from what its JSON renders to."""
    out = []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        for m in BLOCK.finditer(text):
            if m.group(3) != render(m.group(2)):
                where = page.relative_to(ROOT) if page.is_relative_to(ROOT) else page
                out.append(f"{where}: {m.group(2)}")
    return out


def constraints() -> str:
    """Pinned versions of funnel-mj's runtime dependencies and their closure, in this env."""
    seen: dict[str, str] = {}
    todo = ["funnel-mj"]
    while todo:
        name = todo.pop()
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        key = dist.metadata["Name"].lower().replace("_", "-")
        if key in seen:
            continue
        seen[key] = dist.version
        for req in dist.requires or []:
            if "extra ==" in req and "distributed" not in req:
                continue
            todo.append(re.split(r"[ ;<>=!~\[(]", req, maxsplit=1)[0])
    seen.pop("funnel-mj")
    return "".join(f"{k}=={v}\n" for k, v in sorted(seen.items()))


# figures drawn from a results file: (result, run, path): the benchmark's pass-rate heat maps
FIGURES = [
    ("benchmark_quick", "quick", ROOT / "docs" / "benchmark_quick.png"),
    ("benchmark_full", "full", ROOT / "docs" / "benchmark_full.png"),
]


def draw_figures() -> None:
    """Draw each figure of :data:`FIGURES` from its results file (the command's own plot)."""
    from funnel_mj.outputs.report_benchmark import pass_rate_heatmap

    for name, run, path in FIGURES:
        pass_rate_heatmap(load(name)["runs"][run]["output"], path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", action="append", choices=sorted(RESULTS), help="one result")
    ap.add_argument("--render", action="store_true", help="only re-render the blocks")
    ap.add_argument("--constraints", action="store_true", help="write constraints.txt")
    args = ap.parse_args()
    if args.constraints:
        (ROOT / "constraints.txt").write_text(constraints())
        return
    if not args.render:
        versions()  # the commit as it is before any file is written
        for name in args.only or sorted(RESULTS):
            print(f"wrote {regenerate(name).relative_to(ROOT)}")
    draw_figures()
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        new = render_text(text)
        if new != text:
            page.write_text(new, encoding="utf-8")
            print(f"rendered {page.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
