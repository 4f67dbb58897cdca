"""Link-shaper profiles: the thesis's measured Bluetooth links, its simulator's delay chains, serial pacing.

A :class:`LinkProfile` holds one :class:`DirectionParams` per direction (``up`` = ground station → vehicle,
``down`` = vehicle → ground station), the vocabulary of Kulis (2006) §5.3.6.  :mod:`links.shaper` turns a
profile into delivery times.

Sources (all times in ms):

* **Table 5.1** (§5.3.6): uplink and downlink mean, standard deviation, min and max for each device pairing and
  uplink/downlink data rate.  Each direction's one-way delay is drawn from a four-parameter Beta distribution on
  ``[min, max]`` whose two shape parameters are fitted by moments, so the distribution has exactly the table's
  mean and std and never leaves its min/max.  The table's delays are skewed (the mean sits 1.5–2 std above the
  min and 3–5 std below the max); the Beta reproduces that skew, a normal would not.
* **Fig. 5.4** (round trip vs downlink data rate): the rate-dependent profiles ``f2m-linksys`` and ``f2m-f2m``
  interpolate each statistic between the rates the table measured (16.2, 22.0, 41.0 kbps) at the downlink data
  rate actually flowing through the shaper, and hold the end values outside that range (the thesis measured
  nothing beyond it).  ``f2m-linksys@30`` fixes the rate at 30 kbps instead.
* **The thesis simulator** (§6.1.1, Figs. 6.3–6.4): "downlink: a chain of 6 delay elements at the 6 ms IMU
  rate; uplink: 2 delay elements at the 20 ms servo update rate" — constant 36 ms down, 40 ms up.
* **Serial pacing**: bytes leave at the line rate (8N1: 10 bits per byte), 115.2 kbps as the thesis's serial
  devices (§5.3.6), or any rate (``baud=`` of the shaper, e.g. the 22–41 kbps the Bluetooth links carried).

Data rates here are line rates: bits on an 8N1 serial line, 10 per byte, as the thesis's 115.2 kbps devices
carried them (its 2.9 kbps uplink is ~6-byte commands at 50 Hz on such a line).

RFCOMM is a reliable stream: the Bluetooth profiles never lose or corrupt a byte; their "loss" is a stall
followed by a burst (``stall_*``).  Only the raw serial profile corrupts bytes (``bit_error_rate``).
"""
from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field, replace

import numpy as np

BITS_PER_BYTE_8N1 = 10


@dataclass(frozen=True)
class DelayStats:
    """One-way delay statistics in ms (a row of Table 5.1)."""

    mean: float
    std: float
    min: float
    max: float

    def __post_init__(self) -> None:
        if not (self.min <= self.mean <= self.max) or self.std < 0:
            raise ValueError(f"inconsistent delay statistics {self}")
        if self.std > 0 and self.std ** 2 >= (self.mean - self.min) * (self.max - self.mean):
            raise ValueError(f"std {self.std} too large for a distribution on [{self.min}, {self.max}] "
                             f"with mean {self.mean}")

    @classmethod
    def constant(cls, ms: float) -> "DelayStats":
        return cls(ms, 0.0, ms, ms)

    def beta_shape(self) -> tuple[float, float]:
        """Shape parameters (a, b) of the Beta on [min, max] with this mean and std (method of moments)."""
        span = self.max - self.min
        m = (self.mean - self.min) / span
        v = (self.std / span) ** 2
        common = m * (1.0 - m) / v - 1.0
        return m * common, (1.0 - m) * common

    def lerp(self, other: "DelayStats", w: float) -> "DelayStats":
        f = lambda a, b: (1.0 - w) * a + w * b  # noqa: E731
        return DelayStats(f(self.mean, other.mean), f(self.std, other.std), f(self.min, other.min),
                          f(self.max, other.max))


@dataclass(frozen=True)
class DirectionParams:
    """What the shaper does to one direction of a link.

    ``delay``: one-way delay statistics (ms).  ``corr_time_s``: correlation time of the delay process; the
    delay of successive writes is a stationary process with the ``delay`` marginal (a Gaussian copula of an
    Ornstein–Uhlenbeck process), so a stream keeps its order without the FIFO clamp distorting the
    statistics (0 = independent draws).  ``rate_bps`` / ``bits_per_byte``: line pacing (None = unlimited).
    ``stall_rate_hz``, ``stall_mean_ms``, ``stall_max_ms``: Poisson stalls during which nothing is delivered,
    then a burst.  ``bit_error_rate``: raw serial only.  ``drop_prob``: per write, datagram links only.
    ``kbps``: the nominal line data rate the statistics were measured at (Table 5.1), for display.
    """

    delay: DelayStats = field(default_factory=lambda: DelayStats.constant(0.0))
    corr_time_s: float = 0.1
    rate_bps: float | None = None
    bits_per_byte: int = BITS_PER_BYTE_8N1
    stall_rate_hz: float = 0.0
    stall_mean_ms: float = 0.0
    stall_max_ms: float = 0.0
    bit_error_rate: float = 0.0
    drop_prob: float = 0.0
    kbps: float | None = None

    def describe(self) -> dict:
        d = asdict(self)
        d["delay_ms"] = d.pop("delay")
        d["rate_kbps"] = None if self.rate_bps is None else self.rate_bps / 1000.0
        d.pop("rate_bps")
        return d


@dataclass(frozen=True)
class RatePoint:
    """Table 5.1 statistics of both directions at one downlink line rate (kbps)."""

    down_kbps: float
    up_kbps: float
    up: DelayStats
    down: DelayStats
    round_trip: DelayStats | None = None


@dataclass(frozen=True)
class LinkProfile:
    name: str
    description: str
    up: DirectionParams
    down: DirectionParams
    source: str = ""
    round_trip: DelayStats | None = None  # what the thesis measured for the round trip, for comparison
    rate_points: tuple[RatePoint, ...] = ()  # non-empty: delays follow the measured downlink rate (Fig. 5.4)
    reliable: bool = True

    @property
    def rate_dependent(self) -> bool:
        return bool(self.rate_points)

    def at_rate(self, down_kbps: float) -> tuple[DirectionParams, DirectionParams]:
        """(up, down) parameters at a downlink line rate, interpolated between the measured points."""
        if not self.rate_points:
            return self.up, self.down
        up, down, _ = interpolate_rate_points(self.rate_points, down_kbps)
        return replace(self.up, delay=up, kbps=None), replace(self.down, delay=down, kbps=down_kbps)

    def predicted_round_trip(self) -> DelayStats:
        """Round trip if the two directions were independent: means add, variances add."""
        u, d = self.up.delay, self.down.delay
        return DelayStats(round(u.mean + d.mean, 3), round(math.hypot(u.std, d.std), 3), u.min + d.min,
                          u.max + d.max)

    def describe(self) -> dict:
        out = {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "reliable": self.reliable,
            "up": self.up.describe(),
            "down": self.down.describe(),
            "round_trip_predicted_ms": asdict(self.predicted_round_trip()),
            "round_trip_thesis_ms": None if self.round_trip is None else asdict(self.round_trip),
        }
        if self.rate_points:
            out["rate_dependent"] = [
                {"down_kbps": p.down_kbps, "up_kbps": p.up_kbps, "up_ms": asdict(p.up), "down_ms": asdict(p.down),
                 "round_trip_thesis_ms": None if p.round_trip is None else asdict(p.round_trip)}
                for p in self.rate_points
            ]
        return out


def rate_bracket(points: tuple[RatePoint, ...], down_kbps: float) -> tuple[RatePoint, RatePoint, float]:
    """The measured points around ``down_kbps`` and the weight of the upper one (flat outside the range)."""
    pts = sorted(points, key=lambda p: p.down_kbps)
    if down_kbps <= pts[0].down_kbps:
        return pts[0], pts[0], 0.0
    if down_kbps >= pts[-1].down_kbps:
        return pts[-1], pts[-1], 0.0
    for lo, hi in zip(pts, pts[1:]):
        if down_kbps <= hi.down_kbps:
            return lo, hi, (down_kbps - lo.down_kbps) / (hi.down_kbps - lo.down_kbps)
    raise AssertionError("unreachable")


def interpolate_rate_points(points: tuple[RatePoint, ...], down_kbps: float):
    """Piecewise-linear interpolation of each statistic in the downlink rate; flat outside the measured range.

    The shaper interpolates the two quantile functions with the same weight, which interpolates mean, min and
    max exactly and the std to within a few percent of this linear value."""
    lo, hi, w = rate_bracket(points, down_kbps)
    rt = lo.round_trip.lerp(hi.round_trip, w) if lo.round_trip and hi.round_trip else None
    return lo.up.lerp(hi.up, w), lo.down.lerp(hi.down, w), rt


# ---- Table 5.1 (Kulis 2006, §5.3.6): (uplink, downlink, round trip) mean, std, min, max in ms ---------------
_S = DelayStats
TABLE_5_1: dict[tuple[str, float], tuple[DelayStats, DelayStats, DelayStats]] = {
    ("f2m-linksys", 41.0): (_S(51.04, 15.09, 22, 118), _S(39.02, 9.23, 20, 74), _S(95.48, 18.01, 58, 157)),
    ("f2m-f2m", 41.0): (_S(66.01, 10.22, 40, 102), _S(95.36, 12.02, 59, 141), _S(160.21, 13.86, 124, 194)),
    ("f2m-linksys", 22.0): (_S(40.81, 10.61, 22, 90), _S(34.32, 8.18, 19, 67), _S(77.54, 14.44, 46, 110)),
    ("f2m-f2m", 22.0): (_S(62.76, 11.13, 40, 106), _S(100.01, 13.64, 53, 161), _S(162.98, 16.58, 113, 208)),
    ("f2m-linksys", 16.2): (_S(38.83, 8.80, 20, 68), _S(32.62, 8.49, 14, 65), _S(75.69, 13.82, 49, 126)),
}
TABLE_UPLINK_KBPS = 2.9
PAIRINGS = {
    "f2m-linksys": "Free2Move plug (vehicle, master) to a Linksys USB BT100 dongle on BlueZ rfcomm",
    "f2m-f2m": "two Free2Move serial plugs",
}
SERIAL_BAUD = 115200.0  # every serial device of §5.3.6 ("All serial devices were set to 115.2 kbps")

# Thesis simulator (§6.1.1, Figs. 6.3, 6.4): delay chains standing for the 2.9/22.0 kbps mean delays.
SIM_DOWN_ELEMENTS, SIM_DOWN_PERIOD_MS = 6, 6.0   # 6 delay elements at the 6 ms IMU rate
SIM_UP_ELEMENTS, SIM_UP_PERIOD_MS = 2, 20.0     # 2 delay elements at the 20 ms servo update rate

# Stalls of the "rfcomm-stalls" profile: illustrative, not measured in the thesis (its Table 5.1 runs show
# none beyond the max column); they exercise a reliable stream's stall-then-burst behaviour.
STALL_RATE_HZ, STALL_MEAN_MS, STALL_MAX_MS = 0.2, 120.0, 400.0
RAW_SERIAL_BER = 1e-5  # illustrative bit error rate of an unshielded raw serial line


def _kbps_tag(kbps: float) -> str:
    return f"{kbps:g}".replace(".", "k") if kbps != int(kbps) else f"{int(kbps)}k"


def _measured(name: str, description: str, source: str, up: DelayStats, down: DelayStats, down_kbps: float,
              round_trip: DelayStats | None) -> LinkProfile:
    return LinkProfile(name=name, description=description, source=source,
                       up=DirectionParams(delay=up, kbps=TABLE_UPLINK_KBPS),
                       down=DirectionParams(delay=down, kbps=down_kbps), round_trip=round_trip)


def _table_profile(pairing: str, kbps: float) -> LinkProfile:
    return _measured(f"{pairing}-{_kbps_tag(kbps)}", f"{PAIRINGS[pairing]}, {TABLE_UPLINK_KBPS}/{kbps} kbps",
                     "Kulis 2006, Table 5.1", *TABLE_5_1[(pairing, kbps)][:2], kbps, TABLE_5_1[(pairing, kbps)][2])


def _rate_profile(pairing: str, fixed_kbps: float | None = None) -> LinkProfile:
    points = tuple(
        RatePoint(kbps, TABLE_UPLINK_KBPS, *TABLE_5_1[(p, kbps)]) for (p, kbps) in sorted(TABLE_5_1) if p == pairing
    )
    lo, hi = points[0].down_kbps, points[-1].down_kbps
    source = "Kulis 2006, Table 5.1 and Fig. 5.4"
    if fixed_kbps is None:
        base = points[-1]  # what a reader of .up/.down without a rate sees: the highest measured rate
        prof = _measured(pairing, f"{PAIRINGS[pairing]}: delays follow the measured downlink line rate, interpolated "
                         f"over {', '.join(f'{p.down_kbps:g}' for p in points)} kbps (flat outside {lo:g}–{hi:g})",
                         source, base.up, base.down, base.down_kbps, base.round_trip)
        return replace(prof, down=replace(prof.down, kbps=None), rate_points=points)
    up, down, rt = interpolate_rate_points(points, fixed_kbps)
    return _measured(f"{pairing}@{fixed_kbps:g}",
                     f"{PAIRINGS[pairing]} at {fixed_kbps:g} kbps downlink (interpolated, flat outside {lo:g}–{hi:g})",
                     source, up, down, fixed_kbps, rt)


def _builtin_profiles() -> dict[str, LinkProfile]:
    profiles: list[LinkProfile] = [
        LinkProfile("none", "no shaping: bytes arrive at once, in order",
                    up=DirectionParams(), down=DirectionParams(), source="-"),
        LinkProfile(
            "thesis-sim",
            f"the thesis simulator's delay chains: downlink {SIM_DOWN_ELEMENTS} x {SIM_DOWN_PERIOD_MS:g} ms, "
            f"uplink {SIM_UP_ELEMENTS} x {SIM_UP_PERIOD_MS:g} ms (the 2.9/22.0 kbps mean delays)",
            up=DirectionParams(delay=DelayStats.constant(SIM_UP_ELEMENTS * SIM_UP_PERIOD_MS)),
            down=DirectionParams(delay=DelayStats.constant(SIM_DOWN_ELEMENTS * SIM_DOWN_PERIOD_MS)),
            source="Kulis 2006, §6.1.1, Figs. 6.3-6.4",
        ),
        LinkProfile(
            "serial-115k2", "a serial cable at 115.2 kbps 8N1: pacing only, no errors",
            up=DirectionParams(rate_bps=SERIAL_BAUD), down=DirectionParams(rate_bps=SERIAL_BAUD),
            source="Kulis 2006, §5.3.6 (115.2 kbps)",
        ),
        LinkProfile(
            "serial-raw-115k2",
            f"a raw serial line at 115.2 kbps 8N1 with bit errors (BER {RAW_SERIAL_BER:g}, illustrative)",
            up=DirectionParams(rate_bps=SERIAL_BAUD, bit_error_rate=RAW_SERIAL_BER),
            down=DirectionParams(rate_bps=SERIAL_BAUD, bit_error_rate=RAW_SERIAL_BER),
            source="-", reliable=False,
        ),
    ]
    for pairing, kbps in TABLE_5_1:
        profiles.append(_table_profile(pairing, kbps))
    for pairing in PAIRINGS:
        profiles.append(_rate_profile(pairing))
    base = _table_profile("f2m-linksys", 22.0)
    stalls = dict(stall_rate_hz=STALL_RATE_HZ, stall_mean_ms=STALL_MEAN_MS, stall_max_ms=STALL_MAX_MS)
    profiles.append(replace(
        base, name="rfcomm-stalls",
        description=(f"{base.description}, plus stalls then bursts ({STALL_RATE_HZ:g}/s, mean {STALL_MEAN_MS:g} ms, "
                     f"max {STALL_MAX_MS:g} ms; stall figures illustrative, not from the thesis)"),
        up=replace(base.up, **stalls), down=replace(base.down, **stalls),
    ))
    return {p.name: p for p in profiles}


PROFILES: dict[str, LinkProfile] = _builtin_profiles()
_AT_RATE = re.compile(r"^(?P<pairing>[a-z0-9-]+)@(?P<kbps>\d+(\.\d+)?)(k|kbps)?$")


def list_profiles() -> list[LinkProfile]:
    return list(PROFILES.values())


def get_profile(name: "str | LinkProfile | None") -> LinkProfile:
    """A profile by name (see :data:`PROFILES`), or ``PAIRING@KBPS`` (e.g. ``f2m-linksys@30``).  ``None`` and
    ``""`` are ``none``.  Unknown names raise ``KeyError`` with the list of known ones."""
    if isinstance(name, LinkProfile):
        return name
    if not name:
        return PROFILES["none"]
    key = name.strip().lower()
    if key in PROFILES:
        return PROFILES[key]
    m = _AT_RATE.match(key)
    if m and m.group("pairing") in PAIRINGS:
        return _rate_profile(m.group("pairing"), float(m.group("kbps")))
    raise KeyError(f"unknown link profile {name!r}; known: {', '.join(PROFILES)} "
                   f"(or PAIRING@KBPS with PAIRING in {', '.join(PAIRINGS)})")


# ---- the Beta quantile function used by the shaper -------------------------------------------------------------
_QUANTILE_POINTS = 4097


def quantile_table(stats: DelayStats) -> np.ndarray:
    """Delay (ms) at u = 0, 1/(N-1), ..., 1 for the Beta on [min, max] with ``stats``' mean and std.

    The CDF is integrated numerically on a fine grid (Simpson-free trapezoid on 2^16 cells; the shapes of
    Table 5.1 are all > 1, so the density is finite) and inverted by interpolation.
    """
    if stats.std == 0 or stats.max == stats.min:
        return np.full(_QUANTILE_POINTS, float(stats.mean))
    a, b = stats.beta_shape()
    x = np.linspace(0.0, 1.0, 65537)
    with np.errstate(divide="ignore"):
        logpdf = (a - 1.0) * np.log(x) + (b - 1.0) * np.log1p(-x)
    pdf = np.exp(logpdf - np.nanmax(logpdf[1:-1]))
    pdf[~np.isfinite(pdf)] = 0.0
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]))])
    cdf /= cdf[-1]
    u = np.linspace(0.0, 1.0, _QUANTILE_POINTS)
    q = np.interp(u, cdf, x)
    return stats.min + (stats.max - stats.min) * q
