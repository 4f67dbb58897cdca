"""The endpoint's datagram fast path (one whole frame per chunk -> ``MAVLink.decode``) against pymavlink's
stream parser (``parse_char``): the same chunks fed to an endpoint with ``fast_path=True`` and one with
``fast_path=False`` must give the same messages, the same health counters, the same pymavlink counters and
the same signing verdicts; and both must agree with a bare pymavlink parser fed the same bytes."""
from __future__ import annotations

import random

import pytest

from links.clock import VirtualClock
from links.endpoint import MavEndpoint
from links.mavlink_dialect import dialect
from links.signing import key_from_passphrase, setup_signing
from links.transport import memory_pair

KEY = key_from_passphrase("fast path key")
OTHER_KEY = key_from_passphrase("some other key")
T_SIGN = 400_000_000_000  # a fixed signing timestamp (10 µs units since 2015): same seed, same frames


class Feed:
    """A transport that hands chosen chunks to the endpoint, as a datagram or stream transport would."""

    name = "feed"

    def start(self, clock, on_bytes):
        self.on_bytes = on_bytes

    def write(self, data):
        pass

    def close(self):
        pass


def endpoint(fast: bool, **kw) -> tuple[MavEndpoint, Feed, list]:
    feed = Feed()
    ep = MavEndpoint(feed, VirtualClock(), src_system=255, src_component=190, fast_path=fast, **kw).start()
    ep.mav.signing.timestamp = T_SIGN - 100  # the receiver's own signing time: fixed, just before the senders'
    got: list = []
    ep.on_message(lambda m, t: got.append(m))
    return ep, feed, got


def sender(sysid=1, compid=1, key=None, t_sign=T_SIGN):
    mav = dialect().MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        setup_signing(mav, key, initial_timestamp=t_sign)
    return mav


def pack(mav, msg, v1=False) -> bytes:
    buf = msg.pack(mav, force_mavlink1=v1)
    mav.seq = (mav.seq + 1) % 256
    return bytes(buf)


def unknown_frame(mav_src) -> bytes:
    """A real frame of a message our dialect does not know (ardupilotmega's AHRS, id 163), packed by pymavlink."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    other = apm.MAVLink(None, srcSystem=mav_src.srcSystem, srcComponent=mav_src.srcComponent)
    other.seq = mav_src.seq
    mav_src.seq = (mav_src.seq + 1) % 256
    return bytes(apm.MAVLink_ahrs_message(0.1, 0.2, 0.3, 0.4, 0.5, 1.5, 2.5).pack(other))


def view(msg) -> tuple:
    """Everything a callback can see of a message."""
    h = msg._header
    return (msg.get_type(), msg.to_dict(), bytes(msg.get_msgbuf()), msg._signed, h.seq, h.srcSystem, h.srcComponent, h.incompat_flags)


def state(ep: MavEndpoint) -> dict:
    mav, s = ep.mav, ep.mav.signing
    return {"health": ep.health.snapshot(), "seqs": dict(ep.health._last_seq),
            "mav": (mav.total_bytes_received, mav.total_packets_received, mav.total_receive_errors, mav.buf_len()),
            "signing": (s.sig_count, s.goodsig_count, s.badsig_count, s.unsigned_count, s.reject_count,
                        s.timestamp, dict(s.stream_timestamps))}


def feed_both(chunks, **kw):
    fast, f_feed, f_got = endpoint(True, **kw)
    slow, s_feed, s_got = endpoint(False, **kw)
    for c in chunks:
        f_feed.on_bytes(c)
        s_feed.on_bytes(c)
    assert [view(m) for m in f_got] == [view(m) for m in s_got]
    assert state(fast) == state(slow)
    assert slow.fast_frames == 0
    return fast, f_got


def bare_pymavlink(chunks, key=None, require=False) -> list:
    """pymavlink alone (robust parsing), the library's own verdicts on the same bytes."""
    mav = dialect().MAVLink(None, srcSystem=255, srcComponent=190)
    mav.robust_parsing = True
    if key is not None:
        setup_signing(mav, key, require_signing=require, initial_timestamp=T_SIGN - 100)
    out = []
    for c in chunks:
        for m in mav.parse_buffer(c) or []:
            if m.get_type() != "BAD_DATA":
                out.append(view(m))
    return out


def mixed_frames():
    a, b = sender(1, 1), sender(2, 1)
    frames = {
        "hb": pack(a, a.heartbeat_encode(11, 0, 0, 7, 0)),
        "timesync": pack(a, a.timesync_encode(0, 123456789)),
        "v1": pack(b, b.heartbeat_encode(11, 0, 0, 8, 0), v1=True),
        "dialect": pack(a, a.hover_cricket_fix_encode(5, 1, 4, 1, 1.25, 2.5, 0.5)),
        "unknown": unknown_frame(a),
        "statustext": pack(b, b.statustext_encode(6, b"fast path")),
    }
    return a, b, frames


def test_clean_frames_take_the_fast_path_and_match_the_stream_parser():
    _, _, frames = mixed_frames()
    chunks = list(frames.values())
    ep, got = feed_both(chunks)
    assert ep.fast_frames == len(chunks)
    assert [m.get_type() for m in got] == ["HEARTBEAT", "TIMESYNC", "HEARTBEAT", "HOVER_CRICKET_FIX",
                                           "UNKNOWN_163", "STATUSTEXT"]
    assert got[3].x == pytest.approx(1.25) and got[5].text == "fast path"
    assert [view(m) for m in got] == bare_pymavlink(chunks)
    assert ep.health.msgs_in == 6 and ep.health.bytes_in == sum(map(len, chunks))
    assert ep.health.lost == 0 and ep.health.garbage_bytes == 0


def test_bad_crc_truncated_garbage_and_bad_flags():
    a, _, frames = mixed_frames()
    bad_crc = bytearray(frames["timesync"])
    bad_crc[12] ^= 0x55  # a payload byte: the length still says "one frame", the CRC does not
    bad_flags = bytearray(pack(a, a.heartbeat_encode(11, 0, 0, 9, 0)))
    bad_flags[2] |= 0x02  # an incompat flag nobody defines
    lookalike = bytes([0xFD, 3, 0, 0, 0, 1, 1, 0, 0, 0, 9, 9, 9, 0x12, 0x34])  # magic + length fit, CRC not
    truncated = frames["hb"][:-3]
    chunks = [bytes(bad_crc), frames["hb"], bytes(bad_flags), lookalike, truncated, b"\x00garbage\x01",
              frames["dialect"], frames["statustext"]]
    ep, got = feed_both(chunks)
    h = ep.health
    # the flipped byte, the look-alike, and the truncated heartbeat completed by the garbage that followed it
    # (pymavlink's parser takes the header's length, so the frame it cuts fails its CRC)
    assert h.crc_failures == 3
    assert ep.fast_frames == 6  # all but the truncated frame and the garbage (the parser is empty again after)
    assert h.garbage_bytes == sum(map(len, chunks)) - sum(len(m.get_msgbuf()) for m in got)
    assert [m.get_type() for m in got] == ["HEARTBEAT", "HOVER_CRICKET_FIX", "STATUSTEXT"]
    assert [view(m) for m in got] == bare_pymavlink(chunks)


def test_split_and_coalesced_chunks_fall_back_to_the_stream_parser():
    _, _, frames = mixed_frames()
    hb, ts = frames["hb"], frames["timesync"]
    chunks = [hb + ts, ts[:5], ts[5:], hb[:1], hb[1:], frames["dialect"], b"\xfd", frames["v1"]]
    ep, got = feed_both(chunks)
    # only the whole frame arriving with the parser empty took the fast path
    assert ep.fast_frames == 1
    assert [view(m) for m in got] == bare_pymavlink(chunks)


@pytest.mark.parametrize("require", [True, False])
def test_signing_verdicts_match(require):
    good, wrong, plain = sender(1, 1, KEY), sender(1, 2, OTHER_KEY), sender(1, 3)
    stale = sender(1, 4, KEY, t_sign=T_SIGN - 7_000_000)  # a new stream 70 s behind: older than a minute
    g = [pack(good, good.heartbeat_encode(11, 0, 0, i, 0)) for i in range(4)]
    chunks = [g[0], pack(wrong, wrong.heartbeat_encode(11, 0, 0, 50, 0)),
              pack(stale, stale.heartbeat_encode(11, 0, 0, 70, 0)),
              pack(plain, plain.heartbeat_encode(11, 0, 0, 60, 0)), g[1], g[1],  # a replay: stale timestamp
              g[3], g[2],  # out of order: the older timestamp is refused
              pack(good, good.timesync_encode(1, 2))]
    ep, got = feed_both(chunks, signing_key=KEY, require_signing=require)
    assert ep.fast_frames == len(chunks)
    h = ep.health
    if require:
        assert [m.custom_mode for m in got if m.get_type() == "HEARTBEAT"] == [0, 1, 3]
        # signed but refused: the wrong key, the stale stream, the replay, the older timestamp
        assert (h.unsigned_refused, h.bad_signature_refused) == (1, 4)
    else:
        assert len(got) == len(chunks) and h.signature_refused == 0
    assert [m._signed for m in got if m.get_srcComponent() == 1 and m.get_type() == "HEARTBEAT"][:2] == [True, True]
    assert [view(m) for m in got] == bare_pymavlink(chunks, key=KEY, require=require)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_line_noise_same_verdicts(seed):
    """Random frames, some corrupted, cut or glued, with noise between them: both paths agree exactly."""
    rng = random.Random(seed)
    a, b = sender(1, 1, KEY), sender(3, 1)
    chunks = []
    for i in range(400):
        src = a if rng.random() < 0.5 else b
        kind = rng.randrange(4)
        if kind == 0:
            f = bytearray(pack(src, src.heartbeat_encode(11, 0, 0, i, 0)))
        elif kind == 1:
            f = bytearray(pack(src, src.timesync_encode(i, rng.getrandbits(63))))
        elif kind == 2:
            f = bytearray(pack(src, src.hover_cricket_fix_encode(i, 0, 3, 1, rng.random(), rng.random(), 0.0)))
        else:
            f = bytearray(pack(src, src.heartbeat_encode(11, 0, 0, i, 0), v1=True))
        r = rng.random()
        if r < 0.1:
            f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)  # a flipped bit anywhere, header included
        elif r < 0.15:
            continue  # lost: a sequence gap
        if rng.random() < 0.05:
            f += bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 6)))
        cut = rng.random()
        if cut < 0.1 and len(f) > 2:
            k = rng.randrange(1, len(f))
            chunks += [bytes(f[:k]), bytes(f[k:])]
        elif cut < 0.2 and chunks:
            chunks[-1] += bytes(f)
        else:
            chunks.append(bytes(f))
    for require in (False, True):
        ep, got = feed_both(chunks, signing_key=KEY, require_signing=require)
        assert ep.fast_frames > len(chunks) // 2
        assert [view(m) for m in got] == bare_pymavlink(chunks, key=KEY, require=require)
        h = ep.health
        assert h.lost > 0 and h.crc_failures > 0 and h.msgs_in == len(got)
        assert h.bytes_in == sum(map(len, chunks))
        if not require:  # every byte is a delivered message or counted as skipped (refused frames are neither)
            assert h.garbage_bytes == h.bytes_in - sum(len(m.get_msgbuf()) for m in got) - ep.mav.buf_len()


def test_memory_link_uses_the_fast_path_with_health_as_before():
    clock = VirtualClock()
    a, b = memory_pair()
    gs = MavEndpoint(a, clock, src_system=255).start()
    veh = MavEndpoint(b, clock, src_system=1).start()
    got = []
    gs.on_message(lambda m, t: got.append(m.custom_mode))
    for i in range(50):
        clock.call_at(i * 0.02, lambda i=i: veh.send(veh.mav.heartbeat_encode(11, 0, 0, i, 0)))
    clock.run_until(1.0)
    assert got == list(range(50)) and gs.fast_frames == 50
    h = gs.health.snapshot()
    assert h["msgs_in_per_s"] == pytest.approx(50, rel=0.05)
    assert h["bytes_in_per_s"] == pytest.approx(50 * len(veh.mav.heartbeat_encode(11, 0, 0, 0, 0).pack(veh.mav)),
                                                rel=0.05)
    assert h["msgs_out_per_s"] == 0 and veh.health.snapshot()["msgs_out_per_s"] == pytest.approx(50, rel=0.05)


def test_a_stream_never_cut_on_a_frame_boundary_keeps_a_bounded_buffer():
    """Serial bytes cut so that a partial frame is always pending: pymavlink alone would keep every byte ever
    received (it frees its buffer only when a chunk ends on a frame boundary); the endpoint drops the parsed
    bytes, and every message still arrives, in order."""
    from links import endpoint as endpoint_mod

    ep, feed, got = endpoint(False)
    mav = sender()
    stream = b"".join(mav.heartbeat_encode(6, 8, 0, i, 4).pack(mav) for i in range(3000))
    rng = random.Random(5)
    held = []
    i = 0
    while i < len(stream):
        n = rng.randint(1, 40)
        if (i + n) % 21 == 0 and i + n < len(stream):    # heartbeats are 21 bytes: never end on a boundary
            n += 1
        feed.on_bytes(stream[i:i + n])
        i += n
        held.append(len(ep.mav.buf))
    assert [m.custom_mode for m in got] == list(range(3000))
    assert max(held) <= endpoint_mod._COMPACT_AFTER + 2 * 21 + 40
    assert len(stream) > 10 * endpoint_mod._COMPACT_AFTER        # pymavlink alone would have held it all
