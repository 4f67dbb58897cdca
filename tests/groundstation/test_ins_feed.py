"""The codec's InsFeed: subscribed to an endpoint by message type, it hands HIGHRES_IMU and the Cricket messages
to the INS at their own times (the field only with the magnetometer bits, valid fixes only, the ``count`` valid
ranges) and counts them; nothing reaches the INS before it subscribes (the INS starts with the mission)."""
from __future__ import annotations

import pytest

from groundstation.mavlink_codec import InsFeed
from links.clock import VirtualClock
from links.endpoint import MavEndpoint
from links.mavlink_constants import HIGHRES_IMU_ACCEL_GYRO, HIGHRES_IMU_MAG
from links.transport import memory_pair


class Recorder:
    def __init__(self):
        self.calls = []

    def on_imu(self, t, acc, gyro, mag):
        self.calls.append(("imu", t, acc, gyro, mag))

    def on_cricket_fix(self, unit, t, x, y, z):
        self.calls.append(("fix", unit, t, x, y, z))

    def on_cricket_ranges(self, unit, t, ids, ranges):
        self.calls.append(("ranges", unit, t, ids, ranges))


def test_the_feed_routes_each_ins_message_to_the_ins_and_counts_it():
    clock = VirtualClock()
    a, b = memory_pair()
    tx = MavEndpoint(a, clock, src_system=1).start()
    rx = MavEndpoint(b, clock, src_system=255).start()
    ins = Recorder()
    feed = InsFeed(ins)
    mav = tx.mav

    def send_all(t_us):
        tx.send(mav.highres_imu_encode(t_us, 0.5, -0.25, 9.75, 0.0, 0.0, 0.125, 0.25, 0.5, -0.5, 0, 0, 0, 0,
                                       HIGHRES_IMU_ACCEL_GYRO | HIGHRES_IMU_MAG))
        tx.send(mav.highres_imu_encode(t_us + 6554, 0.5, -0.25, 9.75, 0.0, 0.0, 0.125, 0.25, 0.5, -0.5, 0, 0, 0,
                                       0, HIGHRES_IMU_ACCEL_GYRO))
        tx.send(mav.hover_cricket_fix_encode(t_us, 1, 4, 1, 1.5, 2.25, 0.0))
        tx.send(mav.hover_cricket_fix_encode(t_us, 0, 2, 0, 9.0, 9.0, 0.0))      # not valid: counted, not fed
        tx.send(mav.hover_cricket_ranges_encode(t_us, 0, 2, [3, 5, 0, 0, 0, 0, 0, 0],
                                                [1.5, 2.5, 0, 0, 0, 0, 0, 0]))
        tx.send(mav.heartbeat_encode(6, 8, 0, 0, 0))                              # not the feed's
        clock.run_until(clock.now() + 0.05)

    send_all(1_000_000)
    assert ins.calls == [] and feed.imu == 0   # not subscribed yet: nothing reaches the INS
    feed.subscribe(rx)
    send_all(2_000_000)
    assert ins.calls == [
        ("imu", 2.0, (0.5, -0.25, 9.75), (0.0, 0.0, 0.125), (0.25, 0.5, -0.5)),
        ("imu", pytest.approx(2.006554), (0.5, -0.25, 9.75), (0.0, 0.0, 0.125), None),
        ("fix", 1, 2.0, 1.5, 2.25, 0.0),
        ("ranges", 0, 2.0, (3, 5), (1.5, 2.5)),
    ]
    assert (feed.imu, feed.cricket_fixes, feed.cricket_ranges) == (2, 2, 1)
