"""Issue 14 through ``hover-gs sim --realtime --forward``: MAVProxy and MAVSDK-Python on the ground station's
two-way forward, both at once, during one realtime run of a manual-phase mission (conftest.MANUAL_MISSION).

One session (module fixture) does everything a client user would, in order, and records what the clients showed:
MAVSDK connects, reads every parameter and the estimate's telemetry, tries ``action.arm()`` (the ground station
flies: denied), flies the pilot phase with ``manual_control`` for :data:`STICK_S`; then MAVProxy joins and downloads the
parameters (its own download at vehicle detection), asks for the mission (``wp list``), tries ``arm throttle`` and ``mode MANUAL`` (denied) and flies with
``rc 3 1800`` for :data:`STICK_S`.  The tests check the records and the run's trace.
"""
from __future__ import annotations

import asyncio
import math
import time

import pytest
from client_harness import (GroundStation, MavProxy, every, first, free_port, last, mavsdk_connect,
                            mavsdk_server_stop, run_async)

STICK_S = 2.0          # how long each pilot holds the stick
STICK_X = 0.6          # MAVSDK manual_control x (forward) in -1..1; rc 3 1800 us is the same 0.6 of full stick
RC_THROTTLE_US = 1800
DURATION_S = 75.0
ORIGIN = {"lat_deg": 38.99, "lon_deg": -76.94, "alt_m": 20.0, "x_heading_deg": 30.0}   # conftest.MANUAL_MISSION


async def _mavsdk_session(port: int, rec: dict) -> None:
    from mavsdk.action import ActionError

    drone = await mavsdk_connect(port, timeout=45)
    try:
        rec["params"] = await asyncio.wait_for(drone.param.get_all_params(), 30)
        # every attitude from 1 s before the heading read to 0.5 s after it: the estimate may move meanwhile,
        # and the heading MAVSDK hands out is the last one it received (on a busy machine, a while ago)
        rec["attitude_euler"] = await first(drone.telemetry.attitude_euler(), 10)
        attitudes = asyncio.ensure_future(every(drone.telemetry.attitude_euler(), 1.5))
        await asyncio.sleep(1.0)
        rec["heading"] = await first(drone.telemetry.heading(), 10)
        rec["attitudes"] = [rec["attitude_euler"]] + await attitudes
        rec["position_velocity_ned"] = await first(drone.telemetry.position_velocity_ned(), 10)
        rec["position"] = await first(drone.telemetry.position(), 10)
        rec["home"] = await first(drone.telemetry.home(), 10)
        rec["health"] = await last(drone.telemetry.health(), 3.0)
        t = time.monotonic()
        try:
            await asyncio.wait_for(drone.action.arm(), 20)
            rec["arm"] = "SUCCESS"
        except ActionError as exc:
            rec["arm"] = exc._result.result.name
        rec["arm_s"] = time.monotonic() - t
        # the pilot phase: MAVSDK wants manual_control at >= 10 Hz; 20 Hz here
        n = int(STICK_S / 0.05)
        rec["stick_start"] = time.monotonic()
        for _ in range(n):
            await drone.manual_control.set_manual_control_input(STICK_X, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05)
        rec["stick_end"] = time.monotonic()
    finally:
        mavsdk_server_stop(drone)


@pytest.fixture(scope="module")
def session(tmp_path_factory, mavproxy_dialect):
    tmp = tmp_path_factory.mktemp("forward_clients")
    p_mp, p_sdk = free_port(), free_port()
    gs = GroundStation([p_mp, p_sdk], tmp / "gs", duration=DURATION_S)
    mp = None
    sdk: dict = {}
    mprec: dict = {}
    try:
        run_async(_mavsdk_session(p_sdk, sdk), timeout=150)
        # MAVProxy joins now: its own parameter download starts when it detects the vehicle (FTP first)
        mp = MavProxy(p_mp, tmp / "mavproxy", mavproxy_dialect)
        seen = mp.wait_for(r"Detected vehicle 1:1", 30)
        assert seen, mp.text()
        got = mp.wait_for(r"Received (\d+) parameters", 45)
        mprec["param_fetch"] = (got[0] - seen[0], got[1]) if got else None
        t = mp.send("param show FS_TIMEOUT")
        mprec["fs_timeout"] = mp.wait_for(r"FS_TIMEOUT\s+[-+0-9.eE]+\s*$", 10, since=t)
        t = mp.send("wp list")
        mprec["wp_list"] = mp.wait_for(r"MISSION_ACK", 10, since=t)
        t = mp.send("arm throttle")
        mprec["arm"] = mp.wait_for(r"COMMAND_ACK: COMPONENT_ARM_DISARM", 10, since=t)
        t = mp.send("mode MANUAL")
        mprec["mode"] = mp.wait_for(r"COMMAND_ACK: DO_SET_MODE", 10, since=t)
        mprec["stick_start"] = mp.send(f"rc 3 {RC_THROTTLE_US}")
        time.sleep(STICK_S)
        mprec["stick_end"] = mp.send("rc 3 0")
        rc = gs.wait(DURATION_S + 60)
    finally:
        if mp is not None:
            mp.close()
        gs.close()
    (tmp / "mavproxy.txt").write_text(mp.text())
    return {"gs": gs, "rc": rc, "sdk": sdk, "mp": mprec, "mp_text": mp.text(), "gs_log": gs.stdout.read_text()}


def test_the_run_finished(session):
    """The mission ran to its end: exit 0, or 3 where the ground station's supervision (issue 13) calls a run on a
    loaded machine "degraded" (late control steps); never 4 (abandoned) or a crash."""
    assert session["rc"] in (0, 3), session["gs_log"]
    assert "Traceback" not in session["gs_log"]


# -- MAVSDK ------------------------------------------------------------------------------------------------
def test_mavsdk_reads_every_parameter(session):
    p = session["sdk"]["params"]
    names = {x.name for x in p.int_params} | {x.name for x in p.float_params}
    assert {"IMU_DECIM", "GCS_SYSID", "FS_TIMEOUT", "RPM_MAX"} <= names


def test_mavsdk_integer_parameters_decode(session):
    """Integer settings read as their value (the agent sends every parameter as REAL32; before, MAVSDK decoded
    its float-valued INT32 bytewise: GCS_SYSID = 1132396544)."""
    values = {x.name: x.value for x in session["sdk"]["params"].int_params}
    values.update({x.name: x.value for x in session["sdk"]["params"].float_params})
    assert values["GCS_SYSID"] == 255


def test_mavsdk_sees_the_estimate_on_the_map(session):
    s = session["sdk"]
    assert s["heading"] is not None and s["attitude_euler"] is not None and s["position_velocity_ned"] is not None
    # at rest at the room origin, heading 0 in the room: true heading = the room x axis's 30 deg
    yaws = [a.yaw_deg for a in s["attitudes"]]
    assert len(yaws) >= 3 and max(abs(y) for y in yaws) < 10.0
    # true heading = room heading + the room x axis's heading: one of the attitudes around the heading read (its
    # integer-degree field: 0.5 deg either way)
    in_room = (s["heading"].heading_deg - ORIGIN["x_heading_deg"] + 180) % 360 - 180
    assert min(yaws) - 0.5 <= in_room <= max(yaws) + 0.5, (yaws, in_room)
    pos = s["position_velocity_ned"].position
    assert math.hypot(pos.north_m, pos.east_m) < 0.5
    assert s["position"].latitude_deg == pytest.approx(ORIGIN["lat_deg"], abs=1e-5)    # ~1 m
    assert s["position"].longitude_deg == pytest.approx(ORIGIN["lon_deg"], abs=1e-5)
    assert s["position"].absolute_altitude_m == pytest.approx(ORIGIN["alt_m"], abs=0.01)


def test_mavsdk_home_is_the_room_origin(session):
    """MAVSDK asks for HOME_POSITION when its telemetry starts; the ground station answers with the room origin."""
    home = session["sdk"]["home"]
    assert home is not None and session["sdk"]["health"].is_home_position_ok
    assert (home.latitude_deg, home.longitude_deg) == (pytest.approx(ORIGIN["lat_deg"], abs=1e-7),
                                                       pytest.approx(ORIGIN["lon_deg"], abs=1e-7))
    assert home.absolute_altitude_m == pytest.approx(ORIGIN["alt_m"], abs=1e-3)


def test_mavsdk_arm_denied_while_the_ground_station_flies(session):
    assert session["sdk"]["arm"] == "COMMAND_DENIED"
    assert session["sdk"]["arm_s"] < 5.0            # answered, not timed out


# -- MAVProxy ----------------------------------------------------------------------------------------------
def test_mavproxy_param_fetch_gets_the_vehicles_parameters(session):
    got = session["mp"]["param_fetch"]
    assert got is not None, session["mp_text"]
    n = int(got[1].split("Received ")[1].split()[0])
    assert n == len({x.name for x in session["sdk"]["params"].int_params}
                    | {x.name for x in session["sdk"]["params"].float_params})
    line = session["mp"]["fs_timeout"]
    assert line is not None and float(line[1].split()[-1]) == pytest.approx(0.3, abs=1e-6)   # agent default


def test_mavproxy_param_fetch_without_ftp_wait(session):
    """The agent's immediate FTP NAK, through the forward: MAVProxy falls back to PARAM_REQUEST_LIST at its next
    check instead of waiting out its FTP timeout (how soon it looks again is the machine's business)."""
    assert session["mp"]["param_fetch"] is not None, session["mp_text"]
    assert "FTP: request timed out" not in session["mp_text"]


def test_mavproxy_mission_request_answered_unsupported(session):
    line = session["mp"]["wp_list"]
    assert line is not None and "UNSUPPORTED" in line[1], session["mp_text"]


def test_mavproxy_arm_and_mode_denied_while_flying(session):
    assert session["mp"]["arm"] is not None and "DENIED" in session["mp"]["arm"][1], session["mp_text"]
    assert session["mp"]["mode"] is not None and "DENIED" in session["mp"]["mode"][1], session["mp_text"]


# -- the pilot phase: both sticks moved the manual law --------------------------------------------------
def _segments(rows):
    """(t_start, t_end, rows) of the stretches where the manual law was not holding (a stick was in)."""
    out, cur = [], []
    for r in rows:
        if r["mode"] != "hold":
            cur.append(r)
        elif cur:
            out.append(cur)
            cur = []
    if cur:
        out.append(cur)
    return [(float(s[0]["t"]), float(s[-1]["t"]), s) for s in out]


def test_both_pilots_flew_the_manual_law(session):
    """Two stick stretches (MAVSDK's manual_control, then MAVProxy's rc), each as long as the stick was held plus
    the law's 0.5 s timeout; in each the law cruised forward towards P̄_X = px_max·(0.6 − 0.05)/0.95 and, the
    stick released, went back to holding."""
    rows = session["gs"].trace()
    segs = _segments(rows)
    assert len(segs) == 2, [(a, b) for a, b, _ in segs]
    sdk_len = session["sdk"]["stick_end"] - session["sdk"]["stick_start"]
    mp_len = session["mp"]["stick_end"] - session["mp"]["stick_start"]
    for (t0, t1, seg), held in zip(segs, (sdk_len, mp_len)):
        assert t1 - t0 == pytest.approx(held + 0.5, abs=0.5)
        assert {r["mode"] for r in seg} <= {"cruise", "settle", "turn"} and "cruise" in {r["mode"] for r in seg}
        # forward force while the stick is in, speed up along the body x axis
        assert all(float(r["fx_cmd"]) > 0 for r in seg[:5])
        assert float(seg[-1]["est_vx"]) > float(seg[0]["est_vx"]) + 0.15
    # the released stick: holding again at the end of the run, slower than at the end of the last stretch
    assert rows[-1]["mode"] == "hold"
