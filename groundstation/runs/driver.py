"""Fly missions and write their results: the part of ``hover-gs sim`` / ``hover-gs run`` after parsing.

For each mission: the real run (lockstep or realtime), its ideal twin (the law closed around the ideal
model, thesis section 6.1.1), then ``trace.csv``, ``telemetry.tlog``, ``metrics.json`` and the plots in the
mission's output folder; with ``--all`` a ``report.md`` beside them.
"""
from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class RunOptions:
    fidelity: str | None = None
    out: str | None = None
    seed: int | None = None
    realtime: bool = False
    via: str = "zenoh"
    link_profile: str | None = None
    delay_compensation: bool | None = None
    forward: list = field(default_factory=list)
    plots: bool = True
    quiet: bool = False
    report: bool = False
    link_url: str | None = None  # hover-gs run: an existing vehicle agent
    sysid: int = 1               # hover-gs run: that agent's MAVLink system id
    take_control: bool = False   # hover-gs run --take-control: take over a session another GS holds
    from_here: bool = False      # hover-gs run --from-here: start wherever the sensors put the vehicle
    gamepad: str | None = None   # --gamepad /dev/input/eventN: a pilot stick for the manual law
    signing_key_file: str | None = None  # --signing-key FILE: sign everything, require signed frames
    # hover-gs sweep: (mission, trace rows) -> dict of study figures, kept in metrics.json under "figures"
    row_figures: object = None
    workers: int | None = None   # sim: lockstep missions in this many worker processes (None: one per core)
    # False: no trace.csv, ideal_trace.csv or telemetry.tlog, only metrics.json (hover-gs sweep's runs whose
    # folders are not kept: their rows give the figures in memory)
    files: bool = True


@dataclass
class Outcome:
    mission: object
    out_dir: Path
    metrics: dict
    ok: bool
    verdict: str = "clean"       # clean | degraded | abandoned (groundstation/supervision.py)


EXIT_CODES = {"clean": 0, "degraded": 3, "abandoned": 4}   # the README's table; 1 link, 2 user input


def exit_code(outcomes) -> int:
    """The worst verdict's exit code over the missions flown."""
    return max((EXIT_CODES.get(o.verdict, 1) for o in outcomes), default=0)


def apply_overrides(mission, opts: RunOptions):
    changes = {}
    if opts.fidelity:
        changes["fidelity"] = opts.fidelity
    if opts.seed is not None:
        changes["seed"] = opts.seed
    if opts.link_profile:
        changes["link_profile"] = opts.link_profile
    if opts.delay_compensation is not None:
        control = dict(mission.control)
        control["delay_compensation"] = opts.delay_compensation
        changes["control"] = control
    return dataclasses.replace(mission, **changes) if changes else mission


def output_dir(opts: RunOptions, mission, n_missions: int) -> Path:
    """``--out DIR`` (``DIR/<name>`` for several missions) or ``runs/<date-time>-<name>``: always inside the
    chosen folder (the mission loader allows only plain folder names; checked again here)."""
    name = str(mission.name)
    if not name or Path(name).name != name or name in (".", "..") or "/" in name or "\\" in name:
        from ..errors import UserError

        raise UserError(f"mission name {name!r}: not a plain folder name, outputs would leave the output folder")
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    if opts.out:
        base = Path(opts.out)
        return base / mission.name if n_missions > 1 else base
    return Path("runs") / f"{stamp}-{mission.name}"


def _say(opts: RunOptions, text: str) -> None:
    print(text, file=sys.stdout, flush=True)


def check_urls(opts: RunOptions) -> None:
    """Refuse a malformed ``--link`` / ``--forward`` URL (LinkError: one line, exit 1) or an unknown
    ``--link-profile`` (UserError, exit 2) before any mission
    flies or any output folder exists (e2e test: ``--forward udpout:nope`` used to fail after the run had
    started and left a folder behind)."""
    from links.urls import parse_url

    for url in ([opts.link_url] if opts.link_url else []) + list(opts.forward or ()):
        parse_url(url)
    from ..vehicle_session import read_signing_key

    read_signing_key(opts.signing_key_file)    # a missing or world-readable key file: before any output
    if opts.gamepad is not None:
        from ..errors import UserError

        if not (opts.realtime or opts.link_url):
            raise UserError("--gamepad: only for realtime runs (sim --realtime, run)")
        if not Path(opts.gamepad).exists():
            raise UserError(f"--gamepad {opts.gamepad}: no such input device")
    if opts.link_profile:
        from links.profiles import get_profile

        from ..errors import UserError

        try:
            get_profile(opts.link_profile)
        except KeyError as exc:   # --link-profile NAME: one line, exit 2, before any output exists
            raise UserError(f"--link-profile: {exc.args[0]}") from None


def run_missions(missions, opts: RunOptions) -> list[Outcome]:
    check_urls(opts)
    outcomes = []
    report_dir = None
    todo = [(mission, output_dir(opts, mission, len(missions))) for mission in (apply_overrides(m, opts)
                                                                               for m in missions)]
    from ..sweep.engine import pool_workers, run_missions_in_pool

    workers = pool_workers(opts, len(todo))
    if workers > 1:   # lockstep runs in the sweep engine's worker processes (issue 16), reported in order
        outcomes = run_missions_in_pool(todo, opts, workers)
    else:             # one after the other; the plots of each drawn in a worker while the next one flies
        plotter = None
        if opts.plots and todo:
            from ..plot_worker import PlotWorker

            plotter = PlotWorker(start_now=not (opts.realtime or opts.link_url))
        try:
            for mission, out in todo:
                outcomes.append(run_one(mission, out, opts, plotter))
        finally:
            if plotter is not None:
                plotter.finish()
    if todo:
        report_dir = todo[-1][1].parent if len(missions) > 1 else todo[-1][1]
    if opts.report:
        from ..report import write_report

        path = write_report(Path(opts.out) if opts.out else report_dir, [(o.mission, o.metrics, o.out_dir) for o in outcomes])
        _say(opts, f"report: {path}")
    return outcomes


def run_one(mission, out: Path, opts: RunOptions, plotter=None) -> Outcome:
    """Fly ``mission`` and write its outputs into ``out``.  When the run fails (a link that cannot be opened,
    an agent that never answers) an output folder this call created is removed again, so a failed run leaves
    nothing behind (e2e test: ``hover-gs run M --link serial:/dev/does-not-exist`` left a lone tlog).
    ``plotter``: a :class:`~groundstation.plot_worker.PlotWorker` drawing the plots; None: drawn here."""
    from links.transport import LinkError

    from ..errors import UserError

    preflight_vehicle(mission, opts)
    created = [p for p in [out, *out.parents] if not p.exists()]
    try:
        return _run_one(mission, out, opts, plotter)
    except (UserError, LinkError):   # not on Ctrl-C: an interrupted run keeps its tlog
        if created:
            _remove_created(out, created)
        raise


def preflight_vehicle(mission, opts: RunOptions) -> None:
    """Refuse, before any output exists, a mission whose emulated vehicle would not start (a truth override the
    emulator rejects, e.g. a zero motor time constant): the embedded-vehicle plugin is started on a scratch
    virtual clock and stopped again; the ``ValueError`` it raises for a bad spec (docs/design.md) becomes the
    mission's one-line error (exit 2).  ``hover-gs run`` flies a vehicle that is its own truth: nothing to do."""
    if opts.link_url or (mission.fidelity == "ideal" and not opts.realtime):
        return
    from links.clock import VirtualClock
    from links.transport import memory_pair

    from ..errors import MissionError
    from .embedded import load_embedded_vehicle
    from .lockstep import vehicle_spec

    start = load_embedded_vehicle()
    _, veh_t = memory_pair("preflight-gs", "preflight-vehicle")
    try:
        handle = start(VirtualClock(), veh_t, vehicle_spec(mission))
    except ValueError as exc:
        raise MissionError(mission.path, "vehicle", str(exc)) from None
    handle.stop()


def _remove_created(out: Path, created: list[Path]) -> None:
    """Remove the files this run wrote into ``out`` and the folders it created (deepest first)."""
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    for p in created[1:]:
        try:
            p.rmdir()          # only if empty: never a folder someone else filled meanwhile
        except OSError:
            break


def _run_one(mission, out: Path, opts: RunOptions, plotter=None) -> Outcome:
    from ..telemetry import metrics as metrics_mod
    from ..telemetry.tlog import TlogWriter
    from ..telemetry.files import write_atomic
    from ..telemetry.trace import TraceRecorder, read_trace_columns, write_trace
    from .trace_stream import TraceStream

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:   # --out under a missing or read-only folder: the user's to fix
        from ..errors import UserError

        raise UserError(f"{out}: cannot create the output folder: {exc.strerror}", exit_code=1) from None
    dc = bool(mission.control.get("delay_compensation", False))
    # against a real link no shaper runs: the mission's profile is then only the uplink delay assumed until the
    # first CLOCK_TIME echo, so the line names the link itself
    link_said = opts.link_url if opts.link_url else (mission.link_profile or "none")
    _say(opts, f"{mission.name}: {mission.duration:g} s, fidelity {mission.fidelity}, seed {mission.seed}, "
               f"link {link_said}, delay compensation {'on' if dc else 'off'}"
               f"{', realtime' if opts.realtime else ''}")
    wall0 = time.perf_counter()
    live = bool(opts.realtime or opts.link_url)
    ideal_rows = simulate_ideal_rows(mission, memo=not live)
    result = None
    tlog_path = out / "telemetry.tlog"
    trace_path = out / "trace.csv"
    files = opts.files or live          # a run on a link always keeps its tlog and trace
    if mission.fidelity == "ideal" and not live:
        rows = ideal_rows
        if files:
            TlogWriter(tlog_path).close()  # an ideal run exchanges no MAVLink: an empty, valid tlog
            write_trace(trace_path, rows)
    else:
        # trace.csv streamed as the rows happen; a realtime run keeps none of them in memory (issue 13)
        sink = TraceStream(trace_path if files else None, keep_rows=not live, expect_truth=not opts.link_url)
        try:
            with (TlogWriter(tlog_path) if files else contextlib.nullcontext()) as tlog:
                epoch = time.time()
                progress = None if opts.quiet else _progress_printer(mission)
                if opts.link_url:
                    from .realtime import run_against_link

                    result = run_against_link(mission, opts.link_url, delay_compensation=dc, tlog=tlog,
                                              forward=opts.forward, quiet=opts.quiet, sysid=opts.sysid,
                                              take_control=opts.take_control,
                                              signing_key_file=opts.signing_key_file, from_here=opts.from_here,
                                              gamepad=opts.gamepad, row_sink=sink)
                elif opts.realtime:
                    from .realtime import run_realtime

                    result = run_realtime(mission, via=opts.via, delay_compensation=dc, tlog=tlog,
                                          forward=opts.forward, quiet=opts.quiet,
                                          signing_key_file=opts.signing_key_file, gamepad=opts.gamepad,
                                          row_sink=sink)
                else:
                    from .lockstep import run_lockstep

                    def on_raw(t, buf, link=0):
                        tlog.write(epoch + t, buf, link)

                    from ..vehicle_session import read_signing_key

                    result = run_lockstep(mission, delay_compensation=dc, link_profile=mission.link_profile,
                                          on_raw=on_raw if files else None, progress=progress, forward=opts.forward,
                                          signing_key=read_signing_key(opts.signing_key_file), row_sink=sink)
                if progress is not None:
                    progress(None, None)
        finally:
            sink.close()
        rows = result.rows
    if ideal_rows is not rows and files:
        write_trace(out / "ideal_trace.csv", ideal_rows)
    link = dict(result.health) if result is not None else {}
    meta = {"fidelity": mission.fidelity, "seed": mission.seed,
            "link_profile": None if opts.link_url else mission.link_profile,   # no shaper on a real link
            "delay_compensation": dc, "realtime": live, "via": opts.via if opts.realtime else None}
    if result is not None:
        meta.update(result.extra)
        meta["vehicle_statustext"] = [text for _, text in result.statustext]
    if rows is None:   # realtime: the streamed trace, read back as columns
        trace = read_trace_columns(trace_path, link=link, meta=meta)
    else:
        trace = TraceRecorder(rows, link=link, meta=meta)
    metrics = metrics_mod.compute(trace, mission, ideal_rows if ideal_rows is not rows else None)
    if result is not None and result.extra.get("real_time_factor"):
        metrics["real_time_factor"] = round(result.extra["real_time_factor"], 1)
    if opts.row_figures is not None and rows is not None:
        metrics["figures"] = opts.row_figures(mission, rows)
    metrics["wall_time_s"] = round(time.perf_counter() - wall0, 3)
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2, default=_json_default) + "\n")
    if opts.plots:
        ideal = None if ideal_rows is rows else ideal_rows
        if plotter is not None:
            plotter.submit(out, trace, ideal, mission.room, mission.name, mission)
        else:
            from ..plots import make_plots

            make_plots(out, trace, ideal, mission.room, title=mission.name, mission=mission)
    _say(opts, summary_line(mission, metrics, out))
    sup = (result.extra.get("supervision") if result is not None else None) or {}
    verdict = sup.get("verdict", "clean")
    if verdict != "clean":
        print(f"hover-gs: {mission.name}: {_verdict_line(sup)}", file=sys.stderr, flush=True)
    return Outcome(mission, out, metrics, ok=verdict == "clean", verdict=verdict)


def _verdict_line(sup: dict) -> str:
    if sup.get("verdict") == "abandoned":
        return f"mission abandoned: {sup.get('abandoned')}"
    parts = []
    if sup["link_lost"]["count"]:
        parts.append(f"link lost {sup['link_lost']['count']}x ({sup['link_lost']['total_s']:.2f} s)")
    if sup["vehicle_failsafes"]["count"]:
        parts.append(f"vehicle failsafes {sup['vehicle_failsafes']['count']}x "
                     f"({sup['vehicle_failsafes']['total_s']:.2f} s)")
    if sup["late_fraction"] > 0.01:
        parts.append(f"{sup['steps_late']} of {sup['steps']} control steps late")
    return "mission completed degraded: " + ", ".join(parts)


def simulate_ideal_rows(mission, *, memo: bool = True) -> list[dict]:
    """The ideal twin (thesis section 6.1.1): the mission's laws closed around eq. 2.11, no sensors, link or
    actuators; as trace rows with the phase's law name in ``law``.

    It depends on the phases, the initial state, the ground station's vehicle and the duration, not on the
    seed, link or fidelity: a process that flies the same mission again (a sweep's worker going through the
    seeds of one grid point) takes the rows of the last few twins it computed (:data:`IDEAL_MEMO_SIZE`), as
    copies.  ``memo=False`` (a realtime run, which may last hours) neither takes nor keeps them."""
    if not memo:
        return _ideal_rows(mission)
    key = _ideal_key(mission)
    hit = _IDEAL_MEMO.pop(key, None)
    if hit is None:
        hit = _ideal_rows(mission)
    _IDEAL_MEMO[key] = hit                    # the newest last
    while len(_IDEAL_MEMO) > IDEAL_MEMO_SIZE:
        del _IDEAL_MEMO[next(iter(_IDEAL_MEMO))]
    return [dict(r) for r in hit]


IDEAL_MEMO_SIZE = 4
_IDEAL_MEMO: dict = {}


def _ideal_key(mission) -> str:
    """What the ideal twin is computed from, as text (the phases' laws, parameters and ends, the initial state,
    the vehicle, the duration)."""
    return json.dumps([[(p.law, p.params, p.until) for p in mission.phases], mission.initial, mission.vehicle,
                       float(mission.duration)], sort_keys=True, default=repr)


def _ideal_rows(mission) -> list[dict]:
    from ..control.ideal import simulate_ideal

    cols = simulate_ideal(mission.phases, mission.initial, mission.vehicle, float(mission.duration))
    names = [p.law for p in mission.phases]
    n = len(cols["t"])
    keys = [k for k in cols if k != "law"]
    rows = []
    for i in range(n):
        r = {k: (cols[k][i].item() if hasattr(cols[k][i], "item") else cols[k][i]) for k in keys}
        r["law"] = names[int(cols["phase"][i])]
        rows.append(r)
    return rows


def _progress_printer(mission):
    """A one-line progress bar on stderr (rich), in simulated seconds."""
    if not sys.stderr.isatty():
        return None
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    prog = Progress(TextColumn(f"[bold]{mission.name}"), BarColumn(), TextColumn("{task.completed:.1f}/{task.total:.0f} s"),
                    TimeElapsedColumn(), transient=True)
    state = {"task": None}

    def update(t, total):
        if t is None:
            prog.stop()
            return
        if state["task"] is None:
            prog.start()
            state["task"] = prog.add_task("sim", total=total)
        prog.update(state["task"], completed=t)

    return update


def summary_line(mission, metrics: dict, out: Path) -> str:
    final = metrics.get("final", {})
    parts = [f"  -> {out}"]
    for k in ("vx", "vy", "omega", "theta"):
        if k in final and final[k] is not None and not (isinstance(final[k], float) and math.isnan(final[k])):
            parts.append(f"{k}={final[k]:+.3f}")
    if "real_time_factor" in metrics and metrics["real_time_factor"]:
        parts.append(f"{metrics['real_time_factor']:.0f}x real time")
    return "  ".join(parts)


def _json_default(o):
    if hasattr(o, "item"):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    return str(o)
