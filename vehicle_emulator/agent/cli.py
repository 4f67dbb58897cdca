"""``hover-vehicle``: the onboard agent as a program.

    hover-vehicle [--hardware emulated|pi] --link URL [--sysid N] [--config FILE] [--spec FILE.json]
                  [--truth-link URL] [--gcs-sysid N] [--signing-key FILE] [--strobe-pin BCM] [--duration S]
                  [--check-devices]
    hover-vehicle --list-params

``--hardware emulated`` (default) runs the emulated world on the wall clock behind the agent (``--spec``: the
embedded-vehicle spec of docs/design.md as JSON, without ``truth_transport``; ``--truth-link`` carries
HOVER_SIM_TRUTH); ``--hardware pi`` drives the Raspberry Pi devices named in the config's ``[pi]`` table.
Command-line options override the config file.  Bad input: one line on stderr, exit 2; a link or device
that cannot be opened: one line, exit 1.  SIGTERM/SIGINT stop it cleanly (outputs to safe values).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from pathlib import Path

PROG = "hover-vehicle"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description="Onboard vehicle agent of hovercraft-gs (emulated or Raspberry Pi).")
    p.add_argument("--hardware", choices=("emulated", "pi"), default=None,
                   help="device backend (default: the config's 'hardware', else emulated)")
    p.add_argument("--link", help="link URL, e.g. udpout:127.0.0.1:14550, zenoh:, serial:/dev/rfcomm0 "
                                  "(default: the config's 'link')")
    p.add_argument("--sysid", type=int, help="this vehicle's MAVLink system id (default 1)")
    p.add_argument("--gcs-sysid", type=int, help="the paired ground station's system id (default 255)")
    p.add_argument("--config", help="agent TOML configuration file")
    p.add_argument("--spec", help="emulated vehicle spec (JSON, docs/design.md)")
    p.add_argument("--truth-link", help="link URL for HOVER_SIM_TRUTH (emulated only)")
    p.add_argument("--signing-key", help="MAVLink 2 signing key file: commands must be signed with it")
    p.add_argument("--strobe-pin", type=int, metavar="BCM",
                   help="wired strobe input (thesis 5.3.6, docs/latency.md): answer delay probes on the ground "
                        "station's time base (default: the config's pi.strobe_pin)")
    p.add_argument("--duration", type=float, help="stop after this many seconds (default: run until killed)")
    p.add_argument("--exit-with-parent", type=int, metavar="PID",
                   help="stop when process PID (the ground station that started this agent) is gone, even "
                        "after a SIGKILL of it (checked twice a second)")
    p.add_argument("--list-params", action="store_true",
                   help="print the parameter table (names, types, defaults, ranges, units) and exit")
    p.add_argument("--check-devices", action="store_true",
                   help="probe the [pi] devices, print what was found, exit (1 naming what is missing)")
    return p


class _UserError(Exception):
    def __init__(self, msg: str, code: int = 2) -> None:
        super().__init__(msg)
        self.code = code


def _load_spec(path: str | None, cfg) -> dict:
    spec: dict = {}
    if path:
        try:
            spec = json.loads(Path(path).read_bytes().decode("utf-8"))
        except FileNotFoundError:
            raise _UserError(f"{path}: no such spec file") from None
        except json.JSONDecodeError as exc:
            raise _UserError(f"{path}: not valid JSON: line {exc.lineno} column {exc.colno}: {exc.msg}") from None
        except OSError as exc:
            raise _UserError(f"{path}: cannot read: {exc.strerror}") from None
        except UnicodeDecodeError as exc:   # JSON files are UTF-8
            raise _UserError(f"{path}: not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} at offset "
                             f"{exc.start})") from None
        except RecursionError:
            raise _UserError(f"{path}: JSON nested too deeply to read") from None
        if not isinstance(spec, dict):
            raise _UserError(f"{path}: the spec must be a JSON object")
    spec.pop("truth_transport", None)
    return spec


def run(args) -> int:
    from links.clock import WallClock
    from links.urls import open_endpoint

    from .agent import VehicleAgent
    from .config import apply_overrides, load_config, read_signing_key, validate

    cfg = load_config(args.config)
    if args.sysid is not None:
        cfg.sysid = args.sysid
    if args.gcs_sysid is not None:
        cfg.gcs_sysid = args.gcs_sysid
    if args.hardware is not None:
        cfg.hardware = args.hardware
    if args.link is not None:
        cfg.link = args.link
    if args.signing_key:
        cfg.signing_key = read_signing_key(args.signing_key)
    if args.strobe_pin is not None:
        cfg.pi.strobe_pin = args.strobe_pin
    validate(cfg, "command line")
    if args.check_devices:
        from ..devices.pi.check import check_devices

        return check_devices(cfg)
    import secrets

    cfg.uid = secrets.randbits(63) | 1     # this process's AUTOPILOT_VERSION.uid (duplicate-id detection)
    if args.truth_link and cfg.hardware != "emulated":
        raise _UserError("--truth-link: only the emulated backend has a truth to send")
    if args.duration is not None and not (0 < args.duration < math.inf):   # nan and inf too
        raise _UserError(f"--duration: must be a positive number of seconds, got {args.duration}")

    clock = WallClock()
    spec = None
    if cfg.hardware == "emulated":
        spec = _load_spec(args.spec, cfg)
        if "agent" in spec:
            apply_overrides(cfg, spec["agent"], f"{args.spec}: agent")
        spec["sysid"], spec["gcs_sysid"] = cfg.sysid, cfg.gcs_sysid
    elif args.spec:
        raise _UserError("--spec: only for --hardware emulated")

    ep = open_endpoint(cfg.link, clock, role="vehicle", src_system=cfg.sysid, src_component=1, sysid=cfg.sysid,
                       signing_key=cfg.signing_key, require_signing=cfg.require_signing)
    truth_ep = None
    if args.truth_link:
        try:
            truth_ep = open_endpoint(args.truth_link, clock, role="vehicle", src_system=cfg.sysid, sysid=cfg.sysid)
        except BaseException:   # a bad --truth-link: close the main link, or its zenoh session keeps us alive
            ep.close()
            raise
    # The devices last: the emulated world's timers start now, so the loop has no backlog to catch up.
    strobe = None
    try:
        factory = None
        if cfg.hardware == "pi" or cfg.pi.strobe_pin is not None:
            from ..devices.pi import pin_factory_from_name

            factory = pin_factory_from_name(cfg.pi.pin_factory)
        if cfg.pi.strobe_pin is not None:
            from ..devices.pi import make_strobe_input

            strobe = make_strobe_input(cfg, factory)
        if spec is not None:
            from ..devices.emulated import make_emulated_devices

            devices = make_emulated_devices(clock, spec)
        else:
            from ..devices.pi import make_pi_devices

            devices = make_pi_devices(cfg, pin_factory=factory)
            if cfg.room is None:
                print(f"{PROG}: no room in the configuration: Cricket ranges only, no position fixes",
                      file=sys.stderr, flush=True)
    except BaseException:
        if strobe is not None:
            strobe.close()
        ep.close()
        if truth_ep is not None:
            truth_ep.close()
        raise
    from .watchdog import SystemdWatchdog

    agent = VehicleAgent(clock, ep, devices, cfg, truth_endpoint=truth_ep, strobe=strobe,
                         watchdog=SystemdWatchdog.from_environment(),
                         log=lambda text: print(f"{PROG}: {text}", file=sys.stderr, flush=True))

    def on_signal(signum, frame):
        clock.call_soon_threadsafe(clock.stop)

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    print(f"{PROG}: sysid {cfg.sysid} ({cfg.hardware}) on {cfg.link}, paired with GCS {cfg.gcs_sysid}"
          f"{', signing required' if cfg.require_signing else ''}"
          f"{f', strobe on GPIO{cfg.pi.strobe_pin}' if strobe is not None else ''}", file=sys.stderr, flush=True)
    agent.start()
    if args.exit_with_parent is not None:
        parent = args.exit_with_parent

        def parent_gone():
            if os.getppid() != parent:       # reparented: the ground station that started us has died
                print(f"{PROG}: the ground station (pid {parent}) is gone: stopping", file=sys.stderr, flush=True)
                clock.stop()

        clock.call_every(0.5, parent_gone)
    try:
        clock.run_until(float("inf") if args.duration is None else clock.now() + args.duration)
    finally:
        agent.stop()
        verifier = getattr(ep.mav, "signature_verifier", None)
        if cfg.require_signing and verifier is not None:
            r = verifier.refused
            print(f"{PROG}: signing: refused unsigned={ep.health.unsigned_refused} "
                  + " ".join(f"{k}={r.get(k, 0)}" for k in ("bad_signature", "replay", "far_future", "stale_stream")),
                  file=sys.stderr, flush=True)
        if devices.close is not None:
            devices.close()
        ep.close()
        if truth_ep is not None:
            truth_ep.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    from links.transport import LinkError
    from links.urls import LinkUrlError

    from .config import ConfigError
    from ..devices.pi.errors import DeviceError
    from ..world.vehicle_truth import VehicleSpecError

    args = build_parser().parse_args(argv)
    if args.list_params:
        from .params import format_table

        print(format_table())
        return 0
    try:
        return run(args)
    except (_UserError, ConfigError, VehicleSpecError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return getattr(exc, "code", 2)
    except (LinkError, DeviceError) as exc:  # a malformed URL is the user's mistake (2); a link that won't open, 1
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, LinkUrlError) else 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
