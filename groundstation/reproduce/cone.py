"""Table 5.2: the Cricket cone-angle range ratios r/ρ, from the emulated Cricket units (thesis §5.5.4).

As the thesis did it: one ceiling beacon 270.48 cm above the client's plane; the client set on a circle of
radius h·tan θ about the beacon's plumb point for θ = 0°, 10°, 20°, 30°, 35°; the true range r = h/cos θ;
240 measurements ρ averaged per angle (four minutes in the thesis: its units ranged once a second; ours range
in every TDMA slot); the ratio e = r/ρ̄.  The emulated vehicle sits at rest (lift off) with Cricket unit 0 at
that spot; its raw ranges (HOVER_CRICKET_RANGES) reach the ground station over MAVLink.

Circular: the emulated unit lengthens each range by eq. 5.7, which is the thesis's fit *to* Table 5.2, so
the ratios come back as eq. 5.7's values (which match the table to about 1e-4) plus the emulator's range
noise and speed-of-sound error.  What it still tests: the emulator's cone geometry (θ from the unit's
place and the beacon height, in radians), the noise averaging of 240 samples, and the MAVLink range path.
"""
from __future__ import annotations

import math

import numpy as np

from links.mavlink_constants import GCS_COMPID, GCS_SYSID

from ..ins.equations import cone_angle_ratio

CEILING_M = 2.7048
ANGLES_DEG = (0.0, 10.0, 20.0, 30.0, 35.0)
SAMPLES = 240
# Table 5.2 (thesis): cone angle deg -> (true range cm, measured range cm, ratio r/rho)
TABLE_5_2 = {0.0: (270.48, 270.48, 1.0), 10.0: (274.65, 274.83, 0.99935), 20.0: (287.84, 288.83, 0.99657),
             30.0: (312.32, 315.07, 0.99127), 35.0: (330.20, 334.25, 0.98788)}


def _read_vehicle() -> dict:
    import tomllib

    from ..bench_ins import VEHICLE_FILE

    return tomllib.loads(VEHICLE_FILE.read_text())


def record_ranges(angle_deg: float, *, samples: int = SAMPLES, seed: int = 0) -> np.ndarray:
    """``samples`` raw ranges (m) of unit 0 to the one beacon at cone angle ``angle_deg``."""
    from links.clock import VirtualClock
    from links.endpoint import MavEndpoint
    from links.transport import memory_pair

    from ..bench_ins import VEHICLE_FILE
    from ..runs.embedded import load_embedded_vehicle

    vehicle = _read_vehicle()
    unit0 = vehicle.get("cricket", {}).get("units", [[0.1016, 0.0]])[0]
    slot = float(vehicle.get("cricket", {}).get("slot_s", 0.1))
    n_units = len(vehicle.get("cricket", {}).get("units", [0, 0]))
    d = CEILING_M * math.tan(math.radians(angle_deg))
    # heading 0: unit 0 sits at (x + ux, y + uy); put it at (d, 0) from the beacon at the origin
    initial = {"x": d - float(unit0[0]), "y": -float(unit0[1]), "theta": 0.0, "vx": 0.0, "vy": 0.0, "omega": 0.0}
    room = {"name": "table-5.2", "beacon_height_m": CEILING_M, "beacons": [[0.0, 0.0]]}
    clock = VirtualClock()
    gs, veh = memory_pair("gs", "vehicle")
    ep = MavEndpoint(gs, clock, src_system=GCS_SYSID, src_component=GCS_COMPID, name="cone")
    got: list[float] = []

    def on_msg(msg, _t):
        if msg.get_type() == "HOVER_CRICKET_RANGES" and msg.unit_id == 0 and msg.count:
            got.append(float(msg.range_m[0]))

    ep.on_message(on_msg)
    ep.start()
    spec = {"sysid": 1, "gcs_sysid": 255, "vehicle_file": str(VEHICLE_FILE), "vehicle_overrides": {},
            "room": room, "initial": initial, "seed": int(seed), "fidelity": "real", "agent": {},
            "truth_transport": None, "scenario": None}
    handle = load_embedded_vehicle()(clock, veh, spec)
    try:
        clock.run_until((samples + 5) * slot * n_units + 1.0)
    finally:
        handle.stop()
    if len(got) < samples:
        from ..errors import UserError

        raise UserError(f"reproduce: Table 5.2 at {angle_deg:g} deg: {len(got)} ranges, expected {samples}")
    return np.asarray(got[:samples])


def cone_row(angle_deg: float, *, samples: int = SAMPLES, seed: int = 0) -> dict:
    rho = record_ranges(angle_deg, samples=samples, seed=seed)
    th = math.radians(angle_deg)
    r = CEILING_M / math.cos(th)
    mean = float(np.mean(rho))
    return {"angle_deg": angle_deg, "true_cm": 100.0 * r, "measured_cm": 100.0 * mean, "ratio": r / mean,
            "ratio_se": r / mean * float(np.std(rho, ddof=1)) / mean / math.sqrt(len(rho)),
            "eq_5_7": cone_angle_ratio(th), "samples": len(rho), "thesis": TABLE_5_2.get(angle_deg)}


def table_5_2(angles=ANGLES_DEG, *, samples: int = SAMPLES, seed: int = 0) -> list[dict]:
    return [cone_row(a, samples=samples, seed=seed) for a in angles]
