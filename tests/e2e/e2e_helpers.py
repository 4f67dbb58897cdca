"""Helpers for the end-to-end tests: the real console scripts in subprocesses, small missions in tmp_path.

Every test here runs ``hover-gs`` / ``hover-vehicle`` as a user would (the installed console script when it is
on PATH, else ``python -m``), reads what they wrote, and checks it against something that could be wrong: the
vehicle file's numbers, kinematics, pymavlink's own decoder, a second run.
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import tomllib
from pathlib import Path

from vehicle_emulator.agent.params import BY_NAME

REPO = Path(__file__).resolve().parents[2]
VEHICLE_FILE = REPO / "missions" / "vehicles" / "hoverdemon.toml"
CONTROL_PERIOD_S = 0.020  # the 50 Hz controller rate (docs/design.md, issue 7)
FS_TIMEOUT_S = BY_NAME["FS_TIMEOUT"].default   # the agent's command timeout (its parameter table), s
STATE = ["x", "y", "theta", "vx", "vy", "omega"]
CORE_COLUMNS = ["t", "x", "y", "theta", "vx", "vy", "omega",
                "est_x", "est_y", "est_theta", "est_vx", "est_vy", "est_omega",
                "fx_cmd", "fy_cmd", "fx_applied", "fy_applied", "law"]  # issue 7's list, in its order


def script(name: str, module: str) -> list[str]:
    exe = shutil.which(name)
    return [exe] if exe else [sys.executable, "-m", module]


HOVER_GS = script("hover-gs", "groundstation.cli")
HOVER_VEHICLE = script("hover-vehicle", "vehicle_emulator.agent.cli")


def env(**extra) -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e["MAVLINK20"] = "1"
    e.pop("HOVER_MISSIONS", None)
    e.update({k: str(v) for k, v in extra.items()})
    return e


def hover_gs(*args, timeout: float = 120, cwd=None, **env_extra) -> subprocess.CompletedProcess:
    """Run ``hover-gs ARGS`` to completion; stdout/stderr captured as text (stderr is not a tty: no console)."""
    return subprocess.run(HOVER_GS + [str(a) for a in args], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd or REPO, env=env(**env_extra), stdin=subprocess.DEVNULL)


def vehicle_body() -> dict:
    """m (kg), d (m), J (kg m^2) from the vehicle file the ground station and the emulator both read."""
    body = tomllib.loads(VEHICLE_FILE.read_text())["body"]
    return {"m": body["mass_kg"], "d": body["lever_arm_m"], "J": body["inertia_kgm2"]}


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


def mission_toml(name: str, duration: float, phases: list[dict], *, seed: int = 1, initial: dict | None = None,
                 fidelity: str = "real", extra: str = "") -> str:
    init = {"x": 0.0, "y": 0.0, "theta": 0.0, "vx": 0.0, "vy": 0.0, "omega": 0.0, **(initial or {})}
    lines = [f'name = "{name}"', f"duration = {duration!r}", f'fidelity = "{fidelity}"', f"seed = {seed}", "",
             "[initial]"] + [f"{k} = {float(v)!r}" for k, v in init.items()]
    if extra:
        lines += ["", extra.strip()]
    for ph in phases:
        lines += ["", "[[phase]]"]
        for k, v in ph.items():
            lines.append(f"{k} = {toml_value(v)}")
    return "\n".join(lines) + "\n"


def write_mission(folder: Path, name: str, duration: float, phases: list[dict], **kw) -> Path:
    path = Path(folder) / f"{name}.toml"
    path.write_text(mission_toml(name, duration, phases, **kw))
    return path


ZERO_VELOCITY = {"law": "zero_velocity", "k1": 1.0, "k2": 2.5, "until": "end"}   # Table 6.1 gains


def read_trace(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def column(rows: list[dict], name: str) -> list[float]:
    return [float(r[name]) if r[name] not in ("", None) else math.nan for r in rows]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def processes_mentioning(text: str) -> dict[int, str]:
    """Live processes (pid -> command line) whose command line contains ``text`` (zombies excluded)."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmd and state != "Z" and int(d.name) != os.getpid():
            out[int(d.name)] = cmd
    return out


def assert_one_error_line(proc: subprocess.CompletedProcess, *needles: str, code: int) -> str:
    """Exit ``code``, exactly one non-empty stderr line, no traceback, the line contains every needle."""
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr
    assert len(lines) == 1, proc.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def assert_realtime_mission_completed(proc, out: Path) -> dict:
    """A realtime mission flew to its end: exit 0 (clean) or exit 3 (completed degraded) *for late control steps
    only*, and the vehicle failsafes a step that late explains — what a busy machine does to a wall-clock loop,
    which the ground station must then count and say.
    Either way metrics.json's supervision block agrees with the exit code and the stderr line.  Returns it."""
    assert proc.returncode in (0, 3), proc.stderr
    sup = json.loads((out / "metrics.json").read_text())["meta"]["supervision"]
    assert sup["link_lost"]["count"] == 0, (sup, proc.stderr)
    fs = sup["vehicle_failsafes"]
    if fs["count"]:
        # A starved machine: a step late by FS_TIMEOUT less one period leaves the vehicle that long without a
        # command, and it fails safe until the late command lands.  Allowed only beside such a step, and no
        # longer in all than that lateness per failsafe (seen under load 5 on two cores: one step 0.395 s late,
        # one failsafe of 0.08 s)
        assert proc.returncode == 3, (sup, proc.stderr)
        assert sup["worst_step_lateness_s"] >= FS_TIMEOUT_S - CONTROL_PERIOD_S, (sup, proc.stderr)
        assert fs["total_s"] <= fs["count"] * sup["worst_step_lateness_s"], (sup, proc.stderr)
    if proc.returncode == 0:
        assert sup["verdict"] == "clean", sup
    else:
        assert sup["verdict"] == "degraded" and sup["late_fraction"] > 0.01, sup
        assert f"{sup['steps_late']} of {sup['steps']} control steps late" in proc.stderr
    return sup
