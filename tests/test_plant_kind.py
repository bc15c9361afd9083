"""A plant kind defined outside the package runs through the engine, compiled and as a Python
law's plant, without an edit of ``funnel_mj/``.

The kind below is the slide written from scratch as its own kind (its own layout, header, hooks
and trace row), registered with :func:`funnel_mj.plants.kinds.register_kind`. A plant that shows
only this layout runs the packaged ``slide_fc`` scenario with the traces of the packaged axis
kind, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pytest
from numba import njit

from funnel_mj.buffers import Arena, put_sensors, sense
from funnel_mj.plants.kinds import KINDS, kind_of, register_kind
from funnel_mj.plants.protocol import PlantKind, Run
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build

# a force step inside the run and the force limit hit: every input of the kind shows in the traces
SET = ["timing.duration_s=0.3", "plant.disturbance=[[0.1, 15.0], [0.2, -2.0]]"]


@dataclass(frozen=True)
class SlideView:
    """What the kind reads of a slide."""

    qadr: int
    vadr: int
    act: int
    limit: float
    sensors: tuple[Any, Any]  # pos, vel
    force: Any  # F_d at plant times t [s]


class SlideHead(NamedTuple):
    nw: int = 0
    qnt: int = 0
    noise: int = 0
    ftab: int = 0
    ncol: int = 0
    q: int = 0
    v: int = 0
    act: int = 0
    t_pos: int = 0
    t_err: int = 0
    t_vel: int = 0
    t_frc: int = 0
    lim: float = 0.0


_TRACES = {
    "slide/reference": "t_ref", "slide/position": "t_pos", "slide/error": "t_err",
    "slide/velocity": "t_vel", "slide/disturbance": "t_frc",
}  # fmt: skip
_LABELS = {"slide/velocity": ["v"], "slide/disturbance": ["F_d"]}


def _pack_steps(a: Arena, v: SlideView, run: Run) -> None:
    a.head.update(q=v.qadr, v=v.vadr, act=v.act, lim=v.limit)
    ts = np.asarray((np.arange(run.n_steps, dtype=np.int64) + run.k0) * run.dt)
    a.put_f("ftab", v.force(ts))


def _pack(a: Arena, v: SlideView, run: Run) -> dict[str, str]:
    _pack_steps(a, v, run)
    put_sensors(a, list(v.sensors), 1, run.n_rows)
    return dict(_TRACES)


@njit
def _pre_step(k, mj, W, L, h, p):
    mj.qfrc_applied[p.v] = W[p.ftab + k]  # F_d of the step (mj_step2 applies it)


@njit
def _measure(k, row, mj, W, L, h, p):
    W[h.scr] = sense(W, L, p, row, 0, 0, mj.qpos[p.q])
    W[h.scr + 1] = sense(W, L, p, row, 1, 0, mj.qvel[p.v])


@njit
def _actuate(k, row, mj, W, L, h, p, T):
    qpos, qvel, ctrl = mj.qpos, mj.qvel, mj.ctrl
    c = W[h.scr + 8]
    ctrl[p.act] = min(max(c, -p.lim), p.lim)
    W[h.sat] = 1.0 if abs(c) > p.lim else 0.0
    r = W[h.ref + row * h.nref]
    T[h.t_ref + row], T[p.t_pos + row], T[p.t_err + row] = r, qpos[p.q], r - qpos[p.q]
    T[p.t_vel + row], T[p.t_frc + row] = qvel[p.v], W[p.ftab + k]
    T[h.t_cmd + row], T[h.t_app + row], T[h.t_sat + row] = c, ctrl[p.act], W[h.sat]


def _trace_row(v: SlideView, plant: Any, sig: dict[str, Any], row: int, r_pos: Any) -> None:
    truth = plant.truth()
    sig["slide/reference"][row] = r_pos
    sig["slide/position"][row] = truth["pos"]
    sig["slide/error"][row] = r_pos - truth["pos"]
    sig["slide/velocity"][row] = truth["vel"]
    sig["slide/disturbance"][row] = plant.data.qfrc_applied[v.vadr]


def _nothing(*args: Any) -> None:
    pass


SLIDE = PlantKind(
    "axis",  # the measurement a law reads: y = [pos, vel], r = [pos, vel]; the axis twins apply
    lambda plant: getattr(plant, "slide_view", lambda: None)(),
    ("pos", "vel"),
    SlideHead,
    lambda v: (["x"], {k: _LABELS.get(k, ["x"]) for k in _TRACES}),
    _pack,
    _pack_steps,
    tuple(_TRACES.values()),
    _pre_step,
    _measure,
    _actuate,
    lambda v, plant, W, p, k, t: plant.before_step(t),
    _trace_row,
    _nothing,
)


class ViewOnly:
    """The packaged slide behind the test kind's layout only (no ``compiled_layout``)."""

    compiled_layout = None

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def slide_view(self) -> SlideView:
        p = self._inner
        return SlideView(
            p._q, p._v, p.act_id, p.input_limit, (p.sensors["pos"], p.sensors["vel"]),
            p.disturbance_table,
        )  # fmt: skip


@pytest.fixture(scope="module", autouse=True)
def _registered() -> None:
    register_kind(SLIDE)


def _setups() -> tuple[Any, Any, Any]:
    sc = load_scenario("slide_fc", SET)
    ref, ours = build(sc), build(sc)
    ours.plant = ViewOnly(ours.plant)
    return sc, ref, ours


def test_the_registered_kind_is_the_one_the_engine_finds() -> None:
    _sc, ref, ours = _setups()
    assert kind_of(ref.plant)[0] is KINDS[0]  # the packaged axis kind
    assert kind_of(ours.plant)[0] is SLIDE


@pytest.mark.parametrize("engine_law", ["compiled", "python"])
def test_a_kind_from_outside_the_package_runs_the_slide_bit_for_bit(engine_law: str) -> None:
    sc, ref_setup, ours = _setups()
    ref = simulate(sc, setup=ref_setup, engine_law=engine_law, progress=False)
    got = simulate(sc, setup=ours, engine_law=engine_law, progress=False)
    assert got.engine["law"] == engine_law
    assert set(got.traces.signals) == set(ref.traces.signals)
    for name in ref.traces.signals:
        np.testing.assert_array_equal(got.traces[name], ref.traces[name], err_msg=name)
    # live: the force steps and the limit show in the traces
    assert set(np.unique(ref.traces["slide/disturbance"])) == {0.0, 15.0, -2.0}
    assert np.any(ref.traces["input/saturated"])
