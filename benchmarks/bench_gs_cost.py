"""Ground-station cost per HIGHRES_IMU and per control step in lockstep, beside a naive yardstick (issue 16 goal 3:
both <= 0.2 ms p99).

One lockstep mission (real fidelity, default ``default``) is flown as ``hover-gs sim`` flies it (the tlog's
records and the trace included), with two timers on the ground station's side:

* per HIGHRES_IMU: the ground-station endpoint's receipt of the frame (the frame decode, the tlog write, the
  codec's hand-over, the INS step: everything the GS does for that frame, ``MavEndpoint._on_bytes``), also
  split into the samples that ran a delayed-fusion replay (a late Cricket fix makes the INS re-run the ~14
  samples since the fix's time; it now runs at the fix's own message, so no sample should) and those that
  did not; and per Cricket message (HOVER_CRICKET_FIX, HOVER_CRICKET_RANGES), the replays included;
* per control step: ``Autopilot._step`` (estimate, prediction when on, law, allocation, HOVER_ACTUATOR_CMD
  packed and written, the step published to the trace and the tlog's records), and the same less the
  listeners (``Autopilot._publish``: the trace row and the tlog's four records, off the control path).

Beside them in the same run, each right after the real call it is compared with (the same machine state), the
yardstick: per HIGHRES_IMU, pymavlink's decode of the same frame and two filterpy KalmanFilter predicts (a
2-state and a 6-state filter); per control step a law (eq. 2.16, zero velocity), one ``np.interp`` look-up in a
thrust-table row and a HOVER_ACTUATOR_CMD pack; and their sum, step plus the latest sample (the "naive GS
cycle" once measured at p50 109 µs, p99 165 µs).  Each figure is the time of one call, p50 and p99 over the run, on two clocks side
by side: the wall clock (``time.perf_counter``) and the thread's CPU time (``time.thread_time``), which leaves
out the time other processes held the CPU (on this shared 2-core machine the wall p99 is mostly theirs).

    python benchmarks/bench_gs_cost.py [--mission default] [--json]
"""
from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from groundstation import autopilot as autopilot_mod  # noqa: E402  (after the path: run from a checkout)
from groundstation.control.allocation import Allocator  # noqa: E402
from groundstation.control.laws import zero_velocity_2_16  # noqa: E402
from groundstation.control.state import VehicleParams  # noqa: E402
from groundstation.ins import fusion as fusion_mod  # noqa: E402
from groundstation.ins.kalman_filter_class import kalman_filter_class  # noqa: E402
from groundstation.mission import find_mission, load_mission  # noqa: E402
from groundstation.runs.lockstep import run_lockstep  # noqa: E402
from groundstation.telemetry.tlog import TlogWriter  # noqa: E402
from links import endpoint as endpoint_mod  # noqa: E402
from links.mavlink_dialect import dialect  # noqa: E402

GOAL_MS = 0.2
HIGHRES_IMU_ID = 105
_MOD = dialect()
CRICKET_IDS = frozenset({_MOD.MAVLINK_MSG_ID_HOVER_CRICKET_FIX, _MOD.MAVLINK_MSG_ID_HOVER_CRICKET_RANGES})


def _now() -> tuple[float, float]:
    """Both clocks at once: the wall clock (``time.perf_counter``) and this thread's CPU time
    (``time.thread_time``, which does not count the time the thread waited for the CPU)."""
    return time.perf_counter(), time.thread_time()


def _since(t0: tuple[float, float]) -> tuple[float, float]:
    """(wall, CPU) s since ``t0`` of :func:`_now`."""
    w, c = _now()
    return w - t0[0], c - t0[1]


def _msg_id(frame: bytes) -> int:
    return frame[7] | frame[8] << 8 | frame[9] << 16 if frame[0] == 0xFD else frame[5]


class Yardstick:
    """The naive ground station, run beside the real one on the same frames in the same process, each call
    right after the real call it is compared with (the same machine state, load and caches)."""

    def __init__(self, mission) -> None:
        self.mav = dialect().MAVLink(None, srcSystem=255, srcComponent=190)
        self.p = VehicleParams.from_vehicle(mission.vehicle)
        alloc = Allocator.from_vehicle(mission.vehicle, mission.vehicle_path)
        self.row = np.asarray(alloc.table[len(alloc.table) // 2], float)
        self.forces = np.asarray(alloc.forces, float)
        dt = 0.0065536
        KalmanFilter = kalman_filter_class()
        self.kf1 = KalmanFilter(dim_x=2, dim_z=1)
        self.kf1.F = np.array([[1.0, dt], [0.0, 1.0]])
        self.kf1.Q = np.diag([1e-6, 1e-9])
        self.kf2 = KalmanFilter(dim_x=6, dim_z=2)
        self.kf2.F = np.eye(6)
        self.kf2.F[0, 4] = self.kf2.F[1, 5] = self.kf2.F[2, 0] = self.kf2.F[3, 1] = dt
        self.kf2.Q = np.eye(6) * 1e-6
        self.msg = None
        self.seq = 0
        self.sample, self.step, self.cycle = [], [], []
        self._last_sample = (0.0, 0.0)

    def on_frame(self, frame: bytes) -> None:
        """pymavlink's decode of the HIGHRES_IMU frame and two filterpy predicts."""
        t0 = _now()
        self.msg = self.mav.decode(bytearray(frame))
        self.kf1.predict()
        self.kf2.predict()
        self._last_sample = _since(t0)
        self.sample.append(self._last_sample)

    def on_step(self) -> None:
        """A law (eq. 2.16), one np.interp in a thrust-table row, a HOVER_ACTUATOR_CMD pack."""
        msg = self.msg
        if msg is None:
            return
        p = self.p
        t0 = _now()
        fx, fy = zero_velocity_2_16(p.m * msg.xacc * 0.01, p.m * msg.yacc * 0.01, 0.0, p, 1.0, 2.5)
        rpm = float(np.interp(fx, self.forces, self.row))
        self.seq = (self.seq + 1) & 0xFFFF
        self.mav.hover_actuator_cmd_encode(int(msg.time_usec), 1, 1, self.seq, 1500.0, rpm, 1, 0).pack(self.mav)
        dt = _since(t0)
        self.step.append(dt)
        self.cycle.append((self._last_sample[0] + dt[0], self._last_sample[1] + dt[1]))


def fly(mission, tlog_path, yard: Yardstick) -> tuple[list, list, list, list, list, list]:
    """One lockstep run with the timers (and the yardstick beside each timed call); returns the IMU costs, the
    step costs, the step costs less the listeners (the trace and the tlog's records), all s, and per IMU cost
    whether that sample ran a delayed-fusion replay (a Cricket fix that arrived late: the INS re-runs the
    samples since the fix's time, ``fusion.DelayedFusionEstimator._replay``); and the same two for the Cricket
    messages (HOVER_CRICKET_FIX, HOVER_CRICKET_RANGES), where the replays run now."""
    imu_cost, step_cost, publish_cost, replayed = [], [], [], []
    cricket_cost, cricket_replayed = [], []
    on_bytes = endpoint_mod.MavEndpoint._on_bytes
    step = autopilot_mod.Autopilot._step
    publish = getattr(autopilot_mod.Autopilot, "_publish", None)   # None: a tree before telemetry subscribed
    replay = fusion_mod.DelayedFusionEstimator._replay
    replays = [0]

    def counted_replay(self):
        replays[0] += 1
        return replay(self)

    def timed_on_bytes(self, data):
        if self.name != "gs" or len(data) < 10 or _msg_id(data) != HIGHRES_IMU_ID:
            if self.name != "gs" or len(data) < 10 or _msg_id(data) not in CRICKET_IDS:
                return on_bytes(self, data)
            r0 = replays[0]
            t0 = _now()
            on_bytes(self, data)
            cricket_cost.append(_since(t0))
            cricket_replayed.append(replays[0] != r0)
            return
        r0 = replays[0]
        t0 = _now()
        on_bytes(self, data)
        imu_cost.append(_since(t0))
        replayed.append(replays[0] != r0)
        yard.on_frame(data)

    def timed_step(self):
        t0 = _now()
        step(self)
        step_cost.append(_since(t0))
        yard.on_step()

    def timed_publish(self, s):
        t0 = _now()
        publish(self, s)
        publish_cost.append(_since(t0))

    endpoint_mod.MavEndpoint._on_bytes = timed_on_bytes
    fusion_mod.DelayedFusionEstimator._replay = counted_replay
    autopilot_mod.Autopilot._step = timed_step
    if publish is not None:
        autopilot_mod.Autopilot._publish = timed_publish
    tlog = TlogWriter(tlog_path)     # as hover-gs sim writes it
    try:
        run_lockstep(mission, delay_compensation=bool(mission.control.get("delay_compensation", False)),
                     link_profile=mission.link_profile, on_raw=lambda t, buf, link=0: tlog.write(t, buf, link))
    finally:
        tlog.close()
        endpoint_mod.MavEndpoint._on_bytes = on_bytes
        fusion_mod.DelayedFusionEstimator._replay = replay
        autopilot_mod.Autopilot._step = step
        if publish is not None:
            autopilot_mod.Autopilot._publish = publish
    # every step published once (a supervisor's safe-hold step publishes nothing: it has no law step)
    control = [(s[0] - p[0], s[1] - p[1]) for s, p in zip(step_cost, publish_cost)] if len(publish_cost) == len(step_cost) else []
    return imu_cost, step_cost, control, replayed, cricket_cost, cricket_replayed


def pct(v: list, q: float) -> float:
    return float(np.percentile(np.asarray(v, float) * 1e6, q)) if v else float("nan")


TIMERS = ("wall", "cpu")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="default")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    mission = load_mission(find_mission(a.mission))
    mission = dataclasses.replace(mission, fidelity="real")
    gc.collect()
    yard = Yardstick(mission)
    with tempfile.TemporaryDirectory(prefix="bench-gs-cost-") as tmp:
        imu, steps, control, replayed, cricket, cricket_replayed = fly(mission, Path(tmp) / "telemetry.tlog", yard)
    y_sample, y_step, y_cycle = yard.sample, yard.step, yard.cycle
    rows = [("GS per HIGHRES_IMU (decode -> INS)", imu),
            ("  of which samples without a replay", [c for c, r in zip(imu, replayed) if not r]),
            ("  of which samples with a delayed-fusion replay", [c for c, r in zip(imu, replayed) if r]),
            ("GS per Cricket message (decode -> INS, replays included)", cricket),
            ("  of which messages that ran a delayed-fusion replay", [c for c, r in zip(cricket, cricket_replayed) if r]),
            ("GS per control step (estimate -> command + trace, tlog)", steps),
            ("GS per control step less its listeners (trace, tlog)", control),
            ("yardstick per sample (parse + 2 predicts)", y_sample),
            ("yardstick per step (law + look-up + pack)", y_step),
            ("yardstick cycle (parse + 2 predicts + law + look-up + pack)", y_cycle)]
    rows = [(name, v) for name, v in rows if v]
    out = {name: {"n": len(v), **{f"{k}_{tm}": pct([c[i] for c in v], q) for i, tm in enumerate(TIMERS)
                                  for k, q in (("p50_us", 50), ("p99_us", 99))}}
           for name, v in rows}
    if a.json:
        print(json.dumps(out))
        return
    print(f"ground-station cost in lockstep, mission {a.mission} (real fidelity), goal p99 <= {GOAL_MS * 1e3:.0f} µs;")
    print("each call timed on the wall clock and on the thread's CPU time (which leaves out the time other")
    print("processes held the CPU: on a loaded machine the wall p99 is theirs)")
    print(f"{'':62s} {'n':>6s} {'wall p50':>9s} {'wall p99':>9s} {'cpu p50':>8s} {'cpu p99':>8s} {'cpu p99/goal':>13s}")
    for name, v in rows:
        r = out[name]
        print(f"{name:62s} {r['n']:6d} {r['p50_us_wall']:9.1f} {r['p99_us_wall']:9.1f} {r['p50_us_cpu']:8.1f} "
              f"{r['p99_us_cpu']:8.1f} {r['p99_us_cpu'] / (GOAL_MS * 1e3):13.2f}")
    # the budget view (issue 16 goal 1): CPU per simulated second, means (the sum over the run / its duration)
    dur = float(mission.duration)
    gs = (sum(c[1] for c in imu) + sum(c[1] for c in cricket) + sum(c[1] for c in steps)) / dur
    ys = (sum(c[1] for c in y_sample) + sum(c[1] for c in y_step)) / dur
    print(f"CPU per simulated second: the GS {gs * 1e3:.1f} ms (HIGHRES_IMU, Cricket messages, control steps), "
          f"the yardstick {ys * 1e3:.1f} ms; 50x real time leaves 20 ms for all of it (world, agent, link, GS)")
    cyc = out[rows[-1][0]]
    for name, v in rows[:-3]:
        r = out[name]
        name = name.strip()
        print(f"{name}: CPU p50 {r['p50_us_cpu'] / cyc['p50_us_cpu']:.2f}x, p99 {r['p99_us_cpu'] / cyc['p99_us_cpu']:.2f}x "
              f"the yardstick cycle")


if __name__ == "__main__":
    main()
