"""The agent's downlink: sensor streams and the periodic status messages.

* per IMU sample (every ``IMU_DECIM``-th, or as SET_MESSAGE_INTERVAL set it): HIGHRES_IMU stamped with the
  IMU's own time; per Cricket report: HOVER_CRICKET_RANGES and HOVER_CRICKET_FIX with the measurement time;
* every heartbeat period (1 s): HEARTBEAT, HOVER_LINK_STATUS, SYS_STATUS, SYSTEM_TIME, HOVER_CONTROL_SESSION;
* every status period (100 ms): HOVER_ACTUATOR_STATUS;
* every truth period (emulated only, on the separate truth channel): HOVER_SIM_TRUTH.

HEARTBEAT means what it says (docs/design.md, "What standard clients see"): type MAV_TYPE_SURFACE_BOAT,
autopilot MAV_AUTOPILOT_GENERIC; ``base_mode`` has CUSTOM_MODE_ENABLED, SAFETY_ARMED when armed,
MANUAL_INPUT_ENABLED under RC override, AUTO_ENABLED while the ground station drives; ``custom_mode`` is a
HOVER_CUSTOM_MODE (MANUAL, HOLD, AUTO in PX4's main/sub-mode layout); ``system_status`` STANDBY while
disarmed, CRITICAL in a failsafe, ACTIVE otherwise.  The agent's state bits are in HOVER_ACTUATOR_STATUS.
"""
from __future__ import annotations

import time
from typing import Callable

from links.clock import Clock
from links.endpoint import MavEndpoint
from links.mavlink_constants import HIGHRES_IMU_ACCEL_GYRO, HIGHRES_IMU_MAG
from links.mavlink_dialect import dialect

from ..devices.interfaces import CricketReport, Devices, ImuSample
from .outputs import SEVERITY_WARNING
from .probes import usec

M = dialect()
MODE_VALUE = {"MANUAL": M.HOVER_MODE_MANUAL, "HOLD": M.HOVER_MODE_HOLD, "AUTO": M.HOVER_MODE_AUTO}
IMU_NOMINAL_PERIOD_S = 0.0065536      # 3DM-GX1 tick (thesis §5.4); the measured period replaces it
# SYS_STATUS sensor bits: the Cricket positioning is an external positioning system (VISION_POSITION).
SENSOR_GYRO, SENSOR_ACCEL, SENSOR_MAG = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                                         M.MAV_SYS_STATUS_SENSOR_3D_MAG)
SENSOR_POSITION = M.MAV_SYS_STATUS_SENSOR_VISION_POSITION
SENSOR_MOTORS, SENSOR_RC = M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
SENSOR_PREARM = M.MAV_SYS_STATUS_PREARM_CHECK     # healthy = the arming checks pass (MAVSDK's is_armable)
# Extra IMU views, off until SET_MESSAGE_INTERVAL asks (MAVSDK's set_rate_scaled_imu / set_rate_raw_imu)
IMU_VIEWS = (M.MAVLINK_MSG_ID_SCALED_IMU, M.MAVLINK_MSG_ID_RAW_IMU)
G0 = 9.80665      # m/s^2 per g (SCALED_IMU reports mG)
# Message ids whose rate SET_MESSAGE_INTERVAL may change (HIGHRES_IMU through the decimation).
PERIODIC = {M.MAVLINK_MSG_ID_HEARTBEAT: "heartbeat", M.MAVLINK_MSG_ID_SYS_STATUS: "sys_status",
            M.MAVLINK_MSG_ID_SYSTEM_TIME: "system_time", M.MAVLINK_MSG_ID_HOVER_ACTUATOR_STATUS: "status",
            M.MAVLINK_MSG_ID_HOVER_LINK_STATUS: "link_status",
            M.MAVLINK_MSG_ID_HOVER_CONTROL_SESSION: "control_session"}
U32 = 0xFFFFFFFF


class Telemetry:
    def __init__(self, clock: Clock, ep: MavEndpoint, devices: Devices, cfg, *, core, authority, counters,
                 signing: Callable[[], bool], say: Callable[[int, str], None], truth_ep: MavEndpoint | None = None,
                 device_errors: Callable[[], dict] | None = None) -> None:
        self.clock = clock
        self.ep = ep
        self.devices = devices
        self.cfg = cfg
        self.core = core
        self.authority = authority
        self.counters = counters
        self.signing = signing
        self.say = say
        self.truth_ep = truth_ep
        self.device_errors = device_errors
        self._timers: dict[str, object] = {}
        self._periods: dict[str, float] = {}
        self._imu_index = 0
        self.imu_enabled = True
        self.imu_period_s = IMU_NOMINAL_PERIOD_S
        self._t_last_imu: float | None = None
        self._t_imu_rx: float | None = None
        self._t_last_mag: float | None = None
        self._t_last_cricket: float | None = None
        self._last_refused_reported = 0
        self._views: dict[int, list] = {}      # msg id -> [decimation, counter] of SCALED_IMU / RAW_IMU

    # -- schedule -----------------------------------------------------------------------------------
    def default_periods(self) -> dict[str, float]:
        a = self.cfg.agent
        hb = a.heartbeat_period_s
        return {"heartbeat": hb, "link_status": hb, "sys_status": hb, "system_time": hb, "control_session": hb,
                "status": a.status_period_s}

    def start(self) -> None:
        now = self.clock.now()
        self._periods = self.default_periods()
        for name in ("heartbeat", "status", "link_status", "sys_status", "system_time", "control_session"):
            self._schedule(name, now)
        if self.truth_ep is not None and self.devices.truth is not None:
            self._timers["truth"] = self.clock.call_every(self.cfg.agent.truth_period_s, self.send_truth,
                                                          start=now)

    def _schedule(self, name: str, start: float) -> None:
        old = self._timers.pop(name, None)
        if old is not None:
            old.cancel()
        period = self._periods.get(name, 0.0)
        if period > 0:
            self._timers[name] = self.clock.call_every(period, getattr(self, "send_" + name), start=start)

    def stop(self) -> None:
        for t in self._timers.values():
            t.cancel()
        self._timers.clear()

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL: -1 stops a stream, 0 restores its default, > 0 sets its period (µs).
        False for a message this agent does not stream."""
        if msg_id == M.MAVLINK_MSG_ID_HIGHRES_IMU:
            if interval_us < 0:
                self.imu_enabled = False
            else:
                self.imu_enabled = True
                decim = (self.cfg.agent.imu_decimation if interval_us == 0 else
                         max(1, min(100, round(interval_us * 1e-6 / self.imu_period_s))))
                self.cfg.agent.imu_decimation = int(decim)
            return True
        if msg_id in IMU_VIEWS:
            if interval_us <= 0:
                self._views.pop(msg_id, None)
            else:
                self._views[msg_id] = [max(1, round(interval_us * 1e-6 / self.imu_period_s)), 0]
            return True
        name = PERIODIC.get(msg_id)
        if name is None:
            return False
        if interval_us < 0:
            self._periods[name] = 0.0
        elif interval_us == 0:
            self._periods[name] = self.default_periods()[name]
        else:
            self._periods[name] = max(0.01, interval_us * 1e-6)
        self._schedule(name, self.clock.now())
        return True

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL's interval_us: -1 stopped, 0 not available."""
        if msg_id == M.MAVLINK_MSG_ID_HIGHRES_IMU:
            return int(round(self.imu_period_s * self.cfg.agent.imu_decimation * 1e6)) if self.imu_enabled else -1
        if msg_id in IMU_VIEWS:
            v = self._views.get(msg_id)
            return -1 if v is None else int(round(self.imu_period_s * v[0] * 1e6))
        name = PERIODIC.get(msg_id)
        if name is None:
            return 0
        p = self._periods.get(name, 0.0)
        return int(round(p * 1e6)) if p > 0 else -1

    def send_now(self, msg_id: int) -> bool:
        """REQUEST_MESSAGE for a periodic message: send one now."""
        name = PERIODIC.get(msg_id)
        if name is None:
            return False
        getattr(self, "send_" + name)()
        return True

    # -- sensors ------------------------------------------------------------------------------------
    def on_imu(self, s: ImuSample) -> None:
        c = self.counters
        c.imu_samples += 1
        if self._t_last_imu is not None:
            dt = s.t_imu - self._t_last_imu
            if 0 < dt < 1.0:
                self.imu_period_s += 0.05 * (dt - self.imu_period_s)
        self._t_last_imu = s.t_imu
        self._t_imu_rx = self.clock.now()
        if s.mag is not None:
            self._t_last_mag = s.t_imu
        if self._views:
            self._imu_views(s)
        self._imu_index += 1
        if self._imu_index < self.cfg.agent.imu_decimation:
            return
        self._imu_index = 0
        if not self.imu_enabled:
            return
        c.imu_sent += 1
        mag = s.mag or (0.0, 0.0, 0.0)
        fields = HIGHRES_IMU_ACCEL_GYRO | (HIGHRES_IMU_MAG if s.mag is not None else 0)
        # the frame packed from the field values (the endpoint's codec: highres_imu_encode's bytes, no message
        # object made; ~150 a second)
        self.ep.send_values(M.MAVLink_highres_imu_message, (
            usec(s.t_imu), s.accel[0], s.accel[1], s.accel[2], s.gyro[0], s.gyro[1], s.gyro[2],
            mag[0], mag[1], mag[2], 0.0, 0.0, 0.0, 0.0, fields, 0))

    def _imu_views(self, s: ImuSample) -> None:
        """SCALED_IMU (mG, mrad/s, mgauss) and RAW_IMU (the same integers: the 3DM-GX1's raw counts are not
        kept past the driver) at the rates SET_MESSAGE_INTERVAL asked."""
        mag = s.mag or (0.0, 0.0, 0.0)
        for msg_id, v in self._views.items():
            v[1] += 1
            if v[1] < v[0]:
                continue
            v[1] = 0
            a = [int(max(-32768, min(32767, round(x / G0 * 1000.0)))) for x in s.accel]
            g = [int(max(-32768, min(32767, round(x * 1000.0)))) for x in s.gyro]
            m = [int(max(-32768, min(32767, round(x * 1000.0)))) for x in mag]
            if msg_id == M.MAVLINK_MSG_ID_SCALED_IMU:
                self.ep.send(self.ep.mav.scaled_imu_encode(int(s.t_imu * 1e3) & U32, *a, *g, *m))
            else:
                self.ep.send(self.ep.mav.raw_imu_encode(usec(s.t_imu), *a, *g, *m))

    def on_cricket(self, r: CricketReport) -> None:
        """HOVER_CRICKET_RANGES with the report's ranges; HOVER_CRICKET_FIX when the unit solved a fix, or
        valid = 0 when a slot of two or more ranges gave none (a lone range, as MIT's stock firmware reports
        them one by one, never could: no fix message for it)."""
        self.counters.cricket_reports += 1
        self._t_last_cricket = self.clock.now()
        t = usec(r.t_meas)
        n = min(8, len(r.ranges_m))
        if n:
            ids = [int(b) & 0xFF for b in r.beacon_ids[:n]] + [0] * (8 - n)
            rng = [float(x) for x in r.ranges_m[:n]] + [0.0] * (8 - n)
            self.ep.send(self.ep.mav.hover_cricket_ranges_encode(t, r.unit_id & 0xFF, n, ids, rng))
        if r.fix is not None:
            x, y, z = r.fix
            self.ep.send(self.ep.mav.hover_cricket_fix_encode(t, r.unit_id & 0xFF, r.n_used, 1, x, y, z))
        elif n >= 2:
            self.ep.send(self.ep.mav.hover_cricket_fix_encode(t, r.unit_id & 0xFF, r.n_used, 0, 0.0, 0.0, 0.0))

    # -- state words ----------------------------------------------------------------------------------
    def flags(self) -> int:
        core = self.core
        f = 0
        if core.in_failsafe():
            f |= M.HOVER_AGENT_FAILSAFE
        if core.rc_override:
            f |= M.HOVER_AGENT_RC_OVERRIDE
        if core.regulator.braking(self.clock.now()):
            f |= M.HOVER_AGENT_ESC_BRAKING
        if core.lift_on:
            f |= M.HOVER_AGENT_LIFT_ON
        if self.signing():
            f |= M.HOVER_AGENT_SIGNING
        if core.armed:
            f |= M.HOVER_AGENT_ARMED
        if core.hold:
            f |= M.HOVER_AGENT_HOLD
        if self.authority.holder is not None:
            f |= M.HOVER_AGENT_CONTROLLED
        return f

    def heartbeat_fields(self) -> tuple[int, int, int]:
        """(base_mode, custom_mode, system_status) of the HEARTBEAT."""
        core = self.core
        mode = core.mode()
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if core.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if core.rc_override:
            base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        elif mode == "AUTO":
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        if not core.armed and not core.rc_override:
            state = M.MAV_STATE_STANDBY
        elif core.in_failsafe():
            state = M.MAV_STATE_CRITICAL
        else:
            state = M.MAV_STATE_ACTIVE
        return base, MODE_VALUE[mode], state

    # -- periodic messages -------------------------------------------------------------------------------
    def send_heartbeat(self) -> None:
        base, custom, state = self.heartbeat_fields()
        self.ep.send(self.ep.mav.heartbeat_encode(M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_GENERIC, base, custom,
                                                  state, 3))

    def send_link_status(self) -> None:
        """HOVER_LINK_STATUS: what this end of the link has seen of the uplink."""
        h = self.ep.health.snapshot()
        age = h["last_message_age_s"]
        self.ep.send(self.ep.mav.hover_link_status_encode(
            usec(self.clock.now()), h["msgs_in"] & U32, h["lost"] & U32, h["crc_failures"] & U32,
            h["garbage_bytes"] & U32, h.get("unsigned_refused", 0) & U32, h.get("bad_signature_refused", 0) & U32,
            float(h["bytes_in_per_s"]), float(h["bytes_out_per_s"]), -1.0 if age is None else float(age)))

    def sensor_bits(self) -> tuple[int, int, int]:
        """SYS_STATUS (present, enabled, healthy) sensor bit words."""
        t = self.clock.now()
        present = SENSOR_GYRO | SENSOR_ACCEL | SENSOR_MOTORS | SENSOR_RC
        if self._t_last_mag is not None:
            present |= SENSOR_MAG
        if self.devices.crickets:
            present |= SENSOR_POSITION
        enabled = present & ~SENSOR_MOTORS
        if self.core.armed or self.core.rc_override:
            enabled |= SENSOR_MOTORS
        healthy = SENSOR_RC
        # The IMU is healthy while its samples keep coming (a few periods); the magnetometer within 1 s;
        # the Cricket positioning while reports arrive (its TDMA cycle is 100-200 ms; 2 s allows gaps).
        if self.imu_healthy(t):
            healthy |= SENSOR_GYRO | SENSOR_ACCEL
        if self._t_last_mag is not None and self.imu_healthy(t) and self._t_last_imu - self._t_last_mag < 1.0:
            healthy |= SENSOR_MAG
        if self._t_last_cricket is not None and t - self._t_last_cricket < 2.0:
            healthy |= SENSOR_POSITION
        if not self.core.in_failsafe():
            healthy |= SENSOR_MOTORS
        present |= SENSOR_PREARM
        enabled |= SENSOR_PREARM
        # No geofence: not present, reported healthy (a clear health bit reads as "fence breached" in MAVProxy)
        healthy |= M.MAV_SYS_STATUS_GEOFENCE
        if self.imu_healthy(t) and not self.core.rc_override:
            healthy |= SENSOR_PREARM
        return present, enabled, healthy

    def imu_healthy(self, t: float | None = None) -> bool:
        """An IMU sample arrived within the last 0.1 s (15 periods of the 3DM-GX1)."""
        t = self.clock.now() if t is None else t
        return self._t_imu_rx is not None and t - self._t_imu_rx < 0.1

    def send_sys_status(self) -> None:
        present, enabled, healthy = self.sensor_bits()
        h = self.ep.health
        total = h.msgs_in + h.lost
        drop = int(round(10000 * h.lost / total)) if total else 0
        imu_err, cricket_err = self.device_error_sums()
        a = self.authority
        self.ep.send(self.ep.mav.sys_status_encode(
            present, enabled, healthy, 0, 0xFFFF, -1, -1, min(drop, 10000), min(h.crc_failures, 0xFFFF),
            min(imu_err, 0xFFFF), min(cricket_err, 0xFFFF), min(a.refused_commands, 0xFFFF),
            min(a.refused_requests + a.stale, 0xFFFF)))

    def device_error_sums(self) -> tuple[int, int]:
        """SYS_STATUS errors_count1 (IMU: bad frames, skipped bytes, tick gaps) and errors_count2 (Cricket
        lines rejected, all units) from the drivers' counters (docs/raspberry-pi.md names them)."""
        if self.device_errors is None:
            return 0, 0
        counts = self.device_errors()
        imu = sum(v for k, v in counts.items() if k.startswith("imu."))
        return imu, sum(v for k, v in counts.items() if k.startswith("cricket"))

    def send_system_time(self) -> None:
        self.ep.send(self.ep.mav.system_time_encode(int(time.time() * 1e6), int(self.clock.now() * 1e3) & U32))

    def send_control_session(self) -> None:
        a = self.authority
        h = a.holder
        self.ep.send(self.ep.mav.hover_control_session_encode(
            usec(self.clock.now()), 0 if h is None else h.session, a.refused_requests & U32,
            a.refused_commands & U32, a.stale & U32, a.sessions & 0xFFFF, a.takeovers & 0xFFFF,
            0 if h is None else h.system, 0 if h is None else h.component, 1 if self.core.armed else 0,
            a.last_end))

    def send_status(self) -> None:
        c = self.counters
        core = self.core
        refused = c.refused_total()
        self.ep.send(self.ep.mav.hover_actuator_status_encode(
            usec(self.clock.now()), core.rudder_pulse_us, core.regulator.setpoint_rpm,
            core.regulator.measured_rpm, self.flags(), c.cmd_count & U32, c.clamp_count & U32,
            refused & U32, self.authority.last_seq & 0xFFFF))
        if refused > self._last_refused_reported:
            self.say(SEVERITY_WARNING, f"refused {refused - self._last_refused_reported} command(s) "
                                    f"(total {refused}: no session, unsigned or badly signed)")
            self._last_refused_reported = refused

    def send_truth(self) -> None:
        x, y, theta, vx, vy, omega, fx, fy = self.devices.truth()
        self.truth_ep.send(self.truth_ep.mav.hover_sim_truth_encode(
            usec(self.clock.now()), x, y, theta, vx, vy, omega, fx, fy))
