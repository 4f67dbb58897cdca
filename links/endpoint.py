"""A MAVLink 2 endpoint: pymavlink's generated codec over one :class:`~links.transport.Transport`.

The endpoint is the only thing the ground station and the vehicle agent talk to::

    ep = MavEndpoint(transport, clock, src_system=1, src_component=1)
    ep.on_message(lambda msg, t_rx: ...)      # every decoded message, on the clock loop
    ep.on_message(on_imu, types=("HIGHRES_IMU",))   # or only those of some types
    ep.start()
    ep.send(ep.mav.heartbeat_encode(...))     # build messages with the generated *_encode methods

All encoding and decoding is pymavlink's (``links.mavlink_dialect``); nothing is packed by hand.
Garbage bytes and bad CRCs are skipped and counted (``ep.health``), never raised.

MAVLink 2 signing (``signing_key=`` 32 bytes, see :mod:`links.signing`): outgoing frames are signed; with
``require_signing=True`` unsigned or wrongly signed frames are refused before any callback sees them and
counted in ``ep.health`` (``unsigned_refused``, ``bad_signature_refused``).

Receiving has two paths that give the same messages, counters and signing verdicts:

* the **datagram fast path**: zenoh puts, UDP datagrams and in-memory writes deliver exactly one frame per
  chunk.  When the parser holds no partial frame and a chunk's magic byte and length byte (plus the signed
  flag) say it is exactly one MAVLink 2 (or 1) frame, the chunk goes straight to pymavlink's
  ``MAVLink.decode()`` (which checks the CRC and the signature), skipping the byte-stream state machine;
* the **stream parser** (``MAVLink.parse_char``) for everything else: serial bytes cut anywhere, several frames
  in one chunk, garbage, truncated frames.

The fast path does what ``parse_char`` does for such a chunk (the same ``robust_parsing`` verdicts: bad
``incompat_flags`` and ``MAVError`` from ``decode`` become BAD_DATA; the same ``total_*`` counters), so
``fast_path=False`` changes only the cost (``tests/links/test_links_fastpath.py`` checks it frame by frame).

Latency order: ``send`` writes the packed frame before its bookkeeping (sequence number, counters, health),
and both receive paths call the message callbacks before the frame's health bookkeeping, so neither sits between
a message and its reader.  Both run in ``finally`` blocks: a write or a callback that raises leaves the counters
as exact as one that returns.  (A callback reading ``ep.health`` sees the counters up to the previous frame.)
"""
from __future__ import annotations

from typing import Callable, Iterable

from .clock import Clock
from .health import LinkHealth
from .mavlink_dialect import dialect
from .signing import setup_signing
from .transport import Transport

_MAVLINK_IFLAG_SIGNED = 0x01
_MAGIC_V2, _MAGIC_V1 = 0xFD, 0xFE
_OVERHEAD_V2 = 12  # MAVLink 2: 10 header bytes + 2 CRC bytes around the payload
_OVERHEAD_V1 = 8  # MAVLink 1: 6 header bytes + 2 CRC bytes
_SIGNATURE_LEN = 13  # link id, 6-byte timestamp, 6-byte signature
_COMPACT_AFTER = 4096  # parsed bytes the stream parser's buffer may hold before they are dropped

OnMessage = Callable[[object, float], None]


class MavEndpoint:
    def __init__(
        self,
        transport: Transport,
        clock: Clock,
        *,
        src_system: int,
        src_component: int = 1,
        name: str | None = None,
        signing_key: bytes | None = None,
        require_signing: bool = False,
        signing_link_id: int = 0,
        fast_path: bool = True,
    ) -> None:
        self.transport = transport
        self.clock = clock
        self.name = name or getattr(transport, "name", "link")
        mod = dialect()
        self.mavlink = mod
        self.mav = mod.MAVLink(None, srcSystem=src_system, srcComponent=src_component, use_native=False)
        self.mav.robust_parsing = True
        self.require_signing = bool(require_signing)
        if signing_key is not None:
            setup_signing(self.mav, signing_key, require_signing=require_signing, link_id=signing_link_id)
        elif require_signing:
            raise ValueError("require_signing needs a signing_key")
        self.health = LinkHealth(clock)
        self.fast_path = bool(fast_path)
        self.fast_frames = 0  # frames that took the datagram fast path (the rest went through parse_char)
        self._decode = self.mav.decode
        self._mav_callbacks = self.mav._MAVLink__callbacks  # what parse_char calls for each message
        self._bad_data_cls = mod.MAVLink_bad_data
        self._mav_error = mod.MAVError
        self._callbacks: list[tuple[OnMessage, frozenset | None]] = []   # (listener, its types or None: all)
        self._routes: dict[str, tuple] = {}   # message type -> its listeners (built on first use)
        self._started = False

    # -- wiring --------------------------------------------------------------------------------------
    def on_message(self, callback: OnMessage, types: Iterable[str] | None = None) -> None:
        """Call ``callback(msg, t_rx)`` for every decoded message, or with ``types`` (message names, e.g.
        ``("HIGHRES_IMU",)``) for those only.  Listeners of one message run in the order they subscribed."""
        self._callbacks.append((callback, None if types is None else frozenset(types)))
        self._routes.clear()

    def remove_message_callback(self, callback: OnMessage) -> None:
        """Stop calling ``callback`` (a listener that was only needed for a while)."""
        self._callbacks = [(cb, t) for cb, t in self._callbacks if cb != callback]
        self._routes.clear()

    def _route(self, mtype: str) -> tuple:
        """The listeners of messages of type ``mtype``, in subscription order (cached until the next change)."""
        cbs = self._routes[mtype] = tuple(cb for cb, types in self._callbacks if types is None or mtype in types)
        return cbs

    def start(self) -> "MavEndpoint":
        if not self._started:
            self.transport.start(self.clock, self._on_bytes)
            self._started = True
        return self

    def close(self) -> None:
        self.transport.close()

    # -- sending -------------------------------------------------------------------------------------
    def send(self, msg) -> bytes:
        """Pack ``msg`` (a generated MAVLink_*_message) with this endpoint's ids and sequence and write it."""
        mav = self.mav
        buf = msg.pack(mav)
        try:
            self.transport.write(buf)  # first: the bookkeeping below runs while the frame is in flight
        finally:
            mav.seq = (mav.seq + 1) % 256
            mav.total_packets_sent += 1
            mav.total_bytes_sent += len(buf)
            self.health.on_sent(len(buf))
        return buf

    # -- receiving -----------------------------------------------------------------------------------
    def _on_bytes(self, data: bytes) -> None:
        t_rx = self.clock.now()
        n = len(data)
        mav = self.mav
        if self.fast_path and n >= _OVERHEAD_V1 and mav.buf_index == len(mav.buf):
            magic = data[0]
            if magic == _MAGIC_V2:
                if n == data[1] + (_OVERHEAD_V2 + _SIGNATURE_LEN if data[2] & _MAVLINK_IFLAG_SIGNED else _OVERHEAD_V2):
                    self._one_frame(data, n, t_rx, _OVERHEAD_V2)
                    return
            elif magic == _MAGIC_V1 and n == data[1] + _OVERHEAD_V1:
                self._one_frame(data, n, t_rx, _OVERHEAD_V1)
                return
        self._stream(data, n, t_rx)

    def _one_frame(self, data: bytes, n: int, t_rx: float, overhead: int) -> None:
        """Exactly one whole frame in ``data`` and nothing buffered: what ``parse_char`` would do with it
        (``robust_parsing``), less the byte-stream bookkeeping."""
        mav = self.mav
        mav.total_bytes_received += n
        mav.have_prefix_error = False
        mav.expected_length = overhead  # the parser's idle state after a frame of this version
        frame = bytearray(data)
        self.fast_frames += 1
        if overhead == _OVERHEAD_V2 and data[2] & ~_MAVLINK_IFLAG_SIGNED:
            msg = self._bad_data_cls(frame, "invalid incompat_flags 0x%x 0x%x %u" % (data[2], data[0], overhead))
            mav.total_receive_errors += 1
        else:
            try:
                msg = self._decode(frame)
            except self._mav_error as reason:
                msg = self._bad_data_cls(frame, reason.message)
                mav.total_receive_errors += 1
            except Exception:  # as the stream path: a frame pymavlink chokes on is dropped and counted
                self.health.on_bytes_in(n, t_rx)
                self.health.on_garbage(n)
                return
        mav.total_packets_received += 1
        self._mav_callbacks(msg)
        if msg._type == "BAD_DATA":
            self.health.on_bytes_in(n, t_rx)
            self._bad_data(msg)
            return
        try:
            cbs = self._routes.get(msg._type)
            for cb in self._route(msg._type) if cbs is None else cbs:
                cb(msg, t_rx)
        finally:  # health after the callbacks: they see the message first, the counters stay exact
            self.health.on_frame_in(n, msg, t_rx)

    def _stream(self, data: bytes, n: int, t_rx: float) -> None:
        """Bytes cut anywhere: pymavlink's stream parser, one message per ``parse_char`` call."""
        health = self.health
        health.on_bytes_in(n, t_rx)
        mav = self.mav
        chunk = data
        while True:
            held = mav.buf_len() + len(chunk)
            try:
                msg = mav.parse_char(chunk)
            except Exception:  # pymavlink can still raise on some malformed frames: drop its buffer
                health.on_garbage(held)
                mav.buf, mav.buf_index = bytearray(), 0
                mav.expected_length = _OVERHEAD_V1
                return
            chunk = b""
            if msg is None:
                if mav.buf_index > _COMPACT_AFTER:
                    # pymavlink frees its buffer only when a chunk ends exactly on a frame boundary; a serial
                    # stream cut anywhere rarely does, and every byte ever received stayed (the ground
                    # station grew ~0.18 MB/min over a pty).  Drop the parsed bytes, keep the pending ones.
                    del mav.buf[:mav.buf_index]
                    mav.buf_index = 0
                return
            if msg._type == "BAD_DATA":
                self._bad_data(msg)
                continue
            try:
                cbs = self._routes.get(msg._type)
                for cb in self._route(msg._type) if cbs is None else cbs:
                    cb(msg, t_rx)
            finally:
                health.on_message(msg, t_rx)

    def _bad_data(self, msg) -> None:
        reason = str(getattr(msg, "reason", ""))
        raw = bytes(getattr(msg, "data", b"") or b"")
        if reason == "Invalid signature":
            signed = len(raw) > 2 and bool(raw[2] & _MAVLINK_IFLAG_SIGNED)
            self.health.on_signature_refused(raw, signed)
        elif "CRC" in reason.upper():
            self.health.on_crc_failure(len(raw))
        else:
            self.health.on_garbage(len(raw))
