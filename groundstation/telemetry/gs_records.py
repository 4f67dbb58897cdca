"""The ground station's own records in the tlog: a listener of the autopilot's control steps.

Per step (``on_step``, subscribed to :meth:`groundstation.autopilot.Autopilot.subscribe`): the estimate the step
used (ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT with a room origin) and then the step itself
(HOVER_CONTROL: law, phase, forces asked for and allocated) — in that order, since ``hover-gs replay`` pairs each
step with the estimate logged before it.  Besides: the mission's start marker and the ground station's events
as STATUSTEXT.  None of it goes up the link: the records have their own packer (system 255, component 190, own
sequence numbers; the endpoint's :class:`~links.endpoint.FrameCodec`) and are written with the ``on_raw(t, frame, link)`` the tlog writer gives.
"""
from __future__ import annotations

from typing import Callable

from links.endpoint import frame_codec
from links.mavlink_constants import GCS_COMPID, GCS_SYSID

from ..mavlink_codec import estimate_fields, hover_control_fields, statustext_messages
from .tlog import LINK_MAIN, mission_statustext


class GroundStationLog:
    """``on_raw(t, frame, link)``: the tlog's writer; ``mavlink``: the dialect module (its ``MAVLink`` packs);
    ``room_origin``: a :class:`~groundstation.telemetry.room_origin.RoomOrigin` or None (no GLOBAL_POSITION_INT)."""

    def __init__(self, clock, on_raw: Callable, mavlink, room_origin=None) -> None:
        self.clock = clock
        self.on_raw = on_raw
        self.room_origin = room_origin
        self._mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        codec = frame_codec(mavlink)   # the endpoint's cached packer: pymavlink's frames, cheaper
        self._pack = codec.pack
        self._pack_values = codec.pack_values
        self._classes = {name: mavlink.mavlink_map[getattr(mavlink, "MAVLINK_MSG_ID_" + name)]
                         for name in ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "HOVER_CONTROL")}
        self._text_id = 0

    def log(self, msg) -> None:
        """One ground-station message into the tlog at the clock's time (packed here, never sent)."""
        mav = self._mav
        buf = self._pack(mav, msg)
        mav.seq = (mav.seq + 1) % 256
        self.on_raw(self.clock.now(), bytes(buf), LINK_MAIN)

    def log_values(self, name: str, values: tuple) -> None:
        """:meth:`log` of the message ``name`` with these field values (packed without making the message)."""
        mav = self._mav
        buf = self._pack_values(mav, self._classes[name], values)
        mav.seq = (mav.seq + 1) % 256
        self.on_raw(self.clock.now(), buf, LINK_MAIN)

    def on_step(self, step) -> None:
        """A control step (:class:`groundstation.autopilot.ControlStep`): its estimate, then HOVER_CONTROL."""
        now = step.t_clock
        est = step.est
        out = step.out
        for name, values in estimate_fields(int(now * 1e3), est.x, est.y, est.theta, est.vx, est.vy, est.omega,
                                            self.room_origin):
            self.log_values(name, values)
        self.log_values(*hover_control_fields(int(now * 1e6), getattr(out, "law_id", 0), step.phase, out.fx, out.fy,
                                              step.cmd.fx_applied, step.cmd.fy_applied))

    def mission_start(self, mission_name: str) -> None:
        """"hover-gs mission NAME": the mission's time origin in the tlog (``hover-gs replay``)."""
        self.log(mission_statustext(self._mav, mission_name))

    def statustext(self, text: str, severity: int = 4) -> None:
        """A ground-station event as STATUSTEXT (chunked over 50 bytes, each chunked text its own id)."""
        text_id = self._text_id % 65535 + 1
        msgs = statustext_messages(self._mav, text, severity, text_id)
        if len(msgs) > 1:
            self._text_id = text_id
        for m in msgs:
            self.log(m)
