"""A MAVLink 2 endpoint: pymavlink's generated codec over one :class:`~links.transport.Transport`.

The endpoint is the only thing the ground station and the vehicle agent talk to::

    ep = MavEndpoint(transport, clock, src_system=1, src_component=1)
    ep.on_message(lambda msg, t_rx: ...)      # every decoded message, on the clock loop
    ep.on_message(on_imu, types=("HIGHRES_IMU",))   # or only those of some types
    ep.start()
    ep.send(ep.mav.heartbeat_encode(...))     # build messages with the generated *_encode methods

Encoding and decoding follow pymavlink's generated dialect (``links.mavlink_dialect``): :class:`FrameCodec`
packs and decodes unsigned MAVLink 2 frames from the generated classes' own tables (struct, CRC extra, field
order), bit for bit as pymavlink does but without its generic per-frame work; signed frames, MAVLink 1 and
anything unusual go through pymavlink's own ``decode``/``pack``.  Garbage bytes and bad CRCs are skipped and
counted (``ep.health``), never raised.

MAVLink 2 signing (``signing_key=`` 32 bytes, see :mod:`links.signing`): outgoing frames are signed; with
``require_signing=True`` unsigned or wrongly signed frames are refused before any callback sees them and
counted in ``ep.health`` (``unsigned_refused``, ``bad_signature_refused``).

Receiving has two paths that give the same messages, counters and signing verdicts:

* the **datagram fast path**: zenoh puts, UDP datagrams and in-memory writes deliver exactly one frame per
  chunk.  When the parser holds no partial frame and a chunk's magic byte and length byte (plus the signed
  flag) say it is exactly one MAVLink 2 (or 1) frame, the chunk goes straight to the frame decoder
  (:meth:`FrameCodec.decode`, i.e. ``MAVLink.decode()``: it checks the CRC and the signature), skipping the
  byte-stream state machine;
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

import operator
import struct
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


# -- the cached codec: pymavlink's generated tables, without its generic per-frame work ----------------------
class _Layout:
    """One message class's wire layout, read once from the generated class: its struct, CRC extra, the
    decode plan (``orders``/``lengths``, as ``MAVLink.decode`` walks them) and the pack plan (the fields in
    wire order, arrays element by element, as the generated ``pack`` passes them)."""

    __slots__ = ("cls", "msg_id", "unpacker", "size", "crc_extra", "plain", "identity", "order", "arrays",
                 "strings", "pack_fields", "getter", "wire_of_args")

    def __init__(self, cls) -> None:
        self.cls = cls
        self.msg_id = cls.id
        self.unpacker = cls.unpacker
        self.size = cls.unpacker.size
        self.crc_extra = bytes((cls.crc_extra,))
        order, lengths = list(cls.orders), list(cls.lengths)
        self.plain = sum(lengths) == len(lengths)          # no arrays (a char[] is one struct item)
        self.order = tuple(order)
        self.identity = order == list(range(len(order)))
        self.arrays = tuple((lengths[o], sum(lengths[:o])) for o in order)   # (L, tip) per field, decode order
        self.strings = "char" in cls.fieldtypes
        fields = []
        if not self.strings:   # the generated pack passes char[] fields through private raw attributes
            for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):   # both in wire order
                fields.extend([(name, None)] if not n else [(name, k) for k in range(n)])
        self.pack_fields = tuple(fields) if fields else None
        # no arrays: the fields in wire order in one C call
        self.getter = (operator.attrgetter(*[f for f, _ in fields]) if fields and all(k is None for _, k in fields)
                       else None)
        # the constructor's argument (fieldnames order) at each wire position, for pack_values
        self.wire_of_args = tuple(cls.fieldnames.index(f) for f, _ in fields) if self.getter else ()
        if len(fields) == 1:   # attrgetter of one name gives the value, not a 1-tuple
            one = self.getter
            self.getter = None if one is None else (lambda m, one=one: (one(m),))


class FrameCodec:
    """pymavlink's decode and pack of unsigned MAVLink 2 frames, bit for bit, at a fraction of the cost.

    ``MAVLink.decode`` and ``MAVLink_message._pack`` are generic: per frame they build struct formats,
    CRC objects, slices and a header object through several calls (a HIGHRES_IMU here: decode 12.6 µs
    against this codec's 5.4, pack 7.7 against 6.1; ``pack_values`` without the message 5.4 against
    pymavlink's encode and pack 9.7).
    This codec reads each message class's layout once (:class:`_Layout`), checks the X.25 CRC with the
    generated module's own ``mcrf4xx`` (fastcrc), and makes the same message object (the generated class's
    constructor, then ``_header``, ``_msgbuf``, ``_payload``, ``_crc``, ``_signed`` as ``decode`` sets
    them).  Anything else is pymavlink's own path: signed frames and any MAVLink object with a signing key
    (so every signature is verified, and every outgoing frame signed, by pymavlink and links.signing),
    MAVLink 1, ids the dialect lacks, a bad CRC (pymavlink raises its own MAVError), messages with char[]
    fields when packing, ``MAV_IGNORE_CRC``.  ``tests/links/test_frame_codec.py`` checks it against
    pymavlink with random field values for every message of the dialect."""

    def __init__(self, mod) -> None:
        self.mod = mod
        self._crc = getattr(mod, "mcrf4xx", None)
        self.enabled = (self._crc is not None and not getattr(mod, "MAVLINK_IGNORE_CRC", 0)
                        and float(getattr(mod, "WIRE_PROTOCOL_VERSION", "1.0")) == 2.0)
        self._header = mod.MAVLink_header
        self._map = mod.mavlink_map
        self._layouts: dict = {}
        self._head = struct.Struct("<BBBBBBBHB")

    def layout(self, msg_id: int) -> "_Layout | None":
        lay = self._layouts.get(msg_id)
        if lay is None and msg_id in self._map:
            lay = self._layouts[msg_id] = _Layout(self._map[msg_id])
        return lay

    def decode(self, mav, frame: bytearray):
        """``mav.decode(frame)`` for one whole frame: the same message (or the same exception)."""
        n = len(frame)
        if (not self.enabled or n < 12 or frame[0] != 0xFD or frame[2] or frame[1] != n - 12
                or mav.signing.secret_key is not None):
            return mav.decode(frame)
        msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
        lay = self._layouts.get(msg_id) or self.layout(msg_id)
        crc = frame[n - 2] | frame[n - 1] << 8
        if lay is None or self._crc(bytes(frame[1:n - 2]) + lay.crc_extra, 0xFFFF) != crc:
            return mav.decode(frame)   # an unknown id or a bad CRC: pymavlink's own answer
        mbuf = frame[10:n - 2]
        if len(mbuf) < lay.size:   # MAVLink 2 trims the payload's trailing zeros
            mbuf.extend(bytes(lay.size - len(mbuf)))
        t = lay.unpacker.unpack_from(mbuf)   # (a longer payload: its first ``size`` bytes, as decode takes)
        if lay.plain:
            tlist = list(t) if lay.identity else [t[o] for o in lay.order]
        else:
            tlist = []
            for L, tip in lay.arrays:
                field = t[tip]
                tlist.append(field if L == 1 or isinstance(field, bytes) else list(t[tip:tip + L]))
        if lay.strings:
            tlist = [e.rstrip(b"\x00") if isinstance(e, bytes) else e for e in tlist]
        try:
            m = lay.cls(*tlist)
        except Exception:
            return mav.decode(frame)   # pymavlink's MAVError for it
        m._signed = False
        m._msgbuf = frame
        m._payload = frame[6:n - 2]     # sic: MAVLink.decode's slice (from 6, also for MAVLink 2)
        m._crc = crc
        m._header = self._header(msg_id, 0, frame[3], frame[1], frame[4], frame[5], frame[6])
        return m

    def pack(self, mav, msg) -> bytes:
        """``msg.pack(mav)``: the same frame, and the same ``_header``, ``_payload``, ``_msgbuf``, ``_crc`` left
        on ``msg``."""
        cls = type(msg)
        msg_id = cls.id   # the class's: an instance's ``id`` may be a field (HIGHRES_IMU's sensor id)
        lay = (self._layouts.get(msg_id) or self.layout(msg_id)) if self.enabled else None
        if lay is None or lay.pack_fields is None or mav.signing.sign_outgoing or cls is not lay.cls:
            return msg.pack(mav)
        if lay.getter is not None:
            payload = lay.unpacker.pack(*lay.getter(msg))
        else:
            g = msg.__dict__
            payload = lay.unpacker.pack(*[g[name] if k is None else g[name][k] for name, k in lay.pack_fields])
        payload = payload.rstrip(b"\x00") or payload[:1]   # MAVLink 2 trims trailing zeros, keeps one byte
        buf, crc = self._frame(mav, lay, payload)
        msg._payload = payload
        msg._header = self._header(msg_id, 0, 0, len(payload), mav.seq, mav.srcSystem, mav.srcComponent)
        msg._crc = crc
        msg._msgbuf = buf
        return bytes(buf)

    def pack_values(self, mav, cls, values: tuple) -> bytes:
        """``cls(*values).pack(mav)``'s frame without making the message (``values`` in the constructor's order,
        all of them): for records that are only ever bytes, e.g. the tlog's own."""
        lay = (self._layouts.get(cls.id) or self.layout(cls.id)) if self.enabled else None
        if (lay is None or lay.getter is None or mav.signing.sign_outgoing or cls is not lay.cls
                or len(values) != len(lay.wire_of_args)):
            return self.pack(mav, cls(*values))
        payload = lay.unpacker.pack(*[values[i] for i in lay.wire_of_args])
        buf, _crc = self._frame(mav, lay, payload.rstrip(b"\x00") or payload[:1])
        return bytes(buf)

    def _frame(self, mav, lay: _Layout, payload: bytes) -> tuple[bytearray, int]:
        """Header, payload and CRC of a MAVLink 2 frame with ``mav``'s ids and sequence number."""
        msg_id = lay.msg_id
        buf = bytearray(self._head.pack(253, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                                        msg_id & 0xFFFF, msg_id >> 16))
        buf += payload
        crc = self._crc(bytes(buf[1:]) + lay.crc_extra, 0xFFFF)
        buf.append(crc & 0xFF)
        buf.append(crc >> 8)
        return buf, crc


_codecs: dict = {}


def frame_codec(mod=None) -> FrameCodec:
    """The :class:`FrameCodec` of the generated module ``mod`` (default: the project's dialect), made once."""
    mod = mod or dialect()
    codec = _codecs.get(id(mod))
    if codec is None or codec.mod is not mod:
        codec = _codecs[id(mod)] = FrameCodec(mod)
    return codec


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
        self._codec = frame_codec(mod)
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
        return self._write(self._codec.pack(self.mav, msg))

    def send_values(self, cls, values: tuple) -> bytes:
        """``send(cls(*values))`` without making the message (``values`` in the generated constructor's order,
        all of them): the frame :meth:`FrameCodec.pack_values` packs, written the same way."""
        return self._write(self._codec.pack_values(self.mav, cls, values))

    def _write(self, buf: bytes) -> bytes:
        mav = self.mav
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
                msg = self._codec.decode(mav, frame)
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
