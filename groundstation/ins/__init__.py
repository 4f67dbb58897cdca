"""The aided INS (issue 4): heading, angular velocity, velocity and position from the IMU stream and
the Cricket (or magnetometer and encoder) aiding.

    est = make_estimator("thesis" | "range_ekf", vehicle, room, config=None, initial=None)
    est.on_imu(t_imu, (ax, ay, az), (gx, gy, gz), (mx, my, mz) | None)
    est.on_cricket_fix(unit_id, t_meas, x, y, z)          # unit 255 = reference position aid
    est.on_cricket_ranges(unit_id, t_meas, beacon_ids, ranges_m)
    est.estimate() -> NavEstimate
    est.set_config(key=value, ...)                        # noise parameters etc. at run time

Times are seconds on the vehicle clock.  See docs/ins.md.
"""
from __future__ import annotations

from ..errors import UserError
from .config import DEFAULTS, geometry_from, merged_config
from .estimate import COV_STATES, NavEstimate
from .fusion import DelayedFusionEstimator
from .range_ekf import RangeEkfChain
from .thesis_filters import ThesisChain

KINDS = ("thesis", "range_ekf")

__all__ = ["make_estimator", "NavEstimate", "COV_STATES", "KINDS", "DEFAULTS", "DelayedFusionEstimator"]


def make_estimator(kind: str, vehicle: dict, room: dict | None, config: dict | None = None,
                   initial: dict | None = None) -> DelayedFusionEstimator:
    """Build an estimator.  ``kind``: "thesis" (the two Kalman filters of the thesis) or "range_ekf".

    ``vehicle``/``room``: the parsed TOML tables ([imu].mount, [cricket].units; beacons,
    beacon_height_m).  ``config``: overrides of :data:`DEFAULTS`.  ``initial``: the mission's initial
    x, y, theta (and optionally vx, vy, omega); None = align from the first aiding measurements.
    """
    if kind not in KINDS:
        raise UserError(f"ins: unknown estimator kind {kind!r} (choose from {', '.join(KINDS)})")
    cfg = merged_config(config, kind)
    geom = geometry_from(vehicle or {}, room)
    if kind == "thesis":
        chain = ThesisChain(cfg, geom, initial)
    else:
        chain = RangeEkfChain(cfg, geom, initial)
    return DelayedFusionEstimator(chain, cfg, geom, kind)
