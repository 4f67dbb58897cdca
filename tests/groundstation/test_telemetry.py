"""tlog (MAVProxy format, read back by pymavlink's own tools), trace.csv columns/units, metrics against
closed-form values on synthetic traces."""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from groundstation.control.laws import lyapunov_2_14
from groundstation.control.state import VehicleParams
from groundstation.geometry import wrap_angle
from groundstation.telemetry import metrics
from groundstation.telemetry.tlog import LINK_TRUTH, TlogWriter, mission_statustext, parse_mission_text, read_tlog
from groundstation.telemetry.trace import CORE_COLUMNS, UNITS, TraceRecorder, TraceWriter, read_trace
from links import mavlink_dialect

from gsdata_helpers import J, M, energy_by_hand, exp_decay_trace, vehicle, write_mission

REPO = Path(__file__).resolve().parents[2]


# -- tlog -------------------------------------------------------------------------------------------------------
def _mav(sysid, compid):
    mod = mavlink_dialect.dialect()
    return mod, mod.MAVLink(None, srcSystem=sysid, srcComponent=compid, use_native=False)


def _packed(mav, msg) -> bytes:
    buf = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return buf


def _sample_log(path: Path, t0: float = 0.0) -> list[tuple[float, str]]:
    """A few real frames both ways; returns (t, type) written."""
    mod, veh = _mav(1, 1)
    _, gcs = _mav(255, 190)
    written = []
    with TlogWriter(path) as w:
        w.write(t0, _packed(gcs, mission_statustext(gcs, "zero_velocity")))
        written.append((t0, "STATUSTEXT"))
        for k in range(5):
            t = t0 + 0.02 * (k + 1)
            w.write(t, _packed(veh, veh.heartbeat_encode(mod.MAV_TYPE_SURFACE_BOAT, mod.MAV_AUTOPILOT_GENERIC,
                                                          0, 0, 0)))
            w.write(t, _packed(veh, veh.highres_imu_encode(int(t * 1e6), 0.1 * k, 0.0, -9.81, 0.0, 0.0, 0.5,
                                                            0, 0, 0, 0, 0, 0, 0, 0x3F)))
            w.write(t, _packed(gcs, gcs.hover_control_encode(int(t * 1e6), 1, 0, -0.1 * k, 0.2, -0.1 * k, 0.19)))
            w.write(t, _packed(veh, veh.hover_sim_truth_encode(int(t * 1e6), 1.0, 2.0, 0.3, 0.2, -0.7, 6.4,
                                                                0.0, 0.0)), link=LINK_TRUTH)
            written += [(t, "HEARTBEAT"), (t, "HIGHRES_IMU"), (t, "HOVER_CONTROL"), (t, "HOVER_SIM_TRUTH")]
    return written


def test_tlog_record_layout(tmp_path):
    p = tmp_path / "a.tlog"
    _, gcs = _mav(255, 190)
    frame = _packed(gcs, gcs.hover_control_encode(1234, 5, 0, 1.0, 2.0, 3.0, 4.0))
    with TlogWriter(p) as w:
        w.write(1.5, frame)
    data = p.read_bytes()
    assert len(data) == 8 + len(frame)
    (usec,) = struct.unpack(">Q", data[:8])   # 8-byte big-endian microseconds, then the raw frame
    assert usec == 1_500_000 and data[8:] == frame and frame[0] == 0xFD   # MAVLink 2


def test_tlog_round_trip_own_reader(tmp_path):
    p = tmp_path / "run.tlog"
    written = _sample_log(p)
    got = list(read_tlog(p))
    assert [(round(t, 5), m.get_type()) for t, _, m in got] == [(round(t, 5), ty) for t, ty in written]
    truth = [m for _, link, m in got if m.get_type() == "HOVER_SIM_TRUTH"]
    assert all(link == LINK_TRUTH for _, link, m in got if m.get_type() == "HOVER_SIM_TRUTH")
    assert truth[0].omega == pytest.approx(6.4) and truth[0].vy == pytest.approx(-0.7)
    ctl = [m for _, _, m in got if m.get_type() == "HOVER_CONTROL"]
    assert [round(m.fx_cmd, 5) for m in ctl] == [round(-0.1 * k, 5) for k in range(5)]
    assert all(m.get_srcSystem() == 255 for m in ctl)
    st = [m for _, _, m in got if m.get_type() == "STATUSTEXT"][0]
    assert parse_mission_text(st.text) == "zero_velocity"


@pytest.fixture(scope="module")
def installed_dialect():
    mavlink_dialect.install_into_pymavlink()
    return "hovercraft"


def test_tlog_decodes_with_pymavlink_mavutil(tmp_path, installed_dialect):
    p = tmp_path / "run.tlog"
    written = _sample_log(p, t0=1_700_000_000.0)   # calendar timestamps, as MAVProxy writes them
    code = (
        "import sys\n"
        "from pymavlink import mavutil\n"
        "m = mavutil.mavlink_connection(sys.argv[1], dialect='hovercraft')\n"
        "while True:\n"
        "    msg = m.recv_match(blocking=False)\n"
        "    if msg is None: break\n"
        "    extra = getattr(msg, 'fx_cmd', '')\n"
        "    print(f'{msg._timestamp:.6f} {msg.get_type()} {extra}')\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "MAVLINK20": "1"})
    assert r.returncode == 0, r.stderr
    lines = [ln.split() for ln in r.stdout.splitlines()]
    assert [(round(float(ln[0]), 4), ln[1]) for ln in lines] == [(round(t, 4), ty) for t, ty in written]
    fx = [float(ln[2]) for ln in lines if ln[1] == "HOVER_CONTROL"]
    assert fx == pytest.approx([-0.1 * k for k in range(5)], abs=1e-6)


def test_tlog_readable_by_mavlogdump(tmp_path, installed_dialect):
    tool = shutil.which("mavlogdump.py")
    assert tool is not None, "pymavlink installs mavlogdump.py on PATH"
    p = tmp_path / "run.tlog"
    _sample_log(p, t0=1_700_000_000.0)
    r = subprocess.run([sys.executable, tool, "--dialect", "hovercraft", "--types", "HOVER_SIM_TRUTH,HOVER_CONTROL",
                        "--format", "json", str(p)], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "MAVLINK20": "1"})
    assert r.returncode == 0, r.stderr
    recs = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith("{")]
    types = [rec["meta"]["type"] for rec in recs]
    assert types.count("HOVER_SIM_TRUTH") == 5 and types.count("HOVER_CONTROL") == 5
    truth = [rec["data"] for rec in recs if rec["meta"]["type"] == "HOVER_SIM_TRUTH"][0]
    assert truth["omega"] == pytest.approx(6.4, abs=1e-6) and truth["x"] == pytest.approx(1.0)


def test_tlog_rejects_pre_1970(tmp_path):
    with TlogWriter(tmp_path / "x.tlog", time_offset_s=-10.0) as w, pytest.raises(ValueError):
        w.write(1.0, b"\xfd")


# -- trace ------------------------------------------------------------------------------------------------------
def test_trace_csv_columns_units_round_trip(tmp_path):
    rec = exp_decay_trace(duration=1.0, modes=lambda i: "stop" if i < 20 else "turn")
    p = rec.save(tmp_path / "trace.csv")
    with open(p, newline="") as f:
        header = next(csv.reader(f))
    assert header[: len(CORE_COLUMNS)] == list(CORE_COLUMNS)
    assert header[-1] == "mode"
    for c in CORE_COLUMNS:
        assert c in UNITS
    assert UNITS["vx"] == "m/s" and UNITS["omega"] == "rad/s" and UNITS["theta"] == "rad" and UNITS["fx_cmd"] == "N"
    back = read_trace(p)
    assert len(back) == len(rec) == 51
    for c in ("t", "vx", "vy", "omega", "theta", "est_vx"):
        np.testing.assert_allclose(back.column(c), rec.column(c), rtol=1e-9, atol=1e-12)
    assert list(back.column("mode")[:21]) == ["stop"] * 20 + ["turn"]
    assert back.column("law")[0] == "zero_velocity"


def test_trace_writer_rejects_bad_rows(tmp_path):
    with TraceWriter(tmp_path / "t.csv") as w:
        with pytest.raises(ValueError, match="lacks columns"):
            w.write({"t": 0.0})
        row = {c: 0.0 for c in CORE_COLUMNS}
        row["law"] = "manual"
        w.write(dict(row, mode="x"))
        with pytest.raises(ValueError, match="not in the header"):
            w.write(dict(row, extra=1))
    assert TraceRecorder([row]).column("vx")[0] == 0.0


# -- metrics ----------------------------------------------------------------------------------------------------
def _mission(tmp_path, text=None):
    from groundstation.mission import load_mission

    return load_mission(write_mission(tmp_path, text) if text else write_mission(tmp_path))


def test_kinetic_energy_eq_2_14():
    p = VehicleParams(m=M, J=J)
    assert lyapunov_2_14(M * 0.2, M * -0.7, J * 6.4, p) == pytest.approx(energy_by_hand(0.2, -0.7, 6.4))
    # Table 6.1 start: 0.5*2.6*(0.04+0.49) + 0.5*0.096*6.4^2 = 0.689 + 1.96608
    assert lyapunov_2_14(M * 0.2, M * -0.7, J * 6.4, p) == pytest.approx(2.65508, abs=1e-5)


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle([0.0, math.pi, -math.pi, 3 * math.pi / 2, 7.0]),
                               [0.0, math.pi, math.pi, -math.pi / 2, 7.0 - 2 * math.pi])


def test_settling_and_first_reach_closed_form(tmp_path):
    tau, dt = 2.0, 0.02
    rec = exp_decay_trace(tau=tau, dt=dt, duration=20.0, v0=(1.0, -0.5, 2.0))
    out = metrics.compute(rec, _mission_with_duration(tmp_path, 20.0))
    ph = out["phases"][0]
    for var, v0, band in (("vx", 1.0, 0.05), ("vy", 0.5, 0.05), ("omega", 2.0, 0.1)):
        exact = tau * math.log(v0 / band)           # |v0| e^{-t/tau} = band
        assert ph["settling_time_s"][var] == pytest.approx(exact, abs=dt)
        assert ph["settling_time_s"][var] >= exact - 1e-9     # first sample at or after the crossing
        assert ph["first_reach_s"][var] == pytest.approx(exact, abs=dt)
    assert ph["reference"] == {"vx": 0.0, "vy": 0.0, "omega": 0.0}
    assert out["summary"]["settling_time_s"] == pytest.approx(tau * math.log(20.0), abs=dt)
    # steady window = last 30 % (t in [14, 20]): mean of e^{-t/tau} over it
    steady = rec.column("vx")[-int(math.ceil(0.3 * len(rec))):]
    assert ph["final"]["vx"] == pytest.approx(float(np.mean(steady)))
    assert ph["steady_rms_error"]["vx"] == pytest.approx(float(np.sqrt(np.mean(steady ** 2))))
    e = out["energy"]
    assert e["initial_J"] == pytest.approx(energy_by_hand(1.0, -0.5, 2.0), rel=1e-6)
    # V ~ e^{-2t/tau}: falls below 0.1 % of its start at t = (tau/2) ln 1000
    assert e["time_to_0p1pct_s"] == pytest.approx(tau / 2 * math.log(1000.0), abs=dt)
    assert e["increase_steps"] == 0


def _mission_with_duration(tmp_path, duration, extra=""):
    from gsdata_helpers import BASE_MISSION

    text = BASE_MISSION.replace("duration = 10.0", f"duration = {duration}") + extra
    return _mission(tmp_path, text)


def test_never_settles_is_none(tmp_path):
    rec = exp_decay_trace(tau=100.0, duration=5.0)
    out = metrics.compute(rec, _mission_with_duration(tmp_path, 5.0))
    assert out["phases"][0]["settling_time_s"]["vx"] is None
    assert out["summary"]["settling_time_s"] is None


def test_steady_rms_of_a_sine_about_the_reference(tmp_path):
    # constant_px at Px = 2.8 (Vx ref = 2.8/2.6): vx = ref + A cos(2 pi f t) -> rms error A/sqrt(2), mean ~0
    mis = _mission_with_duration(tmp_path, 10.0)   # for the vehicle only
    ref, A = 2.8 / M, 0.1
    rec = TraceRecorder()
    for i in range(1001):
        t = i * 0.01
        row = {c: 0.0 for c in CORE_COLUMNS}
        row.update(t=t, vx=ref + A * math.cos(2 * math.pi * 1.0 * t), law="constant_px")
        rec.append(row)
    ph = metrics.phase_metrics(rec, 0.0, 10.0, metrics.phase_reference("constant_px", {"px": 2.8}, mis.vehicle),
                               metrics.DEFAULT_BANDS)
    assert ph["reference"]["vx"] == pytest.approx(1.076923, abs=1e-6)
    assert ph["steady_rms_error"]["vx"] == pytest.approx(A / math.sqrt(2), rel=0.01)
    assert abs(ph["steady_mean_error"]["vx"]) < 0.01
    assert ph["settling_time_s"]["vx"] is None          # A = 0.1 > band 0.05: never inside for good
    assert ph["settling_time_s"]["vy"] == 0.0           # vy = 0 throughout


def test_phase_references():
    v = vehicle()
    assert metrics.phase_reference("constant_pi", {"pi": 0.288}, v)["omega"] == pytest.approx(3.0)
    assert metrics.phase_reference("constant_px", {"px": -1.98}, v)["vx"] == pytest.approx(-0.761538, abs=1e-6)
    assert metrics.phase_reference("constant_px", {"vx": 0.5}, v)["vx"] == 0.5
    assert metrics.phase_reference("heading", {"heading": 5.0}, v)["theta"] == 5.0
    assert metrics.phase_reference("goto", {"waypoints": [[1, 2], [3, 4, 0.5]]}, v) == {
        "vx": 0.0, "vy": 0.0, "omega": 0.0, "x": 3.0, "y": 4.0, "theta": 0.5}
    assert metrics.phase_reference("manual", {}, v) == {}


def test_heading_error_is_wrapped(tmp_path):
    # heading target 5 rad reached as 5 - 2 pi: zero error, settled from the start
    m = _mission_with_duration(tmp_path, 2.0)
    rec = TraceRecorder()
    for i in range(101):
        row = {c: 0.0 for c in CORE_COLUMNS}
        row.update(t=i * 0.02, theta=5.0 - 2 * math.pi + 0.001, law="heading")
        rec.append(row)
    ph = metrics.phase_metrics(rec, 0.0, 2.0, metrics.phase_reference("heading", {"heading": 5.0}, m.vehicle),
                               dict(metrics.DEFAULT_BANDS))
    assert ph["steady_mean_error"]["theta"] == pytest.approx(0.001, abs=1e-9)
    assert ph["final_error_deg"]["theta"] == pytest.approx(math.degrees(0.001), abs=1e-6)
    assert ph["settling_time_s"]["theta"] == 0.0


def test_law_switches_per_second(tmp_path):
    # mode flips every 50 steps over 10 s: 1000 steps -> 19 changes... count them independently
    modes = lambda i: "stop" if (i // 50) % 2 == 0 else "turn"
    rec = exp_decay_trace(duration=10.0, dt=0.01, modes=modes)
    expected = sum(1 for i in range(1, len(rec)) if modes(i) != modes(i - 1))
    sw = metrics.switch_metrics(rec)
    assert sw["law_switches"] == expected == 20
    assert sw["law_switches_per_s"] == pytest.approx(expected / 10.0)


def test_phases_split_the_trace(tmp_path):
    text_extra = '\n[[phase]]\nlaw = "constant_pi"\npi = 0.288\nk1 = 0.5\nk2 = 3.5\nuntil = "end"\n'
    from gsdata_helpers import BASE_MISSION

    text = BASE_MISSION.replace("duration = 10.0", "duration = 20.0").replace('until = "end"', "until = 10.0")
    mis = _mission(tmp_path, text + text_extra)
    rec = TraceRecorder()
    for i in range(1001):
        t = i * 0.02
        row = {c: 0.0 for c in CORE_COLUMNS}
        row.update(t=t, omega=0.0 if t < 10 else 3.0, law="zero_velocity" if t < 10 else "constant_pi")
        rec.append(row)
    out = metrics.compute(rec, mis)
    p0, p1 = out["phases"]
    assert (p0["t_start"], p0["t_end"], p1["t_start"], p1["t_end"]) == (0.0, 10.0, 10.0, 20.0)
    assert p0["samples"] == 500 and p1["samples"] == 501
    assert p1["reference"]["omega"] == pytest.approx(3.0)
    assert p1["settling_time_s"]["omega"] == 0.0
    assert out["switches"]["law_switches"] == 1


def test_ideal_comparison_and_json(tmp_path):
    real = exp_decay_trace(tau=2.0, duration=10.0)
    ideal = exp_decay_trace(tau=1.0, duration=10.0)
    mis = _mission_with_duration(tmp_path, 10.0)
    real.link = {"gs": {"msgs_in": 10, "lost": 1}}
    out = metrics.compute(real, mis, ideal=ideal)
    d = real.column("vx") - ideal.column("vx")
    assert out["real_vs_ideal_rms"]["vx"] == pytest.approx(float(np.sqrt(np.mean(d * d))), rel=1e-5)
    s = out["summary"]
    exact = 2.0 * math.log(20.0) - 1.0 * math.log(20.0)
    assert s["settling_delay_vs_ideal_s.vx"] == pytest.approx(exact, abs=0.04)
    assert out["link"] == {"gs": {"msgs_in": 10, "lost": 1}}
    p = metrics.write_metrics(tmp_path / "metrics.json", out)
    assert json.loads(p.read_text())["summary"]["settling_time_s"] == pytest.approx(2.0 * math.log(20.0), abs=0.02)


from hypothesis import given, settings, strategies as _st


@settings(max_examples=400, deadline=None)
@given(cells=_st.lists(_st.text(alphabet='ab ,"\r\n.1-', max_size=4), min_size=1, max_size=5))
def test_trace_rows_are_written_as_csv_writer_writes_them(tmp_path_factory, cells):
    """TraceWriter joins the cells itself when none needs quoting: the bytes are csv.writer's either way."""
    import csv
    import io

    from groundstation.telemetry.trace import TraceWriter

    path = tmp_path_factory.mktemp("csv") / "t.csv"
    w = TraceWriter(path)
    w._writerow(cells)
    w.close()
    want = io.StringIO()
    csv.writer(want).writerow(cells)
    assert path.read_bytes() == want.getvalue().encode()
