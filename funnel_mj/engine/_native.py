"""Native functions the compiled code calls by address: MuJoCo's ``mj_step1``/``mj_step2``/
``mj_inverse`` (the wheel's own ``libmujoco``) and numpy's float64 arctan, tanh and exp loops.

These rely on layouts outside any public API, so they are checked here once, at import, bit for
bit against the bindings and the ufuncs; :data:`UNAVAILABLE` names the first failed check (None
when all pass) and every run then stops with it. Why and how: ``docs/reference/engine.md``.
"""

from __future__ import annotations

import ctypes
import os
import re
import warnings
from typing import Any

import mujoco
import numpy as np

STEP1 = STEP2 = INVERSE = ATAN_LOOP = TANH_LOOP = EXP_LOOP = 0  # addresses (0: UNAVAILABLE)
ATAN_DATA = TANH_DATA = EXP_DATA = 0  # the ufunc loops' ``void *data`` argument
UNAVAILABLE: str | None = None

_TEST_XML = """<mujoco><option timestep="0.002"/><worldbody><body>
<joint name="j" type="hinge" axis="0 1 0"/>
<geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0"/></body></worldbody>
<actuator><motor joint="j" gear="1"/></actuator></mujoco>"""
_DECL = r"MJAPI\s+void\s+{}\s*\(\s*const\s+mjModel\s*\*\s*m\s*,\s*mjData\s*\*\s*d\s*\)\s*;"
_NPY_DOUBLE = 12


def _mujoco_steps() -> tuple[int, int, int]:
    root = os.path.dirname(mujoco.__file__)
    header = os.path.join(root, "include", "mujoco", "mujoco.h")
    with open(header, encoding="utf-8") as fh:
        text = fh.read()
    for f in ("mj_step1", "mj_step2", "mj_inverse"):
        if re.search(_DECL.format(f), text) is None:
            raise RuntimeError(f"{header} no longer declares void {f}(const mjModel*, mjData*)")
    lib = ctypes.CDLL(os.path.join(root, f"libmujoco.so.{mujoco.__version__}"))
    fns = []
    for f in ("mj_step1", "mj_step2", "mj_inverse"):
        fn = getattr(lib, f)
        fn.argtypes, fn.restype = [ctypes.c_void_p, ctypes.c_void_p], None
        fns.append(fn)
    m = mujoco.MjModel.from_xml_string(_TEST_XML)
    ours, theirs = mujoco.MjData(m), mujoco.MjData(m)
    for d in (ours, theirs):
        d.qpos[0], d.ctrl[0] = 0.3, 0.1
    ma, da = getattr(m, "_address", None), getattr(ours, "_address", None)
    if not isinstance(ma, int) or not isinstance(da, int):
        raise RuntimeError("mujoco.MjModel/MjData have no integer _address attribute")
    for _ in range(2):
        fns[0](ma, da)
        fns[1](ma, da)
        mujoco.mj_step1(m, theirs)
        mujoco.mj_step2(m, theirs)
    if ours.qpos.tobytes() != theirs.qpos.tobytes() or ours.time != theirs.time:
        raise RuntimeError("mj_step1/mj_step2 through ctypes differ from the bindings' steps")
    for d in (ours, theirs):
        d.qacc[0] = 0.7
    fns[2](ma, da)
    mujoco.mj_inverse(m, theirs)
    if ours.qfrc_inverse.tobytes() != theirs.qfrc_inverse.tobytes():
        raise RuntimeError("mj_inverse through ctypes differs from the bindings' mj_inverse")
    return tuple(ctypes.cast(fn, ctypes.c_void_p).value or 0 for fn in fns)  # type: ignore[return-value]


def _numpy_loop(u: Any, name: bytes) -> tuple[int, int]:
    """The float64 inner loop of the ufunc ``u`` and its data argument, checked bit for bit."""
    at = id(u)
    nin, nout = ctypes.c_int.from_address(at + 16).value, ctypes.c_int.from_address(at + 20).value
    ntypes = ctypes.c_int.from_address(at + 48).value
    ufunc_name = ctypes.c_char_p.from_address(at + 56).value
    if (nin, nout, ufunc_name, ntypes) != (1, 1, name, u.ntypes):
        raise RuntimeError(f"numpy's ufunc struct changed ({name.decode()}'s fields not found)")
    sig = ctypes.string_at(ctypes.c_void_p.from_address(at + 64).value or 0, 2 * ntypes)
    idx = [i for i in range(ntypes) if sig[2 * i] == sig[2 * i + 1] == _NPY_DOUBLE]
    if not idx:
        raise RuntimeError(f"numpy.{name.decode()} has no float64 loop in its table")
    fns = ctypes.c_void_p.from_address(at + 32).value or 0
    data = ctypes.c_void_p.from_address(at + 40).value or 0
    fn = ctypes.c_void_p.from_address(fns + 8 * idx[0]).value or 0
    arg = (ctypes.c_void_p.from_address(data + 8 * idx[0]).value or 0) if data else 0
    vp = ctypes.c_void_p
    loop = ctypes.CFUNCTYPE(None, vp, vp, vp, vp)(fn)
    x = np.concatenate([np.linspace(-20.0, 20.0, 4001), np.geomspace(1e-8, 1e6, 2000)])
    x = np.concatenate([x, -x])
    out = np.empty(1)
    ptrs = (ctypes.c_void_p * 2)(0, out.ctypes.data)
    dims, steps = (ctypes.c_ssize_t * 1)(1), (ctypes.c_ssize_t * 2)(8, 8)
    got = np.empty_like(x)
    one = np.empty(1)
    ptrs[0] = one.ctypes.data
    for i, v in enumerate(x):  # one element per call, as the compiled loop calls it
        one[0] = v
        loop(ptrs, dims, steps, arg)
        got[i] = out[0]
    with np.errstate(all="ignore"):  # exp overflows to inf on part of the spread
        want = np.array([u(np.float64(v)) for v in x])
    if got.tobytes() != want.tobytes():
        raise RuntimeError(f"numpy.{name.decode()}'s float64 loop called directly differs from it")
    return fn, arg


try:
    STEP1, STEP2, INVERSE = _mujoco_steps()
    ATAN_LOOP, ATAN_DATA = _numpy_loop(np.arctan, b"arctan")
    TANH_LOOP, TANH_DATA = _numpy_loop(np.tanh, b"tanh")
    EXP_LOOP, EXP_DATA = _numpy_loop(np.exp, b"exp")
except Exception as exc:  # any failed check: no run can start (run_loop says why)
    UNAVAILABLE = f"the compiled engine's native calls failed their check ({exc})"
    warnings.warn(f"funnel_mj cannot run: {UNAVAILABLE}", RuntimeWarning, stacklevel=2)
