"""Open what ``hover-gs latency`` measures: the embedded emulated vehicle behind a shaped in-memory pair on
the wall clock (no ``--link``), or a real link URL to an agent running elsewhere."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from links.clock import WallClock
from links.endpoint import MavEndpoint
from links.mavlink_constants import GCS_COMPID, GCS_SYSID
from links.transport import memory_pair

from groundstation.errors import UserError

from .sweep import run_loop_until

VEHICLE_FILE = Path(__file__).resolve().parents[2] / "missions" / "vehicles" / "hoverdemon.toml"


@dataclass
class Session:
    clock: object
    endpoint: MavEndpoint
    label: str
    shapers: tuple = (None, None)  # (uplink, downlink) LinkShaper, when shaped here
    closers: list[Callable[[], None]] = field(default_factory=list)

    def close(self) -> None:
        for fn in reversed(self.closers):
            try:
                fn()
            except Exception:
                pass
        self.closers.clear()


def _shapers(profile: str | None, seed: int):
    if not profile or profile == "none":
        return None, None
    from links.profiles import get_profile
    from links.shaper import shapers_for

    try:
        get_profile(profile)
    except KeyError as exc:
        raise UserError(f"--link-profile: {exc.args[0]}") from None
    return shapers_for(profile, seed)


def embedded_spec(sysid: int, seed: int, agent: dict | None = None) -> dict:
    """docs/design.md embedded-vehicle spec: the HoverDemon at rest in the default room."""
    return {
        "sysid": sysid, "gcs_sysid": GCS_SYSID, "vehicle_file": str(VEHICLE_FILE), "vehicle_overrides": {},
        "room": None, "initial": {"x": 0.0, "y": 0.0, "theta": 0.0, "vx": 0.0, "vy": 0.0, "omega": 0.0},
        "seed": int(seed), "fidelity": "real", "agent": dict(agent or {}), "truth_transport": None,
        "scenario": None,
    }


def open_embedded(*, profile: str | None = None, seed: int = 0, sysid: int = 1, clock=None,
                  agent: dict | None = None) -> Session:
    """The embedded emulated vehicle (entry point ``hovercraft_gs.embedded_vehicle``) on ``clock``
    (default a new WallClock: real time) behind ``memory_pair`` with the profile's shapers."""
    from groundstation.runs.embedded import load_embedded_vehicle

    up, down = _shapers(profile, seed)
    try:
        start_vehicle = load_embedded_vehicle()
    except ImportError as exc:
        raise UserError(f"the embedded emulated vehicle cannot be loaded ({exc}); use --link URL to an agent",
                        exit_code=1) from None
    clock = clock if clock is not None else WallClock()
    gs_t, veh_t = memory_pair("gs", "vehicle", shaper_ab=up, shaper_ba=down)
    ep = MavEndpoint(gs_t, clock, src_system=GCS_SYSID, src_component=GCS_COMPID, name="gs")
    ep.start()
    handle = start_vehicle(clock, veh_t, embedded_spec(sysid, seed, agent))
    label = f"embedded emulated vehicle, profile {profile or 'none'}"
    return Session(clock, ep, label, (up, down), [handle.stop, ep.close])


def open_link(url: str, *, profile: str | None = None, seed: int = 0, sysid: int = 1) -> Session:
    """A link URL (``links.urls``) to a vehicle agent elsewhere, shaped on our side if ``profile``."""
    from links.urls import open_endpoint

    _shapers(profile, seed)  # validate the name before opening anything
    clock = WallClock()
    ep = open_endpoint(url, clock, role="gs", src_system=GCS_SYSID, src_component=GCS_COMPID, sysid=sysid,
                       shaper_profile=profile if profile and profile != "none" else None, seed=seed)
    label = url + (f", profile {profile}" if profile and profile != "none" else "")
    t = ep.transport
    shapers = (getattr(t, "out_shaper", None), getattr(t, "in_shaper", None))
    return Session(clock, ep, label, shapers, [ep.close])


def wait_for_vehicle(session: Session, sysid: int, timeout_s: float = 5.0, kind: str = "clock_time") -> None:
    """Run the loop until vehicle ``sysid`` is heard (any message, or the echo of a probe sent every 0.25 s
    meanwhile, for a far end that does not talk first); a silent link is a UserError (exit 1)."""
    from .probe import ProbeSender

    heard: list[int] = []

    def on_msg(msg, _t) -> None:
        if not heard and msg.get_srcSystem() == sysid:
            heard.append(1)

    session.endpoint.on_message(on_msg)
    hello = ProbeSender(session.endpoint, session.clock, target_system=sysid, kind=kind, timeout_s=timeout_s)
    timer = session.clock.call_every(0.25, hello.send_probe)
    try:
        ok = run_loop_until(session.clock, lambda: bool(heard), timeout_s)
    finally:
        timer.cancel()
        hello.close()
    if not ok:
        raise UserError(f"no message from vehicle {sysid} on {session.label} within {timeout_s:g} s", exit_code=1)
    run_loop_until(session.clock, lambda: False, 0.3)  # let the hello probes' echoes drain
