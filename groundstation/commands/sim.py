"""``hover-gs sim``: fly missions against the emulated vehicle (lockstep by default, or realtime)."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser(
        "sim",
        help="fly missions against the emulated vehicle (default: the heading demo of thesis 6.1.6)",
        description="Fly one or more missions against the emulated vehicle. Lockstep (virtual clock, faster "
        "than real time) by default; --realtime runs the agent as its own process over a real link.",
    )
    p.add_argument("missions", nargs="*", metavar="MISSION", help="mission file or shipped mission name")
    p.add_argument("--all", action="store_true", help="run every shipped mission and write report.md")
    p.add_argument("--fidelity", choices=["ideal", "real"], help="override the mission's fidelity")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/<date-time>-<mission>)")
    p.add_argument("--seed", type=int, help="override the mission's seed")
    p.add_argument("--realtime", action="store_true", help="wall clock, agent subprocess, real link")
    p.add_argument("--via", choices=["zenoh", "serial"], default="zenoh", help="realtime link (default zenoh)")
    p.add_argument("--link-profile", metavar="NAME", help="link shaper profile (see `hover-gs link-profiles`)")
    p.add_argument("--delay-compensation", choices=["on", "off"], help="override the mission's setting")
    p.add_argument("--alloc-direction", choices=["best", "hysteresis", "scaled"],
                   help="the allocator's thrust-direction rule (overrides the mission's [control] and "
                   "HOVER_GS_ALLOC_DIRECTION; recorded in metrics.json)")
    p.add_argument("--forward", metavar="URL", action="append", default=[],
                   help="forward the stream and the GS estimates to a udp/tcp URL (MAVProxy's --out)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar or console")
    p.add_argument("--workers", type=int, metavar="N",
                   help="fly several lockstep missions (--all) in N worker processes (default: one per core)")
    p.add_argument("--gamepad", metavar="DEVICE",
                   help="a gamepad (evdev, e.g. /dev/input/event3) as the pilot's stick for the manual law (realtime)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key file (hover-gs keygen): the emulated agent requires signed commands")
    p.set_defaults(func=run)


def with_control(mission, **changes):
    """``mission`` with ``[control]`` keys replaced (a copy)."""
    import dataclasses

    return dataclasses.replace(mission, control={**mission.control, **changes})


def run(args) -> int:
    from ..mission import find_mission, list_missions, load_mission
    from ..runs.driver import RunOptions, run_missions

    if args.all:
        paths = list_missions()
    elif args.missions:
        paths = [find_mission(m) for m in args.missions]
    else:
        paths = [find_mission("default")]
    # Load (and so validate) every mission before flying any: a bad file writes nothing.
    missions = [load_mission(p) for p in paths]
    from ..errors import UserError

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers: must be >= 1, got {args.workers}")
    if args.workers is not None and args.workers > 1 and (args.realtime or args.forward or args.gamepad
                                                           or args.signing_key):
        raise UserError("--workers: only for lockstep runs without --forward, --gamepad or --signing-key "
                        "(those fly one mission at a time)")
    if args.alloc_direction:
        missions = [with_control(m, allocation_direction=args.alloc_direction) for m in missions]
    opts = RunOptions(
        fidelity=args.fidelity,
        out=args.out,
        seed=args.seed,
        realtime=args.realtime,
        via=args.via,
        link_profile=args.link_profile,
        delay_compensation=None if args.delay_compensation is None else args.delay_compensation == "on",
        forward=list(args.forward),
        plots=not args.no_plots,
        quiet=args.quiet or not sys.stderr.isatty(),
        report=args.all,
        signing_key_file=args.signing_key,
        gamepad=args.gamepad,
        workers=args.workers,
    )
    from ..runs.driver import exit_code

    return exit_code(run_missions(missions, opts))
