"""Supervision of the vehicle link during a mission: it notices, says so, and keeps the vehicle safe.

Watched, every controller period (20 ms) on the run's clock (lockstep and realtime alike):

* the IMU stream (HIGHRES_IMU arrivals).  A gap of more than ``COAST_PERIODS`` expected sample periods puts
  the estimate in **coasting** (the INS has no new samples: its estimate is the last one, ageing); a gap
  beyond the agent's failsafe time (FS_TIMEOUT, 0.3 s) is **link lost**: the ground station then sends
  safe outputs itself (thrust zero, rudder centred) instead of the law's, since the law would act on a stale
  estimate;
* the vehicle's HEARTBEAT: none for ``GONE_S`` (10 s: long enough for systemd to restart a dead agent) and
  the vehicle is **gone**: the mission is abandoned (exit code 4);
* the agent's failsafe (HOVER_ACTUATOR_STATUS flag): each one is an event with its duration;
* the control session (HOVER_CONTROL_SESSION, via :class:`groundstation.vehicle_session.VehicleSession`):
  taken over by another ground station -> abandoned; ended by the vehicle (its failsafe lasted FS_DISARM,
  or the agent restarted) -> the session is requested and the vehicle armed again once the link is back;
* late control steps (the step ran more than half a period after its slot; realtime only).

Re-alignment after a lost link: when samples come back the INS resumes from its last state (its covariance
has grown with the gap); the law takes over again only on a **fresh estimate**: IMU samples flowing for
``FRESH_S`` (0.2 s) and a Cricket fix received after the link came back.  Until then the outputs stay safe.

Each event goes into the tlog as a ground-station STATUSTEXT, onto the console, and into ``metrics.json``
(``supervision``: per kind the count, total and longest duration; messages lost; steps late).  The verdict
(:meth:`Supervisor.verdict`) is "clean", "degraded" (link lost, vehicle failsafes, or more than
``LATE_FRACTION`` of steps late) or "abandoned".
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

COAST_PERIODS = 5
IMU_PERIOD_S = 0.0065536         # 3DM-GX1 tick (thesis §5.4)
LINK_LOST_S = 0.300              # the agent's failsafe time (FS_TIMEOUT default)
GONE_S = 10.0
FRESH_S = 0.2
LATE_FRACTION = 0.01
EXIT_DEGRADED, EXIT_ABANDONED = 3, 4


@dataclass
class EventStats:
    count: int = 0
    total_s: float = 0.0
    longest_s: float = 0.0
    _since: float | None = field(default=None, repr=False)

    def begin(self, t: float) -> None:
        if self._since is None:
            self._since = t
            self.count += 1

    def end(self, t: float) -> float:
        if self._since is None:
            return 0.0
        d = t - self._since
        self._since = None
        self.total_s += d
        self.longest_s = max(self.longest_s, d)
        return d

    @property
    def active(self) -> bool:
        return self._since is not None

    def as_dict(self, t_now: float) -> dict:
        extra = (t_now - self._since) if self._since is not None else 0.0
        return {"count": self.count, "total_s": round(self.total_s + extra, 4),
                "longest_s": round(max(self.longest_s, extra), 4)}


class Supervisor:
    def __init__(self, clock, ep, autopilot, control, *, imu_decimation: int = 1,
                 say: Callable[[str], None] | None = None, stop: Callable[[], None] | None = None) -> None:
        """``say(text)``: an event for the console/log (besides the tlog STATUSTEXT); ``stop()``: end the
        mission now (abandoned)."""
        self.clock = clock
        self.ep = ep
        self.ap = autopilot
        self.control = control
        self.coast_after_s = COAST_PERIODS * IMU_PERIOD_S * max(1, imu_decimation)
        self.say_fn = say
        self.stop_fn = stop
        self.state = "ok"                 # ok | coasting | lost | waiting (for a fresh estimate)
        self.coasting = EventStats()
        self.link_lost = EventStats()
        self.vehicle_failsafe = EventStats()
        self.events: list[tuple[float, str]] = []
        self.abandoned: str | None = None
        self._t_started: float | None = None
        self.t_fix: float | None = None
        self.t_back: float | None = None
        self.t_heartbeat: float | None = None
        self.reopens = 0
        self._timer = None
        # the IMU stream is read from the link's health (the last HIGHRES_IMU's arrival), not listened to:
        # a sample's path through the ground station stays endpoint -> codec -> INS
        ep.on_message(self._on_message, types=("HOVER_CRICKET_FIX", "HEARTBEAT", "HOVER_ACTUATOR_STATUS",
                                               "HOVER_CONTROL_SESSION"))

    # -- inputs ---------------------------------------------------------------------------------------
    @property
    def t_imu(self) -> float | None:
        """When the vehicle's last IMU sample arrived (clock s); before any, the time supervision started."""
        t = self.ep.health.last_rx_of(self.control.target, "HIGHRES_IMU")
        return self._t_started if t is None else t

    def _on_message(self, msg, t_rx: float) -> None:
        t = msg.get_type()
        if msg.get_srcSystem() != self.control.target:
            return
        if t == "HOVER_CRICKET_FIX":
            if msg.valid:
                self.t_fix = t_rx
        elif t == "HEARTBEAT":
            self.t_heartbeat = t_rx
        elif t == "HOVER_ACTUATOR_STATUS":
            failsafe = bool(msg.flags & self.ep.mavlink.HOVER_AGENT_FAILSAFE)
            if failsafe and not self.vehicle_failsafe.active:
                self.vehicle_failsafe.begin(t_rx)
                self._event(t_rx, "vehicle FAILSAFE: it had no command within its timeout")
            elif not failsafe and self.vehicle_failsafe.active:
                d = self.vehicle_failsafe.end(t_rx)
                self._event(t_rx, f"vehicle failsafe over after {d:.2f} s")
        elif t == "HOVER_CONTROL_SESSION":
            self._on_session(msg, t_rx)

    def _on_session(self, msg, t_rx: float) -> None:
        c = self.control
        if not c.opened or self.abandoned:
            return
        mine = (msg.holder_system == self.ep.mav.srcSystem and msg.holder_component == self.ep.mav.srcComponent
                and msg.session_id == c.session_id)
        if mine:
            return
        m = self.ep.mavlink
        if msg.holder_system != 0:
            self._abandon(t_rx, f"control taken over by {msg.holder_system}/{msg.holder_component} "
                                f"session {msg.session_id:08x}")
        elif msg.last_end == m.HOVER_SESSION_END_TAKEN_OVER:
            self._abandon(t_rx, "control taken over by another ground station")
        elif not c.reopening:
            self._event(t_rx, "the vehicle ended our control session (its failsafe, or it restarted): "
                              "requesting control again")
            self.reopens += 1
            c.reopen()

    # -- the periodic check -----------------------------------------------------------------------------
    def start(self) -> None:
        now = self.clock.now()
        self._t_started = now
        self.t_heartbeat = self.t_heartbeat or now
        self._timer = self.clock.call_every(0.020, self.check, start=now)

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        now = self.clock.now()
        for s in (self.coasting, self.link_lost, self.vehicle_failsafe):
            if s.active:
                s.end(now)

    def check(self) -> None:
        now = self.clock.now()
        gap = now - self.t_imu
        if self.state in ("ok", "coasting"):
            if gap > LINK_LOST_S:
                self.coasting.end(now)
                self.link_lost.begin(self.t_imu)
                self.state = "lost"
                self._event(now, f"LINK LOST: no IMU sample for {gap * 1000:.0f} ms; safe outputs")
            elif gap > self.coast_after_s and self.state == "ok":
                self.coasting.begin(self.t_imu)
                self.state = "coasting"
            elif gap <= self.coast_after_s and self.state == "coasting":
                self.coasting.end(now)
                self.state = "ok"
        elif self.state == "lost":
            if gap <= self.coast_after_s:
                d = self.link_lost.end(now)
                self.t_back = now
                self.state = "waiting"
                self._event(now, f"link back after {d:.2f} s; waiting for a fresh estimate")
        elif self.state == "waiting":
            if gap > LINK_LOST_S:
                self.link_lost.begin(self.t_imu)
                self.state = "lost"
            elif now - self.t_back >= FRESH_S and self.t_fix is not None and self.t_fix > self.t_back \
                    and not self.control.reopening:
                self.state = "ok"
                self._event(now, "fresh estimate: control resumed")
        if self.t_heartbeat is not None and now - self.t_heartbeat > GONE_S and not self.abandoned:
            self._abandon(now, f"vehicle gone: no HEARTBEAT for {now - self.t_heartbeat:.1f} s")

    @property
    def hold_safe(self) -> bool:
        """The autopilot sends safe outputs instead of the law's (stale estimate, or control not ours)."""
        return self.state in ("lost", "waiting") or self.abandoned is not None or self.control.reopening

    # -- events ---------------------------------------------------------------------------------------
    def _event(self, t: float, text: str) -> None:
        self.events.append((t, text))
        self.ap.log_statustext(text)
        if self.say_fn is not None:
            self.say_fn(text)

    def _abandon(self, t: float, why: str) -> None:
        self.abandoned = why
        self._event(t, f"MISSION ABANDONED: {why}")
        if self.stop_fn is not None:
            self.stop_fn()

    # -- results --------------------------------------------------------------------------------------
    def summary(self) -> dict:
        now = self.clock.now()
        ap = self.ap
        h = self.ep.health
        steps = max(1, ap.steps)
        return {
            "verdict": self.verdict(),
            "abandoned": self.abandoned,
            "link_lost": self.link_lost.as_dict(now),
            "imu_coasting": self.coasting.as_dict(now),
            "vehicle_failsafes": self.vehicle_failsafe.as_dict(now),
            "messages_lost": h.lost,
            "messages_unknown": getattr(h, "unknown", 0),
            "steps": ap.steps,
            "steps_late": ap.late_steps,
            "worst_step_lateness_s": round(ap.worst_lateness, 4),
            "late_fraction": round(ap.late_steps / steps, 5),
            "control_reopened": self.reopens,
            "events": [(round(t - (ap.t0 or 0.0), 3), text) for t, text in self.events],
        }

    def verdict(self) -> str:
        if self.abandoned:
            return "abandoned"
        ap = self.ap
        late = ap.late_steps / max(1, ap.steps)
        if self.link_lost.count or self.vehicle_failsafe.count or late > LATE_FRACTION:
            return "degraded"
        return "clean"
