"""groundstation/geometry.py: the one angle wrap gives the same bits for a float as for an array, and B(theta)."""
import math

import numpy as np
from hypothesis import given, strategies as st

from groundstation.geometry import rotate_body_to_room, wrap_angle

angles = st.floats(-1e3, 1e3, allow_nan=False) | st.sampled_from([math.pi, -math.pi, 3 * math.pi, 0.0, -0.0])


@given(st.lists(angles, min_size=1, max_size=20))
def test_float_and_array_wraps_agree_bit_for_bit(values):
    arr = wrap_angle(np.array(values))
    for v, w in zip(values, arr):
        s = wrap_angle(v)
        assert isinstance(s, float)
        assert s == float(w)
        assert -math.pi < s <= math.pi
        assert math.isclose(math.remainder(s - v, 2 * math.pi), 0.0, abs_tol=1e-9)


def test_boundaries():
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    assert wrap_angle(0) == 0.0


@given(st.floats(-10, 10), st.floats(-5, 5), st.floats(-5, 5))
def test_rotation_keeps_length_and_turns_x_to_the_heading(theta, bx, by):
    rx, ry = rotate_body_to_room(theta, bx, by)
    assert math.isclose(math.hypot(rx, ry), math.hypot(bx, by), rel_tol=1e-12, abs_tol=1e-12)
    ux, uy = rotate_body_to_room(theta, 1.0, 0.0)
    assert math.isclose(math.atan2(uy, ux), math.remainder(theta, 2 * math.pi), abs_tol=1e-12) or \
        abs(abs(theta % (2 * math.pi)) - math.pi) < 1e-9
