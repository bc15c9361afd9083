"""Many runs of one scenario: N randomised plants stepped together in one ``mujoco.batch.Batch``.

The loop is :func:`funnel_mj.simulate.simulate`'s, vectorised: each physics step the plant layer
writes its explicit forces, the one control law (the same classes, ``nsim`` rows) reads every
simulation's measurement and writes every ``ctrl`` row, then the batch advances all simulations
on MuJoCo's thread pool. Metrics are reduced on the fly (running maxima and sums), not traced.

What varies, and how. ``--vary key=dist`` replaces the scenario's value of ``key``; ``dist`` is a
number (constant), ``uniform(a, b)``, ``loguniform(a, b)``, ``choice(a, b, ...)``, ``normal(mu,
sigma)`` (truncated to the key's allowed range) or, for ``payload_offset_m`` only, ``ball(r)``
(uniform in the ball of radius r around the flange). Per-axis keys take ``key`` (one factor for
every axis), ``key[k]`` (axis k, 1-based) or ``key[*]`` (an independent draw per axis). Arm keys
become per-simulation MjModel fields through ``Batch.expand`` followed by ``Batch.set_const`` (which
recomputes dof_M0, invweights, subtree masses, ... per simulation exactly as the compiler does):

* ``payload_mass_kg`` → body_mass of ``load``; ``payload_offset_m`` → body_pos of ``load``
  (flange site + offset); ``link_mass_scale`` → body_mass and body_inertia of ``link1…N``;
* ``stiffness_scale`` / ``damping_scale`` → tendon_stiffness / tendon_damping of ``spring<k>``;
* ``friction_scale`` → dof_frictionloss and dof_damping, ``rotor_inertia_scale`` → dof_armature
  of the motor-side DOF — each the file's value times the factor, as ``plant.arm_spec`` does.

Two-mass keys (``theta_m_scale``, ``theta_a_scale``, ``c_scale``, ``d_scale``, ``m_nf_scale``,
``m_nf0_scale`` times the scenario's value; ``a_bl`` absolute [rad]) become dof_armature,
tendon_stiffness, tendon_lengthspring (±a_BL) and dof_damping fields, and per-simulation arrays in
the vectorised plant-layer terms (gap-aware shaft damping, arctan friction; with
``implicit_friction`` the per-step dof_damping / tendon_damping rewrites are expanded fields too).
The fields then equal those of a model compiled with the same parameters bit for bit, except
``link_mass_scale``: the compiler re-diagonalises the scaled full inertia (≤ 2 ulp in
body_inertia and body_iquat). MuJoCo's model statistics (``stat.meaninertia``) stay the nominal's.

Seeds: simulation i draws its parameters from ``SeedSequence(seed, spawn_key=(0, i))`` and its
sensor noise from ``SeedSequence(seed, spawn_key=(1, i))``, so a result depends on (seed, i) only,
never on the chunking, the thread count or the Dask layout. Each simulation starts at rest at the
reference's start with its own springs preloaded and its own holding current (the arm plant's
``rest_state``, vectorised). A simulation that fails (MuJoCo error or bad qpos/qvel/qacc/ctrl
warning, an initial error outside the funnel) is recorded (``failed``, ``reason``) and stops
stepping; the others go on.

Equality with single runs (``tests/test_sweep.py``): every column equals ``simulate`` +
``compute_metrics`` of the same plant (:func:`plant_overrides`) and noise (:func:`noise_rng`) bit
for bit, except ``iae_load_rad`` (a running sum here, NumPy's pairwise sum there: ≤ 1e-13
relative) and plants varied by ``link_mass_scale`` (round-off, see above).
"""

from __future__ import annotations

import json
import math
import re
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import NDArray

from .controllers import FunnelController, FunnelLaw, ViolationLog
from .errors import FunnelMjError
from .factory import build
from .metrics import RAD2DEG, check_bounds
from .plant import ArmPlant, TwoMassPlant
from .scenario import ArmPlantCfg, Scenario, StepsCfg
from .sensors import Sensor
from .two_mass import TwoMassParams, explicit_forces, implicit_split

FloatArray = NDArray[np.float64]
Columns = dict[str, Any]
_PER_AXIS = ("stiffness_scale", "damping_scale", "friction_scale", "rotor_inertia_scale")
#: ``--vary`` keys: every value must be > 0, or >= 0 for the keys in ``_ZERO_OK``
ARM_KEYS = ("payload_mass_kg", "payload_offset_m", *_PER_AXIS, "link_mass_scale")
TWO_MASS_KEYS = tuple(
    "theta_m_scale theta_a_scale c_scale d_scale a_bl m_nf_scale m_nf0_scale".split()
)
_ZERO_OK = {"payload_mass_kg", "payload_offset_m", "damping_scale", "friction_scale", "d_scale"}
_ZERO_OK |= {"a_bl", "m_nf_scale", "m_nf0_scale"}
_WARN_NAMES = ["bad qpos", "bad qvel", "bad qacc", "bad ctrl"]  # mjWARN_BADQPOS … BADCTRL (3…6)


def param_rng(seed: int, sim: int) -> np.random.Generator:
    """The generator that draws simulation ``sim``'s plant parameters."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0, sim)))


def noise_rng(seed: int, sim: int) -> np.random.Generator:
    """The generator of simulation ``sim``'s sensor noise (pass it to ``factory.build``)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, sim)))


@dataclass(frozen=True)
class Distribution:
    """A parameter distribution: ``kind`` in const, uniform, loguniform, choice, normal, ball."""

    kind: str
    args: tuple[float, ...]
    low: float = 0.0
    closed: bool = True

    def __str__(self) -> str:
        a = ", ".join(repr(x) for x in self.args)  # exact: resumed sweeps compare this text
        return a if self.kind == "const" else f"{self.kind}({a})"

    def draw(self, rng: np.random.Generator) -> FloatArray:
        """One draw, shape (1,) (``ball``: (3,))."""
        a = self.args
        if self.kind == "const":
            return np.array([a[0]])
        if self.kind == "uniform":
            return np.array([rng.uniform(a[0], a[1])])
        if self.kind == "loguniform":
            return np.array([math.exp(rng.uniform(math.log(a[0]), math.log(a[1])))])
        if self.kind == "choice":
            return np.array([a[int(rng.integers(len(a)))]])
        if self.kind == "ball":
            d = rng.standard_normal(3)
            return np.asarray(d / np.linalg.norm(d) * a[0] * rng.uniform() ** (1.0 / 3.0))
        for _ in range(10_000):  # normal, truncated to the allowed range by redrawing
            x = rng.normal(a[0], a[1])
            if x > self.low or (self.closed and x == self.low):
                return np.array([x])
        raise FunnelMjError(f"{self}: no draw in the allowed range after 10000 tries")


def _parse_one(
    item: str, keys: tuple[str, ...], axes_of: Callable[[str], list[int]]
) -> list[tuple[str, Distribution]]:
    key, eq, spec = (s.strip() for s in item.partition("="))
    if not eq:
        raise FunnelMjError(
            f"--vary {item!r}: expected key=distribution, e.g. c_scale=uniform(0.5,2)"
        )
    m = re.fullmatch(r"(\w+)(?:\[(\*|\d+)\])?", key)
    if m is None or m.group(1) not in keys:
        raise FunnelMjError(f"--vary {item!r}: unknown parameter; valid parameters: {sorted(keys)}")
    base, index = m.group(1), m.group(2)
    if index is not None and base not in _PER_AXIS:
        raise FunnelMjError(f"--vary {key!r}: only {list(_PER_AXIS)} take an axis index")
    if index not in (None, "*") and int(index) not in axes_of(base):
        raise FunnelMjError(f"--vary {key!r}: no axis {index}; allowed: {axes_of(base)} or *")
    d = re.fullmatch(r"([a-z]+)\((.*)\)", spec.replace(" ", ""))
    kind, args = (d.group(1), d.group(2).split(",")) if d else ("const", [spec])
    ball = base == "payload_offset_m"
    arity = {"const": 1, "uniform": 2, "loguniform": 2, "normal": 2, "ball": 1}
    if (kind == "ball") != ball or kind not in (*arity, "choice"):
        allowed = "ball(r)" if ball else "a number, uniform(a,b), loguniform(a,b), choice(a,...)"
        raise FunnelMjError(
            f"--vary {key}={spec}: unknown distribution; allowed: "
            + (allowed if ball else allowed + ", normal(mu,sigma)")
        )
    try:
        values = tuple(float(x) for x in args)
    except ValueError:
        raise FunnelMjError(f"--vary {key}={spec}: arguments must be numbers") from None
    if len(values) != arity.get(kind, max(1, len(values))) or not all(map(math.isfinite, values)):
        raise FunnelMjError(f"--vary {key}={spec}: {kind} takes {arity.get(kind, 'n')} numbers")
    if kind in ("uniform", "loguniform") and not values[0] < values[1]:
        raise FunnelMjError(f"--vary {key}={spec}: empty range (need a < b)")
    if kind == "normal" and not values[1] > 0:
        raise FunnelMjError(f"--vary {key}={spec}: sigma must be > 0")
    low, closed = 0.0, base in _ZERO_OK
    for v in values[:1] if kind in ("uniform", "loguniform", "normal") else values:
        if v < low or (v == low and not closed) or (kind == "loguniform" and v <= 0):
            bound = f"{'>=' if closed else '>'} {low:g}"
            raise FunnelMjError(f"--vary {key}={spec}: {base} must be {bound}, got {v:g}")
    dist = Distribution(kind, values, low, closed)
    if index == "*":
        return [(f"{base}[{k}]", dist) for k in axes_of(base)]
    return [(key, dist)]


def parse_vary(items: Sequence[str], sc: Scenario) -> dict[str, Distribution]:
    """Validate ``--vary`` items for ``sc``'s plant; returns key → distribution in draw order.

    ``key[*]`` expands to one key per axis (``stiffness_scale``, ``damping_scale``: elastic axes).

    Raises:
        FunnelMjError: unknown key (the message lists the valid ones), bad distribution, empty
            range, a value outside the key's range, or a key given twice.
    """
    keys = TWO_MASS_KEYS if sc.is_two_mass else ARM_KEYS
    cache: list[ArmPlant] = []

    def axes_of(base: str) -> list[int]:
        if not cache:
            cache.append(cast(ArmPlant, build(sc).plant))
        only_elastic = base in ("stiffness_scale", "damping_scale")
        return [k + 1 for k, e in enumerate(cache[0].elastic) if e or not only_elastic]

    out: dict[str, Distribution] = {}
    for item in items:
        for key, dist in _parse_one(item, keys, axes_of):
            if key in out:
                raise FunnelMjError(f"--vary {key!r}: given twice")
            out[key] = dist

    def order(key: str) -> tuple[str, int]:
        base, _, idx = key.partition("[")
        return base, int(idx[:-1]) if idx else 0

    return {k: out[k] for k in sorted(out, key=order)}


def draw_parameters(vary: dict[str, Distribution], seed: int, sims: Sequence[int]) -> Columns:
    """The drawn parameter columns of ``sims`` (``payload_offset_m``: ``…[x|y|z]``)."""
    names = [x for k in vary for x in ([f"{k}[{c}]" for c in "xyz"] if "offset" in k else [k])]
    rows = []
    for i in sims:  # one generator per simulation, drawn key by key in order
        rng = param_rng(seed, int(i))
        rows.append([float(v) for d in vary.values() for v in d.draw(rng)])
    arr = np.array(rows, dtype=np.float64).reshape(len(sims), len(names))
    return {name: arr[:, j].copy() for j, name in enumerate(names)}


class _Noise:
    """Stands in for each simulation's Generator in ``Sensor``: row i draws from ``noise_rng(i)``.

    A call ``normal(0, s, (nsim, k))`` takes each simulation's next k standard normals, in the
    order a single run's sensors draw them, so the noise is bit-identical to the single run's.
    """

    def __init__(self, seed: int, sims: Sequence[int], block: int = 2048) -> None:
        self._seed, self._sims, self._block = seed, list(sims), block
        self._gens: list[np.random.Generator] = []
        self._buf, self._pos = np.zeros((len(self._sims), 0)), 0

    def normal(self, loc: float, scale: float, size: tuple[int, int]) -> FloatArray:
        k = size[1]
        if self._pos + k > self._buf.shape[1]:
            self._gens = self._gens or [noise_rng(self._seed, i) for i in self._sims]
            fresh = np.stack([g.standard_normal(self._block) for g in self._gens])
            self._buf, self._pos = np.concatenate([self._buf[:, self._pos :], fresh], 1), 0
        self._pos += k
        return np.asarray(loc + scale * self._buf[:, self._pos - k : self._pos])


class _Counts(ViolationLog):
    """A violation log that only counts, per simulation (``record`` is called every sample)."""

    def __init__(self, nsim: int) -> None:
        super().__init__()
        self.n = np.zeros(nsim, dtype=np.int64)

    def record(self, t: float, margin: FloatArray, channel_map: NDArray[np.int64] | None) -> None:
        self.n += np.count_nonzero(margin <= 0.0, axis=1)

    def __len__(self) -> int:
        return int(self.n.sum())


class _Plant:
    """A scenario's plant over a batch: per-simulation fields, rest state, measure, actuate."""

    per_step = False  # plant-layer forces every physics step (two-mass)

    def __init__(self, sc: Scenario, cols: Columns, nsim: int, nthread: int, noise: _Noise) -> None:
        self.setup = build(self._nominal(sc, cols))
        self.plant, self.nsim, self.nthread = self.setup.plant, nsim, nthread
        self.n, m = self.plant.n_channels, self.plant.model
        self.fields: list[tuple[str, Any, FloatArray]] = []  # (MjModel field, index, values)
        self._values(sc, cols, m)
        self.b = self.batch()
        self.qpos, self.qvel, self.ctrl = self.b.qpos, self.b.qvel, self.b.ctrl
        noisy = cast(np.random.Generator, noise)
        specs = [x.spec for x in self.plant.sensors.values()]
        self.sensors = [None if sp.ideal else Sensor(sp, noisy) for sp in specs]
        self.acc: dict[str, FloatArray] = {"peak_input": np.zeros((nsim, self.n))}

    def batch(self) -> mujoco.batch.Batch:
        """A fresh Batch of this plant with every simulation's model fields."""
        b = mujoco.batch.Batch(self.plant.model, self.nsim, self.nthread)
        for name, idx, values in self.fields:
            b.expand(name)[:, idx] = values
        if self.fields:
            b.set_const()  # derived constants (dof_M0, invweight0, subtree mass, ...) per sim
        return b

    def _nominal(self, sc: Scenario, cols: Columns) -> Scenario:
        return sc

    def _values(self, sc: Scenario, cols: Columns, m: mujoco.MjModel) -> None:
        raise NotImplementedError

    def _sense(self, signals: list[FloatArray]) -> list[FloatArray]:
        return [s(x) if s is not None else x for s, x in zip(self.sensors, signals, strict=True)]

    def _peak(self, applied: FloatArray) -> None:
        np.maximum(self.acc["peak_input"], np.abs(applied), out=self.acc["peak_input"])

    def before_step(self, t: float) -> None:
        """Plant-layer forces for the step starting at ``t`` (none for the arm)."""


class _Arm(_Plant):
    def _nominal(self, sc: Scenario, cols: Columns) -> Scenario:
        # varied keys back to the file's values: the fields are then file value × factor
        keys = {k.split("[")[0].replace("payload_offset_m", "payload_pos_m") for k in cols}
        p = cast(ArmPlantCfg, sc.plant)
        update = {k: ArmPlantCfg.model_fields[k].default for k in keys}
        return sc.model_copy(update={"plant": p.model_copy(update=update)})

    def _values(self, sc: Scenario, cols: Columns, m: mujoco.MjModel) -> None:
        p, cfg, n, add = (
            cast(ArmPlant, self.plant),
            cast(ArmPlantCfg, sc.plant),
            self.n,
            self.fields.append,
        )
        self.arm, self.mq, self.mv, self.lq = p, p.motor_qadr, p.motor_vadr, p.link_qadr
        a = p.act_ids  # a slice when contiguous: fancy-index writes cost 10× more
        self.act = slice(a[0], a[-1] + 1) if np.array_equal(a, np.arange(a[0], a[0] + n)) else a
        lim = p.current_limit  # full (nsim, n): broadcasting a (n,) row is 2× slower in NumPy
        self.lim = None if lim is None else np.tile(lim, (self.nsim, 1))
        self.nlim = None if self.lim is None else -self.lim
        self.ref, self.tmp = np.zeros((self.nsim, n)), np.zeros((self.nsim, n))
        self.stiffness = np.tile(p.stiffness, (self.nsim, 1))
        if "payload_mass_kg" in cols:
            add(("body_mass", m.body("load").id, np.asarray(cols["payload_mass_kg"])))
        if "payload_offset_m[x]" in cols:
            off = np.stack([cols[f"payload_offset_m[{c}]"] for c in "xyz"], axis=1)
            add(("body_pos", m.body("load").id, flange(m) + off))
        if "link_mass_scale" in cols:
            ids = [m.body(f"link{k}").id for k in range(1, n + 1)]
            s = np.asarray(cols["link_mass_scale"])[:, None]
            add(("body_mass", ids, m.body_mass[ids] * s))
            add(("body_inertia", ids, m.body_inertia[ids] * s[..., None]))
        el = np.nonzero(p.elastic)[0]
        springs = [m.tendon(f"spring{k + 1}").id for k in el]
        targets = {
            "stiffness_scale": (("tendon_stiffness", "tendon_stiffnesspoly"), springs, el),
            "damping_scale": (("tendon_damping", "tendon_dampingpoly"), springs, el),
            "friction_scale": (
                ("dof_frictionloss", "dof_damping", "dof_dampingpoly"),
                self.mv,
                None,
            ),
            "rotor_inertia_scale": (("dof_armature",), self.mv, None),
        }
        for key, (names, idx, axes) in targets.items():
            if any(c.split("[")[0] == key for c in cols):
                scale = per_axis(getattr(cfg, key), cols, key, n, self.nsim)
                scale = scale if axes is None else scale[:, axes]
                for name in names:
                    base = getattr(m, name)[idx]
                    if not name.endswith("poly") or np.any(base):
                        add((name, idx, base * (scale if base.ndim == 1 else scale[..., None])))
                if key == "stiffness_scale":
                    self.stiffness[:, el] = m.tendon_stiffness[springs] * scale

    def rest(self, q0: FloatArray) -> FloatArray:
        """``ArmPlant.rest_state`` for every simulation (its own preload and holding current).

        Computed in a second batch: a bound derived field is copied out after every call, so
        binding qfrc_bias in the main batch would slow every step.
        """
        b, p = self.batch(), self.arm
        bias, passive = b.bind("qfrc_bias"), b.bind("qfrc_passive")
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        b.qpos[:, p.link_qadr] = q0
        b.qpos[:, self.mq] = q0
        b.forward()
        tau = bias[:, p.link_vadr]
        for k in np.nonzero(p.elastic)[0]:  # rotor = q + τ_g/(c·i²)
            b.qpos[:, self.mq[k]] = q0[k] + tau[:, k] / self.stiffness[:, k]
        b.forward()
        u0 = (bias[:, self.mv] - passive[:, self.mv]) / p.gear
        b.ctrl[:, self.act] = u0
        self.b.state[:] = b.state
        self.acc |= {f"e_{k}": np.zeros((self.nsim, self.n)) for k in ("motor", "link")}
        return np.asarray(u0)

    def measure(self, ideal: bool = False) -> dict[str, FloatArray]:
        self.pos, vel = self.qpos[:, self.mq], self.qvel[:, self.mv]
        pos_m, vel_m = (self.pos, vel) if ideal else self._sense([self.pos, vel])
        return {"pos": pos_m, "vel": vel_m}

    def actuate(self, u: FloatArray) -> NDArray[np.bool_]:
        if self.lim is None or self.nlim is None:
            applied, sat = u, np.zeros(u.shape, dtype=bool)
        else:  # = np.clip(u, -lim, lim) of ArmPlant.actuate, value for value
            applied, sat = np.minimum(np.maximum(u, self.nlim), self.lim), np.abs(u) > self.lim
        self.ctrl[:, self.act] = applied
        self._peak(applied)
        return sat

    def observe(self, row: int, r: FloatArray) -> None:
        self.ref[:] = r
        for key, q in (("e_motor", self.pos), ("e_link", self.qpos[:, self.lq])):
            e = np.abs(np.subtract(self.ref, q, out=self.tmp), out=self.tmp)
            np.maximum(self.acc[key], e, out=self.acc[key])

    def metrics(self) -> tuple[Columns, list[dict[str, Any]]]:
        cols: Columns = {}
        deg = {k: self.acc[f"e_{k}"] * RAD2DEG for k in ("motor", "link")}
        for key, d in deg.items():
            for j, name in enumerate(self.arm.joint_names):
                cols[f"max_abs_error_{key}_deg[{name}]"] = d[:, j]
            cols[f"max_abs_error_{key}_deg"] = d.max(axis=1)
        cols["peak_input"] = self.acc["peak_input"].max(axis=1)
        values = [
            {f"max_abs_error_{k}_deg": d[i].tolist() for k, d in deg.items()}
            | {"peak_input": self.acc["peak_input"][i].tolist()}
            for i in range(self.nsim)
        ]
        return cols, values


@dataclass
class _Params:  # TwoMassParams with one value per simulation, for the element-wise force terms
    theta_m: FloatArray
    theta_a: FloatArray
    c: FloatArray
    d: FloatArray
    gr: float
    a_bl: FloatArray
    m_nf: FloatArray
    m_nf0: FloatArray


class _TwoMass(_Plant):
    per_step = True

    def _values(self, sc: Scenario, cols: Columns, m: mujoco.MjModel) -> None:
        p, nsim = cast(TwoMassPlant, self.plant), self.nsim
        nominal = p.params
        names = ("theta_m", "theta_a", "c", "d", "a_bl", "m_nf", "m_nf0")
        v = {f: np.full(nsim, getattr(nominal, f)) for f in names}
        for key, x in cols.items():
            name = key.removesuffix("_scale")
            v[name] = np.asarray(x) * (getattr(nominal, name) if key != name else 1.0)
        self.params = _Params(gr=nominal.gr, **v)
        self.qm, self.ql = (int(m.joint(j).qposadr[0]) for j in ("motor", "load"))
        self.vm, self.vl = (int(m.joint(j).dofadr[0]) for j in ("motor", "load"))
        self.ten, self.act, self.coef = int(m.tendon("shaft").id), p.act_id, 1.0 / nominal.gr
        self.lim, self.implicit = p.torque_limit, p.forces.implicit_friction
        steps = sorted((float(t), float(x)) for t, x in getattr(sc.plant, "load_torque", []))
        self.ml_t, self.ml_v = np.array([t for t, _ in steps]), np.array([x for _, x in steps])
        writes = {
            "theta_m": ("dof_armature", self.vm),
            "theta_a": ("dof_armature", self.vl),
            "c": ("tendon_stiffness", self.ten),
            "m_nf": ("dof_damping", self.vl),
        }
        varied = {k.removesuffix("_scale") for k in cols}
        self.fields += [(f, i, v[k]) for k, (f, i) in writes.items() if k in varied]
        if "a_bl" in varied:
            self.fields.append(
                ("tendon_lengthspring", self.ten, np.stack([-v["a_bl"], v["a_bl"]], 1))
            )

    def rest(self, q0: FloatArray) -> FloatArray:
        self.b.reset()
        if self.implicit:  # the plant layer rewrites these every step, per simulation
            self.dof_damping, self.ten_damping = (
                self.b.expand(f) for f in ("dof_damping", "tendon_damping")
            )
        self.qfrc = self.b.qfrc_applied
        self.acc |= {k: np.zeros((self.nsim, 1)) for k in ("max_abs", "iae", "settled")}
        return np.zeros((self.nsim, 1))

    def before_step(self, t: float) -> None:
        k = int(np.searchsorted(self.ml_t, t, side="right"))
        m_l = float(self.ml_v[k - 1]) if k > 0 else 0.0
        w_m, w_a = self.qvel[:, self.vm], self.qvel[:, self.vl]
        x = self.coef * self.qpos[:, self.qm] - self.qpos[:, self.ql]
        params = cast(TwoMassParams, self.params)
        if self.implicit:
            tau_l, damp_l, damp_s = implicit_split(params, x, w_a)
            self.dof_damping[:, self.vl] = damp_l
            self.ten_damping[:, self.ten] = damp_s
            self.qfrc[:, self.vm] = 0.0
        else:
            tau_m, tau_l = explicit_forces(params, w_m, x, w_a)
            self.qfrc[:, self.vm] = tau_m
        self.qfrc[:, self.vl] = tau_l - m_l

    def measure(self, ideal: bool = False) -> dict[str, FloatArray]:
        x = self.coef * self.qpos[:, self.qm : self.qm + 1] - self.qpos[:, self.ql : self.ql + 1]
        w_m, w_a = (self.qvel[:, v : v + 1].copy() for v in (self.vm, self.vl))
        self.omega_a, truth = w_a, [w_m, x, w_a]
        sig = truth if ideal else self._sense(truth)
        return dict(zip(("omega_m", "twist", "omega_a"), sig, strict=True))

    def actuate(self, u: FloatArray) -> NDArray[np.bool_]:
        sat = np.zeros(u.shape, dtype=bool) if self.lim is None else np.abs(u) > self.lim
        applied = u if self.lim is None else np.where(sat, np.sign(u) * self.lim, u)
        self.ctrl[:, self.act : self.act + 1] = applied
        self._peak(applied)
        return sat

    def observe(self, row: int, r: FloatArray) -> None:
        e = np.abs(r - self.omega_a)
        acc = self.acc
        np.maximum(acc["max_abs"], e, out=acc["max_abs"])
        acc["iae"] += e
        if self.settled[row]:
            np.maximum(acc["settled"], e, out=acc["settled"])

    def metrics(self) -> tuple[Columns, list[dict[str, Any]]]:
        acc, dt = self.acc, self.setup.control_dt
        cols: Columns = {
            "max_abs_error_load_rad_s": acc["max_abs"][:, 0].copy(),
            "iae_load_rad": acc["iae"][:, 0] * dt,
        }
        if self.has_steps:
            cols["max_abs_error_load_settled_rad_s"] = acc["settled"][:, 0].copy()
        cols["peak_input"] = acc["peak_input"][:, 0].copy()
        values = [
            {k: float(c[i]) for k, c in cols.items()}
            | {"peak_input": [float(cols["peak_input"][i])]}
            for i in range(self.nsim)
        ]
        return cols, values

    def settle_rows(self, sc: Scenario, t: FloatArray) -> None:
        """Rows inside the settle windows, as ``metrics.compute_metrics`` selects them."""
        self.has_steps = isinstance(sc.reference, StepsCfg)
        self.settled = np.zeros(t.shape, dtype=bool)
        if isinstance(sc.reference, StepsCfg):
            dt, w = self.setup.control_dt, sc.bounds.settle_window_s
            times = [*sc.reference.times_s, float(t[-1]) + dt]
            for i in range(len(sc.reference.times_s)):
                self.settled |= (t >= times[i] + w) & (t < times[i + 1])


def flange(m: mujoco.MjModel) -> FloatArray:
    """Centre of the payload ball: the ``flange`` site in the load's parent frame (else 0)."""
    load = m.body("load")
    for i in range(m.nsite):
        if m.site(i).name == "flange" and m.site_bodyid[i] == m.body_parentid[load.id]:
            return np.array(m.site_pos[i], dtype=np.float64)
    return np.zeros(3)


def per_axis(
    nominal: float | list[float], cols: Columns, key: str, n: int, nsim: int
) -> FloatArray:
    """(nsim, n) values of per-axis ``key``: the scenario's, then ``key``, then ``key[k]``."""
    out = np.tile(np.broadcast_to(np.asarray(nominal, np.float64), (n,)), (nsim, 1))
    if key in cols:
        out[:] = np.asarray(cols[key], np.float64)[:, None]
    for k in range(1, n + 1):
        if f"{key}[{k}]" in cols:
            out[:, k - 1] = cols[f"{key}[{k}]"]
    return out


def plant_overrides(sc: Scenario, table: Columns, row: int) -> list[str]:
    """``--set`` overrides that give a single run the plant of ``table``'s row ``row``.

    With them, ``funnel-mj run`` (or ``simulate``) reproduces that simulation; its noise also
    matches when the run's generator is :func:`noise_rng` (seed, sim).
    """
    cols = {k: np.asarray(v)[row : row + 1] for k, v in table.items()}
    keys = TWO_MASS_KEYS if sc.is_two_mass else ARM_KEYS
    bases = sorted({k.split("[")[0] for k in cols if k.split("[")[0] in keys})
    out = []
    for base in bases:
        if sc.is_two_mass:
            name = base.removesuffix("_scale")
            value = float(cols[base][0]) * (getattr(sc.plant, name) if name != base else 1.0)
            out.append(f"plant.{name}={value!r}")
        elif base == "payload_offset_m":
            off = np.array([cols[f"payload_offset_m[{c}]"][0] for c in "xyz"])
            pos = flange(build(sc).plant.model) + off
            out.append(f"plant.payload_pos_m={[float(v) for v in pos]!r}")
        elif base in _PER_AXIS:
            n = build(sc).plant.n_channels
            values = per_axis(getattr(sc.plant, base), cols, base, n, 1)[0]
            out.append(f"plant.{base}={[float(v) for v in values]!r}")
        else:
            out.append(f"plant.{base}={float(cols[base][0])!r}")
    return out


def run_batch(
    sc: Scenario,
    vary: dict[str, Distribution],
    seed: int,
    sims: Sequence[int],
    nthread: int = 0,
    progress: Callable[[float], None] | None = None,
    stats: dict[str, float] | None = None,
) -> Columns:
    """Run simulations ``sims`` of a sweep in one Batch; returns their table rows.

    Args:
        sc: the scenario (its bounds score each simulation).
        vary: from :func:`parse_vary`.
        seed: sweep seed (parameters and noise of simulation i depend on (seed, i) only).
        sims: the simulation indices of this batch.
        nthread: MuJoCo batch threads (0: all CPUs).
        progress: called with the finished fraction of this batch, now and then.
        stats: filled with ``setup_s`` (models, draws, rest state) and ``loop_s`` [s].
    """
    t0 = time.perf_counter()
    idx = [int(i) for i in sims]
    nsim, cols = len(idx), draw_parameters(vary, seed, idx)
    pb = (_TwoMass if sc.is_two_mass else _Arm)(sc, cols, nsim, nthread, _Noise(seed, idx))
    s, every, b = pb.setup, sc.timing.control_every, pb.b
    law, m, dt = s.law, pb.plant.model, s.dt
    t_rows = np.array([k * dt for k in range(0, s.n_steps, every)])
    evals = [s.reference.evaluate(float(t)) for t in t_rows]
    rp, rv = np.array([e[0] for e in evals]), np.array([e[1] for e in evals])
    shape, key = (nsim, pb.n), ("omega_a",) if sc.is_two_mass else ("pos", "vel")
    if isinstance(pb, _TwoMass):
        pb.settle_rows(sc, t_rows)
    q0 = np.asarray(sc.initial, np.float64) if sc.initial is not None else rp[0].copy()
    law.reset(nsim, pb.rest(q0))
    core = law.core if isinstance(law, FunnelLaw) else None
    if core is not None:  # count instead of listing every violation (Python cost per entry)
        core.violations = _Counts(nsim)
    alive, fail_t = np.ones(nsim, dtype=bool), np.full(nsim, np.nan)
    reasons = np.array([""] * nsim, dtype=object)
    gmax, snaps, failures = np.full(nsim, -np.inf), {}, [0]

    views = [np.broadcast_to(r[:, None, :], (len(r), *shape)) for r in (rp, rv)[: len(key)]]

    def refs(row: int) -> dict[str, FloatArray]:  # read-only (nsim, n) views, no copies
        return dict(zip(key, (v[row] for v in views), strict=True))

    def fail(which: Sequence[int], t: float, why: Sequence[str]) -> None:
        for i, reason in zip(which, why, strict=True):
            alive[i], fail_t[i], reasons[i] = False, t, reason
            snaps[i] = {k: v[i].copy() for k, v in pb.acc.items()} | {"g": gmax[i : i + 1].copy()}
            if core is not None:
                snaps[i]["v"] = cast(_Counts, core.violations).n[i : i + 1].copy()
            failures[0] += 1

    if isinstance(core, FunnelController) and core.params.restart_f0_factor is None:
        aux = cast(FunnelLaw, law).aux
        norm = core.norm(aux.error(pb.measure(ideal=True), refs(0)))
        f0 = float(np.min(core.boundary.initial()))
        why0 = f"initial error outside the funnel (f0 = {f0:.6g}, SI units)"
        outside = np.nonzero(np.any(norm >= f0, axis=1))[0].tolist()
        fail(outside, 0.0, [why0] * len(outside))
    ids = None if alive.all() else np.flatnonzero(alive).astype(np.int32)
    warn, sat, warned = b.warning, np.zeros(shape, dtype=bool), 0
    report, t1 = max(1, len(t_rows) // 100), time.perf_counter()
    for row, t in enumerate(t_rows.tolist()):
        k = row * every
        pb.before_step(t)
        sat = pb.actuate(law.step(t, pb.measure(), refs(row), sat))
        pb.observe(row, rp[row])
        if core is not None:
            np.maximum(gmax, law.signals["gain"].max(axis=1), out=gmax)
        block = min(every, s.n_steps - k)
        for j in range(block) if pb.per_step else [0]:
            if j:
                pb.before_step((k + j) * dt)
            n_failed, nstep = failures[0], 1 if pb.per_step else block
            t_end = (k + j + nstep) * dt
            try:
                b.step(ids, nstep=nstep)
            except mujoco.batch.SimulationError as exc:
                new = exc.ids[alive[exc.ids]].tolist()
                fail(new, t_end, [f"MuJoCo error: {b.error(i)}" for i in new])
            total = int(warn[:, 3:7, 1].sum())  # BADQPOS, BADQVEL, BADQACC, BADCTRL counters
            if total > warned:
                warned, new = total, np.nonzero(alive & warn[:, 3:7, 1].any(axis=1))[0].tolist()
                fail(new, t_end, [_warned(m, warn[i], t_end) for i in new])
            if failures[0] != n_failed:
                ids = np.flatnonzero(alive).astype(np.int32)
        if progress is not None and (row + 1) % report == 0:
            progress((row + 1) / len(t_rows))
        if not alive.any():
            break
    if stats is not None:
        stats |= {"setup_s": t1 - t0, "loop_s": time.perf_counter() - t1}
    for i, snap in snaps.items():  # a failed simulation keeps its metrics up to the failure
        for name, v in pb.acc.items():
            v[i] = snap[name]
        gmax[i] = snap["g"][0]
        if core is not None:
            cast(_Counts, core.violations).n[i] = snap["v"][0]
    metric_cols, values = pb.metrics()
    return _table(sc, law, idx, cols, metric_cols, values, gmax if core else None, fail_t, reasons)


def _warned(m: mujoco.MjModel, w: NDArray[np.int32], t: float) -> str:
    k = int(np.argmax(w[3:7, 1] > 0))
    info = int(w[3 + k, 0])
    joint = m.joint(int(m.dof_jntid[info])).name if 0 <= info < m.nv and k < 3 else "?"
    return f"MuJoCo warning ({_WARN_NAMES[k]}) by t = {t:.6f} s (index {info}, joint {joint!r})"


def _table(
    sc: Scenario,
    law: Any,
    sims: list[int],
    params: Columns,
    metric_cols: Columns,
    values: list[dict[str, Any]],
    gmax: FloatArray | None,
    fail_t: FloatArray,
    reasons: NDArray[Any],
) -> Columns:
    nsim, failed = len(sims), ~np.isnan(fail_t)
    counts = law.violations.n if gmax is not None else np.zeros(nsim, dtype=np.int64)
    none = failed & (fail_t == 0.0)  # failed before the first sample: no metrics
    out: Columns = {"sim": np.asarray(sims, np.int64), **params}
    out |= {k: np.where(none, np.nan, v) for k, v in metric_cols.items()}
    out["funnel_violations"] = counts
    out["max_gain"] = np.where(none, np.nan, gmax) if gmax is not None else np.full(nsim, np.nan)
    verdicts = [
        check_bounds(
            sc.bounds,
            values[i]
            | {"funnel_violations": int(counts[i])}
            | {"max_gain": None if gmax is None else float(gmax[i])},
        )
        for i in range(nsim)
    ]
    for name in verdicts[0] if verdicts else []:
        out[f"ok_{name}"] = np.array([v[name]["ok"] for v in verdicts], bool) & ~failed
    out["passed"] = np.array([all(b["ok"] for b in v.values()) for v in verdicts], bool) & ~failed
    out["failed"], out["fail_time_s"], out["reason"] = failed, fail_t, reasons
    return out


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep runs (from :func:`make_plan`; picklable, for Dask workers).

    Attributes:
        scenario: the validated scenario, overrides applied.
        vary: key → distribution, in draw order.
        seed: the sweep seed.
        n: number of simulations.
        chunk_size: simulations per chunk (one Batch, one chunk file each).
        items: the ``--vary`` items as given.
        overrides: the ``--set`` overrides as given.
    """

    scenario: Scenario
    vary: dict[str, Distribution]
    seed: int
    n: int
    chunk_size: int
    items: tuple[str, ...] = ()
    overrides: tuple[str, ...] = field(default_factory=tuple)

    def chunk(self, index: int) -> list[int]:
        """Simulation indices of chunk ``index``."""
        return list(range(index * self.chunk_size, min(self.n, (index + 1) * self.chunk_size)))

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.n // self.chunk_size)

    def manifest(self) -> dict[str, Any]:
        """What a resumed sweep must match (the resolved scenario, seed, vary, n, chunking)."""
        from .scenario import dump_toml

        vary = {k: str(d) for k, d in self.vary.items()}
        return {"scenario": self.scenario.name, "scenario_toml": dump_toml(self.scenario)} | {
            "seed": self.seed,
            "vary": vary,
            "n": self.n,
            "chunk_size": self.chunk_size,
        }


def make_plan(
    name: str,
    n: int,
    vary: Sequence[str] = (),
    seed: int | None = None,
    chunk_size: int = 256,
    overrides: Sequence[str] = (),
) -> SweepPlan:
    """Load scenario ``name`` (with ``--set`` overrides) and validate the sweep's inputs.

    Raises:
        FunnelMjError: bad scenario, override, ``--vary`` item, N or chunk size.
    """
    from .scenario import load_scenario

    if int(n) < 1 or int(chunk_size) < 1:
        raise FunnelMjError(f"--n = {n}, --chunk = {chunk_size}: both must be integers >= 1")
    sc = load_scenario(name, list(overrides), seed)
    return SweepPlan(
        sc, parse_vary(vary, sc), sc.seed, int(n), int(chunk_size), tuple(vary), tuple(overrides)
    )


def run_chunk(
    plan: SweepPlan, index: int, nthread: int = 0, progress: Callable[[float], None] | None = None
) -> tuple[int, Columns]:
    """Run chunk ``index`` of ``plan`` (what a Dask worker calls); returns (index, rows)."""
    return index, run_batch(
        plan.scenario, plan.vary, plan.seed, plan.chunk(index), nthread, progress
    )


def concat(tables: Sequence[Columns]) -> Columns:
    """Row-wise concatenation of tables with the same columns."""
    return {k: np.concatenate([np.asarray(t[k]) for t in tables]) for k in tables[0]}


def run_sweep(
    plan: SweepPlan,
    out: Path | None = None,
    *,
    nthread: int = 0,
    dask_address: str | None = None,
    dask_local: int | None = None,
    max_chunks: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> Columns | None:
    """Run ``plan``, locally or on Dask; returns the table sorted by ``sim``, None if unfinished.

    With ``out``, every chunk's rows go to ``out/chunks/chunk_XXXX.parquet`` (atomically) as it
    finishes, finished chunks are skipped on a re-run (its manifest must match ``plan``'s), and
    the full table lands in ``out/sweep.parquet``.

    Args:
        plan: from :func:`make_plan`.
        out: output folder, or None to keep everything in memory.
        nthread: local MuJoCo threads (0: all CPUs).
        dask_address: scheduler address of a running Dask cluster.
        dask_local: start a LocalCluster of this many worker processes.
        max_chunks: stop after this many chunks of this call (an interruption, for tests).
        progress: called with the number of finished simulations (fractional within a chunk).

    Raises:
        FunnelMjError: ``out`` holds a different sweep.
    """
    from .columnar import read_sweep_table, write_sweep_table

    done: dict[int, Columns] = {}
    finished: set[int] = set()
    if out is not None:
        finished = _prepare(out, plan)
    todo = [c for c in range(plan.n_chunks) if c not in finished][:max_chunks]
    base = float(sum(len(plan.chunk(c)) for c in finished))

    def store(index: int, rows: Columns) -> None:
        nonlocal base
        if out is not None:
            write_sweep_table(rows, out / "chunks" / f"chunk_{index:04d}.parquet")
        else:
            done[index] = rows
        finished.add(index)
        base += len(plan.chunk(index))
        if progress is not None:
            progress(base)

    if dask_address is not None or dask_local is not None:
        from .sweep_dask import run_chunks_dask

        run_chunks_dask(plan, todo, store, address=dask_address, local_workers=dask_local)
    else:
        for c in todo:
            size = len(plan.chunk(c))
            inner = None if progress is None else (lambda f, s=size: progress(base + f * s))
            store(*run_chunk(plan, c, nthread, inner))
    if len(finished) < plan.n_chunks:
        return None
    if out is None:
        return concat([done[c] for c in sorted(done)])
    table = concat(
        [
            read_sweep_table(out / "chunks" / f"chunk_{c:04d}.parquet")[0]
            for c in range(plan.n_chunks)
        ]
    )
    write_sweep_table(
        table, out / "sweep.parquet", {"funnel_mj.sweep": json.dumps(plan.manifest())}
    )
    return table


def _prepare(out: Path, plan: SweepPlan) -> set[int]:
    from .outputs import write_text_atomic

    path, want = out / "sweep.json", plan.manifest()
    if path.is_file():
        have = json.loads(path.read_text())
        diff = [k for k in want if have.get(k) != want[k]]
        if diff:
            raise FunnelMjError(
                f"--out {out}: holds a different sweep ({', '.join(diff)} differ: stored "
                f"{have.get(diff[0])!r}); use another --out or delete the folder"
            )
    else:
        write_text_atomic(path, json.dumps(want, indent=2))
    chunks = out / "chunks"
    return {int(p.stem[6:]) for p in chunks.glob("chunk_*.parquet")} if chunks.is_dir() else set()


_METRICS = (
    "max_abs_error_motor_deg",
    "max_abs_error_link_deg",
    "max_abs_error_load_rad_s",
    "max_abs_error_load_settled_rad_s",
    "iae_load_rad",
    "funnel_violations",
    "max_gain",
    "peak_input",
)


def summarize(table: Columns, sc: Scenario) -> dict[str, Any]:
    """Pass rate, per-bound counts, metric percentiles (p50/p90/p99/max) and the 5 worst cases.

    Worst first: failed simulations, then by the number of bounds broken, then by the largest
    ``value / limit`` over the bounds with a positive limit.
    """
    n = len(table["sim"])
    limits = {
        k: v for k, v in sc.bounds.model_dump().items() if v is not None and k != "settle_window_s"
    }
    broken, ratio = np.zeros(n), np.zeros(n)
    for k in limits:
        broken += ~np.asarray(table[f"ok_{k}"])
        v = np.nan_to_num(np.asarray(table["peak_input" if k == "peak_current_a" else k]), nan=0.0)
        ratio = np.maximum(ratio, v / limits[k]) if limits[k] > 0 else ratio
    worst = np.lexsort((-ratio, -broken, ~np.asarray(table["failed"])))[: min(5, n)]
    params = [c for c in table if c.split("[")[0] in ARM_KEYS or c.split("[")[0] in TWO_MASS_KEYS]
    shown = [c for c in _METRICS if c in table and np.any(np.isfinite(table[c]))]
    pct = {
        c: {q: float(np.nanpercentile(table[c], q)) for q in (50, 90, 99, 100)}
        for c in shown
        if np.any(np.isfinite(table[c]))
    }
    cases = []
    for i in worst.tolist():
        case: dict[str, Any] = {"sim": int(table["sim"][i]), "reason": str(table["reason"][i])}
        case["metrics"] = {c: float(table[c][i]) for c in shown}
        cases.append(case | {"params": {c: float(table[c][i]) for c in params}})
    return {
        "scenario": sc.name,
        "n": n,
        "passed": int(np.sum(table["passed"])),
        "failed": int(np.sum(table["failed"])),
        "bounds": {k: {"limit": limits[k], "ok": int(np.sum(table[f"ok_{k}"]))} for k in limits},
        "percentiles": pct,
        "worst": cases,
    }


def format_summary(s: dict[str, Any]) -> str:
    """The summary as a short text table."""
    n = s["n"]
    lines = [f"sweep {s['scenario']}: {n} plants"]
    lines.append(
        f"  passed {s['passed']}/{n} ({100.0 * s['passed'] / n:.1f} %), failed {s['failed']}"
    )
    for k, b in s["bounds"].items():
        lines.append(f"  bound {k} <= {b['limit']:g}: {b['ok']}/{n} ok")
    lines.append(f"  {'metric':<34}{'p50':>11}{'p90':>11}{'p99':>11}{'max':>11}")
    for k, p in s["percentiles"].items():
        lines.append(f"  {k:<34}" + "".join(f"{p[q]:>11.4g}" for q in (50, 90, 99, 100)))
    lines.append("  worst cases (sim: metrics | parameters):")
    for c in s["worst"]:
        why = f"  [{c['reason']}]" if c["reason"] else ""
        lines.append(
            f"    {c['sim']:>6}: "
            + "  ".join(f"{k} {v:.4g}" for k, v in c["metrics"].items())
            + why
        )
        if c["params"]:
            lines.append(
                "            | " + "  ".join(f"{k} {v:.4g}" for k, v in c["params"].items())
            )
    return "\n".join(lines)


def sweep_command(
    name: str,
    n: int,
    vary: Sequence[str],
    seed: int | None,
    out: str | Path | None,
    dask_address: str | None,
    dask_local: int | None,
    chunk_size: int,
    progress: bool = True,
    overrides: Sequence[str] = (),
) -> int:
    """``funnel-mj sweep``: run, write ``OUT/sweep.parquet`` and print the summary.

    Returns:
        0 when the sweep ran (whatever its pass rate), 2 on bad input, 130 when interrupted
        (finished chunks stay in ``OUT/chunks``; the same command resumes).
    """
    from tqdm import tqdm

    from .outputs import write_text_atomic

    bar = None
    try:
        if dask_address is not None and dask_local is not None:
            raise FunnelMjError("give at most one of --dask ADDRESS and --dask-local K")
        if dask_local is not None and dask_local < 1:
            raise FunnelMjError(f"--dask-local = {dask_local}: must be >= 1")
        plan = make_plan(name, n, vary, seed, chunk_size, overrides)
        target = Path(out) if out is not None else Path("runs") / "sweeps" / plan.scenario.name
        fmt = "{l_bar}{bar}| {n:.0f}/{total_fmt} [{elapsed}<{remaining}]"
        bar = tqdm(total=plan.n, desc=plan.scenario.name, disable=not progress, bar_format=fmt)
        t0 = time.perf_counter()
        table = run_sweep(
            plan,
            target,
            dask_address=dask_address,
            dask_local=dask_local,
            progress=lambda done: bar.update(done - bar.n) if bar is not None else None,
        )
        wall = time.perf_counter() - t0
    except FunnelMjError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: finished chunks kept in {target}/chunks; re-run to resume",
            file=sys.stderr,
        )
        return 130
    finally:
        if bar is not None:
            bar.close()
    assert table is not None
    s = summarize(table, plan.scenario)
    steps = plan.n * build(plan.scenario).n_steps
    worst = int(np.nonzero(table["sim"] == s["worst"][0]["sim"])[0][0]) if s["worst"] else 0
    sets = [*plan.overrides, *plant_overrides(plan.scenario, table, worst)]
    s["reproduce_worst"] = " ".join(
        ["funnel-mj run", name, *(f"--set {shlex.quote(x)}" for x in sets)]
    )
    s |= {"seed": plan.seed, "vary": plan.manifest()["vary"], "wall_time_s": wall}
    write_text_atomic(target / "summary.json", json.dumps(s, indent=2))
    print(format_summary(s))
    print(f"  the worst plant alone (sensor noise aside): {s['reproduce_worst']}")
    print(
        f"  seed {plan.seed}; wall {wall:.1f} s ({wall / steps * 1e6:.3g} µs per simulation-step)"
    )
    print(f"wrote {target / 'sweep.parquet'}")
    return 0
