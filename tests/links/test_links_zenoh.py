"""Zenoh transport: peer pair on loopback, clients of a router opened in Python, liveliness, reconnects.

Every test uses its own random high ports on 127.0.0.1 and multicast scouting stays off (the default of our
URLs), so parallel runs never see each other.
"""
from __future__ import annotations

from links.clock import WallClock
from links.urls import open_endpoint, open_transport
from links.zenoh_transport import ZenohRouter, data_key
from linktest_util import free_port, run_until


def hb(ep, n):
    return ep.mav.heartbeat_encode(11, 0, 0, n, 0)


def exchange(clock, gs, veh, n=20):
    """Traffic flows both ways, in order and without duplicates.  Our zenoh publishers drop rather than block
    when the transport is congested (links/zenoh_transport.py), so a loaded machine may lose a frame of the
    burst: what is asserted is order, no duplicates, and that a closing marker (repeated until it arrives)
    gets through after the burst — not that every frame of it did."""
    got_gs, got_veh = [], []
    gs.on_message(lambda m, t: got_gs.append(m.custom_mode))
    veh.on_message(lambda m, t: got_veh.append(m.custom_mode))
    # publications before the routes exist are not queued: repeat until the first one arrives
    assert run_until(clock, lambda: (veh.send(hb(veh, 0)), gs.send(hb(gs, 0)), got_gs and got_veh)[-1], timeout=10)
    got_gs.clear()
    got_veh.clear()
    for i in range(1, n + 1):
        veh.send(hb(veh, i))
        gs.send(hb(gs, 100 + i))
    marker_gs, marker_veh = n + 1, 100 + n + 1
    assert run_until(clock, lambda: (veh.send(hb(veh, marker_gs)), gs.send(hb(gs, marker_veh)),
                                     marker_gs in got_gs and marker_veh in got_veh)[-1], timeout=10)
    # (the warm-up frames, custom_mode 0, may still be arriving; the marker may arrive more than once)
    burst_gs = [v for v in got_gs if 0 < v <= n]
    burst_veh = [v for v in got_veh if 100 < v <= 100 + n]
    for burst in (burst_gs, burst_veh):
        assert burst == sorted(set(burst)), burst          # in order, each frame at most once
    return n - len(burst_gs), n - len(burst_veh)


def test_peer_pair_on_loopback(wall_clock: WallClock):
    ep = f"tcp/127.0.0.1:{free_port()}"
    veh = open_endpoint(f"zenoh:{ep}", wall_clock, role="vehicle", src_system=1, sysid=1)
    gs = open_endpoint(f"zenoh:{ep}", wall_clock, role="gs", src_system=255, sysid=1)
    try:
        assert veh.transport.out_key == data_key(1, "down") == "hover/1/mavlink/down"
        assert gs.transport.out_key == "hover/1/mavlink/up"
        exchange(wall_clock, gs, veh)
        assert run_until(wall_clock, lambda: gs.transport.list_vehicles() == [1])
    finally:
        gs.close()
        veh.close()


def test_clients_of_a_router_in_python_and_liveliness(wall_clock: WallClock):
    """Two vehicles and a ground station, all zenoh clients of a router started in this process."""
    clock = wall_clock
    ep = f"tcp/127.0.0.1:{free_port()}"
    events = []
    with ZenohRouter(ep):
        gs1 = open_endpoint(f"zenoh-client:{ep}", clock, role="gs", src_system=255, sysid=1)
        gs2 = open_endpoint(f"zenoh-client:{ep}", clock, role="gs", src_system=255, sysid=2)
        gs1.transport.on_vehicle(lambda sysid, joined: events.append((sysid, joined)))
        v1 = open_endpoint(f"zenoh-client:{ep}", clock, role="vehicle", src_system=1, sysid=1)
        v2 = open_endpoint(f"zenoh-client:{ep}", clock, role="vehicle", src_system=2, sysid=2)
        try:
            assert run_until(clock, lambda: gs1.transport.list_vehicles() == [1, 2], timeout=5)
            exchange(clock, gs1, v1)
            exchange(clock, gs2, v2)
            # vehicle 2 leaves: its token goes, the ground station sees it
            v2.close()
            assert run_until(clock, lambda: gs1.transport.list_vehicles() == [1], timeout=5)
            assert (2, False) in events and (1, True) in events and (2, True) in events
            # and joins again
            v2 = open_endpoint(f"zenoh-client:{ep}", clock, role="vehicle", src_system=2, sysid=2)
            assert run_until(clock, lambda: gs1.transport.list_vehicles() == [1, 2], timeout=5)
            assert events.count((2, True)) == 2
        finally:
            for e in (gs1, gs2, v1, v2):
                e.close()


def test_vehicle_restart_reconnects_without_restarting_the_ground_station(wall_clock: WallClock):
    clock = wall_clock
    ep = f"tcp/127.0.0.1:{free_port()}"
    veh = open_endpoint(f"zenoh:{ep}", clock, role="vehicle", src_system=1)
    gs = open_endpoint(f"zenoh:{ep}", clock, role="gs", src_system=255)
    try:
        exchange(clock, gs, veh, n=5)
        veh.close()  # the far end goes away (its session closes, the listening port with it)
        assert run_until(clock, lambda: gs.transport.list_vehicles() == [], timeout=5)
        veh = open_endpoint(f"zenoh:{ep}", clock, role="vehicle", src_system=1)
        for cb, _types in list(gs._callbacks):   # the first exchange's listeners
            gs.remove_message_callback(cb)
        exchange(clock, gs, veh, n=5)
        assert gs.transport.list_vehicles() == [1]
    finally:
        gs.close()
        veh.close()


def test_transports_share_one_session_per_configuration():
    ep = f"tcp/127.0.0.1:{free_port()}"
    clock = WallClock()
    a = open_transport(f"zenoh-client:{ep}", role="gs", sysid=1)
    b = open_transport(f"zenoh-client:{ep}", role="gs", sysid=2)
    with ZenohRouter(ep):
        a.start(clock, lambda d: None)
        b.start(clock, lambda d: None)
        try:
            assert a.session is b.session
        finally:
            a.close()
            b.close()


def test_clients_reconnect_after_the_router_restarts(wall_clock: WallClock):
    clock = wall_clock
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = ZenohRouter(ep)
    gs = open_endpoint(f"zenoh-client:{ep}", clock, role="gs", src_system=255)
    veh = open_endpoint(f"zenoh-client:{ep}", clock, role="vehicle", src_system=1)
    try:
        exchange(clock, gs, veh, n=3)
        router.close()
        assert run_until(clock, lambda: gs.transport.list_vehicles() == [], timeout=5)
        router = ZenohRouter(ep)
        for cb, _types in list(gs._callbacks):   # the first exchange's listeners
            gs.remove_message_callback(cb)
        for cb, _types in list(veh._callbacks):   # the first exchange's listeners
            veh.remove_message_callback(cb)
        exchange(clock, gs, veh, n=3)
        assert run_until(clock, lambda: gs.transport.list_vehicles() == [1], timeout=5)
    finally:
        gs.close()
        veh.close()
        router.close()
