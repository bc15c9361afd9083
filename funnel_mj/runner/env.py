"""Scenarios as dm_env environments (dm-control ``rl.control``): the agent is the controller.

:func:`make_env` turns a scenario into a :class:`dm_control.rl.control.Environment` whose action is
the actuator command, held for one control period; the physics steps between actions run in
compiled code (:mod:`funnel_mj.engine._hold`) in :func:`~funnel_mj.runner.simulation.simulate`'s
order, so an agent that runs the scenario's own law reproduces ``simulate`` bit for bit.
Observations, reward and episodes: ``docs/howto/dm-env.md``.
"""

from __future__ import annotations

import collections
import math
import warnings
from typing import TYPE_CHECKING, Any

import dm_env
import numpy as np

with warnings.catch_warnings():
    # dm_control probes GLFW first, which warns "X11: The DISPLAY environment variable is
    # missing" on a headless machine before falling back to EGL/OSMesa; the env never renders
    warnings.filterwarnings("ignore", message=r".*DISPLAY environment variable is missing")
    from dm_control.mujoco import engine, wrapper
    from dm_control.rl import control
from dm_env import specs
from numpy.typing import ArrayLike, NDArray

from ..controllers import FunnelController, FunnelLaw
from ..controllers.rules import restarts_done
from ..engine._hold import HeldSteps
from ..engine.setup import Setup
from ..errors import FunnelMjError
from ..plants.protocol import axis_layout, servo_layout
from ..scenario import FunnelCfg, Scenario
from ..scenario.factory import build
from .startup import initialize, start_pose

if TYPE_CHECKING:
    from ..engine.setup import AnyPlant

FloatArray = NDArray[np.float64]


class PlantPhysics(engine.Physics):
    """dm-control ``Physics`` over a plant's own ``MjData``, stepped in the package's order.

    Use :meth:`from_plant`; ``step(n)`` runs n physics steps and applies the pending action (set
    with :meth:`set_action`) after ``mj_step1`` of the first one.
    """

    plant: AnyPlant
    _held: HeldSteps
    step_count: int
    saturated: FloatArray

    @classmethod
    def from_plant(cls, plant: AnyPlant) -> PlantPhysics:
        """A physics sharing ``plant.data`` (no copy)."""
        physics = cls(wrapper.MjData(plant.data))
        physics.plant = plant
        physics._held = HeldSteps(plant)
        physics.restart()
        return physics

    def restart(self) -> None:
        """Zero the step counter, the pending action and the saturation flags."""
        self.step_count = 0
        self._action: FloatArray | None = None
        self.saturated = np.zeros(self.plant.n_channels)

    def set_action(self, u: FloatArray) -> None:
        """The command applied at the next :meth:`step` (held for all its physics steps)."""
        self._action = u

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps with the pending action held, in compiled code.

        The action goes to ``ctrl`` first (``mj_step1`` does not read it), then
        :class:`~funnel_mj.engine._hold.HeldSteps` runs plant-layer forces → ``mj_step1`` →
        ``mj_step2`` per step; it stops after a step that sets a MuJoCo warning counter.
        """
        if self._action is not None:
            self.saturated = self.plant.actuate(self._action).astype(np.float64)
            self._action = None
        with self.check_invalid_state():
            self._held.run(self.step_count, nstep)
            self.step_count += nstep


class ScenarioTask(control.Task):
    """The task of a scenario: rest state, reference, observation, reward and episode length.

    Args:
        scenario: the validated scenario.
        setup: its :func:`funnel_mj.scenario.factory.build` result (plant, reference, law, timing).
    """

    def __init__(self, scenario: Scenario, setup: Setup) -> None:
        self.scenario, self.setup, self.plant = scenario, setup, setup.plant
        self.arm = axis_layout(self.plant) is not None
        self.n = self.plant.n_channels
        self.every = scenario.timing.control_every
        self.rest_command = np.zeros(self.n)
        law = setup.law
        self._funnel: FunnelController | None = None
        if isinstance(scenario.controller, FunnelCfg) and isinstance(law, FunnelLaw):
            assert isinstance(law.core, FunnelController)
            self._funnel = law.core  # never stepped here: its boundary stays the nominal one
            self._aux = law.aux
        self._restarts = np.asarray(setup.restart_times, dtype=np.float64)
        self._obs: collections.OrderedDict[str, FloatArray] | None = None

    # -- helpers -----------------------------------------------------------------------------
    @property
    def n_env_steps(self) -> int:
        """Env steps in one episode: ``ceil(n_steps / control_every)``."""
        return math.ceil(self.setup.n_steps / self.every)

    @property
    def n_gains(self) -> int:
        """Boundary channels: 1 for a MIMO funnel, n for SISO (0 without a funnel)."""
        if self._funnel is None:
            return 0
        return self._funnel.n_gains

    def time(self, physics: PlantPhysics) -> float:
        """Run time t = k·dt [s] (as in ``simulate``; ``MjData.time`` accumulates rounding)."""
        return physics.step_count * self.setup.dt

    def boundary(self, t: float) -> FloatArray:
        """∂F(t) of the scenario's funnel, (n_gains,) (time origin at the last restart)."""
        assert self._funnel is not None
        done = self._restarts[: restarts_done(self._restarts, t)]
        tau = t - (float(done[-1]) if done.size else 0.0)
        f = self._funnel.boundary.value(tau)
        return np.broadcast_to(np.asarray(f, dtype=np.float64), (self.n_gains,)).copy()

    def _refs(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        pos, vel, acc = (
            np.array(x, dtype=np.float64).reshape(-1) for x in self.setup.reference.evaluate(t)
        )
        return pos, vel, acc

    # -- control.Task ------------------------------------------------------------------------
    def initialize_episode(self, physics: PlantPhysics) -> None:
        """The scenario's start (``init.mode``), at the reference's start or ``initial``.

        ``rest``: at rest with the springs deflected by gravity, ``rest_command`` zero.
        ``steady_state``: the same plant state, ``rest_command`` the holding currents computed
        from the plant model (model knowledge). ``settle``: the scenario's own law holds the
        start pose for ``settle_s`` first (:mod:`funnel_mj.runner.startup`); ``rest_command`` is the
        command its integrators then hold.
        """
        sc = self.scenario
        for sensor in self.plant.sensors.values():
            sensor.reset()
        q0 = start_pose(sc, self.setup)
        hold = np.asarray(self.plant.rest_state(q0), dtype=np.float64).copy()
        if sc.init.mode == "steady_state":
            self.rest_command = hold
        elif sc.init.mode == "rest":
            self.rest_command = np.zeros(self.n)
            self.plant.data.ctrl[:] = 0.0
        else:
            initialize(sc, self.setup)
            law = self.setup.law
            pi = law.pi if isinstance(law, FunnelLaw) else None
            held = pi.integral[0] / pi._t_i if pi is not None else np.zeros(self.n)
            self.rest_command = np.asarray(held, dtype=np.float64).copy()
        physics.restart()
        self._obs = None

    def before_step(self, action: ArrayLike, physics: PlantPhysics) -> None:
        """Check the command (n,) and hand it to the physics for the coming control period."""
        u = np.asarray(action, dtype=np.float64)
        if u.shape != (self.n,):
            raise FunnelMjError(f"action: expected shape ({self.n},), got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise FunnelMjError(f"action = {u.tolist()}: must be finite")
        physics.set_action(u.copy())
        self._obs = None

    def action_spec(self, physics: PlantPhysics) -> specs.Array:
        """Arm: motor current per axis [A]; two-mass: motor torque [N·m]; bounded by the limit."""
        ax, sv = axis_layout(self.plant), servo_layout(self.plant)
        limit = ax.input_limit if ax is not None else sv.torque_limit if sv is not None else None
        name = "motor_current" if self.arm else "motor_torque"
        if limit is None:
            return specs.Array((self.n,), np.float64, name=name)
        lim = np.broadcast_to(np.asarray(limit, dtype=np.float64), (self.n,))
        return specs.BoundedArray((self.n,), np.float64, -lim, lim, name=name)

    def observation_spec(self, physics: PlantPhysics) -> collections.OrderedDict[str, Any]:
        """Shapes of the observation (no measurement is drawn)."""
        n = self.n
        keys: list[tuple[str, int]]
        if self.arm:
            keys = [(k, n) for k in ("motor_pos", "motor_vel", "link_pos", "link_vel")]
            keys += [("ref_pos", n), ("ref_vel", n), ("ref_acc", n)]
        else:
            keys = [("omega_m", 1), ("twist", 1), ("omega_a", 1), ("ref_omega_a", 1)]
        keys += [("saturated", n), ("time", 1)]
        if self._funnel is not None:
            keys.append(("boundary", self.n_gains))
        return collections.OrderedDict(
            (k, specs.Array((size,), np.float64, name=k)) for k, size in keys
        )

    def get_observation(self, physics: PlantPhysics) -> collections.OrderedDict[str, FloatArray]:
        """The observation of the current control sample (measured once, then cached)."""
        if self._obs is not None:
            return collections.OrderedDict((k, v.copy()) for k, v in self._obs.items())
        t = self.time(physics)
        meas = self.plant.measure()
        pos, vel, acc = self._refs(t)
        obs: collections.OrderedDict[str, FloatArray] = collections.OrderedDict()
        if self.arm:
            truth = self.plant.truth()
            obs["motor_pos"], obs["motor_vel"] = meas["pos"][0].copy(), meas["vel"][0].copy()
            obs["link_pos"], obs["link_vel"] = truth["link_pos"], truth["link_vel"]
            obs["ref_pos"], obs["ref_vel"], obs["ref_acc"] = pos, vel, acc
        else:
            for k in ("omega_m", "twist", "omega_a"):
                obs[k] = meas[k][0].copy()
            obs["ref_omega_a"] = pos
        obs["saturated"] = physics.saturated.copy()
        obs["time"] = np.array([t])
        if self._funnel is not None:
            obs["boundary"] = self.boundary(t)
        self._obs = obs
        return collections.OrderedDict((k, v.copy()) for k, v in obs.items())

    def get_reward(self, physics: PlantPhysics) -> float:
        """Negative normalised funnel error (``docs/howto/dm-env.md``), on the true state."""
        t = self.time(physics)
        pos, vel, _ = self._refs(t)
        ideal = self.plant.measure(ideal=True)
        ref = {"pos": pos[None], "vel": vel[None]} if self.arm else {"omega_a": pos[None]}
        if self._funnel is not None:
            e = self._aux.error(ideal, ref)
            norm = self._funnel.norm(np.asarray(e, dtype=np.float64))[0]
            return -float(np.max(norm / self.boundary(t)))
        y = ideal["pos"][0] if self.arm else ideal["omega_a"][0]
        return -float(np.linalg.norm(pos - y))

    def get_termination(self, physics: PlantPhysics) -> float | None:
        """1.0 (time limit) once the scenario's duration is simulated, else None."""
        return 1.0 if physics.step_count >= self.setup.n_steps else None


def make_env(
    scenario: Scenario, *, setup: Setup | None = None, flat_observation: bool = False
) -> control.Environment:
    """A dm_env environment in which the agent commands the plant of ``scenario``.

    Args:
        scenario: any validated scenario (arm or two-mass servo, any controller).
        setup: a prebuilt :func:`funnel_mj.scenario.factory.build` result (default: built here,
            seeded by the scenario, as ``simulate`` does).
        flat_observation: concatenate the observation into one vector (dm-control option).

    Returns:
        The environment; ``env.task`` is the :class:`ScenarioTask` (plant, setup, rest command)
        and ``env.physics`` the :class:`PlantPhysics`. One env step is one control period.
    """
    s = setup if setup is not None else build(scenario)
    ax = axis_layout(s.plant)
    # the held steps add the servo's plant layer only: an axis force table (the slide) is not
    # applied, and neither is a state layout's plant (acc92)
    if servo_layout(s.plant) is None and (ax is None or ax.force is not None):
        raise FunnelMjError(f"environment: plant kind {s.plant.kind!r} is not supported")
    physics = PlantPhysics.from_plant(s.plant)
    task = ScenarioTask(scenario, s)
    env = control.Environment(
        physics,
        task,
        n_sub_steps=scenario.timing.control_every,
        flat_observation=flat_observation,
    )
    assert isinstance(env, dm_env.Environment)
    return env
