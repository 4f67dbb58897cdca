"""The endpoint's cached codec (links.endpoint.FrameCodec) against pymavlink, the reference: for random field
values of every message of the dialect, its pack gives pymavlink's frame byte for byte (and leaves the same
header, payload and CRC on the message) and its decode gives pymavlink's message (every field, the header, the
buffers); bad CRCs, unknown ids and truncated payloads get pymavlink's own answers; signing stays pymavlink's."""
from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from links.clock import VirtualClock
from links.endpoint import MavEndpoint, frame_codec
from links.mavlink_dialect import dialect
from links.signing import setup_signing
from links.transport import memory_pair

MOD = dialect()
CODEC = frame_codec(MOD)
CLASSES = sorted(MOD.mavlink_map.values(), key=lambda c: c.id)
INTS = {"uint8_t": (0, 2**8 - 1), "int8_t": (-2**7, 2**7 - 1), "uint16_t": (0, 2**16 - 1),
        "int16_t": (-2**15, 2**15 - 1), "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1),
        "uint64_t": (0, 2**64 - 1), "int64_t": (-2**63, 2**63 - 1)}
HOT = [MOD.MAVLink_highres_imu_message, MOD.MAVLink_hover_cricket_fix_message,
       MOD.MAVLink_hover_cricket_ranges_message, MOD.MAVLink_hover_actuator_cmd_message,
       MOD.MAVLink_attitude_message, MOD.MAVLink_local_position_ned_message, MOD.MAVLink_hover_control_message]


def _scalar(ftype: str):
    if ftype in INTS:
        lo, hi = INTS[ftype]
        # extremes and zeros are where trailing-zero trimming and sign handling differ
        return st.one_of(st.integers(lo, hi), st.sampled_from([lo, hi, 0]))
    if ftype == "float":
        return st.one_of(st.floats(width=32), st.just(0.0))
    if ftype == "double":
        return st.one_of(st.floats(), st.just(0.0))
    raise AssertionError(ftype)


def _field(cls, i: int):
    name = cls.fieldnames[i]     # fieldtypes follow fieldnames, array_lengths the wire order
    ftype, n = cls.fieldtypes[i], cls.array_lengths[cls.ordered_fieldnames.index(name)]
    if ftype == "char":
        return st.binary(max_size=n or 1).map(lambda b: b.replace(b"\x00", b"a"))
    if n:
        return st.lists(_scalar(ftype), min_size=n, max_size=n)
    return _scalar(ftype)


@st.composite
def messages(draw, classes=CLASSES):
    cls = draw(st.sampled_from(classes))
    values = [draw(_field(cls, i)) for i in range(len(cls.fieldnames))]
    return cls, values


ids = st.tuples(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255))   # seq, system, component


def _mav(seq, system, component):
    mav = MOD.MAVLink(None, srcSystem=system, srcComponent=component, use_native=False)
    mav.seq = seq
    return mav


def _same(a, b) -> None:
    """Two decoded (or packed) messages are the same: type, every field (NaN as NaN), header and buffers."""
    assert type(a) is type(b) and a.get_type() == b.get_type()
    assert list(vars(a)) == list(vars(b))      # the same attributes, set in the same order
    for name, value in vars(a).items():
        if name != "_header":
            assert repr(value) == repr(getattr(b, name)), name
    assert vars(a._header) == vars(b._header)
    assert bytes(a._payload) == bytes(b._payload) and bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
    assert type(a.get_msgbuf()) is type(b.get_msgbuf())
    assert a._crc == b._crc and a._signed == b._signed and a._link_id == b._link_id


def _pack_both(cls, values, seq, system, component):
    ref_msg, fast_msg = cls(*values), cls(*values)
    ref = ref_msg.pack(_mav(seq, system, component))
    fast = CODEC.pack(_mav(seq, system, component), fast_msg)
    return ref_msg, ref, fast_msg, fast


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(messages(), ids)
def test_pack_and_decode_are_pymavlinks_for_every_message(m, i):
    cls, values = m
    try:
        ref_msg, ref, fast_msg, fast = _pack_both(cls, values, *i)
    except Exception as exc:   # a value pymavlink cannot pack (e.g. a char field's str handling): ours neither
        with pytest.raises(type(exc)):
            CODEC.pack(_mav(*i), cls(*values))
        return
    assert fast == ref and type(fast) is bytes
    _same(fast_msg, ref_msg)
    got = CODEC.decode(_mav(0, 255, 190), bytearray(ref))
    _same(got, _mav(0, 255, 190).decode(bytearray(ref)))


@settings(max_examples=300, deadline=None)
@given(messages(HOT), ids)
def test_the_hot_messages_in_particular(m, i):
    """The messages the control loop moves every sample and every step (HIGHRES_IMU, the Cricket messages,
    the command, the tlog's estimate records), with NaN and infinities among the floats."""
    cls, values = m
    ref_msg, ref, fast_msg, fast = _pack_both(cls, values, *i)
    assert fast == ref
    _same(fast_msg, ref_msg)
    _same(CODEC.decode(_mav(0, 255, 190), bytearray(ref)), _mav(0, 255, 190).decode(bytearray(ref)))


@settings(max_examples=200, deadline=None)
@given(messages(HOT), st.integers(0, 200), st.integers(0, 255), st.integers(1, 255))
def test_a_corrupted_frame_gets_pymavlinks_answer(m, pos, xor_seed, flip):
    """A flipped byte anywhere (header, payload, CRC): the same message or the same MAVError text."""
    cls, values = m
    frame = bytearray(cls(*values).pack(_mav(3, 1, 1)))
    frame[pos % len(frame)] ^= flip
    outcomes = []
    for decode in (lambda f: _mav(0, 255, 190).decode(f), lambda f: CODEC.decode(_mav(0, 255, 190), f)):
        try:
            outcomes.append(("msg", decode(bytearray(frame))))
        except Exception as exc:
            outcomes.append(("error", type(exc).__name__, str(exc)))
    if outcomes[0][0] == "msg" and outcomes[1][0] == "msg":
        a, b = outcomes[0][1], outcomes[1][1]
        assert a.get_type() == b.get_type()
        if not a.get_type().startswith("UNKNOWN_"):
            _same(a, b)
    else:
        assert outcomes[0] == outcomes[1]


def test_a_longer_payload_than_the_struct_decodes_as_pymavlink_does():
    """A sender with a newer dialect appends fields: the known ones are read, the rest ignored, both ways."""
    msg = MOD.MAVLink_hover_cricket_fix_message(123, 1, 4, 1, 1.0, 2.0, 0.5)
    frame = bytearray(msg.pack(_mav(0, 1, 1)))
    payload = bytes(frame[10:-2]).ljust(msg.unpacker.size, b"\0") + b"\x07\x08"
    mav = _mav(0, 1, 1)
    head = bytearray(frame[:10])
    head[1] = len(payload)
    body = head + payload
    crc = MOD.x25crc(bytes(body[1:]))
    crc.accumulate(bytes((msg.crc_extra,)))
    longer = body + bytes((crc.crc & 0xFF, crc.crc >> 8))
    _same(CODEC.decode(mav, bytearray(longer)), _mav(0, 1, 1).decode(bytearray(longer)))


def test_signed_frames_go_through_pymavlinks_signing_both_ways():
    """With a key, every frame is signed by pymavlink on the way out and verified on the way in (the codec
    steps aside): a signed stream arrives, a frame signed with another key is refused."""
    key, other = bytes(range(32)), bytes(range(1, 33))
    clock = VirtualClock()
    a, b = memory_pair()
    tx = MavEndpoint(a, clock, src_system=1, signing_key=key).start()
    rx = MavEndpoint(b, clock, src_system=255, signing_key=key, require_signing=True).start()
    got = []
    rx.on_message(lambda msg, t: got.append(msg))
    frames = [tx.send(tx.mav.highres_imu_encode(k, *([0.5] * 13), 0x3F)) for k in range(3)]
    clock.run_until(clock.now() + 0.1)
    assert all(f[2] & 0x01 and len(f) == f[1] + 12 + 13 for f in frames)   # signed MAVLink 2
    assert [m.time_usec for m in got] == [0, 1, 2] and all(m._signed for m in got)
    intruder = MavEndpoint(memory_pair()[0], clock, src_system=1, signing_key=other)
    rx._on_bytes(intruder._codec.pack(intruder.mav, intruder.mav.highres_imu_encode(9, *([0.0] * 13), 0)))
    assert [m.time_usec for m in got] == [0, 1, 2] and rx.health.bad_signature_refused == 1
    unsigned = MavEndpoint(memory_pair()[0], clock, src_system=1)
    rx._on_bytes(unsigned._codec.pack(unsigned.mav, unsigned.mav.highres_imu_encode(9, *([0.0] * 13), 0)))
    assert len(got) == 3 and rx.health.unsigned_refused == 1


def test_the_codec_is_made_once_per_dialect_and_steps_aside_for_mavlink1():
    assert frame_codec() is frame_codec(MOD) is CODEC and CODEC.enabled
    mav = _mav(0, 1, 1)
    v1 = MOD.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav, force_mavlink1=True)
    _same(CODEC.decode(_mav(0, 255, 190), bytearray(v1)), _mav(0, 255, 190).decode(bytearray(v1)))
    assert math.isnan(CODEC.decode(_mav(0, 9, 9), bytearray(
        CODEC.pack(_mav(0, 1, 1), MOD.MAVLink_attitude_message(1, float("nan"), 0, 0, 0, 0, 0)))).roll)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(messages(), ids)
def test_pack_values_gives_the_frame_of_the_message_it_does_not_make(m, i):
    """pack_values(mav, cls, values) == cls(*values).pack(mav), for every message (those it cannot pack from
    the values alone, e.g. char[] fields, it packs through the message)."""
    cls, values = m
    try:
        ref = cls(*values).pack(_mav(*i))
    except Exception as exc:
        with pytest.raises(type(exc)):
            CODEC.pack_values(_mav(*i), cls, tuple(values))
        return
    assert CODEC.pack_values(_mav(*i), cls, tuple(values)) == ref


def test_send_values_writes_the_frame_send_would_and_counts_it():
    clock = VirtualClock()
    got = []
    a, b = memory_pair()
    ep = MavEndpoint(a, clock, src_system=255, src_component=190).start()
    MavEndpoint(b, clock, src_system=1).start().on_message(lambda m, t: got.append(m))
    values = (123456, 1, 1, 7, 1500.0, -2500.0, 1, 0xDEADBEEF)
    ref = MOD.MAVLink_hover_actuator_cmd_message(*values).pack(_mav(0, 255, 190))
    assert ep.send_values(MOD.MAVLink_hover_actuator_cmd_message, values) == ref
    assert ep.send(MOD.MAVLink_hover_actuator_cmd_message(*values)) == \
        MOD.MAVLink_hover_actuator_cmd_message(*values).pack(_mav(1, 255, 190))   # the next sequence number
    clock.run_until(clock.now() + 0.01)
    assert [(m.seq, m.thrust_rpm, m.session) for m in got] == [(7, -2500.0, 0xDEADBEEF)] * 2
    assert ep.health.msgs_out == 2 and ep.mav.seq == 2
