"""Angles and frames the whole ground station shares: the INS, the control laws, the telemetry and the codec.

Frames (thesis ch. 2): body X nose, Y starboard, Z down; room x, y on the floor, z down; heading theta from room
x toward room y (clockwise seen from above).  Plain floats on the per-sample paths; :func:`wrap_angle` also
takes arrays (the metrics' columns).
"""
from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """An angle (rad) wrapped to (-pi, pi]: a float for a number, an array for anything else (array-like).

    The two branches are the same arithmetic (fmod, then + 2 pi where the remainder is not positive, - pi),
    so a value wraps to the same bits either way."""
    if isinstance(a, (float, int)):
        a = math.fmod(a + math.pi, TWO_PI)
        if a <= 0.0:
            a += TWO_PI
        return a - math.pi
    a = np.asarray(a, dtype=float)
    w = np.mod(a + math.pi, TWO_PI) - math.pi
    return np.where(w == -math.pi, math.pi, w)


def rotate_body_to_room(theta: float, bx: float, by: float) -> tuple[float, float]:
    """B(theta) of eq. 3.6 applied to a body vector: room = B(theta) body (any planar rotation by theta rad)."""
    c = math.cos(theta)
    s = math.sin(theta)
    return c * bx - s * by, s * bx + c * by
