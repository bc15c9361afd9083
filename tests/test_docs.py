"""README and docs: their numbers match the results files, their code runs, no history in prose."""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _regenerate():
    spec = importlib.util.spec_from_file_location("regenerate", ROOT / "docs/results/regenerate.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_every_results_block_matches_its_file():
    assert _regenerate().stale() == []


def test_a_number_edited_by_hand_fails_the_check(tmp_path):
    reg = _regenerate()
    text = README.read_text(encoding="utf-8")
    block = re.search(r"<!-- results:paper_robot -->\n(.*?)<!-- /results -->", text, re.S)
    assert block is not None, "README shows the paper experiment's table from its results file"
    edited = text.replace(block.group(1), block.group(1).replace("0.171", "0.170", 1))
    assert edited != text
    page = tmp_path / "README.md"
    page.write_text(edited, encoding="utf-8")
    assert reg.stale([page]) == [f"{page}: paper_robot"]  # the check catches the edit
    assert reg.render_text(edited) == text  # re-rendering restores the number from the JSON


def test_results_files_record_commands_and_versions():
    reg = _regenerate()
    for name in reg.RESULTS:
        data = reg.load(name)
        assert set(data["versions"]) >= {"python", "mujoco", "numpy", "numba", "funnel-mj"}
        assert data["versions"]["git_commit"]
        cmds = [r["command"] for r in data["runs"].values()]
        assert all(c.startswith(("funnel-mj ", "python -m funnel_mj.")) for c in cmds), name
        assert [r["command"] for r in data["runs"].values()] == [
            shlex.join(c.argv if isinstance(c, reg.Step) else c) for c in reg.RESULTS[name].values()
        ], f"{name}.json was made by other commands than regenerate.py lists: run it again"


# the pages that publish results: each shows its numbers from results files, the versions they
# ran on, and how far they move with the physics step
RESULT_PAGES = [
    "docs/results/paper.md",
    "docs/results/two-mass.md",
    "docs/robustness.md",
    "docs/saturation.md",
    "docs/results/benchmark.md",
    "docs/funnel_family.md",
    "docs/acc92.md",
    "docs/sampling.md",
    "docs/results/speed.md",
    "docs/bench_mujoco.md",
    "docs/disturbances.md",
    "docs/handover.md",
]


@pytest.mark.parametrize("page", RESULT_PAGES)
def test_results_pages_show_blocks_versions_and_the_timestep(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    blocks = [m.group(2) for m in _regenerate().BLOCK.finditer(text)]
    assert any(b.endswith(":versions") for b in blocks), f"{page} states no versions"
    assert "physics step" in text, f"{page} says nothing of the physics step"
    assert len(blocks) >= 2


def _blocks_with_digits():
    reg = _regenerate()
    out = []
    for page in reg.PAGES:
        text = page.read_text(encoding="utf-8")
        for m in reg.BLOCK.finditer(text):
            if re.search(r"\d", m.group(3)):
                out.append((page.relative_to(ROOT), m.group(2), m.start(3), m.end(3)))
    return out


@pytest.mark.parametrize(
    ("page", "view", "start", "end"), _blocks_with_digits(), ids=lambda x: str(x)
)
def test_every_number_edited_by_hand_fails_the_check(tmp_path, page, view, start, end):
    reg = _regenerate()
    text = (ROOT / page).read_text(encoding="utf-8")
    body = text[start:end]
    for m in re.finditer(r"\d", body):  # the last digit of the block: a number, not a name
        pos = m.start()
    edited = body[:pos] + str((int(body[pos]) + 1) % 10) + body[pos + 1 :]
    out = tmp_path / page.name
    out.write_text(text[:start] + edited + text[end:], encoding="utf-8")
    assert f"{out}: {view}" in reg.stale([out])  # the check names the edited block


def test_timestep_refinement_moves_the_paper_numbers_by_at_most_3_5_percent():
    reg = _regenerate()
    worst = max(rel for *_, rel in reg.refinement(reg.load("timestep")))
    assert worst <= 0.035  # issue 23: 0.5 ms → 0.05 ms, control period fixed


def test_readme_scenarios_are_every_packaged_scenario():
    out = subprocess.run(
        [sys.executable, "-c", "from funnel_mj.cli import main; main()", "list"],
        capture_output=True,
        text=True,
        check=True,
    )
    names = [line.split()[0] for line in out.stdout.splitlines() if line.strip()]
    text = README.read_text(encoding="utf-8")
    block = re.search(r"<!-- results:scenarios -->\n(.*?)<!-- /results -->", text, re.S)
    assert block is not None
    listed = re.findall(r"^\| `(\w+)` \|", block.group(1), re.M)
    assert listed == names


def test_readme_is_at_most_250_lines_and_says_python_3_11():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    assert "Python ≥ 3.11" in text


def test_readme_quickstart_runs(tmp_path):
    text = README.read_text(encoding="utf-8")
    section = text.split("## Python quickstart", 1)[1].split("\n## ", 1)[0]
    (code,) = _python_blocks(section)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env
    )
    assert out.returncode == 0, out.stderr
    assert "[rad]" in out.stdout  # a unit is printed with the traces
    assert list(tmp_path.glob("*.png")), "the quickstart saves its plot"


def test_reading_runs_snippets_run(tmp_path):
    run = subprocess.run(
        [
            sys.executable,
            "-c",
            "from funnel_mj.cli import main; main()",
            "run",
            "two_mass_fc",
            "--out",
            "runs/two_mass_fc",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    page = (ROOT / "docs/howto/reading-runs.md").read_text(encoding="utf-8")
    blocks = _python_blocks(page)
    assert len(blocks) == 3
    out = subprocess.run(
        [sys.executable, "-c", "\n".join(blocks)], cwd=tmp_path, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert "servo/speed_load[omega_a] rad/s" in out.stdout
    assert "funnel_mj" in out.stdout  # the recording's application id


def test_tutorial_notebook_runs(tmp_path):
    env = {**os.environ, "TUTORIAL_OUT": str(tmp_path), "MPLBACKEND": "Agg"}
    out = subprocess.run(
        [sys.executable, str(ROOT / "docs/tutorial.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
    )
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "tutorial_errors.png").stat().st_size > 10_000
    assert "sweep manutec_r3_fc_mimo: 20 plants" in out.stdout
    assert re.search(r"pass rate \d+ %", out.stdout)


def test_scenario_reference_lists_every_key():
    from pydantic import BaseModel

    from funnel_mj.scenario import Scenario
    from funnel_mj.scenario.reference_doc import _models, scenario_reference

    page = scenario_reference()
    todo: list[type[BaseModel]] = [Scenario]
    seen: set[type[BaseModel]] = set()
    while todo:
        model = todo.pop()
        if model in seen:
            continue
        seen.add(model)
        for key, info in model.model_fields.items():
            forms = (f"`{key}`", f"[{key}]", f"[{key}.", f".{key}]")  # a key, a table, nested
            assert any(f in page for f in forms), f"{model.__name__}.{key} missing from the page"
            todo += _models(info.annotation)
    assert len(seen) > 20  # every section, plant, reference and law table was walked


# development history in prose: commit ids and phrases that narrate changes
_HISTORY = re.compile(
    r"before the round|earlier version|the old |this round|\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)"
    r"[0-9a-f]{7,40}\b",
    re.I,
)


def _prose_files() -> list[Path]:
    files = [README, *sorted((ROOT / "docs").rglob("*.md")), *sorted((ROOT / "docs").glob("*.py"))]
    files += sorted((ROOT / "funnel_mj").rglob("*.py"))
    return files


@pytest.mark.parametrize("path", _prose_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_development_history(path):
    # results blocks record the commit their numbers ran on, on purpose
    text = re.sub(
        r"<!-- results:.*?<!-- /results -->", "", path.read_text(encoding="utf-8"), flags=re.S
    )
    hits = [m.group(0) for m in _HISTORY.finditer(text)]
    assert not hits, f"{path.relative_to(ROOT)}: development history {hits}"


def test_constraints_pin_the_versions_the_results_ran_on():
    reg = _regenerate()
    pins = dict(
        line.split("==") for line in (ROOT / "constraints.txt").read_text().splitlines() if line
    )
    for name in reg.RESULTS:
        v = reg.load(name)["versions"]
        for pkg in ("mujoco", "numpy", "numba"):
            assert pins[pkg] == v[pkg], f"{name}.json ran on {pkg} {v[pkg]}, pinned {pins[pkg]}"
