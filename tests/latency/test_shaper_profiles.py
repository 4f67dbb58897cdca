"""Through the real link shaper (links.shaper) with Table 5.1 profiles: each probe's measured uplink and
downlink delay equals the delay the shaper injected for that probe, and the table's statistics match the
profile's within sampling error."""
import math

import numpy as np
import pytest

from links.clock import VirtualClock, WallClock
from links.profiles import get_profile
from links.shaper import shapers_for

from groundstation.latency.measure import measure
from helpers import gs_and_responder, reply_records, shaper_record_for_probe, shaper_record_for_reply


def _within_sampling_error(measured, profile_stats, n, rho, k=4.0):
    """|mean - µ| and |std - σ| within k standard errors, with n reduced to the effective sample size of a
    process with lag-one correlation rho (AR(1): n (1 - rho) / (1 + rho))."""
    n_eff = n * (1 - rho) / (1 + rho)
    se_mean = profile_stats.std / math.sqrt(n_eff)
    se_std = profile_stats.std / math.sqrt(2 * n_eff) * 1.5  # Beta kurtosis a little above normal
    assert abs(measured.mean - profile_stats.mean) <= k * se_mean, (measured, profile_stats, se_mean)
    assert abs(measured.std - profile_stats.std) <= k * se_std, (measured, profile_stats, se_std)


@pytest.mark.parametrize("profile_name", ["f2m-linksys-41k", "f2m-f2m-22k"])
def test_lockstep_per_probe_and_statistics(profile_name):
    prof = get_profile(profile_name)
    clock = VirtualClock(start=10.0)
    up, down = shapers_for(prof, seed=7)
    gs, resp = gs_and_responder(clock, up=up, down=down, imu_decimation=4)
    rate_hz = 2.0
    m = measure(gs, clock, count=300, rate_hz=rate_hz, clock_mode="shared")
    assert m.lost == 0 and len(m.exchanges) == 300
    replies = reply_records(down)
    for ex in m.exchanges:
        t_send, _, nbytes = m.probe.send_log[ex.seq]
        rec_up = shaper_record_for_probe(up, t_send, nbytes, tol=1e-9)
        rec_down = shaper_record_for_reply(replies, ex.seq)
        assert abs(ex.uplink_s() - rec_up.delay) <= 0.5e-3
        assert abs(ex.downlink_s() - rec_down.delay) <= 0.5e-3
        assert abs(ex.uplink_s() - rec_up.delay) <= 2e-6  # lockstep: exact to the µs fields
        assert abs(ex.downlink_s() - rec_down.delay) <= 2e-6
    t = m.table()
    rho_up = math.exp(-1.0 / rate_hz / prof.up.corr_time_s)
    _within_sampling_error(t.uplink, prof.up.delay, 300, rho_up)
    _within_sampling_error(t.downlink, prof.down.delay, 300, rho_up)
    assert prof.up.delay.min - 1e-6 <= t.uplink.min and t.uplink.max <= prof.up.delay.max + 1e-6
    assert t.round_trip.mean == pytest.approx(t.uplink.mean + t.downlink.mean, abs=1e-3)


def test_thesis_simulator_chains_are_measured_exactly():
    """thesis-sim: constant 2 × 20 ms uplink and 6 × 6 ms downlink (§6.1.1)."""
    clock = VirtualClock()
    up, down = shapers_for("thesis-sim", seed=0)
    gs, resp = gs_and_responder(clock, up=up, down=down, imu_decimation=0)
    t = measure(gs, clock, count=20, rate_hz=5.0).table()
    assert (t.uplink.mean, t.uplink.std) == pytest.approx((40.0, 0.0), abs=2e-3)
    assert (t.downlink.mean, t.downlink.std) == pytest.approx((36.0, 0.0), abs=2e-3)
    assert "shared" in t.clock


def _record_delivery_times(shaper, clock) -> dict:
    """id(shaper record) -> the clock's time when that write's delivery event actually ran."""
    fired: dict[int, float] = {}
    send = shaper.send

    def timed_send(clk, data, deliver):
        box = []

        def delivered(chunk):
            fired[id(box[0])] = clock.now()
            deliver(chunk)

        rec = send(clk, data, delivered)
        box.append(rec)
        return rec

    shaper.send = timed_send
    return fired


def test_realtime_through_the_shaper():
    """WallClock, real time: each measured delay is the injected one plus the lateness of the event that
    delivered it, as the clock ran it — never less, and nothing else beyond the few microseconds between that
    event and the endpoint's timestamp (the median; a loaded machine may preempt in between once in a while).
    How late the loop wakes is the machine's business, not asserted here."""
    clock = WallClock()
    up, down = shapers_for("f2m-linksys-22k", seed=3)
    fired_up, fired_down = _record_delivery_times(up, clock), _record_delivery_times(down, clock)
    gs, resp = gs_and_responder(clock, up=up, down=down, imu_decimation=1)
    m = measure(gs, clock, count=30, rate_hz=10.0, clock_mode="auto")
    assert len(m.exchanges) == 30
    assert m.estimator.shared
    rest = []
    replies = reply_records(down)
    for ex in m.exchanges:
        t_send, _, nbytes = m.probe.send_log[ex.seq]
        rec_up = shaper_record_for_probe(up, t_send, nbytes, 0.0, m.probe.sent_frames[ex.seq])
        rec_down = shaper_record_for_reply(replies, ex.seq)
        for measured, rec, fired in ((ex.uplink_s(), rec_up, fired_up), (ex.downlink_s(), rec_down, fired_down)):
            injected = rec.t_deliver - rec.t_send
            lateness = fired[id(rec)] - rec.t_deliver
            assert lateness >= 0.0                      # the wall clock never runs an event early
            rest.append(measured - injected - lateness)
    rest = np.array(rest)
    assert rest.min() >= -2e-6                       # nothing arrives before its delivery event ran (µs fields)
    assert np.median(rest) <= 0.2e-3
