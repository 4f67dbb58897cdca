"""Short missions for the sweep tests, written into a test's tmp dir beside links to the shipped data files."""
from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def short_missions(folder: Path, duration: float = 1.0) -> dict:
    """``folder`` as a missions folder: the shipped ``vehicles/`` and ``rooms/`` linked in, and two short
    real-fidelity missions (law 2.16 from Table 6.1's start; the turn in place of Table 6.4) of ``duration``."""
    folder.mkdir(parents=True, exist_ok=True)
    for d in ("vehicles", "rooms"):
        if not (folder / d).exists():
            os.symlink(REPO / "missions" / d, folder / d)
    out = {}
    for src, name in (("zero_velocity", "zv_short"), ("spin", "spin_short")):
        lines = []
        for ln in (REPO / "missions" / f"{src}.toml").read_text().splitlines():
            if ln.startswith("duration ="):
                ln = f"duration = {duration}"
            elif ln.startswith("name ="):
                ln = f'name = "{name}"'
            lines.append(ln)
        p = folder / f"{name}.toml"
        p.write_text("\n".join(lines) + "\n")
        out[name] = p
    return out


def cli_env(**extra) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.update(extra)
    return env


PY = sys.executable
