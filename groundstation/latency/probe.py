"""The probe sender: HOVER_CLOCK_TIME requests (thesis §5.3.6) or MAVLink TIMESYNC, matched with their echoes.

The ground station stamps ``gs_time_usec`` (and the thesis's 4-byte truncated milliseconds) just before the
write; the vehicle agent stamps ``vehicle_rx_usec`` at receipt and ``vehicle_tx_usec`` when it sends the echo
in the same callback.  The echo is stamped ``t_recv`` by the endpoint when its bytes arrive.  TIMESYNC
(MAVLink common) carries one vehicle stamp (``tc1``, ns) and echoes ``ts1`` (ns), so receive and transmit
stamps coincide.

Everything here runs on the clock loop (the endpoint's callbacks and clock timers).
"""
from __future__ import annotations

from typing import Callable

from .exchange import (NS_PER_S, US_PER_S, Exchange, seconds_to_usec, truncated_ms, usec_to_seconds)

PROBE_KINDS = ("clock_time", "timesync")


class ProbeSender:
    """Sends probes through a started :class:`links.endpoint.MavEndpoint` and collects :class:`Exchange` s.

    ``strobe`` (optional) has ``mark()``: called immediately before each write, as the thesis's wired strobe
    marked the transmission of CLOCK_TIME (see :mod:`groundstation.latency.strobe`).
    """

    def __init__(self, endpoint, clock, *, target_system: int = 1, kind: str = "clock_time",
                 timeout_s: float = 2.0, strobe=None) -> None:
        if kind not in PROBE_KINDS:
            raise ValueError(f"probe kind must be one of {', '.join(PROBE_KINDS)}, got {kind!r}")
        self.endpoint = endpoint
        self.clock = clock
        self.target_system = int(target_system)
        self.kind = kind
        self.timeout_s = float(timeout_s)
        self.strobe = strobe
        self.exchanges: list[Exchange] = []
        self.sent = 0
        self.lost = 0
        self.late = 0
        self.mismatched = 0
        # seq -> (t_send, gs_time_usec, frame length): kept for every probe sent (tests match them to a shaper)
        self.send_log: dict[int, tuple[float, int, int]] = {}
        self.sent_frames: dict[int, bytes] = {}  # seq -> the frame as written (bounded by the 16-bit seq)
        self._pending: dict[int, float] = {}  # key (seq, or ts1 ns for TIMESYNC) -> t_send
        self._ts_key_to_seq: dict[int, int] = {}
        self._listeners: list[Callable[[Exchange], None]] = []
        self._active = True
        endpoint.on_message(self._on_message, types=("HOVER_CLOCK_TIME", "TIMESYNC"))

    # -- API -----------------------------------------------------------------------------------------
    def on_exchange(self, callback: Callable[[Exchange], None]) -> None:
        self._listeners.append(callback)

    @property
    def pending(self) -> int:
        return len(self._pending)

    def close(self) -> None:
        """Stop listening (the endpoint keeps running); probes still in flight count as lost."""
        self.lost += len(self._pending)
        self._pending.clear()
        self._active = False

    def send_probe(self) -> int:
        """Send one probe now; returns its sequence number (0..65535, wrapping)."""
        self.expire()
        seq = self.sent % 65536
        self.sent += 1
        mav = self.endpoint.mav
        if self.strobe is not None:
            self.strobe.mark()
        t_send = self.clock.now()
        if self.kind == "clock_time":
            gs_us = seconds_to_usec(t_send)
            msg = mav.hover_clock_time_encode(gs_us, 0, 0, truncated_ms(t_send), seq, self.target_system, 0)
            key = seq
        else:
            gs_us = seconds_to_usec(t_send)
            key = gs_us * 1000  # ts1 in ns, unique per probe since probes are > 1 µs apart
            while key in self._ts_key_to_seq:
                key += 1
            msg = mav.timesync_encode(0, key)
            self._ts_key_to_seq[key] = seq
        self._pending[key] = t_send
        buf = self.endpoint.send(msg)
        self.send_log[seq] = (t_send, gs_us, len(buf))
        self.sent_frames[seq] = buf
        return seq

    def expire(self) -> None:
        """Count probes older than ``timeout_s`` as lost."""
        now = self.clock.now()
        for key, t_send in list(self._pending.items()):
            if now - t_send > self.timeout_s:
                del self._pending[key]
                self._ts_key_to_seq.pop(key, None)
                self.lost += 1

    # -- receiving -----------------------------------------------------------------------------------
    def _on_message(self, msg, t_rx: float) -> None:
        if not self._active:
            return
        mtype = msg.get_type()
        if mtype == "HOVER_CLOCK_TIME" and self.kind == "clock_time":
            if msg.reply != 1 or msg.get_srcSystem() != self.target_system:
                return
            t_send = self._pending.get(msg.seq)
            if t_send is None:
                self.late += 1
                return
            if msg.gs_time_usec != seconds_to_usec(t_send) or msg.gs_time_ms_trunc != truncated_ms(t_send):
                self.mismatched += 1  # an echo of some other probe with a reused number
                return
            del self._pending[msg.seq]
            ex = Exchange(msg.seq, t_send, usec_to_seconds(msg.vehicle_rx_usec),
                          usec_to_seconds(msg.vehicle_tx_usec), t_rx, "clock_time")
        elif mtype == "TIMESYNC" and self.kind == "timesync":
            if msg.tc1 == 0 or msg.get_srcSystem() != self.target_system:
                return  # a request from the far end, or someone else's answer
            key = msg.ts1
            t_send = self._pending.pop(key, None)
            if t_send is None:
                self.late += 1
                return
            seq = self._ts_key_to_seq.pop(key)
            t_vehicle = msg.tc1 / NS_PER_S
            ex = Exchange(seq, t_send, t_vehicle, t_vehicle, t_rx, "timesync")
        else:
            return
        self.exchanges.append(ex)
        for cb in self._listeners:
            cb(ex)


__all__ = ["ProbeSender", "PROBE_KINDS", "US_PER_S"]
