"""Preallocated, columnar run traces.

A run writes every signal into preallocated arrays, one row per controller sample. Signal names
are the Rerun entity paths (``tracking/reference``, ``funnel/gain`` …), so the recording, the
metrics and the Parquet writer all read the same table.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import FunnelMjError


@dataclass
class Traces:
    """Columnar traces of one simulation.

    Attributes:
        time: sample times [s], shape (n,).
        step: physics step index of each sample, shape (n,).
        signals: name -> array of shape (n, k), one column per channel.
        channels: name -> the k series names of that signal (e.g. joint names).
        frame_time: times [s] of the 3D display frames, shape (m,).
        body_pos: world positions of the model's bodies per display frame, shape (m, nbody, 3).
        body_quat: world orientations (w, x, y, z) per display frame, shape (m, nbody, 4).
    """

    time: NDArray[np.float64]
    step: NDArray[np.int64]
    signals: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    channels: dict[str, list[str]] = field(default_factory=dict)
    frame_time: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    body_pos: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0, 3)))
    body_quat: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0, 4)))

    @classmethod
    def allocate(cls, n: int, layout: Mapping[str, Sequence[str]]) -> Traces:
        """Preallocate ``n`` NaN rows per signal of ``layout`` (name -> channel names)."""
        signals = {k: np.full((n, len(ch)), np.nan) for k, ch in layout.items()}
        return cls(
            time=np.zeros(n),
            step=np.zeros(n, dtype=np.int64),
            signals=signals,
            channels={k: list(ch) for k, ch in layout.items()},
        )

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        try:
            return self.signals[name]
        except KeyError:
            raise FunnelMjError(
                f"traces: no signal {name!r}; available: {sorted(self.signals)}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self.signals

    def items(self) -> Iterator[tuple[str, NDArray[np.float64]]]:
        """(name, array) pairs in insertion order."""
        return iter(self.signals.items())

    def check_shapes(self, where: str) -> None:
        """Raise FunnelMjError unless every signal is (rows, channels) as declared."""
        n = len(self)
        for name, arr in self.signals.items():
            k = len(self.channels.get(name, []))
            if arr.shape != (n, k):
                raise FunnelMjError(
                    f"{where}: signal {name!r} has shape {arr.shape}, expected {(n, k)} "
                    f"(rows, channels {self.channels.get(name)})"
                )

    def truncate(self, n: int) -> None:
        """Keep only the first ``n`` rows (after a run stopped early)."""
        self.time = self.time[:n]
        self.step = self.step[:n]
        self.signals = {k: v[:n] for k, v in self.signals.items()}

    def columns(self) -> dict[str, NDArray[np.float64]]:
        """Flat columns ``name[channel]`` -> (n,) for a columnar file (Parquet)."""
        out: dict[str, NDArray[np.float64]] = {"time_s": self.time}
        for name, arr in self.signals.items():
            for j, ch in enumerate(self.channels[name]):
                out[f"{name}[{ch}]"] = arr[:, j]
        return out

    @property
    def units(self) -> dict[str, str]:
        """Signal name -> unit of its values (``"1"``: a number without unit, flags 0/1)."""
        return signal_units(self.signals)


# Units of each signal per plant kind; the funnel signals follow the plant's error and input.
_ARM = {"error": "rad", "input": "A", "gain": "A/rad"}
_SERVO = {"error": "rad/s", "input": "N·m", "gain": "N·m·s/rad"}
_ACC92 = {"error": "m", "input": "N", "gain": "N/m"}
_FIXED = {
    "tracking/reference": "rad",
    "tracking/position_motor": "rad",
    "tracking/position_link": "rad",
    "tracking/error_motor": "rad",
    "tracking/error_link": "rad",
    "servo/reference": "rad/s",
    "servo/speed_motor": "rad/s",
    "servo/speed_load": "rad/s",
    "servo/twist": "rad",
    "servo/load_torque": "N·m",
    "acc92/reference": "m",
    "acc92/x1": "m",
    "acc92/x2": "m",
    "acc92/v1": "m/s",
    "acc92/v2": "m/s",
    "input/saturated": "1",
    "funnel/e_k_norm": "1",
}
_BY_ROLE = {
    "funnel/error": "error",
    "funnel/boundary_upper": "error",
    "funnel/boundary_lower": "error",
    "funnel/error_reference": "error",
    "funnel/gain": "gain",
    "funnel/psi": "input",
    "input/command": "input",
    "input/applied": "input",
    "input/u_funnel": "input",
    "input/u_pi": "input",
}


def signal_units(names: Iterable[str]) -> dict[str, str]:
    """Unit of each signal in ``names`` (the plant is told by its signals; unknown: ``""``)."""
    names = list(names)
    if any(n.startswith("tracking/") for n in names):
        role = _ARM
    elif any(n.startswith("acc92/") for n in names):
        role = _ACC92
    else:
        role = _SERVO
    return {n: _FIXED.get(n) or (role[_BY_ROLE[n]] if n in _BY_ROLE else "") for n in names}
