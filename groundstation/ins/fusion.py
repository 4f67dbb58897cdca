"""Fusing late measurements at the time they were taken (a fusion time horizon, as PX4's EKF2 and
robot_localization's lagged-data mode do).

The IMU stream drives everything: each sample, stamped on the vehicle clock, steps the estimator's
*chain* (mechanization plus filters).  The last ``history_s`` seconds of samples are kept with a
snapshot of the chain taken right after each step.  A measurement stamped ``t_meas`` belongs to the
first sample with ``t_k >= t_meas``; if that sample has already been processed, the chain is
restored to its snapshot there, the measurement (and every later one already in the window) is fused
at its own sample, and the stored samples are replayed up to the present.  The replay runs as soon as the
message with the late measurement is in (``on_cricket_fix``, ``on_cricket_ranges``), so it fills the gap
before the next IMU sample instead of holding that sample up; the measurements of one message share it.

Whether a measurement arrives at once or 260 ms late, it is fused at the same sample with the same
chain state, so the estimate afterwards is the same (``tests/ins/test_delayed_fusion.py``).
"""
from __future__ import annotations

import bisect
import math
from typing import Protocol

from ..errors import UserError
from .config import Geometry, merged_config
from .equations import extrapolate, gyro_model_inverse_step
from .estimate import NavEstimate
from .windowed_fix import WindowedMultilateration


class Chain(Protocol):
    """Mechanization + filters.  ``step`` advances one IMU sample (dt None on the first one)."""

    def step(self, t: float, dt: float | None, ax: float, ay: float, gz: float, saturated: bool,
             mag: tuple | None) -> None: ...
    def fuse(self, meas: tuple, poses: tuple | None) -> None: ...
    def wants(self, kind: str, unit: int) -> bool: ...
    def snapshot(self): ...
    def restore(self, snap) -> None: ...
    def pose(self) -> tuple[float, float, float]: ...   # (theta, x, y) of the IMU point now
    def pose_of(self, snap) -> tuple[float, float, float]: ...   # the same from a snapshot
    def estimate(self) -> NavEstimate: ...


class DelayedFusionEstimator:
    """The public estimator: ``on_imu``, ``on_cricket_fix``, ``on_cricket_ranges``, ``estimate``."""

    REFERENCE_UNIT = 255

    def __init__(self, chain: Chain, cfg: dict, geom: Geometry, kind: str) -> None:
        self.kind = kind
        self.chain = chain
        self.cfg = cfg
        self.geom = geom
        self._t: list[float] = []          # sample times, oldest first
        self._samples: list[tuple] = []    # (t, dt, ax, ay, gz, saturated, mag)
        self._snaps: list = []             # chain snapshot after each sample's step, before its fusions
        self._poses: list = []             # (theta, x, y) after a sample's fusions; None: none fused there
        self._base = 0                     # absolute index of _t[0]
        self._meas: dict[int, list] = {}   # absolute sample index -> measurements fused there
        self._pending: list = []           # measurements newer than the last sample, sorted
        self._dirty: int | None = None     # replay from this absolute index before going on
        self._seq = 0
        self._last_fix: dict[int, tuple] = {}
        self._cycle_t = -1e9
        # gyro preprocessing (causal, independent of the filters)
        self._gy1 = None
        self._gy2 = None
        self._t_last: float | None = None
        self._t_chain: float | None = None
        self._latest: tuple | None = None
        self._acc_buf: list = []
        self._delay = int(cfg["gyro_delay_samples"] or 0)
        self.stats = {"imu": 0, "imu_out_of_order": 0, "meas": 0, "meas_late_dropped": 0,
                      "meas_ignored": 0, "replays": 0, "replay_steps": 0, "gyro_saturated": 0}
        # ranges without fixes (MIT's stock Cricket timing) -> fixes, for chains that take no ranges
        self.window = WindowedMultilateration(cfg, geom)

    # -- configuration -----------------------------------------------------------------------------
    def set_config(self, **changes) -> None:
        """Change noise parameters (or any config key) at run time; takes effect from the next step."""
        if "nav_accel_states" in changes and bool(changes["nav_accel_states"]) != bool(self.cfg["nav_accel_states"]):
            raise UserError("ins config: nav_accel_states sets the EKF's state size; choose it when the "
                            "estimator is made, not at run time")
        new = merged_config({**self.cfg, **changes})
        self.cfg.clear()
        self.cfg.update(new)

    # -- IMU ---------------------------------------------------------------------------------------
    def on_imu(self, t_imu: float, accel, gyro, mag=None) -> None:
        """One IMU sample: time on the vehicle clock (s), specific force (m/s^2), rate (rad/s), field."""
        t = float(t_imu)
        if self._t_last is not None and t <= self._t_last:
            self.stats["imu_out_of_order"] += 1
            return
        if self._dirty is not None:
            self._replay()
        cfg = self.cfg
        gz_raw = float(gyro[2])
        limit = cfg["gyro_limit_radps"] or self.geom.gyro_range_radps
        saturated = abs(gz_raw) >= 0.995 * limit
        if saturated:
            self.stats["gyro_saturated"] += 1
        dt = None if self._t_last is None else t - self._t_last
        gz = gz_raw
        if cfg["gyro_compensation"]:
            nominal = cfg["nominal_dt_s"]
            if dt is not None and abs(dt - nominal) < 0.25 * nominal and self._gy2 is not None:
                gz = gyro_model_inverse_step(gz_raw, self._gy1, self._gy2)
                self._gy2, self._gy1 = self._gy1, gz_raw
            else:  # first samples or a gap: restart the inverse filter at steady state
                gz = gz_raw
                self._gy1 = self._gy2 = gz_raw
        self._t_last = t
        ax, ay = float(accel[0]), float(accel[1])
        self._latest = (t, ax, ay)
        if self._delay:
            # the gyro output lags by `gyro_delay_samples` ticks (section 6.2.1.3): pair today's rate with
            # the accelerometers (and field) of that many ticks ago, and run the chain at their time
            buf = self._acc_buf
            buf.append((t, ax, ay, mag))
            if len(buf) <= self._delay:
                return
            t, ax, ay, mag = buf.pop(0)
            dt = None if self._t_chain is None else t - self._t_chain
        self._t_chain = t
        n = self._base + len(self._t)
        sample = (t, dt, ax, ay, gz, saturated, mag)
        self.chain.step(*sample)
        self._t.append(t)
        self._samples.append(sample)
        self._snaps.append(self.chain.snapshot())
        self.stats["imu"] += 1
        if self._pending and self._pending[0][0] <= t:
            due = []
            while self._pending and self._pending[0][0] <= t:
                due.append(self._pending.pop(0))
            self._meas.setdefault(n, []).extend(due)
            for m in due:
                self._fuse(m)
            self._poses.append(self.chain.pose())
        else:
            self._poses.append(None)   # the pose is the snapshot's (pose_at)
        self._prune(t)

    def _prune(self, t_now: float) -> None:
        horizon = self.cfg["history_s"]
        cut = bisect.bisect_left(self._t, t_now - horizon)
        if cut > 64 or (cut > 0 and len(self._t) > 4096):
            del self._t[:cut]
            del self._samples[:cut]
            del self._snaps[:cut]
            del self._poses[:cut]
            old_base = self._base
            self._base += cut
            for k in [k for k in self._meas if k < self._base]:
                del self._meas[k]
            if old_base > self._base:  # pragma: no cover - bases only grow
                raise AssertionError

    # -- measurements ------------------------------------------------------------------------------
    def _add(self, kind: str, t_meas: float, unit: int, data: tuple) -> None:
        self.stats["meas"] += 1
        self._seq += 1
        meas = (t_meas, self._seq, kind, unit, data)
        if not self._t or t_meas > self._t[-1]:
            bisect.insort(self._pending, meas)
            return
        if t_meas < self._t[0] - 1e-9 and self._base > 0:
            self.stats["meas_late_dropped"] += 1
            return
        i = bisect.bisect_left(self._t, t_meas)
        k = self._base + i
        lst = self._meas.setdefault(k, [])
        bisect.insort(lst, meas)
        if self._dirty is None or k < self._dirty:
            self._dirty = k

    def on_cricket_fix(self, unit_id: int, t_meas: float, x: float, y: float, z: float = 0.0) -> None:
        """A Cricket unit's position fix (room frame, m) measured at ``t_meas``; unit 255 = reference aid."""
        self._cricket_fix(unit_id, t_meas, x, y, z)
        if self._dirty is not None:   # a late fix: replay now, not in front of the next sample
            self._replay()

    def _cricket_fix(self, unit_id: int, t_meas: float, x: float, y: float, z: float) -> None:
        unit = int(unit_id)
        t = float(t_meas)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(t)):
            self.stats["meas_ignored"] += 1
            return
        if unit == self.REFERENCE_UNIT:
            if self.chain.wants("ref_pos", unit):
                self._add("ref_pos", t, unit, (float(x), float(y)))
            else:
                self.stats["meas_ignored"] += 1
            return
        if self.geom.unit_arm(unit) is None:
            self.stats["meas_ignored"] += 1
            return
        self.window.own_fix(unit, t)
        self._unit_fix(unit, t, x, y)

    def _unit_fix(self, unit: int, t: float, x: float, y: float, windowed: bool = False) -> None:
        """A unit's fix into the chain (position, and heading with the other unit's).  ``windowed``: solved by
        the multilateration window, which has its own rejection rule: the filters' innovation gate is not
        applied to it (nor to a heading it takes part in)."""
        every = self.cfg["cricket_every_s"]
        if every:
            # thesis section 6.2.1.4: heading and position once per second.  A cycle starts with unit 0.
            if unit == 0:
                # the first cycle in each whole `every` of vehicle time, from t = every on
                if t < every or math.floor(t / every) == math.floor(self._cycle_t / every):
                    return
                self._cycle_t = t
            elif t - self._cycle_t > self.cfg["cricket_pair_window_s"]:
                return
        if self.chain.wants("fix", unit):
            self._add("fix", t, unit, (float(x), float(y)) + ((False,) if windowed else ()))
        # Cricket heading: the line through unit 0's fix and the later fix of unit 1 (section 6.2.1.2)
        self._last_fix[unit] = (t, float(x), float(y), windowed)
        if unit == 1 and 0 in self._last_fix and self.chain.wants("pair", unit):
            t0, x0, y0, w0 = self._last_fix[0]
            if 0.0 <= t - t0 <= self.cfg["cricket_pair_window_s"]:
                self._add("pair", t, unit, (t0, x0, y0, t, float(x), float(y)) + ((False,) if w0 or windowed else ()))

    def on_cricket_ranges(self, unit_id: int, t_meas: float, beacon_ids, ranges_m) -> None:
        """Raw slant ranges (m) from one unit to the listed beacons, measured at ``t_meas``."""
        self._cricket_ranges(unit_id, t_meas, beacon_ids, ranges_m)
        if self._dirty is not None:   # late ranges (or a fix solved from them): replay now
            self._replay()

    def _cricket_ranges(self, unit_id: int, t_meas: float, beacon_ids, ranges_m) -> None:
        unit = int(unit_id)
        if self.geom.unit_arm(unit) is None:
            self.stats["meas_ignored"] += 1
            return
        if not self.chain.wants("ranges", unit):
            self._windowed_ranges(unit, float(t_meas), beacon_ids, ranges_m)
            return
        pairs = []
        for b, r in zip(beacon_ids, ranges_m):
            b = int(b)
            r = float(r)
            if 0 <= b < len(self.geom.beacons) and math.isfinite(r) and r > 0.0:
                pairs.append((b, r))
        if pairs:
            self._add("ranges", float(t_meas), unit, tuple(pairs))

    def _windowed_ranges(self, unit: int, t: float, beacon_ids, ranges_m) -> None:
        """A chain that takes fixes only: the unit's ranges go into its multilateration window
        (windowed_fix.py) and a fix solved from it is fused as the unit's fix at ``t``."""
        pairs = [(int(b), float(r)) for b, r in zip(beacon_ids, ranges_m)
                 if 0 <= int(b) < len(self.geom.beacons) and math.isfinite(float(r)) and float(r) > 0.0]
        if not pairs or not math.isfinite(t):
            self.stats["meas_ignored"] += 1
            return
        if self._dirty is not None:
            self._replay()
        chain = self.chain
        fix = self.window.add(unit, t, pairs, self.track_at(t), self.pose_at(t) or chain.pose(),
                              chain.velocity_error() if hasattr(chain, "velocity_error") else (0.0, 0.0),
                              solve=self.window.active(unit, t))
        if fix is not None:
            self._unit_fix(unit, t, fix[0], fix[1], windowed=True)

    def _fuse(self, m: tuple) -> None:
        """One measurement into the chain with what it needs of the history: a Cricket pair (Fig. 6.20's
        INS-assisted heading) the INS poses at its two fixes' times, t0 = data[0] and t1 = data[3]."""
        if m[2] == "pair":
            data = m[4]
            self.chain.fuse(m, (self.pose_at(data[0]), self.pose_at(data[3])))
        else:
            self.chain.fuse(m, None)

    # -- replay ------------------------------------------------------------------------------------
    def _replay(self) -> None:
        k = self._dirty
        self._dirty = None
        i = k - self._base
        if i < 0:
            i, k = 0, self._base
        self.stats["replays"] += 1
        chain = self.chain
        chain.restore(self._snaps[i])
        for m in self._meas.get(k, ()):
            self._fuse(m)
        poses = self._poses
        poses[i] = chain.pose()
        for j in range(i + 1, len(self._t)):
            chain.step(*self._samples[j])
            self._snaps[j] = chain.snapshot()
            ms = self._meas.get(self._base + j)
            if ms:
                for m in ms:
                    self._fuse(m)
                poses[j] = chain.pose()
            else:
                poses[j] = None
        self.stats["replay_steps"] += len(self._t) - 1 - i

    def pose_at(self, t: float) -> tuple[float, float, float] | None:
        """(theta, x, y) of the IMU point after the first sample at or after ``t``, with what was fused there.

        Called from a fusion at an earlier time than the present, it sees the poses of that replay so far;
        for the sample being fused it gives the chain's pose at this moment."""
        i = bisect.bisect_left(self._t, t)
        if i >= len(self._t):
            return None
        if self.chain.t is not None and self._t[i] >= self.chain.t:
            return self.chain.pose()
        p = self._poses[i]
        return self.chain.pose_of(self._snaps[i]) if p is None else p

    def track_at(self, t: float) -> tuple[float, float, float] | None:
        """The chain's smooth INS track (theta, x, y) of the IMU point at the first sample at or after ``t``
        (``chain.track``: no jumps at aids); chains without one give :meth:`pose_at`."""
        chain = self.chain
        if not hasattr(chain, "track_of"):
            return self.pose_at(t)
        i = bisect.bisect_left(self._t, t)
        if i >= len(self._t) or (chain.t is not None and self._t[i] >= chain.t):
            return chain.track() if chain.t is not None else None
        return chain.track_of(self._snaps[i])

    def estimate(self) -> NavEstimate:
        """The estimate at the latest IMU sample (extrapolated over the gyro delay, if any)."""
        if self._dirty is not None:
            self._replay()
        e = self.chain.estimate()
        if self._latest is None or self._latest[0] <= e.t or self._t_chain is None:
            return e
        return extrapolate(e, self._latest[0], self._latest[1], self._latest[2], self.geom.imu_mount)
