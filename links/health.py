"""Per-link health: bytes/s and messages/s each way, loss from MAVLink sequence gaps, CRC failures,
garbage bytes skipped, frames refused for their signature, age of the last message (and of the last one of
each type from each system: :meth:`LinkHealth.last_rx_of`).

Loss counts the sequence numbers missing between two frames of one (system, component) stream; a gap of
128 or more is taken as the sender restarting, not as loss.  Frames that arrive but fail their CRC are
counted both as ``crc_failures`` and, through the gap they leave, as ``lost`` (they never reached the
application).  Frames refused for their signature are not loss: their header is read and the stream's
sequence number advanced.  Frames whose message id is not in the dialect (pymavlink's ``UNKNOWN_<id>``) arrived
whole: they count in ``msgs_in`` and in ``unknown``, never as loss (their own header's sequence number is read:
pymavlink gives such a message no decoded header).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .clock import Clock


@dataclass
class SmoothedRate:
    """Exponentially smoothed rate (per second) over a ~``tau`` s window, read at any time: it decays while
    nothing comes (a dead link reads 0, not its last rate), and over the first ``tau`` seconds the window is
    the time elapsed since the first event, so a fresh link reads its true rate."""

    tau: float = 2.0
    _sum: float = 0.0
    _t: float | None = None
    _t0: float | None = None

    def add(self, t: float, amount: float) -> None:
        if self._t is None:
            self._t = self._t0 = t
        self._decay(t)
        self._sum += amount

    def _decay(self, t: float) -> None:
        dt = t - self._t
        if dt > 0:
            self._sum *= math.exp(-dt / self.tau)
            self._t = t

    def rate(self, t: float) -> float:
        if self._t is None:
            return 0.0
        self._decay(t)
        window = self.tau * (1.0 - math.exp(-max(t - self._t0, 0.0) / self.tau))
        return self._sum / max(window, 0.05 * self.tau)


class SmoothedRates:
    """Exponentially smoothed rates (per second) of bytes and of messages over a ~``tau`` s window, read at any
    time: they decay while nothing comes (a dead link reads 0, not its last rate), and over the first ``tau``
    seconds the window is the time elapsed since the first event, so a fresh link reads its true rate.

    Bytes and messages of one direction share one time base, so an arrival costs one decay, not two.
    """

    __slots__ = ("tau", "_bytes", "_msgs", "_t", "_t0")

    def __init__(self, tau: float = 2.0) -> None:
        self.tau = float(tau)
        self._bytes = 0.0
        self._msgs = 0.0
        self._t: float | None = None
        self._t0: float | None = None

    def add(self, t: float, nbytes: float, nmsgs: float = 0.0) -> None:
        last = self._t
        if last is None:
            self._t = self._t0 = t
        elif t > last:
            k = math.exp((last - t) / self.tau)
            self._bytes *= k
            self._msgs *= k
            self._t = t
        self._bytes += nbytes
        self._msgs += nmsgs

    def _window(self, t: float) -> float:
        if t > self._t:
            k = math.exp((self._t - t) / self.tau)
            self._bytes *= k
            self._msgs *= k
            self._t = t
        window = self.tau * (1.0 - math.exp(-max(t - self._t0, 0.0) / self.tau))
        return max(window, 0.05 * self.tau)

    def bytes_rate(self, t: float) -> float:
        return 0.0 if self._t is None else self._bytes / self._window(t)

    def msgs_rate(self, t: float) -> float:
        return 0.0 if self._t is None else self._msgs / self._window(t)


@dataclass
class LinkHealth:
    """Counters of one link.  The endpoint passes each arrival's time (``t``) so the clock is read once per
    chunk; called without it, they read the clock themselves."""

    clock: Clock
    bytes_in: int = 0
    bytes_out: int = 0
    msgs_in: int = 0
    msgs_out: int = 0
    lost: int = 0
    crc_failures: int = 0
    garbage_bytes: int = 0
    unsigned_refused: int = 0
    bad_signature_refused: int = 0
    unknown: int = 0
    last_rx: float | None = None
    _last_seq: dict = field(default_factory=dict)
    _last_of: dict = field(default_factory=dict)   # (system id, message type) -> time of its last arrival
    _rate_in: SmoothedRates = field(default_factory=SmoothedRates)
    _rate_out: SmoothedRates = field(default_factory=SmoothedRates)

    def on_bytes_in(self, n: int, t: float | None = None) -> None:
        self.bytes_in += n
        self._rate_in.add(self.clock.now() if t is None else t, n)

    def on_sent(self, n: int, t: float | None = None) -> None:
        self.bytes_out += n
        self.msgs_out += 1
        self._rate_out.add(self.clock.now() if t is None else t, n, 1)

    def on_message(self, msg, t: float | None = None) -> None:
        """One decoded message whose bytes were already counted by :meth:`on_bytes_in`."""
        if t is None:
            t = self.clock.now()
        self.msgs_in += 1
        self.last_rx = t
        self._rate_in.add(t, 0, 1)
        self._sequence_of(msg, t)

    def on_frame_in(self, n: int, msg, t: float) -> None:
        """A chunk of ``n`` bytes that was exactly one decoded message: :meth:`on_bytes_in` + :meth:`on_message`."""
        self.bytes_in += n
        self.msgs_in += 1
        self.last_rx = t
        self._rate_in.add(t, n, 1)
        self._sequence_of(msg, t)

    def last_rx_of(self, system: int, mtype: str) -> float | None:
        """When the last message of type ``mtype`` (e.g. "HIGHRES_IMU") from system ``system`` arrived (clock
        time, s), or None: what a watchdog of one stream reads instead of listening to every message."""
        return self._last_of.get((system, mtype))

    def _sequence_of(self, msg, t: float) -> None:
        if msg._type.startswith("UNKNOWN_"):   # an id the dialect lacks: its header only in its bytes
            self.unknown += 1
            self._sequence_of_frame(bytes(msg.get_msgbuf()))
            return
        h = msg._header
        self._last_of[(h.srcSystem, msg._type)] = t
        self._sequence((h.srcSystem, h.srcComponent), h.seq)

    def _sequence_of_frame(self, frame: bytes) -> None:
        """The sequence number, system and component of a raw MAVLink 2 or 1 frame's header."""
        if len(frame) >= 7 and frame[0] == 0xFD:    # v2: seq, sysid, compid at 4, 5, 6
            self._sequence((frame[5], frame[6]), frame[4])
        elif len(frame) >= 5 and frame[0] == 0xFE:  # v1: at 2, 3, 4
            self._sequence((frame[3], frame[4]), frame[2])

    def _sequence(self, key: tuple[int, int], seq: int) -> None:
        prev = self._last_seq.get(key)
        if prev is not None:
            gap = (seq - prev - 1) % 256
            if gap < 128:  # a larger "gap" is a restart or reordering, not loss
                self.lost += gap
        self._last_seq[key] = seq

    def on_crc_failure(self, nbytes: int) -> None:
        self.crc_failures += 1
        self.garbage_bytes += nbytes

    def on_garbage(self, nbytes: int) -> None:
        self.garbage_bytes += nbytes

    def on_signature_refused(self, frame: bytes, signed: bool) -> None:
        """A whole frame refused by MAVLink 2 signing: unsigned, or signed with another key / a stale time."""
        if signed:
            self.bad_signature_refused += 1
        else:
            self.unsigned_refused += 1
        self._sequence_of_frame(frame)

    @property
    def signature_refused(self) -> int:
        return self.unsigned_refused + self.bad_signature_refused

    @property
    def loss_fraction(self) -> float:
        total = self.msgs_in + self.lost
        return self.lost / total if total else 0.0

    def age(self) -> float | None:
        return None if self.last_rx is None else self.clock.now() - self.last_rx

    def snapshot(self) -> dict:
        t = self.clock.now()
        return {
            "bytes_in": self.bytes_in,
            "bytes_out": self.bytes_out,
            "msgs_in": self.msgs_in,
            "msgs_out": self.msgs_out,
            "bytes_in_per_s": round(self._rate_in.bytes_rate(t), 1),
            "bytes_out_per_s": round(self._rate_out.bytes_rate(t), 1),
            "msgs_in_per_s": round(self._rate_in.msgs_rate(t), 2),
            "msgs_out_per_s": round(self._rate_out.msgs_rate(t), 2),
            "lost": self.lost,
            "loss_fraction": round(self.loss_fraction, 5),
            "crc_failures": self.crc_failures,
            "garbage_bytes": self.garbage_bytes,
            "unsigned_refused": self.unsigned_refused,
            "bad_signature_refused": self.bad_signature_refused,
            "unknown": self.unknown,
            "last_message_age_s": None if self.age() is None else round(self.age(), 4),
        }
