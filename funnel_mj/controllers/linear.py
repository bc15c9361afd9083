"""Fixed linear output feedback: a discrete state-space compensator on named measurements.

A continuous design ``(A, B, C, D)`` on the measurements minus their references is discretised
with a zero-order hold (``scipy.signal.cont2discrete``); a static gain is used as it is. It runs
the ACC benchmark's published compensator and its LQ state feedback ``u = −K·x``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._checks import finite
from ..errors import FunnelMjError
from ._common import _hold, _matvec
from .base import BoolArray, ControlLaw, FloatArray, Signals


@dataclass(frozen=True, kw_only=True, eq=False)
class LinearParams:
    """A continuous-time compensator ``ξ̇ = Aξ + By, u = Cξ + Dy``.

    Attributes:
        a: A (nc, nc) (nc = 0: a static gain). b: B (nc, ny). c: C (1, nc). d: D (1, ny).
        input_keys: the ny measurement keys forming y, in order.
        ref_keys: for each input, the ref key subtracted from it (None: nothing subtracted).
        source: where the numbers come from (shown in the run's outputs).
    """

    a: ArrayLike
    b: ArrayLike
    c: ArrayLike
    d: ArrayLike
    input_keys: tuple[str, ...]
    ref_keys: tuple[str | None, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        keys = tuple(self.input_keys)
        ny = len(keys)
        if ny == 0:
            raise FunnelMjError("linear.input_keys: give at least one measurement")
        flat = finite("linear.a", self.a).reshape(-1)
        nc = round(float(np.sqrt(flat.size)))
        if nc * nc != flat.size:
            raise FunnelMjError(
                f"linear.a: expected a square (nc, nc) matrix, got {flat.size} values"
            )
        a = flat.reshape(nc, nc)
        b = finite("linear.b", self.b).reshape(nc, -1) if nc else np.zeros((0, ny))
        c = finite("linear.c", self.c).reshape(1, -1) if nc else np.zeros((1, 0))
        d = finite("linear.d", self.d).reshape(1, -1)
        for name, arr, want in (("b", b, (nc, ny)), ("c", c, (1, nc)), ("d", d, (1, ny))):
            if arr.shape != want:
                raise FunnelMjError(f"linear.{name}: expected shape {want}, got shape {arr.shape}")
        refs = tuple(self.ref_keys) or (None,) * ny
        if len(refs) != ny:
            raise FunnelMjError(f"linear.ref_keys: expected {ny} entries, got {len(refs)}")
        for name, arr in (("a", a), ("b", b), ("c", c), ("d", d)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "input_keys", keys)
        object.__setattr__(self, "ref_keys", refs)


class LinearCompensator(ControlLaw):
    """Discrete-time realisation of :class:`LinearParams` at the controller period ``dt``.

    Signals: ``"u"`` the command (before the plant's saturation).

    ``model_based`` is True: every compensator here is a design on a plant model (the acc92 LQ
    gain, the published compensator), and the run's outputs say so.

    Attributes:
        a_d, b_d, c_d, d_d: the discrete matrices the law runs.
    """

    model_based = True

    def __init__(self, params: LinearParams, dt: float) -> None:
        super().__init__(1, dt)
        self.params = params
        a, b, c, d = (np.array(getattr(params, x), dtype=np.float64) for x in "abcd")
        if a.shape[0]:
            from scipy.signal import cont2discrete  # scipy.signal is slow to import

            a, b, c, d, _ = cont2discrete((a, b, c, d), self.dt, method="zoh")
        self.a_d, self.b_d, self.c_d, self.d_d = a, b, c, d
        self.reset()

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh run with the compensator state at zero (``u0`` is ignored: nothing to hold)."""
        self.nsim = int(nsim)
        self.xi = np.zeros((self.nsim, self.a_d.shape[0]))
        self.signals = {}

    def inputs(self, meas: Signals, ref: Signals) -> FloatArray:
        """y (nsim, ny): each input key's measurement minus its reference."""
        cols = []
        for key, rkey in zip(self.params.input_keys, self.params.ref_keys, strict=True):
            y = self._get(meas, key, "meas")
            cols.append(y if rkey is None else y - self._get(ref, rkey, "ref"))
        return np.hstack(cols)

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """One sample; returns the command (nsim, 1)."""
        y = self.inputs(meas, ref)
        u = _matvec(self.d_d, y)
        if self.xi.shape[1]:
            u = u + _matvec(self.c_d, self.xi)
            self.xi = _matvec(self.a_d, self.xi) + _matvec(self.b_d, y)
        _hold(self, t, u, u, saturated, False)  # only the finiteness and shape checks
        self.signals = {"u": u.copy()}
        return u
