"""The numbers both ends of the link agree on beyond the dialect's own enums: field masks, system and
component ids, the reference-aid unit and the layout of the control-session answer.

One home for each: the vehicle's agent writes them and the ground station reads them (and the tests check
them against the generated dialect's enums, ``tests/links/test_mavlink_constants.py``).  Plain integers, so
importing this costs nothing (the generated dialect is 1.8 MB of Python).
"""
from __future__ import annotations

# HIGHRES_IMU.fields_updated (common.xml HIGHRES_IMU_UPDATED_FLAGS): bits 0-5 x/y/z acceleration and rate,
# bits 6-8 the magnetometer's x/y/z.  The agent sets HIGHRES_IMU_MAG only on samples that carry a field.
HIGHRES_IMU_ACCEL_GYRO = 0x3F
HIGHRES_IMU_MAG = 0x1C0

# Ground-station ids.  255 is the ground station's system id by convention; component 190 is
# MAV_COMP_ID_MISSIONPLANNER (common.xml: "a ground control station"), the one QGroundControl uses.  MAVProxy's
# own defaults are 255/230 (its --source-system/--source-component); this project keeps 190 for itself.
GCS_SYSID = 255
GCS_COMPID = 190
# The ground station's estimate as --forward sends it: the vehicle's system id with MAV_COMP_ID_ONBOARD_COMPUTER,
# the convention for a companion estimator.
ESTIMATOR_COMPID = 191

# HOVER_CRICKET_FIX.unit_id of a reference position aid (the rotating platform's optical encoder, thesis
# section 6.2.1): not a Cricket listener, a position of the IMU point itself.
REFERENCE_UNIT_ID = 255

# COMMAND_ACK.result_param2 of MAV_CMD_HOVER_CONTROL_SESSION: (session & 0x7FFFFF) << 8 | refusal code, so a
# ground station can tell its own answer from that to another process with the same system and component ids.
SESSION_TAG_MASK = 0x7FFFFF
SESSION_TAG_SHIFT = 8


def session_ack_tag(session: int, code: int) -> int:
    """``result_param2`` of a control-session COMMAND_ACK: the session's low 23 bits and the refusal code."""
    return (int(session) & SESSION_TAG_MASK) << SESSION_TAG_SHIFT | int(code)


def session_of_ack_tag(result_param2: int) -> int:
    """The (low 23 bits of the) session a control-session COMMAND_ACK answers."""
    return (int(result_param2) >> SESSION_TAG_SHIFT) & SESSION_TAG_MASK
