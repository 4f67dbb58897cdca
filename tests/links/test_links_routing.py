"""The endpoint routes messages by type: a listener subscribed with ``types`` sees only those, listeners of one
message run in subscription order (typed and untyped mixed), and a listener can leave while a message is being
delivered; the link's health keeps the last arrival of each (system, type) for watchdogs that do not listen."""
from __future__ import annotations

import pytest

from links.clock import VirtualClock
from links.endpoint import MavEndpoint
from links.transport import memory_pair


def _pair(fast_path=True, src_system=1):
    clock = VirtualClock()
    a, b = memory_pair()
    tx = MavEndpoint(a, clock, src_system=src_system).start()
    rx = MavEndpoint(b, clock, src_system=255, fast_path=fast_path).start()
    return clock, tx, rx


def _send_mix(clock, tx):
    """HEARTBEAT, SYSTEM_TIME, HEARTBEAT, HIGHRES_IMU, 10 ms apart."""
    msgs = [tx.mav.heartbeat_encode(6, 8, 0, 0, 0), tx.mav.system_time_encode(1, 2),
            tx.mav.heartbeat_encode(6, 8, 0, 1, 0),
            tx.mav.highres_imu_encode(5, *([0.0] * 13), 0x3F)]
    for m in msgs:
        tx.send(m)
        clock.run_until(clock.now() + 0.01)


@pytest.mark.parametrize("fast_path", [True, False])
def test_typed_listeners_see_their_types_only_in_subscription_order(fast_path):
    clock, tx, rx = _pair(fast_path)
    log = []
    rx.on_message(lambda m, t: log.append(("all", m.get_type())))
    rx.on_message(lambda m, t: log.append(("hb", m.get_type())), types=("HEARTBEAT",))
    rx.on_message(lambda m, t: log.append(("imu+time", m.get_type())), types=["HIGHRES_IMU", "SYSTEM_TIME"])
    rx.on_message(lambda m, t: log.append(("all2", m.get_type())))
    _send_mix(clock, tx)
    assert log == [("all", "HEARTBEAT"), ("hb", "HEARTBEAT"), ("all2", "HEARTBEAT"),
                   ("all", "SYSTEM_TIME"), ("imu+time", "SYSTEM_TIME"), ("all2", "SYSTEM_TIME"),
                   ("all", "HEARTBEAT"), ("hb", "HEARTBEAT"), ("all2", "HEARTBEAT"),
                   ("all", "HIGHRES_IMU"), ("imu+time", "HIGHRES_IMU"), ("all2", "HIGHRES_IMU")]


def test_a_listener_added_or_removed_later_changes_the_routes_from_the_next_message():
    clock, tx, rx = _pair()
    log = []

    def once(m, t):   # leaves while its message is being delivered: the listener after it still runs
        log.append("once")
        rx.remove_message_callback(once)

    rx.on_message(once, types=("HEARTBEAT",))
    rx.on_message(lambda m, t: log.append("after"), types=("HEARTBEAT",))
    tx.send(tx.mav.heartbeat_encode(6, 8, 0, 0, 0))
    clock.run_until(clock.now() + 0.01)
    rx.on_message(lambda m, t: log.append("late"), types=("HEARTBEAT",))
    tx.send(tx.mav.heartbeat_encode(6, 8, 0, 1, 0))
    clock.run_until(clock.now() + 0.01)
    assert log == ["once", "after", "after", "late"]


@pytest.mark.parametrize("fast_path", [True, False])
def test_health_keeps_the_last_arrival_of_each_system_and_type(fast_path):
    clock, tx, rx = _pair(fast_path, src_system=7)
    assert rx.health.last_rx_of(7, "HEARTBEAT") is None
    t0 = clock.now()
    _send_mix(clock, tx)   # HEARTBEAT at +0 and +20 ms, SYSTEM_TIME at +10 ms, HIGHRES_IMU at +30 ms (no delay)
    assert rx.health.last_rx_of(7, "HEARTBEAT") == pytest.approx(t0 + 0.02)
    assert rx.health.last_rx_of(7, "SYSTEM_TIME") == pytest.approx(t0 + 0.01)
    assert rx.health.last_rx_of(7, "HIGHRES_IMU") == pytest.approx(t0 + 0.03)
    assert rx.health.last_rx_of(8, "HEARTBEAT") is None      # another system's stream: nothing came
    assert rx.health.last_rx_of(7, "ATTITUDE") is None
