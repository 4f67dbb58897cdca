"""The heading study as sweeps (issue 16, goal 4): missions/sweeps/heading_*.toml are the runs
benchmarks/heading_real_fidelity.py flies (mission documents compared as data); the ``heading`` figure set
against an independent computation from a run's trace; the study's rule (choose) on hand-made settings; and the
script's table from a sweep's sweep.csv equal to the one from the runs themselves."""
import collections
import contextlib
import csv
import importlib
import io
import json
import math
import sys
from pathlib import Path

import pytest

from groundstation.sweep.engine import run_task, study_tasks
from groundstation.sweep.figures import choose_heading_setting, heading_run_passes, INS_ALLOWANCE_DEG
from groundstation.sweep.run import prepared, run_sweep
from groundstation.sweep.spec import load_spec

from sweep_helpers import REPO


@pytest.fixture(scope="module")
def h():
    """benchmarks/heading_real_fidelity.py, imported (so the script is checked too)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        return importlib.import_module("heading_real_fidelity")
    finally:
        sys.path.remove(str(REPO / "benchmarks"))


def _as_data(tasks) -> collections.Counter:
    """Each task as (mission file, seed, its mission document): what a run is, whatever the grid's order."""
    return collections.Counter((str(Path(t.path).resolve()), t.seed,
                                json.dumps(t.doc, sort_keys=True)) for t in tasks)


@pytest.mark.parametrize("variant", ["bang_bang", "proportional"])
def test_definition_is_the_scripts_sweep(h, variant):
    """`hover-gs sweep heading_<law> --seeds 1` flies the mission documents the script's `--mode sweep --laws
    <law> --seeds 1` builds for its default grid (the definition's axes, each setting through the script's
    job_settings), no more, no fewer."""
    sweep = load_spec(h.SWEEP_SPECS[variant], seeds="1")
    assert sweep.figures == "heading"
    _pts, tasks, _missions = prepared(sweep)
    _keys, script_tasks = study_tasks(h.jobs_for(h.sweep_tasks(variant, h.SCENARIOS, [1])), "heading")
    grid, tolerances, dcs = h.default_grid(variant)
    assert tolerances == (1.0, 2.0, 3.0) and dcs == (False, True)
    assert grid == ({"omega": (0.3, 0.5, 0.8, 1.5), "k2": (2.5, 10.0, 20.0)} if variant == "bang_bang" else
                    {"k": (0.5, 1.0, 2.0), "k2": (2.5, 10.0, 20.0)})              # docs/control.md's grid
    assert len(tasks) == len(script_tasks) == 3 * 3 * 2 * math.prod(len(v) for v in grid.values())
    assert _as_data(tasks) == _as_data(script_tasks)


def test_a_setting_resets_what_it_does_not_sweep(h):
    """The study's setting replaces the phase's law parameters: the proportional missions' k1 = 6 and
    stillness_tau_s = 0.25 ([phase.real]) become the law's defaults (1 kg/s, off) unless the setting names them."""
    st = h.job_settings("rest", "proportional", (("tolerance_deg", 3.0), ("k", 2.0), ("k2", 10.0)), True)
    assert st == {"fidelity": "real", "k1": 1.0, "stillness_tau_s": 0.0, "tolerance_deg": 3.0, "k": 2.0,
                  "k2": 10.0, "delay_compensation": True}
    own = h.job_settings("rest", "proportional", (("k1", 6.0), ("stillness_tau_s", 0.25)), None)
    assert own["k1"] == 6.0 and own["stillness_tau_s"] == 0.25 and "delay_compensation" not in own
    assert h.job_settings("trial", "bang_bang", (("tolerance_deg", 3.0), ("omega", 0.5), ("k2", 10.0))) == {
        "fidelity": "real", "tolerance_deg": 3.0, "omega": 0.5, "k2": 10.0}
    assert h.job_settings("rest", "smooth") == {"fidelity": "real"}


def _wrapped_deg(theta, target):
    return math.degrees(math.atan2(math.sin(theta - target), math.cos(theta - target)))


def _short_task(tmp_path, mission: str, figures: str, duration: float):
    from groundstation.mission import find_mission, read_mission_doc
    from groundstation.sweep.grid import point_tasks

    path = find_mission(mission)
    (task,) = point_tasks(path, read_mission_doc(path), [({"duration": duration}, 1, {})], figures=figures)
    task.out = str(tmp_path / "run")
    return task


def _trace(folder):
    with open(folder / "trace.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_heading_figures_of_a_short_run(tmp_path):
    """The figure set of a 6 s proportional run against the same figures computed here from its trace.csv
    (plain Python, angles wrapped by atan2; the trace keeps 10 significant digits) and its ideal twin."""
    from groundstation.mission import mission_from_doc
    from groundstation.runs.driver import simulate_ideal_rows

    task = _short_task(tmp_path, "heading_rest_proportional", "heading", 6.0)
    res = run_task(task)
    assert res["error"] is None, res["error"]
    f = res["metrics"]["figures"]
    rows = [{k: (v if k in ("law", "mode") else float(v)) for k, v in r.items()} for r in _trace(tmp_path / "run")]
    rows = [r for r in rows if math.isfinite(r["vx"])]
    target, tol, dur = 1.0, 3.0, 6.0          # the mission's heading and [phase.real] tolerance; the duration set
    err = [_wrapped_deg(r["theta"], target) for r in rows]
    assert f["final_deg"] == pytest.approx(sum(err[-25:]) / 25, abs=1e-6)
    t_end = rows[-1]["t"]
    assert f["max_last5_deg"] == pytest.approx(max(abs(e) for r, e in zip(rows, err) if r["t"] > t_end - 5.0),
                                               abs=1e-6)
    outside = [i for i, e in enumerate(err) if abs(e) > tol + INS_ALLOWANCE_DEG]
    settle = math.inf if outside and outside[-1] == len(err) - 1 else (
        rows[outside[-1] + 1]["t"] if outside else rows[0]["t"])
    assert f["settle_s"] == pytest.approx(settle, abs=1e-6)
    assert f["switches_per_s"] == pytest.approx(rows[-1]["switches"] / dur)
    nz = [r["thrust_rpm"] for r in rows if r["thrust_rpm"] != 0.0]
    assert f["reversals"] == sum(1 for a, b in zip(nz, nz[1:]) if (a > 0) != (b > 0))
    assert f["speed_end"] == pytest.approx(sum(math.hypot(r["vx"], r["vy"]) for r in rows[-25:]) / 25, abs=1e-6)
    assert f["omega_end"] == pytest.approx(sum(abs(r["omega"]) for r in rows[-25:]) / 25, abs=1e-6)
    ideal = simulate_ideal_rows(mission_from_doc(task.doc, task.path))
    ideal_final = sum(_wrapped_deg(r["theta"], target) for r in ideal[-25:]) / 25
    assert f["ideal"]["final_deg"] == pytest.approx(ideal_final, abs=1e-6)
    assert f["ideal"]["reversals"] == 0                       # the ideal twin commands no fan
    assert f["band_deg"] == pytest.approx(max(tol, abs(ideal_final)), abs=1e-6)   # proportional: §6.1.6's error
    assert f["passes"] == (abs(f["final_deg"]) <= f["band_deg"]
                           and f["max_last5_deg"] <= f["band_deg"] + INS_ALLOWANCE_DEG)


def test_diagnosis_logs_the_lockstep_runs_turn_steps_only(tmp_path):
    """heading_diagnose's turn log holds the lockstep run's turn steps — one per trace row in mode "turn" — and
    none of the ideal twin's, flown before it by the same law class; the class is restored afterwards."""
    from groundstation.control.heading import HybridHeadingLaw
    from groundstation.runs import lockstep

    step, run = HybridHeadingLaw.step, lockstep.run_lockstep
    res = run_task(_short_task(tmp_path, "heading_trial_proportional", "heading_diagnose", 4.0))
    assert res["error"] is None, res["error"]
    g = res["metrics"]["figures"]
    turn_rows = sum(1 for r in _trace(tmp_path / "run") if r["mode"] == "turn")
    assert turn_rows > 0 and g["turn_steps"] == turn_rows
    assert g["stillness"]["n"] <= len(_trace(tmp_path / "run"))
    assert HybridHeadingLaw.step is step and lockstep.run_lockstep is run


def _run(final, last5, settle):
    return {"final_deg": final, "max_last5_deg": last5, "settle_s": settle}


def test_choose_follows_the_rule():
    """A setting passes when all of its runs do; then the smallest band, the fastest worst settling, and
    compensation off."""
    ok, slow, bad = _run(0.5, 1.0, 3.0), _run(-0.9, 2.5, 8.0), _run(1.5, 2.0, 4.0)
    assert heading_run_passes(ok, 1.0) and heading_run_passes(slow, 1.0) and not heading_run_passes(bad, 1.0)
    assert not heading_run_passes(_run(0.5, 3.5, 1.0), 1.0)      # the last 5 s beyond B + the INS allowance
    a, b, c, d = (("tolerance_deg", 1.0),), (("tolerance_deg", 2.0),), (("tolerance_deg", 3.0),), (("k", 1.0),)
    assert choose_heading_setting({(a, False): [(ok, 1.0), (bad, 1.0)], (b, True): [(ok, 2.0), (slow, 2.0)],
                                   (c, False): [(ok, 3.0)]}) == (b, True)
    assert choose_heading_setting({(a, True): [(ok, 1.0), (slow, 1.0)], (d, True): [(ok, 1.0)]}) == (d, True)
    assert choose_heading_setting({(a, True): [(ok, 1.0)], (a, False): [(ok, 1.0)]}) == (a, False)
    assert choose_heading_setting({(a, True): [(bad, 1.0)], (b, False): []}) is None


def test_script_table_from_a_sweep_csv(h, tmp_path):
    """The script's sweep table and choice from a sweep's sweep.csv are those it prints from the same runs'
    figures in memory (the CSV keeps every figure exactly); two short missions, one setting, two seeds."""
    spec = tmp_path / "hbb.toml"
    spec.write_text('mission = ["heading_rest_bang_bang", "heading_trial_bang_bang"]\nseeds = "1-2"\n'
                    'figures = "heading"\n[fixed]\nfidelity = "real"\nduration = 2.0\n'
                    '[set]\ntolerance_deg = [3.0]\nomega = [0.5]\nk2 = [10.0]\ndelay_compensation = [true]\n')
    out = run_sweep(load_spec(spec), out=str(tmp_path / "sw"), workers=1, quiet=True, plots=False)
    assert not out["failed"]
    params = (("tolerance_deg", 3.0), ("omega", 0.5), ("k2", 10.0))
    done = {}
    for r in out["results"]:
        sc = r["metrics"]["mission"].split("_")[1]
        done[(sc, "bang_bang", r["seed"], params, True)] = r["metrics"]["figures"]
    assert len(done) == 4
    direct = io.StringIO()
    with contextlib.redirect_stdout(direct):
        h.print_sweep("bang_bang", [(params, True)], ["rest", "trial"], [1, 2], done)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert h.main(["--from-sweep", str(tmp_path / "sw" / "sweep.csv")]) == 0
    text = buf.getvalue()
    assert text.splitlines()[0].startswith(f"from {tmp_path / 'sw' / 'sweep.csv'}: 4 runs")
    assert "\n".join(text.splitlines()[1:]) == direct.getvalue().rstrip("\n")
    settings, scenarios, seeds, from_csv = h.study_from_sweep(str(tmp_path / "sw" / "sweep.csv"))
    assert settings == {"bang_bang": [(params, True)]} and scenarios == ["rest", "trial"] and seeds == [1, 2]
    assert from_csv == done                                     # every figure, == after the CSV round trip


def test_from_sweep_refuses_a_csv_without_heading_figures(h, tmp_path, capsys):
    p = tmp_path / "sweep.csv"
    p.write_text("run,point,k1,seed,verdict,error,mission\n0,0,1.0,1,clean,,zero_velocity\n")
    assert h.main(["--from-sweep", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--from-sweep" in err and "figures" in err
