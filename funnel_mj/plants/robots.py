"""The robots of the installed example-robot-data package, by name (the only module reading it)."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from ..errors import FunnelMjError


def _robot_table() -> dict[str, Path]:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise FunnelMjError("robot: package 'example-robot-data' is not installed") from exc
    marker = "share/example-robot-data/package.xml"
    shares = [f for f in dist.files or [] if f.as_posix().endswith(marker)]
    if not shares:
        raise FunnelMjError("robot: example-robot-data has no share/example-robot-data folder")
    root = Path(str(dist.locate_file(shares[0]))).parent / "robots"
    files = sorted([*root.glob("*/urdf/*.urdf"), *root.glob("*/robots/*.urdf")])
    stems = [f.stem for f in files]  # a stem found in two folders is named <folder>/<stem>
    table = {
        f.stem if stems.count(f.stem) == 1 else f"{f.parent.parent.name}/{f.stem}": f for f in files
    }
    for f in files:  # aliases: ur5_robot -> ur5; a folder holding one URDF -> xarm, iris, ...
        table.setdefault(f.stem.removesuffix("_robot"), f)
        if sum(g.parent.parent == f.parent.parent for g in files) == 1:
            table.setdefault(f.parent.parent.name.removesuffix("_description"), f)
    return table


def available_robots() -> list[str]:
    """Names of the robots in the installed example-robot-data package, sorted."""
    return sorted(_robot_table())


def urdf_path(name: str) -> Path:
    """URDF file of example-robot-data robot ``name`` (e.g. ``"ur5"``, ``"panda"``, ``"z1"``).

    Raises:
        FunnelMjError: unknown name; the message lists the available robots.
    """
    table = _robot_table()
    if name not in table:
        raise FunnelMjError(f"robot = {name!r}: unknown robot; available: {sorted(table)}")
    return table[name]
