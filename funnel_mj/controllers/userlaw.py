"""Bring your own control law: a Python/numpy class named by a scenario's ``[controller] entry``.

``entry = "my_law.py:MyLaw"`` (a file relative to the working folder) or
``"package.module:MyLaw"``; the class subclasses :class:`~funnel_mj.controllers.ControlLaw`
(called once per control sample) or :class:`~funnel_mj.controllers.compiled_law.CompiledLaw` (a
numba step run inside the compiled loop). Both protocols: ``docs/howto/controller.md``.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
from pathlib import Path
from typing import Any

from ..errors import FunnelMjError
from . import ControlLaw

_USER_MODULES: set[str] = set()  # the names this process loaded user files under


def _module_name(path: Path) -> str:
    """The name a user file is loaded under: its stem, unless that names another module.

    The stem is the name the file has when the user imports it: numba's on-disk cache of a
    compiled law's step records the module's name and only loads under the same one.
    """
    stem = path.stem
    name = stem if stem.isidentifier() else "funnel_mj_user_" + re.sub(r"\W", "_", stem)
    if name in _USER_MODULES:
        return name
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    if (
        spec is not None
        and spec.origin is not None
        and Path(spec.origin).resolve() != path.resolve()
    ):
        return f"funnel_mj_user_{name}"  # would shadow an importable module (json.py, …)
    _USER_MODULES.add(name)
    return name


def _load_class(entry: str) -> type:
    where, sep, name = entry.rpartition(":")
    if not sep or not where or not name.isidentifier():
        raise FunnelMjError(
            f"controller.entry = {entry!r}: expected 'file.py:Class' or 'package.module:Class'"
        )
    try:
        if where.endswith(".py"):
            path = Path(where)
            if not path.is_file():
                raise FunnelMjError(f"controller.entry = {entry!r}: file {where!r} does not exist")
            spec = importlib.util.spec_from_file_location(_module_name(path), path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = module
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
    except FunnelMjError:
        raise
    except Exception as exc:  # the user's module failed to import: one line, not a traceback
        raise FunnelMjError(
            f"controller.entry = {entry!r}: importing {where!r} failed: {type(exc).__name__}: {exc}"
        ) from None
    cls = getattr(module, name, None)
    if cls is None:
        public = sorted(k for k in vars(module) if not k.startswith("_"))
        raise FunnelMjError(
            f"controller.entry = {entry!r}: no {name!r} in {where!r}; it has {public}"
        )
    if not (isinstance(cls, type) and issubclass(cls, ControlLaw)):
        raise FunnelMjError(
            f"controller.entry = {entry!r}: {name} is not a subclass of "
            "funnel_mj.controllers.ControlLaw"
        )
    return cls


def load_law(
    entry: str,
    n_channels: int,
    dt: float,
    *,
    anti_windup: bool,
    params: dict[str, Any],
    plant_kind: str = "arm",
) -> ControlLaw:
    """Import and construct the user's law ``entry`` for ``n_channels`` at sample period ``dt``.

    Raises:
        FunnelMjError: a bad entry, an import error, a class that is no ControlLaw, a
            constructor that refuses the parameters, or a law of the compiled protocol
            (:mod:`funnel_mj.controllers.compiled_law`) with a bad step, params or state, or on a
            plant it does not support (one line each).
    """
    cls = _load_class(entry)
    try:
        law = cls(n_channels, dt, anti_windup=anti_windup, **params)
    except FunnelMjError:
        raise
    except Exception as exc:
        raise FunnelMjError(
            f"controller.params = {params!r}: {cls.__name__}(n_channels={n_channels}, dt={dt}, "
            f"anti_windup={anti_windup}, **params) failed: {type(exc).__name__}: {exc}"
        ) from None
    assert isinstance(law, ControlLaw)
    compiled = sys.modules.get(
        "funnel_mj.controllers.compiled_law"
    )  # loaded by a compiled law's module
    if compiled is not None and isinstance(law, compiled.CompiledLaw):
        if plant_kind not in ("arm", "two_mass", "acc92"):
            raise FunnelMjError(
                f"controller.entry = {entry!r}: {cls.__name__} is a compiled law; they run on "
                f"the arm, two-mass and acc92 plants, not {plant_kind!r}"
            )
        try:
            law.check()
        except FunnelMjError as exc:
            raise FunnelMjError(f"controller.entry = {entry!r}: {exc}") from None
    return law
