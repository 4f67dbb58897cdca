"""MAVProxy's ``wp load`` and ``wp list`` against the ground station's mission protocol (groundstation/
mission_protocol.py) on its forward link: a real UDP socket on loopback, the ground station's session in this
process on the wall clock (the vehicle side a memory link that only sends HEARTBEAT, so MAVProxy detects it)."""
from __future__ import annotations

import math
import threading

from client_harness import MavProxy, free_port

from groundstation.forward import Forwarder
from groundstation.mission import find_mission, load_mission
from groundstation.runs.session import build_session
from links.clock import WallClock
from links.endpoint import MavEndpoint
from links.transport import memory_pair
from links.urls import open_endpoint

# QGC WPL 110: seq current frame command p1 p2 p3 p4 x y z autocontinue; frame 1 = LOCAL_NED, 16 = NAV_WAYPOINT
PLAN = [(0.5, -0.5, "nan"), (1.5, 0.5, "90"), (0.0, 0.0, "0")]


def test_mavproxy_wp_load_sets_the_goto_waypoints_and_wp_list_reads_them(tmp_path, mavproxy_dialect):
    plan = tmp_path / "plan.txt"
    plan.write_text("QGC WPL 110\n" + "".join(
        f"{i}\t0\t1\t16\t0\t0\t0\t{yaw}\t{x}\t{y}\t0\t1\n" for i, (x, y, yaw) in enumerate(PLAN)))
    port = free_port()
    mp = MavProxy(port, tmp_path / "mavproxy", mavproxy_dialect)
    clock = WallClock()
    gs_t, veh_t = memory_pair("gs", "vehicle")
    gs = MavEndpoint(gs_t, clock, src_system=255, src_component=190).start()
    veh = MavEndpoint(veh_t, clock, src_system=1, src_component=1).start()
    session = build_session(load_mission(find_mission("waypoints")), clock, gs, delay_compensation=False,
                            probe_hz=None, on_raw=lambda *a: None)
    out = open_endpoint(f"udpout:127.0.0.1:{port}", clock, role="gs", src_system=255, src_component=190)
    fwd = Forwarder(clock, gs, [out], autopilot=session.autopilot, vehicle_sysid=1)
    beat = clock.call_every(0.5, lambda: veh.send(veh.mav.heartbeat_encode(11, 0, 0, 0, 4)))   # SURFACE_BOAT
    rec = {}

    def operator():
        try:
            rec["detected"] = mp.wait_for(r"Detected vehicle 1:1", 30)
            mp.send("set wp_use_mission_int 0")      # its MISSION_ITEM_INT scales local x, y by 1e7 (as lat/lon)
            t = mp.send(f"wp load {plan}")
            rec["load"] = mp.wait_for(r"Got MISSION_ACK", 20, since=t)
            t = mp.send("wp list")
            rec["list"] = mp.wait_for(r"Saved \d+ waypoints to (\S+)", 20, since=t)
        finally:
            clock.call_soon_threadsafe(clock.stop)

    th = threading.Thread(target=operator, daemon=True)
    th.start()
    try:
        clock.run_until(clock.now() + 90)
    finally:
        th.join(5)
        beat.cancel()
        fwd.close()
        mp.close()
    assert rec.get("detected"), mp.text()
    assert rec.get("load") and "ACCEPTED" in rec["load"][1], mp.text()
    phase = next(p for p in session.autopilot.executive.phases if p.law == "goto")
    got = phase.params["waypoints"]
    assert [w[:2] for w in got] == [[x, y] for x, y, _ in PLAN]
    assert len(got[0]) == 2 and math.degrees(got[1][2]) == 90.0 and got[2][2] == 0.0
    assert rec.get("list") and "Saved 3 waypoints" in rec["list"][1], mp.text()
    saved = (tmp_path / "mavproxy" / "way.txt").read_text().splitlines()[1:]     # what MAVProxy downloaded
    rows = [line.split("\t") for line in saved]
    assert [(float(r[8]), float(r[9])) for r in rows] == [(x, y) for x, y, _ in PLAN]
    assert [r[2:4] for r in rows] == [["1", "16"]] * 3 and math.isnan(float(rows[0][7])) and float(rows[1][7]) == 90.0
    assert fwd.missions.uploads == 1
