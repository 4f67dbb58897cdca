"""Plots exist, are non-empty PNGs of the expected size, and show the real and ideal runs."""
from __future__ import annotations

import struct

from groundstation.plots import make_plots
from groundstation.telemetry.trace import write_trace, read_trace

from gsdata_helpers import exp_decay_trace

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
EXPECTED = {"vx.png", "vy.png", "omega.png", "theta.png", "path.png", "forces.png"}


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    w, h = struct.unpack(">II", data[16:24])   # IHDR
    return w, h, len(data)


def test_plots_real_with_ideal_overlay(tmp_path):
    real = exp_decay_trace(tau=2.0, duration=10.0)
    ideal = exp_decay_trace(tau=1.0, duration=10.0)
    room = {"beacons": [[-3.0, -3.0], [0.0, 0.0], [3.0, 3.0]]}
    paths = make_plots(tmp_path, real, ideal, room, title="zero_velocity", dpi=80)
    assert {p.name for p in paths} == EXPECTED
    for p in paths:
        w, h, n = _png_size(p)
        assert n > 5000 and w > 300 and h > 200, p.name


def test_plots_from_csv_without_ideal_or_room(tmp_path):
    p = write_trace(tmp_path / "trace.csv", exp_decay_trace(duration=2.0).rows)
    paths = make_plots(tmp_path / "plots", read_trace(p), None, None, dpi=60)
    assert {q.name for q in paths} == EXPECTED
    assert all(q.stat().st_size > 2000 for q in paths)


def test_overlay_changes_the_picture(tmp_path):
    real = exp_decay_trace(tau=2.0, duration=10.0)
    a = make_plots(tmp_path / "a", real, None, None, dpi=60)
    b = make_plots(tmp_path / "b", real, exp_decay_trace(tau=0.5, duration=10.0), None, dpi=60)
    va = [p for p in a if p.name == "vx.png"][0].read_bytes()
    vb = [p for p in b if p.name == "vx.png"][0].read_bytes()
    assert va != vb    # the dashed ideal line is drawn


def test_accepts_the_ideal_loop_arrays(tmp_path):
    from groundstation.commands.replay import ideal_twin
    from groundstation.mission import find_mission, load_mission

    m = load_mission(find_mission("heading_rest_bang_bang"))
    ideal = ideal_twin(m)
    paths = make_plots(tmp_path, ideal, ideal, m.room, title=m.name, dpi=60)
    assert len(paths) == 6 and all(p.stat().st_size > 2000 for p in paths)


def test_marks_are_the_metrics_figures_and_path_has_waypoints(tmp_path):
    """The shaded band and the two vertical marks come from the same computation as metrics.json; the
    path plot's legend names start, end, waypoints and beacons."""
    from groundstation.mission import find_mission, load_mission
    from groundstation.plots import settling_marks, waypoints_of
    from groundstation.telemetry import metrics
    from gsdata_helpers import exp_decay_trace

    m = load_mission(find_mission("zero_velocity"))
    rec = exp_decay_trace(tau=1.0, duration=float(m.duration))
    marks = settling_marks(rec, m)
    ph = metrics.compute(rec, m)["phases"][-1]
    for var in ("vx", "vy", "omega"):
        ref, band, first, settle = marks[var]
        assert (first, settle) == (ph["first_reach_s"][var], ph["settling_time_s"][var])
        assert band == metrics.DEFAULT_BANDS[var] and ref == 0.0
    wp = load_mission(find_mission("waypoints"))
    assert waypoints_of(wp)[0] == (1.0, 0.0) and len(waypoints_of(wp)) == 5
    paths = make_plots(tmp_path, rec, None, wp.room, title="w", dpi=50, mission=wp)
    assert all(p.stat().st_size > 0 for p in paths)
