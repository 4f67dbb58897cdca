"""MAVProxy-format telemetry logs (``telemetry.tlog``).

Each record is an 8-byte big-endian timestamp in µs followed by one raw MAVLink frame, exactly what MAVProxy
writes and what pymavlink's ``mavutil.mavlogfile`` / ``mavlogdump.py`` read.  Like MAVProxy, the two low bits of
the timestamp carry a link number (:data:`LINK_MAIN` for the vehicle link, :data:`LINK_TRUTH` for the
simulation-truth channel), so a timestamp is exact to 4 µs.

Timestamps are ``(t + time_offset_s)`` in µs where ``t`` is the run's clock time: in a lockstep run the virtual
clock (the log then starts in January 1970, which pymavlink's tools accept), in a realtime run
``time.monotonic()``; pass ``time_offset_s = time.time() - clock.now()`` for calendar dates.

Frames are written as bytes already packed by pymavlink (``MavEndpoint.send`` returns them; a received
message's ``get_msgbuf()``), never packed here.  :func:`read_tlog` reads a log back through the project
dialect's own parser.

Nothing is lost on a crash (issue 13): each record (stamp and frame) is one append to a
:class:`~groundstation.telemetry.files.RecordFile`, which hands whole records to the operating system at least
every 50 ms of wall time: after a SIGKILL the log decodes to within that of the kill, without a partial record.
"""
from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Iterator

from links.mavlink_dialect import dialect

from .files import FLUSH_INTERVAL_S, RecordFile

LINK_MAIN = 0
LINK_TRUTH = 1
_TS = struct.Struct(">Q")
MISSION_TEXT_PREFIX = "hover-gs mission "


class TlogWriter:
    """Append-only tlog writer.  ``write(t, frame, link=LINK_MAIN)``; use as a context manager or ``close()``.

    ``flush_interval_s``: the longest wall time a written record stays in this process (see
    :class:`~groundstation.telemetry.files.RecordFile`)."""

    def __init__(self, path: str | os.PathLike, *, time_offset_s: float = 0.0,
                 flush_interval_s: float = FLUSH_INTERVAL_S) -> None:
        self.path = Path(path)
        self.time_offset_s = float(time_offset_s)
        self._f = RecordFile(self.path, flush_interval_s=flush_interval_s)
        self.records = 0
        self.bytes = 0

    def write(self, t: float, frame: bytes, link: int = LINK_MAIN) -> None:
        """One record: the frame seen (sent or received) at clock time ``t`` (s) on ``link`` (0..3)."""
        if not frame:
            return
        usec = int(round((t + self.time_offset_s) * 1e6))
        if usec < 0:
            raise ValueError(f"tlog timestamp before 1970: t={t}, offset={self.time_offset_s}")
        usec = (usec & ~3) | (link & 3)
        self._f.append(_TS.pack(usec) + frame)   # stamp and frame in one piece: never an orphan stamp
        self.records += 1
        self.bytes += 8 + len(frame)

    def callback(self, link: int = LINK_MAIN):
        """An ``on_raw(t, frame)`` callable for the autopilot (``Autopilot(on_raw=...)``)."""
        return lambda t, frame: self.write(t, frame, link)

    def flush_if_due(self) -> None:
        self._f.flush_if_due()

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def frames_to(on_raw, link: int = LINK_MAIN):
    """An endpoint listener (``ep.on_message(frames_to(on_raw))``) that hands each received message's frame,
    as it arrived, to ``on_raw(t_rx, frame, link)`` (a :class:`TlogWriter`'s ``write``, or a run's own)."""
    def listener(msg, t_rx: float) -> None:
        on_raw(t_rx, bytes(msg.get_msgbuf()), link)
    return listener


def mission_statustext(mavlink_obj, mission_name: str):
    """The STATUSTEXT the ground station logs at mission start, so ``hover-gs replay`` finds the mission and
    the mission's time origin.  ``mavlink_obj`` is an endpoint's ``.mav``."""
    text = (MISSION_TEXT_PREFIX + mission_name)[:50]
    return mavlink_obj.statustext_encode(6, text.encode())  # MAV_SEVERITY_INFO


def parse_mission_text(text: str) -> str | None:
    text = text.rstrip("\x00")
    return text[len(MISSION_TEXT_PREFIX):].strip() or None if text.startswith(MISSION_TEXT_PREFIX) else None


def read_tlog(path: str | os.PathLike) -> Iterator[tuple[float, int, object]]:
    """Yield ``(t, link, msg)`` for each record of a tlog, decoded with the project dialect (MAVLink 2 and 1).

    ``t`` is the timestamp in s (low link bits cleared).  Records whose frame does not decode are skipped."""
    mod = dialect()
    mav = mod.MAVLink(None, srcSystem=0, srcComponent=0, use_native=False)
    mav.robust_parsing = True
    with open(path, "rb") as f:
        while True:
            head = f.read(8)
            if len(head) < 8:
                return
            (usec,) = _TS.unpack(head)
            t = (usec & ~3) * 1e-6
            link = usec & 3
            msg = None
            while msg is None:
                n = mav.bytes_needed()
                chunk = f.read(n) if n > 0 else b""
                try:
                    msg = mav.parse_char(chunk)
                except Exception:  # malformed frame: resynchronise on the next record
                    msg = None
                    break
                if not chunk:
                    break
            if msg is None:
                continue
            if msg.get_type() == "BAD_DATA":
                continue
            yield t, link, msg
