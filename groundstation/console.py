"""Live console for realtime runs (rich): law and phase, true and estimated state, forces, link health.

Keys: ``q`` stops the run (vehicle left safe), ``z`` switches to the zero velocity law (eq. 2.16) at once;
with a pilot input (``pilot_keys``, a :class:`groundstation.pilot.KeyboardStick`) w/s and a/d move the
``manual`` law's stick (forward/back, yaw left/right) and space centres it.
Keys are read from the terminal in cbreak mode by a thread that hands them to the clock loop; without a
terminal the console only renders.
"""
from __future__ import annotations

import math
import os
import select
import sys
import termios
import threading
import tty

from rich.console import Console
from rich.live import Live
from rich.table import Table


def _fmt(v, nd=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:+.{nd}f}"


class LiveConsole:
    def __init__(self, clock, autopilot, endpoint, *, title: str, on_stop, on_zero_velocity,
                 refresh_hz: float = 5.0, supervisor=None, pilot_keys=None) -> None:
        self.clock = clock
        self.ap = autopilot
        self.ep = endpoint
        self.title = title
        self.on_stop = on_stop
        self.on_zero_velocity = on_zero_velocity
        self.supervisor = supervisor
        self.pilot_keys = pilot_keys
        self.period = 1.0 / refresh_hz
        self.console = Console(stderr=True)
        self._live: Live | None = None
        self._timer = None
        self._keys_thread: threading.Thread | None = None
        self._stop_keys = threading.Event()
        self._saved_tty = None
        self._step = None               # the autopilot's latest control step (a listener of its steps)
        autopilot.subscribe(self._on_step)
        self.message = "q: stop   z: zero velocity" + ("   w/s a/d: stick   space: centre" if pilot_keys else "")

    # -- rendering -----------------------------------------------------------------------------------
    def _on_step(self, step) -> None:
        self._step = step

    def render(self) -> Table:
        ap = self.ap
        step = self._step
        truth = ap.truth[-1] if ap.truth else None
        t = Table(title=f"{self.title}   t = {step.t:6.2f} s" if step else self.title, expand=False)
        t.add_column("")
        for name in ("x m", "y m", "θ rad", "Vx m/s", "Vy m/s", "Ω rad/s"):
            t.add_column(name, justify="right")
        if truth:
            t.add_row("truth", *[_fmt(v) for v in truth[1:7]])
        if step:
            e, out, cmd = step.est, step.out, step.cmd
            t.add_row("estimate", *[_fmt(v) for v in (e.x, e.y, e.theta, e.vx, e.vy, e.omega)])
            t.add_row("", "", "", "", "", "", "")
            t.add_row("law", f"{step.law}", f"phase {step.phase}", f"{getattr(out, 'mode', '')}", "", "", "")
            t.add_row("force N", f"Fx {_fmt(out.fx, 2)}", f"Fy {_fmt(out.fy, 2)}",
                      f"applied {_fmt(cmd.fx_applied, 2)}", f"{_fmt(cmd.fy_applied, 2)}",
                      f"{cmd.thrust_rpm:6.0f} rpm", f"{cmd.rudder_pulse_us:5.0f} us")
        h = self.ep.health.snapshot()
        t.add_row("link", f"in {h['bytes_in_per_s']:.0f} B/s", f"out {h['bytes_out_per_s']:.0f} B/s",
                  f"{h['msgs_in_per_s']:.0f} msg/s", f"lost {h['lost']}", f"crc {h['crc_failures']}",
                  f"age {_fmt(h['last_message_age_s'], 3)}")
        if ap.status is not None:
            t.add_row("vehicle", f"flags {ap.status.flags:#x}", f"rpm {ap.status.rpm_measured:.0f}",
                      f"cmds {ap.status.cmd_count}", f"refused {ap.status.refused_count}", "", "")
        ss = getattr(ap, "sys_status", None)
        if ss is not None:
            t.add_row("devices", f"IMU errors {ss.errors_count1}", f"Cricket rejects {ss.errors_count2}",
                      f"refused cmds {ss.errors_count3}", f"drop {ss.drop_rate_comm / 100:.1f} %",
                      f"crc {ss.errors_comm}", f"health {ss.onboard_control_sensors_health:#x}")
        sup = self.supervisor
        if sup is not None:
            s = sup.summary()
            t.add_row("supervision", f"link {sup.state}", f"lost {s['link_lost']['count']}x",
                      f"failsafes {s['vehicle_failsafes']['count']}x", f"late {s['steps_late']}",
                      f"msgs lost {s['messages_lost']}", s["verdict"])
        t.caption = self.message
        return t

    def _refresh(self) -> None:
        if self._live is not None:
            self._live.update(self.render())

    # -- keys ----------------------------------------------------------------------------------------
    def _read_keys(self) -> None:
        fd = sys.stdin.fileno()
        while not self._stop_keys.is_set():
            r, _, _ = select.select([fd], [], [], 0.2)
            if not r:
                continue
            self.on_key(os.read(fd, 1).decode(errors="ignore").lower())

    def on_key(self, ch: str) -> None:
        """One key from the terminal thread: handed to the clock loop."""
        if ch == "q":
            self.clock.call_soon_threadsafe(self.on_stop)
        elif ch == "z":
            self.clock.call_soon_threadsafe(self._zero)
        elif self.pilot_keys is not None and ch and ch in self.pilot_keys.KEYS:
            self.clock.call_soon_threadsafe(self.pilot_keys.key, ch)

    def _zero(self) -> None:
        self.message = "zero velocity law engaged (q: stop)"
        self.on_zero_velocity()

    # -- lifecycle -----------------------------------------------------------------------------------
    def start(self) -> None:
        self._live = Live(self.render(), console=self.console, refresh_per_second=4, transient=False)
        self._live.start()
        self._timer = self.clock.call_every(self.period, self._refresh)
        if sys.stdin.isatty():
            fd = sys.stdin.fileno()
            self._saved_tty = termios.tcgetattr(fd)
            tty.setcbreak(fd)
            self._keys_thread = threading.Thread(target=self._read_keys, daemon=True)
            self._keys_thread.start()

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self._stop_keys.set()
        if self._saved_tty is not None:
            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved_tty)
            self._saved_tty = None
        if self._live is not None:
            self._live.update(self.render())
            self._live.stop()
            self._live = None
        self.ap.unsubscribe(self._on_step)
