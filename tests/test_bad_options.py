"""Bad-input corpus, options and ranges: every option of every command, every bounded key.

Each case: exit 2, exactly one ``error:`` line on stderr naming the option or key, no traceback,
nothing written. (Before, click's own usage errors printed three lines, and several options were
not checked at all.)
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

import annotated_types as at
import pytest
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.errors import FunnelMjError
from funnel_mj.scenario import packaged_scenarios, validate
from funnel_mj.scenario.load import _section_class

SHORT = ["--set", "timing.duration_s=0.05"]

OPTIONS = [
    (["run", "two_mass_fc", "--seed", "abc"], r"Invalid value for '--seed': 'abc'"),
    (["run", "two_mass_fc", "--seed", "-1"], r"seed = -1: Input should be greater than or equal"),
    (["run", "two_mass_fc", "--set", "controller.psi"], r"--set 'controller\.psi': expected key="),
    (["run", "two_mass_fc", "--set", "seed.x=1"], r"--set seed\.x: 'seed' is not a table"),
    (["run", "two_mass_fc", "--bogus"], r"No such option '--bogus'"),
    (["run", "two_mass_fc", "--connect", "nohost"], r"--connect 'nohost': expected HOST:PORT"),
    (["run", "two_mass_fc", "--spawn", "--connect", "127.0.0.1:9876"], r"spawn.*connect.*not both"),
    (["run"], r"give either SCENARIO or --urdf PATH"),
    (["run", "two_mass_fc", "--urdf", "x.urdf"], r"give either SCENARIO or --urdf PATH"),
    (["run", "--urdf", "/nonexistent/robot.urdf"], r"robot\.urdf"),
    (["run", "--urdf", "no_such_robot"], r"no_such_robot"),
    (["run", "/nonexistent/s.toml"], r"scenario file '/nonexistent/s\.toml' does not exist"),
    (["compare", "nope", "two_mass_fc"], r"scenario 'nope': unknown"),
    (["compare", "two_mass_fc"], r"compare: got 1 scenario"),
    (["compare", "two_mass_fc", "two_mass_lq", "--set", "plant.c=-1"], r"plant: c = -1\.0: .* > 0"),
    (["compare", "two_mass_fc", "--seed", "x"], r"Invalid value for '--seed'"),
    (["compare"], r"Missing argument 'SCENARIOS\.\.\.'"),
    (["report"], r"Missing argument 'RUN_DIRS\.\.\.'"),
    (["report", "/nonexistent/run"], r"run folder /nonexistent/run has no summary\.json"),
    (["sweep", "two_mass_fc", "--n", "0"], r"--n = 0, --chunk = 256: both must be integers >= 1"),
    (["sweep", "two_mass_fc", "--n", "ten"], r"Invalid value for '--n'"),
    (["sweep", "two_mass_fc", "--chunk", "0"], r"--chunk = 0: both must be integers >= 1"),
    (["sweep", "two_mass_fc", "--vary", "nokey=uniform(0,1)"], r"--vary 'nokey=uniform\(0,1\)'"),
    (["sweep", "two_mass_fc", "--vary", "c_scale=uniform(1)"], r"uniform\(1\): uniform takes 2"),
    (["sweep", "two_mass_fc", "--dask-local", "0"], r"--dask-local = 0: must be >= 1"),
    (["sweep", "two_mass_fc", "--dask", "x:1", "--dask-local", "2"], r"at most one of --dask"),
    (["sweep", "two_mass_fc", "--set", "controller.psi=-1"], r"psi"),
    (["bench", "--bogus"], r"No such option '--bogus'"),
    (["nocommand"], r"No such command 'nocommand'"),
]  # fmt: skip


@pytest.mark.parametrize(("args", "pattern"), OPTIONS, ids=[" ".join(a) for a, _ in OPTIONS])
def test_every_option_refuses_bad_values_in_one_line(
    args: list[str], pattern: str, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    extra = ["--out", str(out)] if args[0] in ("run", "sweep", "report") and len(args) > 1 else []
    res = CliRunner().invoke(main, [*args, *extra])
    assert res.exit_code == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in res.stderr and not out.exists()


def _bounded() -> list[Any]:
    """Every key of the packaged scenarios whose field has a lower limit, set just below it."""
    cases = []
    for name in ("manutec_r3_fc_mimo", "manutec_r3_erc_siso", "manutec_r3_ppi", "two_mass_fc",
                 "two_mass_erc", "two_mass_lq"):  # fmt: skip
        raw = tomllib.loads(packaged_scenarios()[name].read_text())
        stack: list[tuple[tuple[str, ...], Any]] = [((), raw)]
        while stack:
            path, node = stack.pop()
            if isinstance(node, dict):
                stack += [((*path, k), v) for k, v in node.items()]
                continue
            cls = _section_class(list(path[:-1]), raw)
            field = path[-1].removesuffix("_deg").removesuffix("_rad_s")
            if cls is None or field not in cls.model_fields or isinstance(node, bool | list):
                continue
            for m in cls.model_fields[field].metadata:
                if isinstance(m, at.Gt | at.Ge):
                    low = m.gt if isinstance(m, at.Gt) else m.ge
                    step = 1 if isinstance(node, int) else 0.5
                    bad = low - step if isinstance(m, at.Ge) else low
                    key = ".".join(path)
                    cases.append(pytest.param(name, path, bad, id=f"{name}:{key}={bad}"))
    return cases


@pytest.mark.parametrize(("name", "path", "bad"), _bounded())
def test_every_bounded_key_refuses_a_value_out_of_range(
    name: str, path: tuple[str, ...], bad: Any
) -> None:
    raw = tomllib.loads(packaged_scenarios()[name].read_text())
    node = raw
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = bad
    with pytest.raises(FunnelMjError) as exc:
        validate(raw)
    msg = str(exc.value)
    key = ".".join(path)
    # the key as written, the value in the user's unit, and what is allowed
    assert f"{key} = {bad!r}" in msg or f"{path[-1]} = {bad!r}" in msg, msg
    assert re.search(r"greater than|must be >", msg), msg


def test_the_corpus_covers_every_bounded_key_kind() -> None:
    keys = {c.values[1][-1] for c in _bounded()}
    for k in ("duration_s", "psi_0", "mu_deg", "f_inf_rad_s", "noise_std", "r", "t_i_s"):
        assert k in keys, sorted(keys)
