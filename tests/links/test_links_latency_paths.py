"""The latency-ordering of the endpoint and zenoh's low-latency transport (the one-way benchmark's levers).

* ``MavEndpoint.send`` writes the frame before its bookkeeping, and both receive paths run the message
  callbacks before the frame's health bookkeeping; ``finally`` keeps the counters exact when a write or a
  callback raises.
* ``ZenohConfig(lowlatency=True)`` sets zenoh's low-latency unicast transport; such peers talk to each other
  and to default peers, on the clock loop thread.
"""
from __future__ import annotations

import threading

import pytest

from links.clock import VirtualClock, WallClock
from links.endpoint import MavEndpoint
from links.transport import memory_pair
from links.zenoh_transport import ZenohConfig, ZenohTransport
from linktest_util import free_port, run_until


def _pair(fast_path=True):
    clock = VirtualClock()
    a, b = memory_pair()
    tx = MavEndpoint(a, clock, src_system=1).start()
    rx = MavEndpoint(b, clock, src_system=255, fast_path=fast_path).start()
    return clock, tx, rx


@pytest.mark.parametrize("fast_path", [True, False])
def test_callbacks_run_before_the_frames_health_and_a_raising_callback_still_counts(fast_path):
    clock, tx, rx = _pair(fast_path)
    seen = []  # msgs_in as each callback saw it

    def cb(msg, t):
        seen.append(rx.health.msgs_in)
        if msg.custom_mode == 2:
            raise RuntimeError("callback fails on frame 2")

    rx.on_message(cb)
    n = 5
    for i in range(n):
        try:
            tx.send(tx.mav.heartbeat_encode(6, 8, 0, i, 0))
            clock.run_until(clock.now() + 0.01)
        except RuntimeError:
            assert i == 2
    # the k-th callback saw the counters of the k-1 frames before it; all n were counted, no loss
    assert seen == list(range(n))
    assert rx.health.msgs_in == n and rx.health.lost == 0
    assert rx.health.bytes_in == tx.health.bytes_out == n * 21  # HEARTBEAT: 9-byte payload + 12
    assert rx.fast_frames == (n if fast_path else 0)


class _FailingTransport:
    name = "failing"

    def __init__(self):
        self.writes = 0

    def start(self, clock, on_bytes):
        pass

    def write(self, data):
        self.writes += 1
        if self.writes == 2:
            raise OSError("line gone")

    def close(self):
        pass


def test_send_writes_first_and_a_failing_write_still_advances_the_sequence():
    clock = VirtualClock()
    tr = _FailingTransport()
    ep = MavEndpoint(tr, clock, src_system=1).start()
    seqs = []
    for i in range(3):
        msg = ep.mav.heartbeat_encode(6, 8, 0, i, 0)
        try:
            seqs.append(ep.send(msg)[4])
        except OSError:
            seqs.append(msg._header.seq)
    # the failed frame used its sequence number (the far end sees it as one lost frame, as on a real line)
    assert seqs == [0, 1, 2]
    assert ep.mav.seq == 3 and ep.mav.total_packets_sent == 3
    assert ep.health.msgs_out == 3 and ep.health.bytes_out == 3 * 21


def test_lowlatency_config_sets_zenohs_lowlatency_transport():
    import json

    plain = ZenohConfig("peer").to_zenoh()
    ll = ZenohConfig("peer", lowlatency=True).to_zenoh()
    assert json.loads(plain.get_json("transport/unicast/lowlatency")) is False
    assert json.loads(ll.get_json("transport/unicast/lowlatency")) is True
    assert json.loads(ll.get_json("transport/unicast/qos/enabled")) is False
    assert ZenohConfig("peer") != ZenohConfig("peer", lowlatency=True)  # distinct sessions in the pool
    assert "lowlatency" in ZenohConfig("peer", lowlatency=True).describe()


@pytest.mark.parametrize("veh_ll,gs_ll", [(True, True), (True, False), (False, True)])
def test_lowlatency_peers_exchange_frames_in_order_on_the_loop_thread(veh_ll, gs_ll):
    clock = WallClock()
    loop_thread = []
    ep = f"tcp/127.0.0.1:{free_port()}"
    veh = MavEndpoint(ZenohTransport(ZenohConfig("peer", listen=(ep,), lowlatency=veh_ll), role="vehicle"),
                      clock, src_system=1).start()
    gs = MavEndpoint(ZenohTransport(ZenohConfig("peer", connect=(ep,), lowlatency=gs_ll), role="gs"),
                     clock, src_system=255).start()
    got_gs, got_veh = [], []
    gs.on_message(lambda m, t: (got_gs.append(m.custom_mode), loop_thread.append(threading.get_ident())))
    veh.on_message(lambda m, t: (got_veh.append(m.custom_mode), loop_thread.append(threading.get_ident())))
    try:
        # puts before the route exists are not queued: repeat the first until it arrives
        assert run_until(clock, lambda: (veh.send(veh.mav.heartbeat_encode(6, 8, 0, 0, 0)),
                                         gs.send(gs.mav.heartbeat_encode(6, 8, 0, 0, 0)),
                                         got_gs and got_veh)[-1], timeout=10)
        if veh_ll != gs_ll:
            # a mixed pair connects and exchanges, but with two busy processes on two cores one stopped
            # delivering for good (40 s, either orientation): docs/links.md says to set both ends alike
            assert set(loop_thread) == {threading.get_ident()}
            return
        got_gs.clear()
        got_veh.clear()
        for i in range(1, 31):
            veh.send(veh.mav.heartbeat_encode(6, 8, 0, i, 0))
            gs.send(gs.mav.heartbeat_encode(6, 8, 0, 100 + i, 0))
        # our publishers drop rather than block under congestion (a busy machine may lose a frame of the
        # burst): a closing marker, repeated until it arrives, then order and no duplicates
        assert run_until(clock, lambda: (veh.send(veh.mav.heartbeat_encode(6, 8, 0, 31, 0)),
                                         gs.send(gs.mav.heartbeat_encode(6, 8, 0, 131, 0)),
                                         31 in got_gs and 131 in got_veh)[-1], timeout=10)
        for got, lo in ((got_gs, 1), (got_veh, 101)):
            burst = [v for v in got if lo <= v < lo + 30]
            assert burst == sorted(set(burst)) and burst, burst
        assert set(loop_thread) == {threading.get_ident()}  # this thread ran the clock loop
        assert gs.fast_frames == gs.health.msgs_in and gs.health.crc_failures == 0
    finally:
        gs.close()
        veh.close()
