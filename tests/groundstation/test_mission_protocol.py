"""The mission protocol on the forward link (groundstation/mission_protocol.py): upload and download of the goto
phase's waypoints, with the microservice's timeouts and retries, around a real ground-station session —
on a virtual clock with memory transports (pymavlink-encoded client messages), and with pymavlink's mavutil
as the client over a real UDP socket on loopback."""
import math
import threading
import time

import pytest
from test_forward_routing import Rig

from groundstation.mission_protocol import ITEM_RETRIES, ITEM_TIMEOUT_S, LOCAL_SCALE
from groundstation.telemetry.metrics import leg_metrics

SQUARE = [[0.5, 0.0], [0.5, 0.5, math.pi / 2], [0.0, 0.0, 0.0]]


def _item(mav, seq, wp, frame=1, command=16):
    yaw = math.degrees(wp[2]) if len(wp) > 2 else math.nan
    return mav.mission_item_int_encode(1, 1, seq, frame, command, 0, 1, 0, 0, 0, yaw,
                                       int(round(wp[0] * LOCAL_SCALE)), int(round(wp[1] * LOCAL_SCALE)), 0.0, 0)


class Client:
    """The client side of an upload on the Rig: answers each MISSION_REQUEST_INT with the item asked for
    (``drop``: sequence numbers whose first request goes unanswered)."""

    def __init__(self, rig, wps, drop=()):
        self.rig, self.wps, self.drop = rig, wps, set(drop)
        self.requests = []
        rig.cli.on_message(self._on)

    def _on(self, msg, t):                    # (the Rig keeps every message in at_client too)
        if msg.get_type() == "MISSION_REQUEST_INT":
            self.requests.append((round(t, 3), msg.seq))
            if msg.seq in self.drop:
                self.drop.discard(msg.seq)
                return
            self.rig.cli.send(_item(self.rig.cli.mav, msg.seq, self.wps[msg.seq]))


def _acks(rig):
    return [m.type for m in rig.at_client if m.get_type() == "MISSION_ACK"]


def _upload(rig, wps, **kw):
    cl = Client(rig, wps, **kw)
    rig.cli.send(rig.cli.mav.mission_count_encode(1, 1, len(wps), 0))
    rig.run(0.5)
    return cl


def test_upload_sets_the_goto_phase_and_download_returns_it():
    rig = Rig("waypoints")
    cl = _upload(rig, SQUARE)
    assert [s for _, s in cl.requests] == [0, 1, 2]
    assert _acks(rig) == [0]                                        # MAV_MISSION_ACCEPTED
    phase = next(p for p in rig.ap.executive.phases if p.law == "goto")
    got = phase.params["waypoints"]
    assert [w[:2] for w in got] == [w[:2] for w in SQUARE]
    assert got[1][2] == pytest.approx(math.pi / 2, abs=1e-6) and len(got[0]) == 2
    # download: MISSION_COUNT, then each item as asked, same values (x, y to 1e-4 m)
    rig.at_client.clear()
    c = rig.cli.mav
    rig.cli.send(c.mission_request_list_encode(1, 1, 0))
    rig.run()
    counts = [m for m in rig.at_client if m.get_type() == "MISSION_COUNT"]
    assert [m.count for m in counts] == [3]
    for i in range(3):
        rig.cli.send(c.mission_request_int_encode(1, 1, i, 0))
    rig.run()
    items = [m for m in rig.at_client if m.get_type() == "MISSION_ITEM_INT"]
    assert [m.seq for m in items] == [0, 1, 2]
    assert [(m.x / LOCAL_SCALE, m.y / LOCAL_SCALE) for m in items] == [tuple(w[:2]) for w in SQUARE]
    assert math.isnan(items[0].param4) and items[1].param4 == pytest.approx(90.0)
    assert all(m.frame == 1 and m.command == 16 for m in items)
    assert all((m.target_system, m.target_component) == (245, 190) for m in items)


def test_a_lost_item_is_requested_again_after_the_timeout():
    rig = Rig("waypoints")
    cl = _upload(rig, SQUARE, drop={1})
    rig.run(ITEM_TIMEOUT_S + 0.2)
    seqs = [s for _, s in cl.requests]
    assert seqs == [0, 1, 1, 2]
    t_first, t_again = (t for t, s in cl.requests if s == 1)
    assert t_again - t_first == pytest.approx(ITEM_TIMEOUT_S, abs=0.01)
    assert _acks(rig) == [0] and rig.fwd.missions.rerequests == 1


def test_an_unanswered_upload_is_cancelled_after_the_retries_and_the_old_list_stays():
    rig = Rig("waypoints")
    phase = next(p for p in rig.ap.executive.phases if p.law == "goto")
    before = [list(w) for w in phase.params["waypoints"]]
    requests = []
    rig.cli.on_message(lambda m, t: requests.append(m.seq) if m.get_type() == "MISSION_REQUEST_INT" else None)
    rig.cli.send(rig.cli.mav.mission_count_encode(1, 1, 2, 0))
    rig.run((ITEM_RETRIES + 1) * ITEM_TIMEOUT_S + 0.5)
    assert requests == [0] * (ITEM_RETRIES + 1)
    assert _acks(rig) == [15]                                       # MAV_MISSION_OPERATION_CANCELLED
    assert phase.params["waypoints"] == before


@pytest.mark.parametrize("frame, command, result", [(0, 16, 2), (1, 21, 3)])   # global frame; NAV_LAND
def test_items_the_goto_law_cannot_fly_are_refused(frame, command, result):
    rig = Rig("waypoints")
    rig.cli.on_message(lambda m, t: rig.cli.send(_item(rig.cli.mav, m.seq, [1.0, 1.0], frame, command))
                       if m.get_type() == "MISSION_REQUEST_INT" else None)
    rig.cli.send(rig.cli.mav.mission_count_encode(1, 1, 1, 0))
    rig.run()
    assert _acks(rig) == [result]


def test_clear_and_empty_uploads_are_denied_and_fences_unsupported():
    rig = Rig("waypoints")
    c = rig.cli.mav
    rig.cli.send(c.mission_clear_all_encode(1, 1, 0))
    rig.cli.send(c.mission_count_encode(1, 1, 0, 0))
    rig.cli.send(c.mission_count_encode(1, 1, 2, 1))                 # a geofence
    rig.run()
    assert _acks(rig) == [14, 14, 3]                                 # DENIED, DENIED, UNSUPPORTED


def test_a_flying_goto_law_takes_the_new_list_and_the_legs_follow_it():
    """An upload while the goto phase flies: the law starts over on the new list at its next step, and the
    per-leg metrics of the run's trace are computed on it."""
    rig = Rig("waypoints")
    rig.ap.start()
    rig.run(0.2)
    law = rig.ap.executive.current_law
    assert law.name == "goto" and law.waypoints[0] == [1.0, 0.0]
    _upload(rig, [[0.3, 0.0]])
    assert law.waypoints == [[0.3, 0.0]] and law.idx == 0
    # the per-leg metrics read the phase's list (telemetry/metrics.py: params["waypoints"]): on a straight
    # 0.1 m/s track along x, the uploaded waypoint is reached (within 0.1 m) at x = 0.2 m, t = 2 s
    from groundstation.telemetry.trace import CORE_COLUMNS, as_trace

    phase = next(p for p in rig.ap.executive.phases if p.law == "goto")
    rows = [dict(dict.fromkeys(CORE_COLUMNS, 0.0), t=0.02 * i, x=0.002 * i, law="goto") for i in range(500)]
    legs = leg_metrics(as_trace(rows), 0.0, 10.0, phase.params["waypoints"], 0.1)
    assert len(legs) == 1 and legs[0]["reached"]
    assert legs[0]["t_reached_s"] == pytest.approx(2.0) and legs[0]["distance_m"] == pytest.approx(0.2)


def test_mavutil_uploads_and_downloads_over_udp():
    """pymavlink's mavutil as the client on a real UDP socket (loopback), the ground station's forward endpoint
    on the wall clock."""
    from pymavlink import mavutil

    from groundstation.forward import Forwarder
    from groundstation.mission import find_mission, load_mission
    from groundstation.runs.session import build_session
    from links.clock import WallClock
    from links.endpoint import MavEndpoint
    from links.transport import memory_pair
    from links.urls import open_endpoint
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    client = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, source_component=190)
    clock = WallClock()
    gs_t, _veh_t = memory_pair("gs", "vehicle")
    gs = MavEndpoint(gs_t, clock, src_system=255, src_component=190).start()
    session = build_session(load_mission(find_mission("waypoints")), clock, gs, delay_compensation=False,
                            probe_hz=None, on_raw=lambda *a: None)
    out = open_endpoint(f"udpout:127.0.0.1:{port}", clock, role="gs", src_system=255, src_component=190)
    fwd = Forwarder(clock, gs, [out], autopilot=session.autopilot, vehicle_sysid=1)
    result = {}

    def gcs():
        try:
            client.wait_heartbeat(timeout=5)
            wps = [[0.8, -0.4], [0.0, 0.6, -math.pi / 4]]
            client.mav.mission_count_send(1, 1, len(wps), 0)
            while True:
                msg = client.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=5)
                if msg is None or msg.get_type() == "MISSION_ACK":
                    result["ack"] = None if msg is None else msg.type
                    break
                w = wps[msg.seq]
                yaw = math.degrees(w[2]) if len(w) > 2 else float("nan")
                client.mav.mission_item_int_send(1, 1, msg.seq, 1, 16, 0, 1, 0, 0, 0, yaw,
                                                 int(w[0] * 1e4), int(w[1] * 1e4), 0.0, 0)
            client.mav.mission_request_list_send(1, 1, 0)
            cnt = client.recv_match(type="MISSION_COUNT", blocking=True, timeout=5)
            result["count"] = cnt.count
            got = []
            for i in range(cnt.count):
                client.mav.mission_request_int_send(1, 1, i, 0)
                got.append(client.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=5))
            client.mav.mission_ack_send(1, 1, 0, 0)
            result["items"] = [(m.seq, m.x / 1e4, m.y / 1e4, m.param4) for m in got]
        finally:
            clock.call_soon_threadsafe(clock.stop)

    th = threading.Thread(target=gcs, daemon=True)
    th.start()
    t_end = time.monotonic() + 30
    clock.run_until(clock.now() + 30)
    th.join(1)
    fwd.close()
    client.close()
    assert time.monotonic() < t_end                                  # ended by the client, not the limit
    assert result["ack"] == 0 and result["count"] == 2
    (s0, x0, y0, yaw0), (s1, x1, y1, yaw1) = result["items"]
    assert (s0, x0, y0, s1, x1, y1) == (0, 0.8, -0.4, 1, 0.0, 0.6)
    assert math.isnan(yaw0) and yaw1 == pytest.approx(-45.0)
    phase = next(p for p in session.autopilot.executive.phases if p.law == "goto")
    assert phase.params["waypoints"][0] == [0.8, -0.4]
