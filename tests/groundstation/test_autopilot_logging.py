"""A diverged estimate can make a law ask for forces beyond float32; the ground station's HOVER_CONTROL log
record (mavlink_codec.hover_control_message) must still pack (issue 13: no traceback, every step logged)."""
import math

from groundstation.mavlink_codec import FLOAT32_MAX, hover_control_message
from links.mavlink_dialect import dialect


def test_huge_forces_pack_into_hover_control_as_the_float32_limit():
    m = dialect()
    mav = m.MAVLink(None, 255, 190)
    frame = hover_control_message(mav, 1, 0, 0, 1e39, -1e300, 1.5, float("nan")).pack(mav)
    back = m.MAVLink(None, 1, 1).decode(bytearray(frame))
    assert back.fx_cmd == FLOAT32_MAX and back.fy_cmd == -FLOAT32_MAX and back.fx_applied == 1.5
    assert math.isnan(back.fy_applied)
