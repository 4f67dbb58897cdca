"""``hover-gs bench ins``: the thesis's rotating-platform test (section 6.2.1) with the emulated sensors.

The emulated vehicle runs in this process on a :class:`links.clock.VirtualClock`, found through the
``hovercraft_gs.embedded_vehicle`` entry point (never imported), with the rotating-platform scenario.  Its
MAVLink stream (HIGHRES_IMU, HOVER_CRICKET_FIX/RANGES, the encoder as HOVER_CRICKET_FIX unit 255) reaches
the estimators through a :class:`links.endpoint.MavEndpoint` over a shaped in-memory link; HOVER_SIM_TRUTH
comes on the separate truth channel and is used only for scoring.

Cases (issue 4):
  (a) magnetometer heading at the IMU rate, encoder position once per second, -166 deg/s;
  (b) Cricket only (two units: heading and position), -57, -115, -230 deg/s;
  (c) the square-wave spin of Table 6.6, magnetometer heading, with and without gyro compensation.
Each estimator is scored on what it output on line (its estimate after each IMU sample), carried to the
truth instants; rms of Omega (deg/s), heading (deg), velocity vector (cm/s), position (cm), after a warm-up.
"""
from __future__ import annotations

import bisect
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from links.clock import VirtualClock
from links.endpoint import MavEndpoint
from links.mavlink_constants import GCS_COMPID, GCS_SYSID
from links.shaper import shapers_for
from links.transport import memory_pair

from .errors import UserError
from .ins import make_estimator, params
from .ins.equations import extrapolate, rotate_body_to_room, wrap_angle
from .ins.estimate import NavEstimate
from .mavlink_codec import feed_ins
from .runs.embedded import load_embedded_vehicle   # the one finder of the plugin (docs/design.md)

REPO = Path(__file__).resolve().parents[1]
VEHICLE_FILE = REPO / "missions" / "vehicles" / "hoverdemon.toml"
ROOM_FILE = REPO / "missions" / "rooms" / "lab.toml"

RADIUS_M = 12 * 0.0254                    # section 6.2.1.1: IMU 12 in from the spin axis
UNITS_IMU_FRAME = [[0.0, 0.0], [0.0, 8 * 0.0254]]   # section 6.2.1.2: one unit at the IMU, one 8 in inward
WARMUP_S = 5.0
# The platform's spin axis leans this far from the vertical (docs/ins.md, "Case (a)"): gravity leaves
# g sin(tilt) in the platform plane, fixed in the room, which the filters' body-frame accelerometer biases
# cannot follow on a spinning IMU.  The thesis reports no levelling; 0.5 deg is the tilt that both of its
# case (a) velocity and position figures imply (one parameter, two figures), an unlevelled bench-top stand.
AXIS_TILT_DEG = 0.5
ENCODER_SIGMA_M = 0.003
# The emulated IMU's white noise set to what the thesis measured over an hour at rest (the noise powers
# of eq. 5.4 and 5.5: gyro 4.9e-4 (rad/s)^2, accelerometers 3.4e-2 and 2.7e-2 (m/s^2)^2, one value for
# both axes here).  "--imu-noise emulator" keeps the emulator's own defaults.
THESIS_IMU_NOISE = {"imu": {"gyro_white_radps": math.sqrt(params.Q1_DIAG[0]),
                            "accel_white_mps2": math.sqrt(0.5 * (params.Q2_DIAG[0] + params.Q2_DIAG[1]))}}


@dataclass
class Case:
    case: str
    rate_dps: float
    scenario: dict
    filters: list            # [(filter kind, label, config overrides)]
    thesis: dict | None
    duration_s: float = 30.0
    vehicle_overrides: dict = field(default_factory=lambda: dict(THESIS_IMU_NOISE))
    # align the magnetometer to the encoder by a calibration run first, as section 6.2.1.4 says was done
    # for the magnetometer/encoder test; otherwise each filter aligns on its first sample
    mag_calibration: bool = False


# The thesis filters reproduce the platform tests with the thesis's own settings: Q1, Q2 added per step
# as printed in eq. 5.4-5.5, R1 for every heading aid, and the raw two-unit Cricket heading of Table 6.7.
THESIS_AS_PRINTED = {"noise_model": "thesis", "R1_cricket": params.R1, "aid_gate_sigma": None}


def _mag_aided(comp: bool | None = None, ekf: bool = False) -> dict:
    cfg = {"mag_heading": True, "reference_position": True, "cricket_position": False,
           "cricket_heading": False, "cricket_ranges": False}
    if not ekf:
        cfg.update(THESIS_AS_PRINTED)
    if ekf:   # the EKF is told how good the 4096-count encoder is; the thesis filter keeps its R2
        cfg["reference_sigma_m"] = ENCODER_SIGMA_M
        cfg.update(EKF_PLATFORM)
    if comp is not None:
        cfg["gyro_compensation"] = comp
    return cfg


CRICKET_THESIS = {"mag_heading": False, "reference_position": False, "cricket_position": True,
                  "cricket_heading": True, "cricket_every_s": 1.0, "cricket_heading_mode": "raw",
                  **THESIS_AS_PRINTED}
# The EKF on the platform carries the two room-frame specific-force error states (range_ekf.py,
# ``nav_accel_states``): the tilted axis's gravity leak g sin(tilt) is fixed in the room, so it turns in
# body axes at the spin rate and the body-frame accelerometer biases cannot hold it (docs/ins.md, "Room-frame
# acceleration error"); the states replace the faster bias walk (0.03 (m/s^2)^2/s) this bench used before.
EKF_PLATFORM = {"nav_accel_states": True}
CRICKET_EKF = {"mag_heading": False, "reference_position": False, "cricket_ranges": True, **EKF_PLATFORM}
# Case (c): Table 6.6's two heading filters read Q1 of eq. 5.4 as the variance of one gyro sample (the
# "sampled" reading, G1 Q1 G1' dt^2 per step).  The thesis's per-step reading makes the heading filter follow
# the magnetometer at a gain of 0.80 per tick, so the gyro -- compensated or not -- cannot change the heading
# at all, while Table 6.6 shows compensation cutting it from 2.5 to 1.1 deg (docs/ins.md, "Case (c)").
SQUARE_WAVE_HEADING = {"heading_noise_model": "sampled"}


def tilt_azimuth_deg(seed: int) -> float:
    """The uphill direction of the tilted platform for a bench seed (deg, uniform): one platform per seed,
    the same in the magnetometer calibration run and the test runs."""
    return 360.0 * float(np.random.default_rng([int(seed), 6211]).random())


def bench_cases(square_amplitude_dps: float = 200.0, axis_tilt_deg: float = AXIS_TILT_DEG) -> list[Case]:
    """The cases of issue 4 on one platform: its spin axis ``axis_tilt_deg`` off the vertical in every case
    (the uphill direction drawn from the seed), the IMU at 12 in for (a) and (b), on the axis for (c)."""
    def platform(rate, **kw):
        sc = {"kind": "rotating_platform", "rate_dps": rate, "profile": "constant", "radius_m": RADIUS_M,
              "cricket_units_imu_frame": UNITS_IMU_FRAME, "axis_tilt_deg": axis_tilt_deg}
        sc.update(kw)
        return sc

    cases = [Case("a", -166.0, platform(-166.0),
                  [("thesis", "thesis", _mag_aided()), ("range_ekf", "range_ekf", _mag_aided(ekf=True))],
                  {k: v for k, v in params.TABLE_6_7_MAG.items() if k != "rate_dps"}, mag_calibration=True)]
    for rate in (-57.0, -115.0, -230.0):
        th = {k: v for k, v in params.TABLE_6_7_CRICKET.items() if k != "rate_dps"} if rate == -115.0 else None
        cases.append(Case("b", rate, platform(rate),
                           [("thesis", "thesis", CRICKET_THESIS), ("range_ekf", "range_ekf", CRICKET_EKF)], th))
    # Table 6.6 was taken with the IMU inline with the spin axis (section 6.2.1.2), heading filters only
    sq = platform(0.0, profile="square", square_amplitude_dps=square_amplitude_dps, square_period_s=6.0,
                  transition_s=0.05, radius_m=0.0)
    filters = []
    for comp in (True, False):
        for kind in ("thesis", "range_ekf"):
            cfg = _mag_aided(comp, kind == "range_ekf")
            if kind == "thesis":
                cfg.update(SQUARE_WAVE_HEADING)
            filters.append((kind, f"{kind}/{'comp' if comp else 'uncomp'}", cfg))
    cases.append(Case("c", square_amplitude_dps, sq, filters, None, duration_s=25.0))
    return cases


def _thesis_for_c(comp: bool) -> dict:
    row = params.TABLE_6_6["compensated" if comp else "uncompensated"]
    return {"rms_omega_dps": row["rms_omega_dps"], "rms_heading_deg": row["rms_heading_deg"],
            "rms_velocity_cms": None, "rms_position_cm": None}


@dataclass
class _Track:
    kind: str
    label: str
    cfg: dict
    est: object
    t: list = field(default_factory=list)
    rows: list = field(default_factory=list)       # (theta, omega, vxi, vyi, x, y, bax, bay) per IMU sample
    acc: list = field(default_factory=list)
    imu_cost: list = field(default_factory=list)   # seconds per on_imu + estimate
    meas_cost: list = field(default_factory=list)


class BenchRun:
    """Feeds every estimator of a case and keeps what each output on line, plus the truth."""

    def __init__(self, case: Case, vehicle: dict, room: dict, initial: dict) -> None:
        self.case = case
        self.tracks = []
        for kind, label, cfg in case.filters:
            est = make_estimator(kind, vehicle, room, dict(cfg), initial=initial)
            if kind == "thesis":
                est.chain.pair_log = []
            else:
                est.chain.nis_log = []
            self.tracks.append(_Track(kind, label, cfg, est))
        self.truth: list[tuple] = []
        self.events: list[tuple] = []     # what reached the estimators, for the timing pass
        self._vehicle, self._room, self._initial = vehicle, room, initial
        self.n_imu = 0
        self.n_fix = 0
        self.n_ranges = 0

    # the INS interface (mavlink_codec.feed_ins hands the decoded stream here): every estimator gets each call
    def on_imu(self, t, acc, gyro, mag) -> None:
        self.n_imu += 1
        self.events.append((0, (t, acc, gyro, mag)))
        pc = time.perf_counter
        for tr in self.tracks:
            t0 = pc()
            tr.est.on_imu(t, acc, gyro, mag)
            e = tr.est.estimate()
            tr.imu_cost.append(pc() - t0)
            tr.t.append(e.t)
            tr.rows.append((e.theta, e.omega, e.vx_inertial, e.vy_inertial, e.x, e.y, *e.accel_bias))
            tr.acc.append((acc[0], acc[1]))

    def on_cricket_fix(self, unit, t, x, y, z) -> None:
        self.n_fix += 1
        self.events.append((1, (unit, t, x, y, z)))
        self._measurement("on_cricket_fix", unit, t, x, y, z)

    def on_cricket_ranges(self, unit, t, ids, rs) -> None:
        self.n_ranges += 1
        self.events.append((2, (unit, t, ids, rs)))
        self._measurement("on_cricket_ranges", unit, t, ids, rs)

    def _measurement(self, method: str, *args) -> None:
        """Hand one measurement to every estimator, timing the call and the estimate after it (incl. replay)."""
        pc = time.perf_counter
        for tr in self.tracks:
            t0 = pc()
            getattr(tr.est, method)(*args)
            tr.est.estimate()
            tr.meas_cost.append(pc() - t0)

    def true_state(self, t, x, y, theta, vx, vy, omega) -> None:
        vxi, vyi = rotate_body_to_room(theta, vx, vy)
        self.truth.append((t, x, y, theta, vxi, vyi, omega))

    def time_filter(self, track: _Track, repeats: int = 3, max_events: int = 4000) -> dict:
        """Per-call cost of one filter on this run's recorded stream, in-process and alone: each call's
        time is the least of ``repeats`` passes (so a busy machine's interruptions drop out)."""
        events = self.events[:max_events]
        best = np.full(len(events), np.inf)
        pc = time.perf_counter
        for _ in range(repeats):
            est = make_estimator(track.kind, self._vehicle, self._room, dict(track.cfg), initial=self._initial)
            calls = (est.on_imu, est.on_cricket_fix, est.on_cricket_ranges)
            for i, (k, args) in enumerate(events):
                t0 = pc()
                calls[k](*args)
                est.estimate()
                dt = pc() - t0
                if dt < best[i]:
                    best[i] = dt
        kinds = np.array([k for k, _ in events])
        imu = best[kinds == 0]
        meas = best[kinds != 0]
        return {"p99_sample_ms": 1e3 * float(np.percentile(imu, 99)),
                "p99_measurement_ms": 1e3 * float(np.percentile(meas, 99)) if len(meas) else 0.0,
                "mean_sample_ms": 1e3 * float(best.sum()) / max(1, len(imu))}

    # -- scoring -----------------------------------------------------------------------------------
    def score(self, track: _Track, warmup: float = WARMUP_S) -> dict:
        eo, eh, ev, er = [], [], [], []
        ts = track.t
        for (t, x, y, th, vxi, vyi, om) in self.truth:
            if t < warmup:
                continue
            i = bisect.bisect_right(ts, t) - 1
            if i < 0 or t - ts[i] > 0.05:
                continue
            r = track.rows[i]
            e = NavEstimate(t=ts[i], x=r[4], y=r[5], theta=r[0], vx=0.0, vy=0.0, omega=r[1], vx_inertial=r[2],
                            vy_inertial=r[3], gyro_bias=0.0, accel_bias=(r[6], r[7]), cov=None, valid=True)
            e = extrapolate(e, t, track.acc[i][0], track.acc[i][1], (0.0, 0.0))
            eo.append(e.omega - om)
            eh.append(wrap_angle(e.theta - th))
            ev.append(math.hypot(e.vx_inertial - vxi, e.vy_inertial - vyi))
            er.append(math.hypot(e.x - x, e.y - y))
        if not eo:
            raise UserError(f"bench ins: case {self.case.case}: no truth samples to score against")
        rms = lambda v: float(np.sqrt(np.mean(np.square(v))))
        return {"rms_omega_dps": math.degrees(rms(eo)), "rms_heading_deg": math.degrees(rms(eh)),
                "rms_velocity_cms": 100.0 * rms(ev), "rms_position_cm": 100.0 * rms(er), "n": len(eo)}

    def pair_errors(self, track: _Track) -> dict | None:
        """Fig. 6.20: rms error of the Cricket heading measurements, raw and INS-assisted (deg)."""
        log = getattr(track.est.chain, "pair_log", None)
        if not log:
            return None
        tt = [s[0] for s in self.truth]
        raw, ass = [], []
        latest = {t1: (z_raw, z_ass) for t1, z_raw, z_ass in log}   # a replay logs a pair again
        for t1, (z_raw, z_ass) in sorted(latest.items()):
            if t1 < WARMUP_S:
                continue
            i = bisect.bisect_left(tt, t1)
            if i <= 0 or i >= len(tt):
                continue
            ta, *_, tha, _, _, oma = self.truth[i - 1]
            th = tha + oma * (t1 - ta)
            raw.append(wrap_angle(z_raw - th))
            ass.append(wrap_angle(z_ass - th))
        if not raw:
            return None
        rms = lambda v: math.degrees(float(np.sqrt(np.mean(np.square(v)))))
        return {"raw": rms(raw), "ins_assisted": rms(ass)}


def initial_for(scenario: dict) -> dict:
    """The platform's pose at t = 0 from its encoder (the thesis aligned the INS to it before testing):
    beam at ``initial_angle_deg`` (0), IMU on it at the radius, heading beam + 90 deg, already spinning."""
    beam = math.radians(float(scenario.get("initial_angle_deg", 0.0)))
    r = float(scenario.get("radius_m", RADIUS_M))
    cx, cy = scenario.get("center", (0.0, 0.0))
    w = math.radians(float(scenario.get("rate_dps", 0.0)))
    if scenario.get("profile") == "square":
        w += math.radians(float(scenario.get("square_amplitude_dps", 0.0)))
    return {"x": cx + r * math.cos(beam), "y": cy + r * math.sin(beam), "theta": beam + math.pi / 2,
            "vx": r * w, "vy": 0.0, "omega": w}


# -- the run through the embedded vehicle ------------------------------------------------------------
def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"bench ins: {path}: {exc}") from None


def bench_vehicle(vehicle: dict) -> dict:
    """The ground station's belief of the platform: the IMU on the beam, the two units at their beam spots."""
    imu = dict(vehicle.get("imu", {}))
    imu["mount"] = [0.0, 0.0]
    return {"imu": imu, "cricket": {"units": UNITS_IMU_FRAME}}


def run_case(case: Case, *, seed: int = 0, link_profile: str | None = "f2m-linksys",
             imu_noise: str = "thesis") -> BenchRun:
    """One emulated run of ``case``: the vehicle on a VirtualClock, MAVLink into every estimator."""
    start = load_embedded_vehicle()
    vehicle = _read_toml(VEHICLE_FILE)
    room = _read_toml(ROOM_FILE)
    clock = VirtualClock()
    down = None
    if link_profile:
        _up, down = shapers_for(link_profile, seed=seed)
    gs_end, veh_end = memory_pair("gs", "vehicle", shaper_ba=down)
    truth_gs, truth_veh = memory_pair("gs-truth", "vehicle-truth")
    run = BenchRun(case, bench_vehicle(vehicle), room, initial_for(case.scenario))
    ep = MavEndpoint(gs_end, clock, src_system=GCS_SYSID, src_component=GCS_COMPID, name="bench")
    tep = MavEndpoint(truth_gs, clock, src_system=GCS_SYSID, src_component=GCS_COMPID, name="bench-truth")

    def on_msg(msg, _t_rx):
        feed_ins(run, msg, msg.get_type())

    def on_truth(msg, _t_rx):
        if msg.get_type() == "HOVER_SIM_TRUTH":
            run.true_state(msg.time_usec * 1e-6, msg.x, msg.y, msg.theta, msg.vx, msg.vy, msg.omega)

    ep.on_message(on_msg)
    tep.on_message(on_truth)
    ep.start()
    tep.start()
    spec = {"sysid": 1, "gcs_sysid": GCS_SYSID, "vehicle_file": str(VEHICLE_FILE),
            "vehicle_overrides": case.vehicle_overrides if imu_noise == "thesis" else {},
            "room": room, "initial": {}, "seed": int(seed), "fidelity": "real", "agent": {},
            "truth_transport": truth_veh, "scenario": dict(case.scenario, duration_s=case.duration_s)}
    handle = start(clock, veh_end, spec)
    try:
        clock.run_until(case.duration_s + 0.5)   # + the link's delay, so the last reports arrive
    finally:
        handle.stop()
    if run.n_imu == 0 or not run.truth:
        raise UserError(f"bench ins: case {case.case}: the emulated vehicle sent no IMU data or no truth")
    return run


MAG_CALIBRATION_S = 10.0
MAG_CALIBRATION_SEED = 7919           # the calibration run's noise: seed + this (its own samples)


def calibrate_mag_reference(case: Case, *, seed: int = 0, imu_noise: str = "thesis",
                            duration_s: float = MAG_CALIBRATION_S) -> tuple[float, float]:
    """Section 6.2.1.4: "prior to testing, we computed a fixed offset (in optical encoder counts) to align
    the magnetometer heading to the optical encoder output".  A separate run of the same platform, the
    magnetometer's body field turned into room axes by the encoder heading at each sample and averaged:
    the room-frame horizontal field (gauss) the heading aid of eq. 3.43-3.44 is measured against
    (``mag_reference``), instead of one noisy first sample."""
    cal = Case(case.case, case.rate_dps, dict(case.scenario), [], None, duration_s=duration_s,
               vehicle_overrides=case.vehicle_overrides)
    run = run_case(cal, seed=int(seed) + MAG_CALIBRATION_SEED, link_profile=None, imu_noise=imu_noise)
    tt = [s[0] for s in run.truth]
    bx = by = 0.0
    n = 0
    for kind, args in run.events:
        t, _acc, _gyro, mag = args if kind == 0 else (None, None, None, None)
        if mag is None:
            continue
        i = bisect.bisect_right(tt, t) - 1
        if i < 0:
            continue
        ti, _x, _y, th, _vx, _vy, om = run.truth[i]
        rx, ry = rotate_body_to_room(th + om * (t - ti), mag[0], mag[1])
        bx += rx
        by += ry
        n += 1
    if n == 0:
        raise UserError(f"bench ins: case {case.case}: no magnetometer samples to calibrate against")
    return bx / n, by / n


def bench_rows(seed: int = 0, link_profile: str | None = "f2m-linksys", imu_noise: str = "thesis",
               cases: list[Case] | None = None, duration_s: float | None = None) -> list[dict]:
    rows = []
    for case in cases or bench_cases():
        if duration_s:
            case.duration_s = duration_s
        if case.scenario.get("axis_tilt_deg") and "axis_tilt_azimuth_deg" not in case.scenario:
            case.scenario["axis_tilt_azimuth_deg"] = tilt_azimuth_deg(seed)
        if case.mag_calibration and any(cfg.get("mag_heading") and cfg.get("mag_reference") is None
                                        for _k, _l, cfg in case.filters):
            ref = calibrate_mag_reference(case, seed=seed, imu_noise=imu_noise)
            case.filters = [(k, l, dict(cfg, mag_reference=ref) if cfg.get("mag_heading") else cfg)
                            for k, l, cfg in case.filters]
        run = run_case(case, seed=seed, link_profile=link_profile, imu_noise=imu_noise)
        for tr in run.tracks:
            s = run.score(tr)
            comp = bool(tr.est.cfg["gyro_compensation"])
            thesis = case.thesis if case.case != "c" else _thesis_for_c(comp)
            row = {"case": case.case, "filter": tr.kind, "rate_dps": case.rate_dps,
                   "rms_omega_dps": s["rms_omega_dps"], "rms_heading_deg": s["rms_heading_deg"],
                   "rms_velocity_cms": s["rms_velocity_cms"], "rms_position_cm": s["rms_position_cm"],
                   "thesis": thesis, "gyro_compensation": comp, "n_scored": s["n"]}
            row.update(run.time_filter(tr))
            pe = run.pair_errors(tr)
            if pe is not None:
                row["cricket_heading_rms_deg"] = dict(pe, thesis=dict(params.FIG_6_20_DEG))
            rows.append(row)
    return rows


def _f(v, nd=1):
    return "   -" if v is None else f"{v:.{nd}f}"


def format_table(rows: list[dict]) -> str:
    """Table 6.7's layout: one row per case and filter, the thesis's figures beside ours."""
    head = (f"{'case':<5}{'filter':<10}{'comp':<6}{'rate':>7} | {'Omega':>6} {'head':>6} {'vel':>6} {'pos':>6} |"
            f" {'thesis: Omega':>13} {'head':>6} {'vel':>6} {'pos':>6} | {'p99 ms':>6}")
    units = (f"{'':<5}{'':<10}{'':<6}{'deg/s':>7} | {'deg/s':>6} {'deg':>6} {'cm/s':>6} {'cm':>6} |"
             f" {'deg/s':>13} {'deg':>6} {'cm/s':>6} {'cm':>6} |")
    lines = [head, units, "-" * len(head)]
    for r in rows:
        t = r["thesis"] or {}
        lines.append(
            f"{r['case']:<5}{r['filter']:<10}{'on' if r['gyro_compensation'] else 'off':<6}{r['rate_dps']:>7.0f} |"
            f" {_f(r['rms_omega_dps']):>6} {_f(r['rms_heading_deg'], 2):>6} {_f(r['rms_velocity_cms']):>6}"
            f" {_f(r['rms_position_cm'], 2):>6} | {_f(t.get('rms_omega_dps')):>13} {_f(t.get('rms_heading_deg'), 2):>6}"
            f" {_f(t.get('rms_velocity_cms')):>6} {_f(t.get('rms_position_cm'), 2):>6} | {r['p99_sample_ms']:>6.3f}")
    return "\n".join(lines)


def format_summary(rows: list[dict]) -> str:
    out = []
    b = {r["filter"]: r for r in rows if r["case"] == "b" and r["rate_dps"] == -115.0}
    if "thesis" in b and "range_ekf" in b:
        th, ekf = b["thesis"], b["range_ekf"]
        out.append(f"(b) -115 deg/s, range_ekf vs thesis filters: heading {th['rms_heading_deg'] / ekf['rms_heading_deg']:.1f}x"
                   f" smaller, position {th['rms_position_cm'] / ekf['rms_position_cm']:.1f}x smaller (goal >= 2x)")
        pe = th.get("cricket_heading_rms_deg")
        if pe:
            out.append(f"Fig. 6.20, Cricket heading measurement rms at -115 deg/s: raw {pe['raw']:.1f} deg, INS-assisted "
                       f"{pe['ins_assisted']:.1f} deg (thesis ~{pe['thesis']['raw']:.0f} -> ~{pe['thesis']['ins_assisted']:.0f} deg)")
    for kind in ("thesis", "range_ekf"):
        p = [r["p99_sample_ms"] for r in rows if r["filter"] == kind]
        m = [r["p99_measurement_ms"] for r in rows if r["filter"] == kind]
        a = [r["mean_sample_ms"] for r in rows if r["filter"] == kind]
        if p:
            out.append(f"per-sample cost {kind} (worst case): p99 {max(p):.3f} ms (goal <= 0.2), per measurement"
                       f" (incl. replay) p99 {max(m):.3f} ms, mean per IMU sample incl. replays {max(a):.3f} ms")
    return "\n".join(out)
