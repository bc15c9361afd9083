"""Recording: real .rrd files written, read back with rerun's own reader and `rerun rrd verify`."""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from funnel_mj.engine.traces import Traces
from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs.recording import LiveStream, _Emitter, write_recording

ARM_XML = """
<mujoco model="tiny_arm">
  <option timestep="0.001"/>
  <asset><mesh name="tet" vertex="0 0 0  0.05 0 0  0 0.05 0  0 0 0.05"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.1"/>
    <body name="base" pos="0 0 0.1">
      <joint name="q1" axis="0 0 1"/>
      <geom name="base_cyl" type="cylinder" size="0.05 0.05"/>
      <body name="l1" pos="0 0 0.1">
        <joint name="q2" axis="0 1 0"/>
        <geom name="l1_capsule" type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <body name="l2" pos="0.3 0 0">
          <joint name="q3" axis="0 1 0"/>
          <geom name="l2_box" type="box" size="0.1 0.02 0.02" pos="0.1 0 0"/>
          <geom name="l2_ball" type="sphere" size="0.03" pos="0.2 0 0"/>
          <geom name="l2_egg" type="ellipsoid" size="0.03 0.02 0.01" pos="0.25 0 0"/>
          <geom name="l2_mesh" type="mesh" mesh="tet" pos="0.3 0 0"/>
          <geom name="l2_collision" type="box" size="0.1 0.1 0.1" group="3"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
JOINTS = ["q1", "q2", "q3"]
DOCS = {
    "scenario.toml": 'model = "tiny_arm"\n[controller]\nname = "fc_mimo"\n',
    "summary.json": "{}",
}


def arm_traces(model: mujoco.MjModel | None, n: int = 300, nframes: int = 20) -> Traces:
    """MIMO arm run: 3 joints, scalar boundary, controller every 2nd step of dt = 1 ms."""
    rng = np.random.default_rng(0)
    layout = {
        **{f"tracking/{s}": JOINTS for s in ("reference", "position_motor", "position_link")},
        **{f"tracking/{s}": JOINTS for s in ("error_motor", "error_link")},
        "funnel/error": JOINTS,
        "funnel/boundary_upper": ["psi"],
        "funnel/boundary_lower": ["psi"],
        "funnel/gain": ["k"],
        "input/command": JOINTS,
        "input/saturated": JOINTS,
    }
    tr = Traces.allocate(n, layout)
    tr.step[:] = 2 * np.arange(n)
    tr.time[:] = tr.step * 0.001
    for name in tr.signals:
        tr.signals[name][:] = rng.standard_normal(tr.signals[name].shape)
    tr.signals["funnel/boundary_lower"][:] = -tr.signals["funnel/boundary_upper"]
    if model is not None:
        data = mujoco.MjData(model)
        tr.frame_time = np.linspace(0.0, tr.time[-1], nframes)
        pos, quat = [], []
        for k in range(nframes):
            data.qpos[:] = np.sin(0.3 * k * np.arange(1, model.nq + 1))
            mujoco.mj_kinematics(model, data)
            pos.append(data.xpos.copy())
            quat.append(data.xquat.copy())
        tr.body_pos, tr.body_quat = np.array(pos), np.array(quat)
    return tr


def servo_traces(n: int = 200) -> Traces:
    names = ["speed_motor", "speed_load", "twist", "reference"]
    tr = Traces.allocate(n, {**{f"servo/{s}": ["w"] for s in names}, "input/command": ["u"]})
    tr.step[:] = np.arange(n)
    tr.time[:] = tr.step * 1e-4
    for arr in tr.signals.values():
        arr[:] = np.random.default_rng(1).standard_normal(arr.shape)
    return tr


@pytest.fixture(autouse=True)
def strict() -> Iterator[None]:
    """Bad rerun input raises instead of a warning and dropped data."""
    before = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(before)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(ARM_XML)


@pytest.fixture(scope="module")
def arm_rrd(tmp_path_factory: pytest.TempPathFactory, model: mujoco.MjModel) -> Path:
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    return write_recording(path, arm_traces(model), model=model, documents=DOCS)


def read_column(
    path: Path, entity: str, component: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Temporal rows of one component: (sim_time ns, step, values (N, k)), sorted by time."""
    chunks = RrdReader(path).stream().filter(content=entity, is_static=False).to_chunks()
    t, s, v = [], [], []
    for c in chunks:
        if c.entity_path != entity:
            continue
        rb = c.to_record_batch()
        assert pa.types.is_duration(rb.schema.field("sim_time").type)
        t.append(rb.column("sim_time").cast(pa.int64()).to_numpy())
        s.append(rb.column("step").to_numpy())
        col = rb.column(component)
        while pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type):
            col = col.flatten()
        v.append(np.asarray(col).reshape(c.num_rows, -1))
    assert t, f"no temporal chunks for {entity}"
    order = np.argsort(np.concatenate(t), kind="stable")
    return np.concatenate(t)[order], np.concatenate(s)[order], np.concatenate(v)[order]


def read_static(path: Path, entity: str, component: str) -> list[object]:
    chunks = RrdReader(path).stream().filter(content=entity, is_static=True).to_chunks()
    out = [
        c.to_record_batch().column(component).to_pylist()[0]
        for c in chunks
        if c.entity_path == entity and component in c.to_record_batch().schema.names
    ]
    assert out, f"no static {component} on {entity}"
    return out


def blueprint_names(path: Path) -> set[str]:
    r = RrdReader(path)
    (bp,) = r.blueprints()
    names: set[str] = set()
    for c in r.stream(store=bp).to_chunks():
        rb = c.to_record_batch()
        for col in ("ContainerBlueprint:display_name", "ViewBlueprint:display_name"):
            if col in rb.schema.names:
                names.update(x for row in rb.column(col).to_pylist() for x in row)
    return names


def test_every_signal_reads_back_equal_on_integer_ns(arm_rrd: Path, model: mujoco.MjModel) -> None:
    tr = arm_traces(model)
    assert RrdReader(arm_rrd).recordings()[0].application_id == "funnel_mj"
    for name, arr in tr.items():
        t_ns, step, vals = read_column(arm_rrd, "/" + name, "Scalars:scalars")
        np.testing.assert_array_equal(t_ns, 2_000_000 * np.arange(len(tr)))  # step · dt_ns exactly
        np.testing.assert_array_equal(step, tr.step)
        assert np.all(np.diff(t_ns) > 0)
        # Scalars are stored as float64, so the trace comes back bit for bit (tolerance 0).
        np.testing.assert_array_equal(vals[:, : arr.shape[1]], arr)
    _, _, e = read_column(arm_rrd, "/funnel/error", "Scalars:scalars")
    assert e.shape == (len(tr), 4)  # MIMO: three joints + the norm
    np.testing.assert_allclose(e[:, 3], np.linalg.norm(tr["funnel/error"], axis=1), rtol=1e-14)


def test_series_styles_and_documents_are_static(arm_rrd: Path) -> None:
    (names,) = read_static(arm_rrd, "/funnel/error", "SeriesLines:names")
    assert names == ["e q1", "e q2", "e q3", "e norm"]
    (names,) = read_static(arm_rrd, "/tracking/reference", "SeriesLines:names")
    assert names == ["ref q1", "ref q2", "ref q3"]
    (colors,) = read_static(arm_rrd, "/input/command", "SeriesLines:colors")
    assert isinstance(colors, list) and len(colors) == 3
    (text,) = read_static(arm_rrd, "/documents/scenario.toml", "TextDocument:text")
    assert text == [DOCS["scenario.toml"]]


def test_world_geometry_static_and_body_poses_temporal(
    arm_rrd: Path, model: mujoco.MjModel
) -> None:
    tr = arm_traces(model)
    for body, component in [
        ("world/floor", "Boxes3D:half_sizes"),  # plane as a flat box on the world body
        ("base/base_cyl", "Cylinders3D:radii"),
        ("l1/l1_capsule", "Capsules3D:radii"),
        ("l2/l2_box", "Boxes3D:half_sizes"),
        ("l2/l2_ball", "Ellipsoids3D:half_sizes"),
        ("l2/l2_egg", "Ellipsoids3D:half_sizes"),
        ("l2/l2_mesh", "Mesh3D:vertex_positions"),
    ]:
        read_static(arm_rrd, f"/world/{body}", component)
    ents = {c.entity_path for c in RrdReader(arm_rrd).stream().to_chunks()}
    assert "/world/l2/l2_collision" not in ents  # group 3 = collision only, not drawn
    for b, name in enumerate(["base", "l1", "l2"], start=1):
        t_ns, _, xyz = read_column(arm_rrd, f"/world/{name}", "Transform3D:translation")
        np.testing.assert_array_equal(t_ns, np.rint(tr.frame_time * 1e9).astype(np.int64))
        # Translations are stored as float32: 1e-6 m is ~8 float32 ulps at 0.5 m.
        np.testing.assert_allclose(xyz, tr.body_pos[:, b], atol=1e-6)
        _, _, q = read_column(arm_rrd, f"/world/{name}", "Transform3D:quaternion")
        np.testing.assert_allclose(q, tr.body_quat[:, b][:, [1, 2, 3, 0]], atol=1e-6)


def test_blueprint_stored_with_paper_tabs(arm_rrd: Path) -> None:
    names = blueprint_names(arm_rrd)
    assert {"Tracking", "Funnel", "Inputs", "3D", "Documents"} <= names
    assert {"q1: position vs reference", "error inside ±∂F", "gain α(t) [A/rad]"} <= names
    assert "Servo" not in names


def test_rerun_rrd_verify_accepts_the_file(arm_rrd: Path) -> None:
    # rerun-sdk installs the `rerun` CLI next to the interpreter
    exe = str(Path(sys.executable).with_name("rerun"))
    done = subprocess.run([exe, "rrd", "verify", str(arm_rrd)], capture_output=True, timeout=30)
    assert done.returncode == 0, done.stderr.decode()


def test_two_mass_without_model_and_unknown_signals(tmp_path: Path) -> None:
    tr = servo_traces()
    tr.signals["custom/thing"] = np.ones((len(tr), 2))
    tr.channels["custom/thing"] = ["a", "b"]
    path = write_recording(tmp_path / "s.rrd", tr, model=None, documents={}, kind="two_mass")
    for name in tr.signals:  # generic rule: every signal is an entity at its own name
        _, _, vals = read_column(path, "/" + name, "Scalars:scalars")
        np.testing.assert_array_equal(vals, tr[name])
    names = blueprint_names(path)
    assert {"Servo", "Inputs", "Other", "speeds vs reference", "twist"} <= names
    assert not names & {"3D", "Tracking", "Documents"}
    assert not any(c.entity_path.startswith("/world") for c in RrdReader(path).stream().to_chunks())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.rrd"]  # no temp file left


def test_bad_input_names_the_problem_and_writes_nothing(tmp_path: Path) -> None:
    tr = servo_traces()
    with pytest.raises(FunnelMjError, match=r"kind = 'servo'.*\['arm', 'two_mass', 'acc92'\]"):
        write_recording(tmp_path / "x.rrd", tr, model=None, documents={}, kind="servo")  # type: ignore[arg-type]
    with pytest.raises(FunnelMjError, match="application_id"):
        write_recording(tmp_path / "x.rrd", tr, model=None, documents={}, application_id="a/b")
    tr.time[5] = np.nan
    with pytest.raises(FunnelMjError, match=r"time\[5\] = nan"):
        write_recording(tmp_path / "x.rrd", tr, model=None, documents={})
    assert list(tmp_path.iterdir()) == []


def test_blockwise_sending_equals_the_whole(tmp_path: Path, model: mujoco.MjModel) -> None:
    """The blocks LiveStream.send emits add up to the trace: rows once, frames once, in order."""
    tr = arm_traces(model)
    path = tmp_path / "blocks.rrd"
    rec = rr.RecordingStream("funnel_mj", recording_id=uuid.uuid4())
    rec.save(path)
    em = _Emitter(rec, model)
    em.statics(tr, {})
    em.style(tr)
    for a, b in [(0, 1), (1, 120), (120, 120), (120, 300)]:
        em.rows(tr, a, b)
        em.frames(tr, float(tr.time[b - 1]))
    rec.disconnect()
    _, step, vals = read_column(path, "/input/saturated", "Scalars:scalars")
    np.testing.assert_array_equal(step, tr.step)
    np.testing.assert_array_equal(vals, tr["input/saturated"])
    t_ns, _, _ = read_column(path, "/world/l2", "Transform3D:translation")
    np.testing.assert_array_equal(t_ns, np.rint(tr.frame_time * 1e9).astype(np.int64))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


LIVE = textwrap.dedent(
    """
    import sys, time, warnings, numpy as np
    from funnel_mj.outputs.recording import LiveStream
    from funnel_mj.engine.traces import Traces
    tr = Traces.allocate(1000, {"funnel/error": ["e"], "input/command": ["u"]})
    tr.step[:] = np.arange(1000); tr.time[:] = tr.step * 1e-3; tr.signals["funnel/error"][:] = 0.1
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with LiveStream(connect=sys.argv[1]) as live:
            for a in range(0, 1000, 250):
                live.send(tr, a, a + 250)
            was_active = live.active
    for w in caught:
        print(w.category.__name__, w.message, file=sys.stderr)
    print(was_active, len(caught), round(time.perf_counter() - t0, 3))
    """
)


def run_live(addr: str) -> tuple[str, str, float]:
    done = subprocess.run(
        [sys.executable, "-c", LIVE, addr], capture_output=True, text=True, timeout=30
    )
    assert done.returncode == 0, done.stderr
    print(done.stderr)
    was_active, n_warnings, seconds = done.stdout.split()
    return was_active, n_warnings, float(seconds)


def test_live_stream_to_closed_port_never_blocks() -> None:
    _, n_warnings, seconds = run_live(f"127.0.0.1:{free_port()}")
    assert n_warnings == "1"  # "no Rerun viewer at …; continuing without it"
    assert seconds < 2.0  # probe timeout 0.5 s; rerun's own client would wait 5 s twice


def test_live_stream_to_a_grpc_server_sends_and_closes_fast() -> None:
    """A headless in-process gRPC server (serve_grpc, no viewer) stands in for the viewer."""
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time, rerun as rr\n"
         "rec = rr.RecordingStream('srv')\n"
         "rec.serve_grpc(grpc_port=int(sys.argv[1]))\n"
         "time.sleep(30)\n", str(port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        was_active, n_warnings, seconds = run_live(f"127.0.0.1:{port}")
    finally:
        server.kill()
        server.wait()
    assert (was_active, n_warnings) == ("True", "0")
    assert seconds < 2.0


def test_live_stream_argument_checks() -> None:
    tr = servo_traces()
    with LiveStream() as live:  # neither spawn nor connect: inactive, send is a no-op
        live.send(tr, 0, 10)
        assert not live.active
        with pytest.raises(FunnelMjError, match=r"rows \[5, 999\) outside 0..200"):
            live.send(tr, 5, 999)
    with pytest.raises(FunnelMjError, match="not both"):
        LiveStream(spawn=True, connect="127.0.0.1:9876")


def test_write_time_for_a_full_size_run(tmp_path: Path) -> None:
    """4000 rows × 15 entities × 6 channels + 120 frames × 8 bodies (7 moving + world)."""
    link = (
        '<body name="b{}" pos="0 0 0.1"><joint axis="0 1 0"/><geom type="capsule" size=".02 .05"/>'
    )
    xml = "".join(link.format(i) for i in range(7)) + "</body>" * 7
    m = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{xml}</worldbody></mujoco>")
    n, ch = 4000, [f"j{i}" for i in range(6)]
    tr = Traces.allocate(n, {f"group{g // 5}/sig{g}": ch for g in range(15)})
    tr.step[:] = np.arange(n)
    tr.time[:] = tr.step * 1e-3
    for arr in tr.signals.values():
        arr[:] = np.random.default_rng(2).standard_normal(arr.shape)
    tr.frame_time = np.linspace(0, tr.time[-1], 120)
    tr.body_pos = np.zeros((120, m.nbody, 3))
    tr.body_quat = np.tile([1.0, 0, 0, 0], (120, m.nbody, 1))
    t0 = time.perf_counter()
    write_recording(tmp_path / "big.rrd", tr, model=m, documents=DOCS)
    seconds = time.perf_counter() - t0
    print(f"write_recording: {seconds * 1e3:.0f} ms")
    assert seconds < 1.5  # ~0.1 s measured on 2 vCPUs; loose for a loaded CI machine


def test_siso_funnel_has_no_norm_series(tmp_path: Path) -> None:
    tr = arm_traces(None, n=50)
    for side in ("upper", "lower"):  # per-joint boundaries: SISO
        tr.signals[f"funnel/boundary_{side}"] = np.ones((50, 3))
        tr.channels[f"funnel/boundary_{side}"] = JOINTS
    path = write_recording(tmp_path / "siso.rrd", tr, model=None, documents={})
    _, _, e = read_column(path, "/funnel/error", "Scalars:scalars")
    np.testing.assert_array_equal(e, tr["funnel/error"])
    assert read_static(path, "/funnel/error", "SeriesLines:names") == [["e q1", "e q2", "e q3"]]


def blueprint_content(path: Path) -> list[tuple[str, pa.RecordBatch]]:
    """The blueprint store's chunks without their ids and log times, sorted by entity."""
    r = RrdReader(path)
    (bp,) = r.blueprints()
    out = []
    for c in r.stream(store=bp).to_chunks():
        rb = c.to_record_batch()
        drop = [n for n in rb.schema.names if "RowId" in n or n == "log_time"]
        out.append((c.entity_path, rb.drop_columns(drop)))
    return sorted(out, key=lambda e: e[0])


def test_reused_blueprint_and_statics_equal_fresh_ones(
    tmp_path: Path, model: mujoco.MjModel
) -> None:
    """From the third file of a layout on, the blueprint and statics come from the cache."""
    from funnel_mj.outputs.recording import _cache

    _cache.clear()
    tr = arm_traces(model)
    paths = [
        write_recording(tmp_path / f"r{i}.rrd", tr, model=model, documents=DOCS) for i in range(3)
    ]
    # file 2 was built fresh and read back; file 3 sends those chunks: equal apart from ids
    fresh, reused = blueprint_content(paths[1]), blueprint_content(paths[2])
    assert [e for e, _ in fresh] == [e for e, _ in reused] and len(fresh) > 50
    for (_, a), (_, b) in zip(fresh, reused, strict=True):
        assert a.equals(b)
    assert blueprint_names(paths[2]) == blueprint_names(paths[0])
    exe = str(Path(sys.executable).with_name("rerun"))
    done = subprocess.run([exe, "rrd", "verify", str(paths[2])], capture_output=True, timeout=30)
    assert done.returncode == 0, done.stderr.decode()
    _, _, vals = read_column(paths[2], "/tracking/reference", "Scalars:scalars")
    np.testing.assert_array_equal(vals, tr["tracking/reference"])
    assert read_static(paths[2], "/funnel/error", "SeriesLines:names") == [
        ["e q1", "e q2", "e q3", "e norm"]
    ]
    # another layout (two-mass servo, no model) never gets the arm's blueprint
    servo = write_recording(tmp_path / "servo.rrd", servo_traces(), model=None, documents={})
    assert "Servo" in blueprint_names(servo) and "Tracking" not in blueprint_names(servo)


def test_cached_geometry_follows_the_model(tmp_path: Path, model: mujoco.MjModel) -> None:
    """A model with other geometry never gets the geometry cached for the first one."""
    wide = mujoco.MjModel.from_xml_string(ARM_XML.replace('size="0.05 0.05"', 'size="0.08 0.05"'))
    for m, radius in [(model, 0.05), (wide, 0.08), (model, 0.05)]:
        path = write_recording(tmp_path / "g.rrd", arm_traces(m), model=m, documents={})
        (radii,) = read_static(path, "/world/base/base_cyl", "Cylinders3D:radii")
        np.testing.assert_allclose(radii, [radius], rtol=1e-6)  # stored as float32


def test_an_error_while_the_recording_is_open_leaves_no_file(
    tmp_path: Path, model: mujoco.MjModel
) -> None:
    """write_run writes Parquet inside recording_written: a failure there leaves nothing."""
    from funnel_mj.outputs.recording import recording_written

    with pytest.raises(RuntimeError, match="parquet failed"):
        with recording_written(tmp_path / "r.rrd", arm_traces(model), model=model, documents={}):
            raise RuntimeError("parquet failed")
    assert list(tmp_path.iterdir()) == []  # neither the .rrd nor its temporary file


def test_gain_series_is_alpha_with_its_unit(arm_rrd: Path, tmp_path: Path) -> None:
    # the arm's one MIMO gain: input per error unit, A/rad (README, funnel_mj.outputs.tables)
    assert read_static(arm_rrd, "/funnel/gain", "SeriesLines:names") == [["α [A/rad]"]]
    assert "gain α(t) [A/rad]" in blueprint_names(arm_rrd)
    tr = arm_traces(None, n=50)
    for name in ("funnel/gain", "funnel/boundary_upper", "funnel/boundary_lower"):
        tr.signals[name] = np.ones((50, 3))
        tr.channels[name] = JOINTS  # SISO: one gain per joint
    path = write_recording(tmp_path / "siso.rrd", tr, model=None, documents={})
    names = read_static(path, "/funnel/gain", "SeriesLines:names")
    assert names == [["α q1 [A/rad]", "α q2 [A/rad]", "α q3 [A/rad]"]]
    servo = servo_traces()
    servo.signals["funnel/gain"] = np.ones((len(servo), 1))
    servo.channels["funnel/gain"] = ["load"]
    path = write_recording(tmp_path / "s.rrd", servo, model=None, documents={}, kind="two_mass")
    assert read_static(path, "/funnel/gain", "SeriesLines:names") == [["α [N·m·s/rad]"]]


def test_run_records_its_settle_phase_at_negative_time(tmp_path: Path) -> None:
    import json

    from click.testing import CliRunner

    from funnel_mj.cli import main

    out = tmp_path / "r"
    res = CliRunner().invoke(main, ["run", "manutec_r3_fc_mimo", "--set", "timing.duration_s=0.02",
                                    "--set", "init.settle_s=0.03", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    settle_s = json.loads((out / "summary.json").read_text())["init"]["settle_s"]
    t, step, _ = read_column(out / "recording.rrd", "/tracking/error_motor", "Scalars:scalars")
    t_s = t * 1e-9
    dt = float(np.median(np.diff(t_s)))  # [s] one control period
    # the rows from -settle_s up to the handover at t = 0, then the run's, on one timeline
    assert t_s[0] == pytest.approx(-settle_s, abs=1.01 * dt) and t_s[-1] > 0
    assert np.all(np.diff(t_s) > 0) and np.all(np.diff(step) > 0)  # no overlap at t = 0
    assert np.sum(t_s < 0) == pytest.approx(settle_s / dt, abs=1)
    _, _, b = read_column(out / "recording.rrd", "/funnel/boundary_upper", "Scalars:scalars")
    k = int(np.searchsorted(t_s, 0.0))  # the run's first row: its funnel restarts from ∂F0
    assert b[k, 0] > b[k - 1, 0]
