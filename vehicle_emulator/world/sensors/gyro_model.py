"""Gyro dynamics of the 3DM-GX1, thesis eq. 6.2, with the two-sample delay removed before that fit (6.2.1.3).

    y(n) = 0.3236 z^2 / (z^2 - 0.9805 z + 0.2898) u(n),   output = y(n - 2)

u is the true angular rate sampled at the IMU tick (6.5536 ms).  Note the model's DC gain
0.3236 / (1 - 0.9805 + 0.2898) = 1.046, which is the thesis's fit (Table 6.5 measures 1.05 at 5 Hz).
"""
from __future__ import annotations

EQ62_B0 = 0.3236
EQ62_A1 = -0.9805
EQ62_A2 = 0.2898
EQ62_DELAY_SAMPLES = 2


def gyro_eq62_dc_gain() -> float:
    return EQ62_B0 / (1.0 + EQ62_A1 + EQ62_A2)


class GyroDynamics:
    """Direct-form recursion of eq. 6.2 followed by a pure delay of ``delay`` samples.

    ``enabled=False`` gives the identity (an ideal gyro) with the same delay line.
    """

    __slots__ = ("enabled", "y1", "y2", "delay", "_buf", "_i")

    def __init__(self, initial_rate: float = 0.0, delay: int = EQ62_DELAY_SAMPLES, enabled: bool = True) -> None:
        self.enabled = enabled
        y0 = initial_rate * (gyro_eq62_dc_gain() if enabled else 1.0)   # start in steady state
        self.y1 = self.y2 = y0
        self.delay = max(0, int(delay))
        self._buf = [y0] * self.delay
        self._i = 0

    def update(self, u: float) -> float:
        if self.enabled:
            y = EQ62_B0 * u - EQ62_A1 * self.y1 - EQ62_A2 * self.y2
            self.y2, self.y1 = self.y1, y
        else:
            y = u
        if not self.delay:
            return y
        i = self._i
        out = self._buf[i]
        self._buf[i] = y
        self._i = (i + 1) % self.delay
        return out
