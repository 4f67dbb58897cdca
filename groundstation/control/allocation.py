"""Force allocation (thesis §6.1.1 'Polar Coords' + LUT blocks) and the reverse table RLUT.

LUT: (F_X, F_Y) → polar (|F|, α = atan2(F_Y, F_X)) → dead zone (|F| ≤ 0.05 N gives no thrust) → rudder angle by
eq. 4.3 → servo pulse through the rudder table → thrust RPM through the 2-D thrust table (signed force along
the rudder line, reverse through eq. 4.4), with saturation.  RLUT: (pulse, RPM) → the force the actuators give.

Conventions (§4.3.2, decided here):

* Eq. 4.1-4.2 write F_X = |F| cos ψ, F_Y = −|F| sin ψ, so the force angle is α = −ψ and eq. 4.3 reads
  φ = −1.40 ψ + 0.566° = 1.40 α + 0.566° (φ the rudder angle, clockwise, deg).
* The fan pushes air along the line the rudder sets; reversing the fan reverses the force *along the same
  line* (§4.3.2.2 computes reverse thrust at any rudder angle from the zero-rudder ratio).  So a force served
  by reverse thrust has α folded by π into (−90°, 90°] (α_line), the rudder set for α_line, and the signed
  table force −|F|.  Which direction serves a request is the allocator's choice (``direction``), and it makes
  the allocator stateful — one per run, ``reset()`` to start again:

  - ``"best"`` (default): the direction whose *achievable* force — the LUT's own result after the rudder
    limit, the 2 N table and the RPM limit, read back through the RLUT — is closest to the request, with the
    cost of a switch: a reversal gives no force for a dead time (``reversal_s``, the fan's spin-down and
    spin-up, plus the ESC's ``esc_brake_s`` on reverse→forward, §4.2.1 and the ESC block of §6.1.1), so it
    switches only when, over a decision horizon ``horizon_s``, the error it saves after the dead time exceeds
    the error it adds during it (:func:`switch_pays`), and by at least ``hysteresis_N``.
  - ``"hysteresis"`` (the first allocator): the sign of F_X with a fixed ``hysteresis_N`` (0.05 N): it flips
    only when F_X is beyond it with the other sign.
  - ``"scaled"``: the sign of F_X with a hysteresis that grows with the part of the request the rudder cannot
    reach (``hysteresis_N + scale · |F_Y|_unreachable``, :func:`scaled_hysteresis_N`).
* Directions the rudder cannot reach (|α_line| beyond (±32.5° − 0.566°)/1.40 ≈ 23°) are clipped at the rudder
  limit keeping |F| (the thesis's "commands that exceed the actuator limits are clipped"); ``angle_mode=
  "project"`` instead keeps the component of F along the reachable line (the least-squares force).
* |F| is clipped to the table's ±2 N and the RPM to ±rpm_max (the table itself saturates).
* In the dead zone the thrust is 0 RPM and the rudder still follows the requested direction (no servo
  chatter toward the centre).
"""
from __future__ import annotations

import math
import os
from bisect import bisect_left
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from .calibration import read_fits, read_rudder_table, read_thrust_table
from .tables import first_at_least, interp, interp_lazy, strictly_increasing

DIRECTIONS = ("best", "hysteresis", "scaled")


class AllocationOptionError(UserError, ValueError):
    """A bad ``[allocation]`` key or ``HOVER_GS_ALLOC_DIRECTION`` value: one line naming where (the CLI prints
    it without a traceback; a ``ValueError`` for library callers)."""

DIRECTION_ENV = "HOVER_GS_ALLOC_DIRECTION"    # overrides the vehicle file's [allocation].direction (A/B runs)


def switch_pays(err_stay_N: float, err_switch_N: float, request_N: float, dead_s: float, horizon_s: float,
                margin_N: float) -> bool:
    """Whether reversing the fan pays, compared over a decision horizon (our rule; the thesis has none).

    Staying gives the error ``err_stay_N`` (|F_req − F_stay|, N) for the whole horizon ``horizon_s``.
    Switching gives no force for the dead time ``dead_s`` (error |F_req| = ``request_N``), then
    ``err_switch_N``.  Switch when the error integrated over the horizon is smaller,
    |F_req|·t_dead + e_switch·(T − t_dead) < e_stay·T, and the switch is better by at least ``margin_N``
    (when the current direction does worse than no force at all, the first condition alone would flip on
    any difference)."""
    if err_switch_N + margin_N >= err_stay_N:
        return False
    if horizon_s <= dead_s:
        return False
    return request_N * dead_s + err_switch_N * (horizon_s - dead_s) < err_stay_N * horizon_s


def scaled_hysteresis_N(fx: float, fy: float, base_N: float, scale: float, alpha_max_deg: float) -> float:
    """Hysteresis on F_X (N) for the ``"scaled"`` direction rule: ``base_N`` plus ``scale`` times the lateral
    force the rudder cannot give, |F_Y| − |F_X| tan α_max (≥ 0), α_max the largest force angle eq. 4.3 reaches
    within the rudder's travel."""
    unreachable = max(0.0, abs(fy) - abs(fx) * math.tan(math.radians(alpha_max_deg)))
    return base_N + scale * unreachable



@dataclass(frozen=True)
class Allocation:
    """One LUT result: ``pulse_us``, ``rpm`` (signed), the rudder angle (deg) and signed force along its line
    (N) that were looked up, ``saturated`` (angle, force or RPM clipped), ``dead_zone``, and the force the RLUT
    says this gives (``fx_applied``, ``fy_applied``, N)."""

    pulse_us: float
    rpm: float
    rudder_deg: float
    force_line_N: float
    saturated: bool
    dead_zone: bool
    fx_applied: float
    fy_applied: float

    @property
    def rudder_pulse_us(self) -> float:
        """Alias of ``pulse_us`` (the HOVER_ACTUATOR_CMD field name)."""
        return self.pulse_us

    @property
    def thrust_rpm(self) -> float:
        """Alias of ``rpm`` (the HOVER_ACTUATOR_CMD field name)."""
        return self.rpm


class Allocator:
    """The LUT and RLUT of §6.1.1 with a thrust-direction rule (``direction``; see the module docstring).

    ``direction``: ``"best"`` (default), ``"hysteresis"`` or ``"scaled"``.  ``hysteresis_N``: the fixed F_X
    hysteresis of ``"hysteresis"``/``"scaled"`` and the least error a switch must save under ``"best"`` (N).
    ``horizon_s`` (1.0 s) and ``reversal_s`` (0.10 s, the fan's reversal, the GS's belief of the motor time
    constant) and ``esc_brake_s`` (0.150 s) price a switch under ``"best"``; ``scale`` (0.1) is the
    ``"scaled"`` rule's slope."""

    def __init__(self, rudder_pulse_us, rudder_angle_deg, rows_deg, forces_N, rpm_table, slope: float = -1.40,
                 offset_deg: float = 0.566, dead_zone_N: float = 0.05, rpm_max: float = 12000.0,
                 pulse_min: float = 1000.0, pulse_max: float = 2000.0, angle_mode: str = "clip",
                 hysteresis_N: float = 0.05, direction: str = "best", horizon_s: float = 1.0,
                 reversal_s: float = 0.10, esc_brake_s: float = 0.150, scale: float = 0.1) -> None:
        if direction not in DIRECTIONS:
            raise ValueError(f"allocation.direction: must be one of {', '.join(DIRECTIONS)}, got {direction!r}")
        if angle_mode not in ("clip", "project"):
            raise ValueError(f"allocation.angle_mode: must be 'clip' or 'project', got {angle_mode!r}")
        for name, val in (("hysteresis_N", hysteresis_N), ("horizon_s", horizon_s), ("reversal_s", reversal_s),
                          ("esc_brake_s", esc_brake_s), ("scale", scale)):
            if not (math.isfinite(val) and val >= 0):
                raise ValueError(f"allocation.{name}: must be a finite number >= 0, got {val!r}")
        if direction == "best" and horizon_s <= reversal_s + esc_brake_s:
            raise ValueError(f"allocation.horizon_s: {horizon_s} must exceed reversal_s + esc_brake_s "
                             f"({reversal_s + esc_brake_s}) or the fan could never return to forward")
        self.pulse = np.asarray(rudder_pulse_us, float)
        self.angle = np.asarray(rudder_angle_deg, float)
        self.rows = np.asarray(rows_deg, float)
        self.forces = np.asarray(forces_N, float)
        self.table = np.asarray(rpm_table, float)
        self.slope, self.offset = slope, offset_deg
        self.dead_zone, self.rpm_max = dead_zone_N, rpm_max
        self.pulse_min, self.pulse_max = pulse_min, pulse_max
        self.angle_mode = angle_mode
        self.direction = direction
        self.hysteresis_N = hysteresis_N
        self.horizon_s, self.reversal_s, self.esc_brake_s, self.scale = horizon_s, reversal_s, esc_brake_s, scale
        self._dir = 1.0            # current thrust direction (+1 forward, -1 reverse); see allocate()
        self.reversals = 0         # direction switches since reset()
        self.phi_min = float(max(self.rows[0], self.angle[0]))     # Python floats: the per-step comparisons
        self.phi_max = float(min(self.rows[-1], self.angle[-1]))
        # the largest |force angle| eq. 4.3 reaches within the rudder's travel (deg), for the "scaled" rule
        self.alpha_max_deg = min(abs(self.force_angle_for_rudder(self.phi_min)),
                                 abs(self.force_angle_for_rudder(self.phi_max)))
        # for the RLUT: strictly increasing angle knots of the rudder table
        keep = np.concatenate([[True], np.diff(self.angle) > 0])
        self._ang_k, self._pul_k = self.angle[keep], self.pulse[keep]
        # the same tables as lists for the per-step scalar look-ups (control/tables.py: numpy.interp's values bit
        # for bit, no arrays built); a table they do not fit (knots not strictly increasing, a thrust row
        # that is not non-decreasing in force) keeps the array path
        self._rows_l, self._forces_l, self._table_l = self.rows.tolist(), self.forces.tolist(), self.table.tolist()
        self._ang_l, self._pul_l = self._ang_k.tolist(), self._pul_k.tolist()
        self._pulse_l, self._angle_l = self.pulse.tolist(), self.angle.tolist()
        self._scalar_rows = strictly_increasing(self._rows_l) and strictly_increasing(self._forces_l)
        self._scalar_pulse = strictly_increasing(self._pulse_l)
        self._scalar_rudder = strictly_increasing(self._ang_l)
        self._monotone_rows = self._scalar_rows and all(
            all(a <= b for a, b in zip(r, r[1:])) for r in self._table_l)
        self._pos_idx = [k for k, f in enumerate(self._forces_l) if f >= 0]          # forces >= 0, ascending
        self._neg_idx = [k for k, f in enumerate(self._forces_l) if f <= 0][::-1]    # forces <= 0, from 0 down
        self._f_pos = [self._forces_l[k] for k in self._pos_idx]
        self._f_neg = [-self._forces_l[k] for k in self._neg_idx]

    @classmethod
    def from_vehicle(cls, vehicle: dict, vehicle_path, **kw) -> "Allocator":
        """Load the tables named in the vehicle file's ``[calibration]`` (paths relative to the file) and, if
        named, its fitted eq. 4.3 regression (``fits``); else the ``[rudder]`` regression keys.

        The direction rule comes from the optional ``[allocation]`` table (``direction``, ``hysteresis_N``,
        ``horizon_s``, ``reversal_s``, ``scale``), ``esc_brake_s`` from ``[actuators]``; the environment
        variable ``HOVER_GS_ALLOC_DIRECTION`` overrides ``direction`` (to rerun a comparison with the
        shipped commands), keyword arguments override both."""
        base = Path(vehicle_path).resolve().parent
        cal = vehicle.get("calibration", {})
        act = vehicle.get("actuators", {})
        rud = vehicle.get("rudder", {})
        pulse, angle = read_rudder_table(base / cal.get("rudder_table", "../calibration/rudder_lut.csv"))
        rows, forces, table = read_thrust_table(base / cal.get("thrust_table", "../calibration/thrust_lut.csv"))
        slope, offset = float(rud.get("regression_slope", -1.40)), float(rud.get("regression_offset_deg", 0.566))
        if cal.get("fits") and (base / cal["fits"]).exists():
            reg = read_fits(base / cal["fits"]).get("regression", {})
            slope, offset = float(reg.get("slope", slope)), float(reg.get("offset_deg", offset))
        opts = dict(direction_options(vehicle, where=str(vehicle_path)))
        opts.update(kw)
        try:
            return cls(pulse, angle, rows, forces, table, slope=slope, offset_deg=offset,
                       dead_zone_N=float(cal.get("dead_zone_N", 0.05)),
                       rpm_max=float(act.get("thrust_rpm_max", 12000)),
                       pulse_min=float(act.get("servo_pulse_min_us", 1000)),
                       pulse_max=float(act.get("servo_pulse_max_us", 2000)), **opts)
        except AllocationOptionError:
            raise
        except ValueError as exc:
            raise AllocationOptionError(f"{vehicle_path}: {exc}") from None

    def reset(self) -> None:
        """Forget the thrust direction (forward) and the reversal count."""
        self._dir = 1.0
        self.reversals = 0

    @property
    def thrust_direction(self) -> int:
        """The current thrust direction: +1 forward, −1 reverse."""
        return int(self._dir)

    def dead_time_s(self, to_sign: float) -> float:
        """Time a reversal toward ``to_sign`` gives no force (s): the fan's reversal ``reversal_s``, plus the
        ESC's ``esc_brake_s`` when it is reverse→forward (§4.2.1; the ESC block of §6.1.1)."""
        return self.reversal_s + (self.esc_brake_s if to_sign > 0 else 0.0)

    # ------------------------------------------------------------------ pieces
    def rudder_for_force_angle(self, alpha_deg: float) -> float:
        """Eq. 4.3 with ψ = −α: φ = slope·(−α) + offset (deg)."""
        return self.slope * (-alpha_deg) + self.offset

    def force_angle_for_rudder(self, phi_deg: float) -> float:
        """Eq. 4.3 inverted: α = −(φ − offset)/slope (deg)."""
        return -(phi_deg - self.offset) / self.slope

    def pulse_for_rudder(self, phi_deg: float) -> float:
        """Rudder table, angle → pulse, linear interpolation (§4.3.1), clamped to the servo range."""
        if self._scalar_rudder:
            p = float(interp(phi_deg, self._ang_l, self._pul_l))
        else:
            p = float(np.interp(phi_deg, self._ang_k, self._pul_k))
        return min(self.pulse_max, max(self.pulse_min, p))

    def rudder_for_pulse(self, pulse_us: float) -> float:
        """Rudder table, pulse → angle (the RLUT side)."""
        if self._scalar_pulse:
            return float(interp(pulse_us, self._pulse_l, self._angle_l))
        return float(np.interp(pulse_us, self.pulse, self.angle))

    def _row_weights(self, phi_deg: float) -> tuple[int, float]:
        """The thrust table's rows i, i + 1 around rudder φ (clamped to the table) and the weight w of row i + 1."""
        rows = self._rows_l
        phi = min(rows[-1], max(rows[0], phi_deg))
        k = bisect_left(rows, phi) if self._scalar_rows else int(np.searchsorted(self.rows, phi))
        i = min(max(k - 1, 0), len(rows) - 2)
        return i, (phi - rows[i]) / (rows[i + 1] - rows[i])

    def _row_curve(self, phi_deg: float) -> np.ndarray:
        """The thrust table's RPM-vs-force curve at rudder φ: linear interpolation between the two rows."""
        i, w = self._row_weights(phi_deg)
        return (1 - w) * self.table[i] + w * self.table[i + 1]

    def _row_value(self, phi_deg: float):
        """``k -> _row_curve(phi_deg)[k]``, each value computed as the array expression computes it."""
        i, w = self._row_weights(phi_deg)
        a, b, u = self._table_l[i], self._table_l[i + 1], 1 - w
        return lambda k: u * a[k] + w * b[k]

    def rpm_for(self, phi_deg: float, force_line_N: float) -> float:
        """Bilinear lookup of the 2-D thrust table (14 × 161), clipped to ±rpm_max."""
        if self._scalar_rows:
            rpm = float(interp_lazy(force_line_N, self._forces_l, self._row_value(phi_deg)))
        else:
            rpm = float(np.interp(force_line_N, self.forces, self._row_curve(phi_deg)))
        return min(self.rpm_max, max(-self.rpm_max, rpm))

    def force_for(self, phi_deg: float, rpm: float) -> float:
        """The RLUT: the signed force along the rudder line for this RPM at rudder φ (the inverse of
        :meth:`rpm_for`; on saturated plateaus, the least force that needs that RPM)."""
        if self._monotone_rows and rpm == rpm:
            return self._force_for_monotone(phi_deg, rpm)
        curve = self._row_curve(phi_deg)
        if rpm == 0:
            return 0.0
        if rpm > 0:
            c, f = curve[self.forces >= 0], self.forces[self.forces >= 0]
            c = np.maximum.accumulate(c)
            k = int(np.searchsorted(c, rpm))
            if k >= len(c):
                return float(f[-1])
            if k == 0:
                return 0.0
            return float(f[k - 1] + (f[k] - f[k - 1]) * (rpm - c[k - 1]) / (c[k] - c[k - 1]))
        c, f = -curve[self.forces <= 0][::-1], -self.forces[self.forces <= 0][::-1]
        c = np.maximum.accumulate(c)
        k = int(np.searchsorted(c, -rpm))
        if k >= len(c):
            return -float(f[-1])
        if k == 0:
            return 0.0
        return -float(f[k - 1] + (f[k] - f[k - 1]) * (-rpm - c[k - 1]) / (c[k] - c[k - 1]))

    def _force_for_monotone(self, phi_deg: float, rpm: float) -> float:
        """:meth:`force_for` on a table whose rows never fall with force: the row curve is then non-decreasing
        (the weights are >= 0 and rounding keeps order), so its running maximum is itself and the search asks
        only O(log n) of its values; the same operations give the same bits."""
        if rpm == 0:
            return 0.0
        c_at = self._row_value(phi_deg)
        if rpm > 0:
            idx, f = self._pos_idx, self._f_pos
            k = first_at_least(len(idx), lambda j: c_at(idx[j]), rpm)
            if k >= len(idx):
                return float(f[-1])
            if k == 0:
                return 0.0
            c0, c1 = c_at(idx[k - 1]), c_at(idx[k])
            return float(f[k - 1] + (f[k] - f[k - 1]) * (rpm - c0) / (c1 - c0))
        idx, f = self._neg_idx, self._f_neg
        k = first_at_least(len(idx), lambda j: -c_at(idx[j]), -rpm)
        if k >= len(idx):
            return -float(f[-1])
        if k == 0:
            return 0.0
        c0, c1 = -c_at(idx[k - 1]), -c_at(idx[k])
        return -float(f[k - 1] + (f[k] - f[k - 1]) * (-rpm - c0) / (c1 - c0))

    # ------------------------------------------------------------------ LUT and RLUT
    def allocate(self, fx: float, fy: float) -> Allocation:
        """LUT: body force (N) → (pulse µs, signed RPM), with the RLUT's applied force.  Chooses the thrust
        direction by ``self.direction`` (outside the dead zone only; inside it the direction is kept)."""
        mag = math.hypot(fx, fy)
        if mag <= self.dead_zone:
            return self.lut(fx, fy, self._dir)
        if self.direction == "best":
            # judged on each direction's achievable set (the reachable line, the table and RPM limits): its
            # closest point is the projection, whatever the delivery convention (``angle_mode``) is
            stay = self.lut(fx, fy, self._dir, angle_mode="project")
            e_stay = self._error_of(stay, fx, fy)
            # a switch must do better by the margin (switch_pays): within it of the request, staying wins
            # whatever the other side gives, so it is not looked up
            if e_stay > self.hysteresis_N:
                other = self.lut(fx, fy, -self._dir, angle_mode="project")
                if switch_pays(e_stay, self._error_of(other, fx, fy), mag, self.dead_time_s(-self._dir),
                               self.horizon_s, self.hysteresis_N):
                    self._dir = -self._dir
                    self.reversals += 1
                    stay = other
            if self.angle_mode == "project" or self.phi_min < stay.rudder_deg < self.phi_max:
                return stay     # the rudder was not clipped: both angle modes give this same result
            return self.lut(fx, fy, self._dir)
        h = self.hysteresis_N
        if self.direction == "scaled":
            h = scaled_hysteresis_N(fx, fy, self.hysteresis_N, self.scale, self.alpha_max_deg)
        # flip only when F_X is clearly of the other sign, so that a near-lateral request does not toggle
        # forward/reverse (and the ESC's 150 ms brake) from step to step
        if (self._dir > 0 and fx < -h) or (self._dir < 0 and fx > h):
            self._dir = -self._dir
            self.reversals += 1
        return self.lut(fx, fy, self._dir)

    @staticmethod
    def _error_of(a: Allocation, fx: float, fy: float) -> float:
        """|F_req − F_applied| of a LUT result (N)."""
        return math.hypot(fx - a.fx_applied, fy - a.fy_applied)

    def lut(self, fx: float, fy: float, sign: float, angle_mode: str | None = None) -> Allocation:
        """The LUT for a given thrust direction (``sign`` +1 forward, −1 reverse), stateless: polar, dead zone,
        eq. 4.3, rudder clip (or projection: ``angle_mode``, default the allocator's), table and RPM
        saturation, and the RLUT's applied force."""
        angle_mode = self.angle_mode if angle_mode is None else angle_mode
        mag = math.hypot(fx, fy)
        alpha = math.degrees(math.atan2(fy, fx)) if mag > 0 else 0.0
        if sign < 0:                     # reverse thrust along the same rudder line
            alpha = alpha - 180.0 if alpha > 0 else alpha + 180.0
        phi = self.rudder_for_force_angle(alpha)
        sat = False
        if not self.phi_min <= phi <= self.phi_max:
            sat = True
            phi_c = min(self.phi_max, max(self.phi_min, phi))
            if angle_mode == "project":
                mag *= max(0.0, math.cos(math.radians(alpha - self.force_angle_for_rudder(phi_c))))
            phi = phi_c
        phi = float(phi)
        dead = mag <= self.dead_zone
        f_line = 0.0 if dead else sign * mag
        f_top = self._forces_l[-1]
        if abs(f_line) > f_top:
            sat = True
            f_line = math.copysign(f_top, f_line)
        pulse = self.pulse_for_rudder(phi)
        rpm = 0.0 if dead else self.rpm_for(phi, f_line)
        if abs(rpm) >= self.rpm_max - 1e-6 and not dead:
            sat = True
        fxa, fya = self.applied_force(pulse, rpm)
        return Allocation(pulse, rpm, phi, f_line, sat, dead, fxa, fya)

    def applied_force(self, pulse_us: float, rpm: float) -> tuple[float, float]:
        """RLUT: (servo pulse µs, signed RPM) → the body force (F_X, F_Y) the actuators give (N)."""
        phi = self.rudder_for_pulse(pulse_us)
        f = self.force_for(phi, rpm)
        a = math.radians(self.force_angle_for_rudder(phi))
        return f * math.cos(a), f * math.sin(a)


def effective_direction(vehicle: dict, setting: str | None = None) -> tuple[str, str]:
    """The thrust-direction rule a run uses and where it came from, in order of precedence: the mission's
    ``[control].allocation_direction`` or ``hover-gs sim --alloc-direction`` (``setting``, source
    ``"mission"``), the ``HOVER_GS_ALLOC_DIRECTION`` environment variable (``"environment"``), the vehicle
    file's ``[allocation].direction`` (``"vehicle file"``), else ``"best"`` (``"default"``).  Recorded in each
    run's ``metrics.json`` (``settings``), so a rule set from outside the mission is never silent."""
    if setting:
        if setting not in DIRECTIONS:
            raise AllocationOptionError(f"allocation_direction: must be one of {', '.join(DIRECTIONS)}, "
                                        f"got {setting!r}")
        return setting, "mission"
    env = os.environ.get(DIRECTION_ENV, "").strip()
    if env:
        return env, "environment"
    table = vehicle.get("allocation", {}) or {}
    if isinstance(table, dict) and table.get("direction"):
        return str(table["direction"]), "vehicle file"
    return "best", "default"


def direction_options(vehicle: dict, where: str = "vehicle") -> dict:
    """The direction rule's keyword arguments from a vehicle dict's optional ``[allocation]`` table and
    ``[actuators].esc_brake_s``, with ``HOVER_GS_ALLOC_DIRECTION`` (if set) overriding ``direction``.
    Unknown keys, non-numbers and unknown rules are :class:`AllocationOptionError` naming the key (``where``:
    the vehicle file, for the message)."""
    table = vehicle.get("allocation", {}) or {}
    if not isinstance(table, dict):
        raise AllocationOptionError(f"{where}: allocation: must be a table")
    known = {"direction", "hysteresis_N", "horizon_s", "reversal_s", "scale", "angle_mode"}
    for key in table:
        if key not in known:
            raise AllocationOptionError(f"{where}: allocation.{key}: unknown key (known: {', '.join(sorted(known))})")
    out: dict = {}
    for key, val in table.items():
        if key in ("direction", "angle_mode"):
            if not isinstance(val, str):
                raise AllocationOptionError(f"{where}: allocation.{key}: must be a string, got {val!r}")
            out[key] = val
        else:
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                raise AllocationOptionError(f"{where}: allocation.{key}: must be a number, got {val!r}")
            out[key] = float(val)
    brake = vehicle.get("actuators", {}).get("esc_brake_s")
    if brake is not None:
        out["esc_brake_s"] = float(brake)
    env = os.environ.get(DIRECTION_ENV, "").strip()
    if env:
        if env not in DIRECTIONS:
            raise AllocationOptionError(f"{DIRECTION_ENV}={env!r}: must be one of {', '.join(DIRECTIONS)}")
        out["direction"] = env
    return out
