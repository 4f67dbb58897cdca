"""``hover-gs bench ins [--json]``: the INS rotating-platform benchmark (thesis section 6.2.1, Table 6.7)."""
from __future__ import annotations

import json

from links.profiles import get_profile

from ..errors import UserError


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks (ins: the rotating-platform test of thesis section 6.2.1)")
    bsub = p.add_subparsers(dest="bench", metavar="BENCH")
    pi = bsub.add_parser("ins", help="aided INS on the emulated rotating platform vs Table 6.7 / 6.6")
    pi.add_argument("--json", action="store_true", help="print one JSON list of rows instead of the table")
    pi.add_argument("--seed", type=int, default=0, help="seed of the emulated sensors and link (default 0)")
    pi.add_argument("--link-profile", "--link", dest="link", metavar="NAME", default="f2m-linksys",
                    help="link profile of the downlink (links.profiles; 'none' = no delay), default f2m-linksys "
                    "(a profile name, not a URL: --link-profile as in sim and latency; --link kept as an alias)")
    pi.add_argument("--imu-noise", choices=("thesis", "emulator"), default="thesis",
                    help="emulated IMU white noise: the thesis's measured powers (eq. 5.4-5.5) or the emulator's")
    pi.add_argument("--duration", type=float, default=None, help="seconds per case (default 30, 25 for (c))")
    pi.add_argument("--axis-tilt", dest="axis_tilt", type=float, default=None, metavar="DEG",
                    help="the platform's spin-axis tilt from the vertical in degrees, 0..10 (default 0.5: "
                    "docs/ins.md, 'Case (a)'); the uphill direction is drawn from the seed")
    pi.add_argument("--cases", default="abc", help="which cases to run, e.g. 'b' (default abc)")
    pi.set_defaults(func=run_ins)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_ins(args) -> int:
    from .. import bench_ins as bench   # in the command, not at the top: the CLI's start-up loads no estimator

    if args.duration is not None and not (bench.WARMUP_S + 1.0 < args.duration <= 3600.0):
        raise UserError(f"bench ins: --duration must be in ({bench.WARMUP_S + 1.0:g}, 3600] s, got {args.duration:g}")
    bad = set(args.cases) - set("abc")
    if bad or not args.cases:
        raise UserError(f"bench ins: --cases takes letters from 'abc', got {args.cases!r}")
    link = None if args.link in ("none", "") else args.link
    if link is not None:
        try:
            get_profile(link)
        except KeyError as exc:   # its message names the profile and lists the known ones
            raise UserError(f"bench ins: --link-profile: {exc.args[0]}") from None
    tilt = bench.AXIS_TILT_DEG if args.axis_tilt is None else args.axis_tilt
    if not (0.0 <= tilt <= 10.0):   # NaN fails too
        raise UserError(f"bench ins: --axis-tilt must be in [0, 10] degrees, got {args.axis_tilt:g}")
    cases = [c for c in bench.bench_cases(axis_tilt_deg=tilt) if c.case in args.cases]
    rows = bench.bench_rows(seed=args.seed, link_profile=link, imu_noise=args.imu_noise, cases=cases,
                            duration_s=args.duration)
    if args.json:
        print(json.dumps(rows))
    else:
        print("hover-gs bench ins: rotating platform (thesis 6.2.1), rms errors after a "
              f"{bench.WARMUP_S:g} s warm-up; seed {args.seed}, link {link or 'none'}, IMU noise {args.imu_noise}, "
              f"spin-axis tilt {tilt:g} deg")
        print(bench.format_table(rows))
        print(bench.format_summary(rows))
    return 0
