"""The streaming truth join (runs/trace_stream.py, issue 13) against the whole-run computation it replaced,
done independently here with numpy over every sample at once (np.unwrap of the sorted truth heading, then
np.interp at each step): the same numbers bit for bit, however rows and truth interleave, while holding only
a handful of samples."""
from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.autopilot import StepRow
from groundstation.runs.trace_stream import TRUTH_KEYS, TraceStream, TruthJoin, attach_truth


def step(t: float) -> StepRow:
    return StepRow(t=t, phase=0, law="heading", mode="", est_x=0.1, est_y=0.2, est_theta=0.3, est_vx=0.4,
                   est_vy=0.5, est_omega=0.6, fx_cmd=0.7, fy_cmd=0.8, fx_applied=0.9, fy_applied=1.0,
                   rudder_pulse_us=1500.0, thrust_rpm=3000.0)


def truth_stream(seed: int, n: int = 2000, period: float = 0.02, t_start: float = 10.0):
    """Truth samples of a craft spinning at up to 9 rad/s: the heading, wrapped to (-pi, pi], jumps by 2 pi."""
    rng = np.random.default_rng(seed)
    t = t_start + period * np.arange(n) + rng.uniform(-0.003, 0.003, n)
    omega = 9.0 * np.sin(np.linspace(0, 7, n))
    theta = np.cumsum(omega) * period
    wrapped = (theta + math.pi) % (2 * math.pi) - math.pi
    cols = rng.normal(size=(n, 7))
    return [(float(t[i]), float(cols[i, 0]), float(cols[i, 1]), float(wrapped[i]), *map(float, cols[i, 2:]))
            for i in range(n)]


def oracle(rows, truth, t0):
    """The whole-run join, computed independently: sorted samples, np.unwrap over all, np.interp per step."""
    arr = np.array(sorted(truth), dtype=float)
    tt, cols = arr[:, 0], arr[:, 1:].copy()
    cols[:, 2] = np.unwrap(cols[:, 2])
    out = []
    for r in rows:
        tv = t0 + r.t
        if tt[0] <= tv <= tt[-1]:
            out.append([float(np.interp(tv, tt, cols[:, k])) for k in range(cols.shape[1])])
        else:
            out.append([math.nan] * cols.shape[1])
    return out


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_streamed_join_is_the_whole_run_join_bit_for_bit(seed):
    truth = truth_stream(seed)
    t0 = 10.05
    rng = np.random.default_rng(100 + seed)
    rows = [step(0.02 * (k + 1)) for k in range(2100)]     # the last ones run past the truth: NaN
    out = []
    join = TruthJoin(out.append)
    join.start(t0)
    # interleave as a run does: a truth sample arrives up to a few steps after its time
    i = j = 0
    held = []
    while i < len(rows) or j < len(truth):
        if j < len(truth) and (i >= len(rows) or truth[j][0] + rng.uniform(0, 0.06) < t0 + rows[i].t):
            join.truth(truth[j])
            j += 1
        else:
            join.step(rows[i])
            i += 1
        held.append(len(join._tt))
    join.finish()
    want = oracle(rows, truth, t0)
    assert len(out) == len(rows)
    assert [d["t"] for d in out] == [r.t for r in rows]
    for d, w in zip(out, want):
        assert all(same(d[k], v) for k, v in zip(TRUTH_KEYS, w)), (d["t"], [d[k] for k in TRUTH_KEYS], w)
    assert max(held) <= 10          # a few samples held, not the run's 2000
    assert math.isnan(out[-1]["x"]) and not math.isnan(out[100]["x"])
    # and the batch form the runs without a sink use gives the same rows
    batch = attach_truth(rows, truth, t0)
    assert all(same(a[k], b[k]) for a, b in zip(batch, out) for k in TRUTH_KEYS)


def test_rows_before_the_first_truth_sample_have_none():
    out = []
    join = TruthJoin(out.append)
    join.start(0.0)
    for k in range(5):
        join.step(step(0.02 * (k + 1)))
    join.truth((0.05, 1, 2, 0.1, 3, 4, 5, 6, 7))
    join.truth((0.07, 1, 2, 0.1, 3, 4, 5, 6, 7))
    join.finish()
    assert [math.isnan(d["x"]) for d in out] == [True, True, False, True, True]   # truth at 0.05..0.07 s


def test_a_stalled_truth_stream_does_not_hold_rows_forever():
    out = []
    join = TruthJoin(out.append, max_pending=50)
    join.start(0.0)
    join.truth((0.0, 0, 0, 0, 0, 0, 0, 0, 0))
    for k in range(200):
        join.step(step(0.02 * (k + 1)))
    assert len(out) == 150 and all(math.isnan(d["x"]) for d in out)
    join.finish()
    assert len(out) == 200


def test_truth_does_not_pile_up_while_the_control_loop_is_stopped():
    """The link is lost: the loop makes no rows while the simulator's truth channel still flows.  The join
    keeps a bounded tail of the truth, and a row after the gap still gets its interpolated truth."""
    from groundstation.runs.trace_stream import MAX_IDLE_TRUTH_SAMPLES

    out = []
    join = TruthJoin(out.append)
    join.start(0.0)
    join.step(step(0.02))
    held = []
    for k in range(3000):                                  # 60 s of truth, no row
        t = 0.02 * k
        join.truth((t, t, 2 * t, 0.1, 3, 4, 5, 6, 7))
        held.append(len(join._tt))
    assert max(held) <= MAX_IDLE_TRUTH_SAMPLES + 1
    join.step(step(59.5 + 0.007))                          # the loop is back
    join.truth((60.0, 60.0, 120.0, 0.1, 3, 4, 5, 6, 7))
    join.finish()
    assert len(out) == 2 and out[0]["x"] == pytest.approx(0.02)
    assert out[1]["x"] == pytest.approx(59.507) and out[1]["y"] == pytest.approx(2 * 59.507)


def test_no_truth_channel_emits_each_row_at_once(tmp_path):
    s = TraceStream(tmp_path / "trace.csv", keep_rows=False, expect_truth=False)
    s.start(0.0)
    s.step(step(0.02))
    assert s.count == 1
    s.close()
    lines = (tmp_path / "trace.csv").read_text().splitlines()
    assert len(lines) == 2 and lines[1].startswith("0.02,")


from hypothesis import given, settings, strategies as hst

from groundstation.runs.trace_stream import interp_between

_vals = hst.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=500, deadline=None)
@given(t0=hst.floats(-1e6, 1e6), span=hst.floats(1e-9, 1e3), frac=hst.floats(0.0, 1.0, exclude_max=True),
       v0=hst.lists(_vals, min_size=1, max_size=8), v1=hst.lists(_vals, min_size=8, max_size=8))
def test_interp_between_is_np_interp_bit_for_bit(t0, span, frac, v0, v1):
    t1 = t0 + span
    t = t0 + frac * span
    if not t0 <= t < t1:
        return
    v1 = v1[:len(v0)]
    got = interp_between(t, t0, t1, v0, v1)
    want = [float(np.interp(t, [t0, t1], [a, b])) for a, b in zip(v0, v1)]
    assert all(same(g, w) for g, w in zip(got, want)), (got, want)
