"""links/mavlink_constants.py: the numbers both ends share agree with the generated dialect's enums."""
from hypothesis import given, strategies as st

from links import mavlink_constants as C
from links.mavlink_dialect import dialect

M = dialect()


def test_highres_imu_masks_are_the_dialects_flags():
    accel_gyro = (M.HIGHRES_IMU_UPDATED_XACC | M.HIGHRES_IMU_UPDATED_YACC | M.HIGHRES_IMU_UPDATED_ZACC
                  | M.HIGHRES_IMU_UPDATED_XGYRO | M.HIGHRES_IMU_UPDATED_YGYRO | M.HIGHRES_IMU_UPDATED_ZGYRO)
    mag = M.HIGHRES_IMU_UPDATED_XMAG | M.HIGHRES_IMU_UPDATED_YMAG | M.HIGHRES_IMU_UPDATED_ZMAG
    assert C.HIGHRES_IMU_ACCEL_GYRO == accel_gyro
    assert C.HIGHRES_IMU_MAG == mag
    assert C.HIGHRES_IMU_ACCEL_GYRO & C.HIGHRES_IMU_MAG == 0


def test_component_ids_are_the_dialects():
    assert C.GCS_COMPID == M.MAV_COMP_ID_MISSIONPLANNER
    assert C.ESTIMATOR_COMPID == M.MAV_COMP_ID_ONBOARD_COMPUTER


@given(st.integers(0, 2**32 - 1), st.integers(0, 255))
def test_session_tag_round_trip(session, code):
    tag = C.session_ack_tag(session, code)
    assert tag & 0xFF == code
    assert C.session_of_ack_tag(tag) == session & C.SESSION_TAG_MASK
    assert tag < 2**31            # fits COMMAND_ACK.result_param2 (int32)
