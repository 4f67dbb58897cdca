"""``hover-gs vehicles --link URL``: which vehicle agents are out there.

On zenoh every agent declares a liveliness token (``hover/<sysid>/alive``), so the list is the tokens alive
now, whatever their system ids; on other links it is the system ids whose HEARTBEAT arrives within ``--wait``.
Fly one with ``hover-gs run MISSION --link URL --sysid N``.
"""
from __future__ import annotations

import json

from links.mavlink_constants import GCS_COMPID, GCS_SYSID


def register(sub) -> None:
    p = sub.add_parser("vehicles", help="list the vehicle agents reachable on a link (zenoh liveliness, HEARTBEATs)")
    p.add_argument("--link", required=True, metavar="URL", help="e.g. zenoh-client:tcp/10.0.0.2:7447 or udpin:0.0.0.0:14550")
    p.add_argument("--wait", type=float, default=2.0, metavar="S", help="how long to listen (default 2 s)")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file (signed vehicles)")
    p.set_defaults(func=run)


def _zenoh_transport(transport):
    """The zenoh transport under any wrapper (shaper), or None."""
    seen = set()
    while transport is not None and id(transport) not in seen:
        seen.add(id(transport))
        if hasattr(transport, "list_vehicles"):
            return transport
        transport = getattr(transport, "inner", None)
    return None


def mode_name(custom_mode: int) -> str:
    """Our HOVER_CUSTOM_MODE name (docs/design.md), or the number."""
    from links.mavlink_dialect import dialect

    m = dialect()
    return {m.HOVER_MODE_MANUAL: "MANUAL", m.HOVER_MODE_HOLD: "HOLD", m.HOVER_MODE_AUTO: "AUTO"}.get(
        custom_mode, str(custom_mode))


def discover(url: str, wait_s: float, signing_key: bytes | None = None) -> list[dict]:
    """Vehicle agents on ``url``: their HEARTBEATs, their AUTOPILOT_VERSION uids (asked for with a broadcast
    REQUEST_MESSAGE) and, on zenoh, their liveliness tokens.  ``agents`` counts the distinct agents seen
    with one system id: more than one is a duplicate id (``hover-gs run`` refuses such an id)."""
    from links.clock import WallClock
    from links.mavlink_dialect import dialect
    from links.urls import open_endpoint

    m = dialect()
    clock = WallClock()
    ep = open_endpoint(url, clock, role="gs", src_system=GCS_SYSID, src_component=GCS_COMPID, signing_key=signing_key,
                       require_signing=signing_key is not None)
    found: dict[int, dict] = {}
    uids: dict[int, set] = {}

    def entry(sysid):
        return found.setdefault(sysid, {"sysid": sysid, "seen_by": [], "agents": 1})

    def on_message(msg, t_rx):
        t = msg.get_type()
        if t == "HEARTBEAT" and msg.type != m.MAV_TYPE_GCS:
            v = entry(msg.get_srcSystem())
            v.update(mav_type=int(msg.type), system_status=int(msg.system_status), mode=mode_name(msg.custom_mode),
                     armed=bool(msg.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED))
            if "heartbeat" not in v["seen_by"]:
                v["seen_by"].append("heartbeat")
        elif t == "AUTOPILOT_VERSION":
            uids.setdefault(msg.get_srcSystem(), set()).add(int(msg.uid))

    ep.on_message(on_message)
    try:
        ep.send(ep.mav.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE, 3))
        ep.send(ep.mav.command_long_encode(0, 0, m.MAV_CMD_REQUEST_MESSAGE, 0,
                                           m.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
        clock.run_until(clock.now() + max(0.1, wait_s))
        zt = _zenoh_transport(ep.transport)
        if zt is not None:
            for sysid, n in zt.vehicle_instances().items():
                v = entry(sysid)
                v["seen_by"].append("liveliness")
                v["agents"] = max(v["agents"], n)
        for sysid, ids in uids.items():
            entry(sysid)["agents"] = max(found[sysid]["agents"], len(ids))
    finally:
        ep.close()
    return [found[k] for k in sorted(found)]


def run(args) -> int:
    import math

    from ..errors import UserError

    if not (math.isfinite(args.wait) and args.wait > 0):
        raise UserError(f"--wait: must be a positive number of seconds, got {args.wait:g}")
    from ..vehicle_session import read_signing_key
    from . import finite_seconds, given_link

    given_link(args.link)
    finite_seconds(args.wait, "--wait")
    vehicles = discover(args.link, args.wait, read_signing_key(args.signing_key))
    if args.json:
        print(json.dumps(vehicles))
        return 0
    if not vehicles:
        print(f"no vehicle agents seen on {args.link} within {args.wait:g} s")
        return 0
    print(f"{'sysid':>5}  {'agents':>6}  {'seen by':<22} {'status':>6}  {'mode':<6} armed")
    for v in vehicles:
        dup = "  DUPLICATE SYSTEM ID" if v["agents"] > 1 else ""
        print(f"{v['sysid']:>5}  {v['agents']:>6}  {','.join(v['seen_by']):<22} {v.get('system_status', '-'):>6}  "
              f"{v.get('mode', '-'):<6} {'yes' if v.get('armed') else 'no'}{dup}")
    return 0
