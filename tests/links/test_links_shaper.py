"""The link shaper: Table 5.1 statistics, order, pacing, stalls, corruption, rate dependence, determinism."""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest

from links.clock import VirtualClock, WallClock
from links.profiles import PROFILES, TABLE_5_1, DelayStats, DirectionParams, LinkProfile, get_profile, quantile_table
from links.shaper import LinkShaper, ShapedTransport, shapers_for
from links.transport import memory_pair

TABLE_PROFILES = ["f2m-linksys-41k", "f2m-f2m-41k", "f2m-linksys-22k", "f2m-f2m-22k", "f2m-linksys-16k2"]


def drive(shaper: LinkShaper, duration: float, rate_hz: float, nbytes: int, clock: VirtualClock | None = None):
    """Write ``nbytes`` every 1/rate_hz s for ``duration`` s; return (sent sequence numbers, delivered ones)."""
    clock = clock or VirtualClock()
    delivered: list[tuple[float, int]] = []
    counter = [0]

    def write() -> None:
        i = counter[0]
        counter[0] += 1
        payload = i.to_bytes(4, "big") + bytes(nbytes - 4)
        shaper.send(clock, payload, lambda d: delivered.append((clock.now(), int.from_bytes(d[:4], "big"))))

    timer = clock.call_every(1.0 / rate_hz, write)
    clock.run_until(duration)
    timer.cancel()
    clock.run_until(duration + 2.0)  # let the tail arrive
    return counter[0], delivered


def test_every_table_row_is_a_profile():
    for name in TABLE_PROFILES:
        prof = get_profile(name)
        assert prof.source.startswith("Kulis 2006, Table 5.1")
        assert prof.round_trip is not None


@pytest.mark.parametrize("name", TABLE_PROFILES)
def test_quantile_table_has_the_table_moments(name):
    """The Beta fitted to each Table 5.1 row has exactly its mean and std and stays inside its min/max."""
    prof = get_profile(name)
    for stats in (prof.up.delay, prof.down.delay):
        q = quantile_table(stats)
        assert q[0] == pytest.approx(stats.min, abs=1e-9) and q[-1] == pytest.approx(stats.max, abs=1e-9)
        u = np.linspace(0, 1, len(q))
        mean = np.trapezoid(q, u)
        std = math.sqrt(np.trapezoid((q - mean) ** 2, u))
        assert mean == pytest.approx(stats.mean, rel=2e-3)
        assert std == pytest.approx(stats.std, rel=1e-2)


@pytest.mark.parametrize("name", TABLE_PROFILES)
@pytest.mark.parametrize("direction", ["up", "down"])
def test_shaped_delays_match_table_5_1(name, direction):
    """On a VirtualClock, a 50 Hz stream through a Table 5.1 profile reproduces the row within sampling error."""
    prof = get_profile(name)
    stats = getattr(prof, direction).delay
    shaper = LinkShaper(prof, direction=direction, seed=7)
    duration = 400.0
    n_sent, delivered = drive(shaper, duration, rate_hz=50.0, nbytes=30)
    assert len(delivered) == n_sent
    d = shaper.delays() * 1000.0
    # the delay process is correlated over corr_time_s: about duration / (2 tau) independent samples
    n_eff = duration / (2 * getattr(prof, direction).corr_time_s)
    se = stats.std / math.sqrt(n_eff)
    assert abs(d.mean() - stats.mean) < 4 * se, (d.mean(), stats.mean, se)
    assert d.std() == pytest.approx(stats.std, rel=0.08)
    assert d.min() >= stats.min - 1e-9 and d.max() <= stats.max + 1e-6
    # the observed range reaches well into the tails of the row
    assert d.min() < stats.mean - 1.5 * stats.std and d.max() > stats.mean + 2.0 * stats.std


def test_order_preserved_on_a_fast_stream():
    """An IMU-rate stream (6.5536 ms) with std ~15 ms delays: every write arrives, in order."""
    shaper = LinkShaper("f2m-linksys-41k", direction="up", seed=1)
    n_sent, delivered = drive(shaper, 60.0, rate_hz=1 / 0.0065536, nbytes=40)
    seqs = [s for _, s in delivered]
    times = [t for t, _ in delivered]
    assert seqs == list(range(n_sent))
    assert all(b >= a for a, b in zip(times, times[1:]))
    # the FIFO clamp barely moves the distribution: delivered delays stay at the row's mean
    d = shaper.delays() * 1000.0
    drawn = np.array([r.delay_drawn for r in shaper.log]) * 1000.0
    assert d.mean() - drawn.mean() < 0.5


def test_log_records_each_write():
    clock = VirtualClock()
    shaper = LinkShaper("thesis-sim", direction="down", seed=0)
    got = []
    clock.call_at(0.010, shaper.send, clock, b"abc", got.append)
    clock.run_until(1.0)
    (t_send, t_deliver, nbytes), = [(r[0], r[1], r[2]) for r in shaper.log]
    assert (t_send, nbytes) == (0.010, 3)
    assert t_deliver == pytest.approx(0.010 + 0.036)
    assert shaper.log[0].data == b"abc" and got == [b"abc"]


def test_thesis_simulator_delay_chains():
    """Downlink 6 x 6 ms, uplink 2 x 20 ms (§6.1.1, Figs. 6.3-6.4)."""
    up, down = shapers_for("thesis-sim", seed=0)
    for shaper, expected in ((up, 0.040), (down, 0.036)):
        drive(shaper, 5.0, 100.0, 20)
        assert np.allclose(shaper.delays(), expected)


def test_none_profile_delivers_at_once():
    shaper = LinkShaper("none", seed=0)
    drive(shaper, 1.0, 100.0, 20)
    assert np.all(shaper.delays() == 0.0)


def test_serial_baud_pacing():
    """115.2 kbps 8N1: a burst of ten 100-byte frames clears the line 10 * 100 * 10 / 115200 s later."""
    clock = VirtualClock()
    shaper = LinkShaper("serial-115k2", direction="down", seed=0)
    got = []
    for i in range(10):
        shaper.send(clock, bytes([i]) * 100, lambda d: got.append((clock.now(), d[0])))
    clock.run_until(1.0)
    assert [g[1] for g in got] == list(range(10))
    byte_time = 10 / 115200
    for k, (t, _) in enumerate(got):
        assert t == pytest.approx((k + 1) * 100 * byte_time)


def test_baud_override_paces_a_bluetooth_profile():
    """baud= adds line pacing (e.g. the 41 kbps the Bluetooth link carried) to any profile."""
    clock = VirtualClock()
    shaper = LinkShaper("thesis-sim", direction="down", baud=41000, seed=0)
    got = []
    for _ in range(50):
        shaper.send(clock, bytes(100), lambda d: got.append(clock.now()))
    clock.run_until(5.0)
    # 50 * 100 bytes * 10 bits at 41 kbps = 1.22 s: pacing, not the 36 ms chain, sets the last arrival
    assert got[-1] == pytest.approx(50 * 100 * 10 / 41000)
    assert got[0] == pytest.approx(0.036)


def test_rfcomm_stalls_then_bursts_without_loss():
    prof = get_profile("rfcomm-stalls")
    assert prof.reliable and prof.down.bit_error_rate == 0 and prof.down.drop_prob == 0
    shaper = LinkShaper(prof, direction="down", seed=3)
    n_sent, delivered = drive(shaper, 120.0, 100.0, 30)
    assert [s for _, s in delivered] == list(range(n_sent))
    stalled = [r for r in shaper.log if r.stalled > 0]
    assert shaper.stalls >= 10 and stalled
    # a burst: after a stall several writes are delivered at the same instant
    times = np.array([t for t, _ in delivered])
    assert np.max(np.unique(times, return_counts=True)[1]) >= 5
    assert max(r.stalled for r in shaper.log) <= prof.down.stall_max_ms / 1000.0 + 1e-9


def test_bluetooth_profiles_never_corrupt_and_raw_serial_does():
    for name in TABLE_PROFILES + ["thesis-sim", "serial-115k2", "rfcomm-stalls", "f2m-linksys"]:
        assert get_profile(name).up.bit_error_rate == 0 and get_profile(name).down.bit_error_rate == 0
    prof = replace(get_profile("serial-raw-115k2"))
    prof = replace(prof, down=replace(prof.down, bit_error_rate=1e-3))
    clock = VirtualClock()
    shaper = LinkShaper(prof, direction="down", seed=5)
    payload = bytes(range(256)) * 4
    got = []
    for _ in range(50):
        shaper.send(clock, payload, got.append)
    clock.run_until(10.0)
    changed = sum(sum(a != b for a, b in zip(g, payload)) for g in got)
    assert changed == shaper.corrupted_bytes > 0
    assert all(len(g) == len(payload) for g in got)


def test_rate_dependent_profile_follows_the_downlink_rate():
    """Fig. 5.4: at a measured 22 kbps downlink both directions take the 2.9/22.0 row's means, at 41 the 41 row's."""
    for kbps in (22.0, 41.0):
        up_row, down_row, _ = TABLE_5_1[("f2m-linksys", kbps)]
        clock = VirtualClock()
        up, down = shapers_for("f2m-linksys", seed=11)
        nbytes = 40
        clock.call_every(nbytes * 10 / (kbps * 1000), lambda: down.send(clock, bytes(nbytes), lambda d: None))
        clock.call_every(0.02, lambda: up.send(clock, bytes(6), lambda d: None), start=0.001)
        clock.run_until(300.0)
        du = np.array([r.delay for r in up.log if r.t_send > 5]) * 1000
        dd = np.array([r.delay for r in down.log if r.t_send > 5]) * 1000
        assert down.meter.kbps(clock.now()) == pytest.approx(kbps, rel=0.03)
        assert du.mean() == pytest.approx(up_row.mean, abs=2.0)
        assert dd.mean() == pytest.approx(down_row.mean, abs=1.5)


def test_fixed_rate_profile_interpolates():
    p = get_profile("f2m-linksys@31.5")
    lo, hi = TABLE_5_1[("f2m-linksys", 22.0)], TABLE_5_1[("f2m-linksys", 41.0)]
    assert p.down.delay.mean == pytest.approx((lo[1].mean + hi[1].mean) / 2)
    assert p.up.delay.max == pytest.approx((lo[0].max + hi[0].max) / 2)
    # flat outside the measured range (the thesis measured nothing beyond it)
    assert get_profile("f2m-linksys@80").down.delay == hi[1]
    assert get_profile("f2m-linksys@5").down.delay == TABLE_5_1[("f2m-linksys", 16.2)][1]


def test_same_seed_same_delays_other_seed_others():
    a = LinkShaper("f2m-f2m-22k", seed=42)
    b = LinkShaper("f2m-f2m-22k", seed=42)
    c = LinkShaper("f2m-f2m-22k", seed=43)
    for s in (a, b, c):
        drive(s, 5.0, 50.0, 20)
    assert np.array_equal(a.delays(), b.delays())
    assert not np.array_equal(a.delays(), c.delays())
    g = LinkShaper("f2m-f2m-22k", rng=np.random.default_rng(42))
    drive(g, 5.0, 50.0, 20)
    assert np.array_equal(g.delays(), a.delays())


def test_drop_probability_for_datagram_links():
    prof = LinkProfile("lossy", "test", up=DirectionParams(), down=DirectionParams(drop_prob=0.1), reliable=False)
    shaper = LinkShaper(prof, direction="down", seed=2)
    n_sent, delivered = drive(shaper, 100.0, 100.0, 10)
    assert shaper.dropped == n_sent - len(delivered)
    assert shaper.dropped / n_sent == pytest.approx(0.1, abs=0.02)


def test_memory_pair_with_shapers_in_lockstep():
    clock = VirtualClock()
    up, down = shapers_for("f2m-linksys-22k", seed=0)
    gs, veh = memory_pair(shaper_ab=up, shaper_ba=down)
    got_gs, got_veh = [], []
    gs.start(clock, lambda d: got_gs.append((clock.now(), d)))
    veh.start(clock, lambda d: got_veh.append((clock.now(), d)))
    clock.call_at(0.0, gs.write, b"cmd")
    clock.call_at(0.0, veh.write, b"imu")
    clock.run_until(1.0)
    assert got_veh[0][0] == pytest.approx(up.log[0].t_deliver) and got_veh[0][1] == b"cmd"
    assert got_gs[0][0] == pytest.approx(down.log[0].t_deliver) and got_gs[0][1] == b"imu"


def test_shaped_transport_on_the_wall_clock():
    """In real time the shaper runs on the WallClock loop and the deliveries keep to its log: thesis-sim's fixed
    40 ms up and 36 ms down from the write, each delivered no sooner than its logged instant and within the run
    (how much later depends on the machine's load: not asserted)."""
    clock = WallClock()
    a, b = memory_pair()
    up, down = shapers_for("thesis-sim", seed=0)
    shaped = ShapedTransport(a, out_shaper=up, in_shaper=down)
    got_b, got_a = [], []
    shaped.start(clock, lambda d: got_a.append((time.monotonic(), d)))
    b.start(clock, lambda d: got_b.append((time.monotonic(), d)))
    t0 = clock.now()
    clock.call_at(t0, shaped.write, b"up")
    clock.call_at(t0, b.write, b"down")
    clock.run_until(t0 + 0.15)
    assert got_b[0][1] == b"up" and got_a[0][1] == b"down"
    assert up.log[0].t_deliver - up.log[0].t_send == pytest.approx(0.040, abs=1e-9)
    assert down.log[0].t_deliver - down.log[0].t_send == pytest.approx(0.036, abs=1e-9)
    assert up.log[0].t_send >= t0 and down.log[0].t_send >= t0
    assert got_b[0][0] >= up.log[0].t_deliver and got_a[0][0] >= down.log[0].t_deliver


def test_builtin_profiles_and_unknown_profile():
    for name in ("none", "thesis-sim", "serial-115k2", "serial-raw-115k2", "f2m-linksys", "f2m-f2m",
                 "rfcomm-stalls"):
        assert name in PROFILES
    with pytest.raises(KeyError, match="unknown link profile 'nope'"):
        get_profile("nope")
    with pytest.raises(ValueError):
        DelayStats(10, 20, 0, 30)  # std impossible on that range


def test_shaped_udp_link_in_real_time_matches_the_log():
    """A Table 5.1 profile on a real UDP link in real time: each frame arrives in order and no sooner than the
    delay the shaper logged for it."""
    import socket as _socket

    from links.urls import open_endpoint
    from linktest_util import free_port, run_until

    clock = WallClock()
    port = free_port(_socket.SOCK_DGRAM)
    veh = open_endpoint(f"udpin:127.0.0.1:{port}", clock, role="vehicle", src_system=1)
    gs = open_endpoint(f"udpout:127.0.0.1:{port}?profile=f2m-linksys-22k&seed=5", clock, role="gs", src_system=255)
    up = gs.transport.out_shaper
    got = {}
    veh.on_message(lambda m, t: got.setdefault(m.custom_mode, time.monotonic()))
    sent = {}

    def send(i):
        sent[i] = time.monotonic()
        gs.send(gs.mav.heartbeat_encode(6, 8, 0, i, 0))

    t0 = clock.now()
    for i in range(40):
        clock.call_at(t0 + 0.025 * i, send, i)
    try:
        assert run_until(clock, lambda: len(got) == 40, timeout=10)
    finally:
        gs.close()
        veh.close()
    recs = list(up.log)
    assert len(recs) == 40
    # What the code guarantees, however busy the machine (issue 13): the shaper's delays are the uplink row's,
    # in [min, max]; frames arrive in the order sent (delivery times never decrease); and none arrives before
    # the time the shaper logged for it (the wall clock's loop and the receiver read the same monotonic clock,
    # and a timer never fires early).  How late after it is the machine's business, not asserted.
    for rec in recs:
        assert 0.022 - 1e-6 <= rec.t_deliver - rec.t_send <= 0.090 + 1e-6  # the uplink row's [min, max]
    assert [r.t_deliver for r in recs] == sorted(r.t_deliver for r in recs)
    assert sorted(got, key=got.get) == list(range(40))
    for i, rec in enumerate(recs):
        assert sent[i] <= rec.t_send
        assert got[i] >= rec.t_deliver
        assert got[i] - sent[i] >= rec.t_deliver - rec.t_send   # the measured one-way delay covers the logged one
    assert len({round(r.t_deliver - r.t_send, 4) for r in recs}) > 10   # the delays do vary (Table 5.1 jitter)
