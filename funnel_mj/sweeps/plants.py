"""The plants of a sweep: the nominal model with each row's variations written into a copy.

:class:`SweepPlants` builds the nominal Setup once per chunk and, per plant, a Setup around the
thread's copy of the nominal ``MjModel`` with the varied fields and ``mj_setConst``: what
``build`` of the scenario with :func:`plant_overrides` gives, without recompiling the MJCF.
"""

from __future__ import annotations

import copy
import threading
from typing import Any, cast

import mujoco
import numpy as np

from ..engine.setup import Setup
from ..plants.acc92 import Acc92Params, Acc92Plant
from ..plants.arm import ArmPlant, TwoMassPlant
from ..plants.two_mass import TwoMassParams
from ..scenario import Acc92PlantCfg, ArmPlantCfg, Scenario, TwoMassPlantCfg
from ..scenario.factory import build, build_law, build_reference
from .params import _PER_AXIS, ACC92_KEYS, ARM_KEYS, TIMING_KEYS, TWO_MASS_KEYS, Columns
from .params import FloatArray as FloatArray

_TWO_MASS = ("theta_m", "theta_a", "c", "d", "a_bl", "m_nf", "m_nf0")


class SweepPlants:
    """Per-simulation setups of one chunk: ``cols`` are its drawn parameter columns.

    Args:
        sc: the sweep's scenario.
        cols: drawn parameter columns (``draw_parameters``), one row per simulation.
        nsim: number of simulations (rows).
    """

    def __init__(self, sc: Scenario, cols: Columns, nsim: int) -> None:
        self.sc, self.cols = sc, {k: np.asarray(v) for k, v in cols.items() if k not in TIMING_KEYS}
        self.nominal = build(self._nominal(sc))
        self.nsim = nsim
        self.fields: list[tuple[str, Any, FloatArray]] = []  # (MjModel field, index, per sim)
        self._slot = threading.local()
        m = self.nominal.plant.model
        if sc.is_acc92:
            self._acc92(m)
        elif sc.is_two_mass:
            self._two_mass(m)
        else:
            self._arm(m)

    def _nominal(self, sc: Scenario) -> Scenario:
        if sc.is_two_mass or sc.is_acc92:
            return sc  # two-mass factors multiply the scenario's values; acc92 keys are absolute
        # arm: varied keys back to the file's values, so the fields are file value × factor
        keys = {k.split("[")[0].replace("payload_offset_m", "payload_pos_m") for k in self.cols}
        p = cast(ArmPlantCfg, sc.plant)
        update = {k: ArmPlantCfg.model_fields[k].default for k in keys}
        return sc.model_copy(update={"plant": p.model_copy(update=update)})

    def _arm(self, m: mujoco.MjModel) -> None:
        p, cfg, cols, add = self.nominal.plant, self.sc.plant, self.cols, self.fields.append
        assert isinstance(p, ArmPlant) and isinstance(cfg, ArmPlantCfg)
        n = p.n_channels
        if "payload_mass_kg" in cols:
            add(("body_mass", m.body("load").id, cols["payload_mass_kg"]))
        if "payload_offset_m[x]" in cols:
            off = np.stack([cols[f"payload_offset_m[{c}]"] for c in "xyz"], axis=1)
            add(("body_pos", m.body("load").id, flange(m) + off))
        if "link_mass_scale" in cols:
            ids = [m.body(f"link{k}").id for k in range(1, n + 1)]
            s = cols["link_mass_scale"][:, None]
            add(("body_mass", ids, m.body_mass[ids] * s))
            add(("body_inertia", ids, m.body_inertia[ids] * s[..., None]))
        el = np.nonzero(p.elastic)[0]
        springs = [m.tendon(f"spring{k + 1}").id for k in el]
        targets = {
            "stiffness_scale": (("tendon_stiffness", "tendon_stiffnesspoly"), springs, el),
            "damping_scale": (("tendon_damping", "tendon_dampingpoly"), springs, el),
            "friction_scale": (
                ("dof_frictionloss", "dof_damping", "dof_dampingpoly"),
                p.motor_vadr,
                None,
            ),
            "rotor_inertia_scale": (("dof_armature",), p.motor_vadr, None),
        }
        for key, (names, idx, axes) in targets.items():
            if any(c.split("[")[0] == key for c in cols):
                scale = per_axis(getattr(cfg, key), cols, key, n, self.nsim)
                scale = scale if axes is None else scale[:, axes]
                for name in names:
                    base = getattr(m, name)[idx]
                    if not name.endswith("poly") or np.any(base):
                        add((name, idx, base * (scale if base.ndim == 1 else scale[..., None])))

    def _two_mass(self, m: mujoco.MjModel) -> None:
        p = self.nominal.plant
        assert isinstance(p, TwoMassPlant)
        v = {f: np.full(self.nsim, getattr(p.params, f)) for f in _TWO_MASS}
        for key, x in self.cols.items():
            name = key.removesuffix("_scale")
            v[name] = x * (getattr(p.params, name) if key != name else 1.0)
        self.values = v
        vm, vl = (int(m.joint(j).dofadr[0]) for j in ("motor", "load"))
        ten = int(m.tendon("shaft").id)
        writes = {
            "theta_m": ("dof_armature", vm),
            "theta_a": ("dof_armature", vl),
            "c": ("tendon_stiffness", ten),
            "m_nf": ("dof_damping", vl),
        }
        varied = {k.removesuffix("_scale") for k in self.cols}
        self.fields += [(f, i, v[k]) for k, (f, i) in writes.items() if k in varied]
        if "a_bl" in varied:
            self.fields.append(("tendon_lengthspring", ten, np.stack([-v["a_bl"], v["a_bl"]], 1)))

    def _acc92(self, m: mujoco.MjModel) -> None:
        cfg = cast(Acc92PlantCfg, self.sc.plant)
        self.values = {f: self.cols.get(f, np.full(self.nsim, getattr(cfg, f))) for f in ACC92_KEYS}
        targets = {
            "k": ("tendon_stiffness", m.tendon("spring").id),
            "m1": ("body_mass", m.body("mass1").id),
            "m2": ("body_mass", m.body("mass2").id),
        }
        self.fields += [(f, i, self.values[k]) for k, (f, i) in targets.items() if k in self.cols]

    def setup(self, i: int, sc: Scenario, rng: np.random.Generator) -> Setup:
        """The Setup of row ``i`` (``sc`` sets the control period).

        Each thread keeps one model copy and its data (the scene textures make copies costly)
        and rewrites them per row: every row writes the same fields and ``mj_setConst`` and
        ``rest_state`` recompute the rest, so a row does not depend on the thread's earlier rows.
        The Setup is valid until the thread's next call.
        """
        nom = self.nominal
        p = nom.plant
        slot = self._slot.__dict__
        if "model" not in slot:
            slot["model"] = copy.copy(p.model)
            slot["data"] = mujoco.MjData(slot["model"])
        m, d = slot["model"], slot["data"]
        for name, idx, values in self.fields:
            getattr(m, name)[idx] = values[i]
        specs = {k: s.spec for k, s in p.sensors.items()}
        plant: ArmPlant | TwoMassPlant | Acc92Plant
        if isinstance(p, ArmPlant):
            plant = ArmPlant(
                m, p.current_limit, specs, rng, data=d, encoder_quantum=p.encoder_quantum,
                encoder_dt=p.encoder_dt,
            )  # fmt: skip
        elif isinstance(p, TwoMassPlant):
            cfg = cast(TwoMassPlantCfg, sc.plant)
            params = TwoMassParams(
                **{f: float(self.values[f][i]) for f in _TWO_MASS}, gr=p.params.gr
            )
            plant = TwoMassPlant(
                params, implicit_friction=cfg.implicit_friction, torque_limit=p.torque_limit,
                load_torque=cfg.load_torque, sensors=specs, rng=rng, model=m, data=d,
            )  # fmt: skip
        else:
            assert isinstance(p, Acc92Plant)
            params_a = Acc92Params(*(float(self.values[f][i]) for f in ACC92_KEYS))
            plant = Acc92Plant(
                params_a, impulse=p.impulse, input_limit=p.input_limit, sensors=specs, rng=rng,
                model=m, data=d,
            )  # fmt: skip
        if self.fields:
            mujoco.mj_resetData(m, d)
            mujoco.mj_setConst(m, d)
        control_dt = nom.dt * sc.timing.control_every
        law = build_law(sc, plant, control_dt, nom.restart_times)
        ref = build_reference(sc)
        return Setup(
            plant, ref, law, nom.dt, control_dt, nom.n_steps, nom.restart_times, nom.disturbances
        )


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
    matches when the run's generator is :func:`~funnel_mj.sweeps.params.noise_rng` (seed, sim).
    """
    cols = {k: np.asarray(v)[row : row + 1] for k, v in table.items()}
    keys = TWO_MASS_KEYS if sc.is_two_mass else ARM_KEYS
    keys = ACC92_KEYS if sc.is_acc92 else keys
    bases = sorted({k.split("[")[0] for k in cols if k.split("[")[0] in keys})
    out = [f"timing.{k}={int(cols[k][0])}" for k in TIMING_KEYS if k in cols]
    for base in bases:
        if sc.is_acc92:
            out.append(f"plant.{base}={float(cols[base][0])!r}")
        elif sc.is_two_mass:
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
