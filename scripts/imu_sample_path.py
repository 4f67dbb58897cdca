"""The files and functions one IMU sample's path runs through, traced in a lockstep run (docs/design.md's
picture and its file count come from here).

The 400th IMU sample of a lockstep flight of ``MISSION`` (default ``default``) is followed with
``sys.setprofile`` through the emulated world's IMU tick, the agent's HIGHRES_IMU, the ground station's receipt
of that frame (decode, the listeners of its type, the tlog, the INS step) and the estimate of a later
control step (up to the NavEstimate the law's state is made from).  Printed: each part's files with the
functions called there, and the count of the project's files over all parts.  The tlog's ``on_raw`` is this
script's (``hover-gs sim``'s is in ``groundstation/runs/driver.py``: one file more).

    python scripts/imu_sample_path.py [MISSION]
"""
from __future__ import annotations

import os
import sys
import tempfile
from collections import OrderedDict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from groundstation.ins import fusion  # noqa: E402  (after the path: run from a checkout)
from groundstation.mission import find_mission, load_mission  # noqa: E402
from groundstation.runs.lockstep import run_lockstep  # noqa: E402
from groundstation.telemetry.tlog import TlogWriter  # noqa: E402
from links import endpoint as endpoint_mod  # noqa: E402
from vehicle_emulator.agent import telemetry as agent_telemetry  # noqa: E402
from vehicle_emulator.world import emulated_world  # noqa: E402

PROJECT = ("groundstation", "links", "vehicle_emulator")
PARTS = ("world: the IMU tick", "agent: HIGHRES_IMU out", "ground station: the frame in",
         "ground station: the control step's estimate")
SAMPLE = 400


def trace(mission_name: str) -> dict:
    root = str(ROOT) + os.sep
    seen = {p: OrderedDict() for p in PARTS}
    state = {"part": None, "done": set()}

    def prof(frame, event, arg):
        if event == "call" and state["part"]:
            f = frame.f_code.co_filename.replace(root, "")
            seen[state["part"]].setdefault(f, OrderedDict()).setdefault(frame.f_code.co_name, None)

    def once(part, fn, *a):
        if part in state["done"] or state["part"]:
            return fn(*a)
        state["part"] = part
        sys.setprofile(prof)
        try:
            return fn(*a)
        finally:
            sys.setprofile(None)
            state["part"] = None
            state["done"].add(part)

    def nth(cls, name, part, n, pick=lambda *a: True):
        orig = getattr(cls, name)
        count = [0]

        def wrapper(*a):
            if pick(*a):
                count[0] += 1
                if count[0] == n:
                    return once(part, orig, *a)
            return orig(*a)
        setattr(cls, name, wrapper)
        return cls, name, orig

    def is_gs_imu(ep, data):
        return ep.name == "gs" and len(data) > 10 and data[0] == 0xFD and (data[7] | data[8] << 8) == 105

    patches = [nth(emulated_world.EmulatedWorld, "_on_imu_tick", PARTS[0], SAMPLE),
               nth(agent_telemetry.Telemetry, "on_imu", PARTS[1], SAMPLE),
               nth(endpoint_mod.MavEndpoint, "_on_bytes", PARTS[2], SAMPLE, is_gs_imu),
               nth(fusion.DelayedFusionEstimator, "estimate", PARTS[3], SAMPLE // 3)]
    mission = load_mission(find_mission(mission_name))
    try:
        with tempfile.TemporaryDirectory(prefix="imu-path-") as tmp:
            tlog = TlogWriter(Path(tmp) / "telemetry.tlog")
            run_lockstep(mission, delay_compensation=False, link_profile=mission.link_profile,
                         on_raw=lambda t, buf, link=0: tlog.write(t, buf, link))
            tlog.close()
    finally:
        for cls, name, orig in patches:
            setattr(cls, name, orig)
    return seen


def main() -> None:
    seen = trace(sys.argv[1] if len(sys.argv) > 1 else "default")
    files = set()
    for part, by_file in seen.items():
        print(part)
        for f, names in by_file.items():
            if f.startswith(PROJECT):
                files.add(f)
                print(f"  {f}: {', '.join(names)}")
    print(f"{len(files)} project files on the path (the generated dialect counted as one)")


if __name__ == "__main__":
    main()
