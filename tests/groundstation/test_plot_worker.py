"""The plot worker (groundstation/plot_worker.py): plots drawn in another process, errors raised at finish."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from groundstation.plot_worker import PlotWorker

from gsdata_helpers import exp_decay_trace

EXPECTED = {"vx.png", "vy.png", "omega.png", "theta.png", "path.png", "forces.png"}


def test_a_run_draws_its_plots_in_the_worker_and_not_in_the_ground_station(tmp_path):
    probe = f"""
import json, sys
from groundstation.plot_worker import PlotWorker
sys.path.insert(0, {str(__import__('pathlib').Path(__file__).parent)!r})
from gsdata_helpers import exp_decay_trace
w = PlotWorker(start_now=True)
for k in range(2):
    w.submit({str(tmp_path)!r} + f"/run{{k}}", exp_decay_trace(tau=1.0 + k, duration=4.0), None, None, f"run {{k}}", None)
w.finish()
print(json.dumps(sorted(m for m in sys.modules if m.startswith("matplotlib"))))
"""
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1]) == []       # matplotlib never entered this process
    for k in range(2):
        assert {p.name for p in (tmp_path / f"run{k}").iterdir()} == EXPECTED


def test_a_plot_that_fails_in_the_worker_fails_the_command_at_finish(tmp_path):
    w = PlotWorker(start_now=False)
    w.submit(tmp_path / "bad", {"vx": [0.0, 1.0]}, None, None, "no time column", None)   # no "t": KeyError
    with pytest.raises(KeyError):
        w.finish()


def test_what_does_not_pickle_is_drawn_here(tmp_path):
    class Local:                      # a class defined in a function cannot be pickled by reference
        pass
    w = PlotWorker(start_now=False)
    w.submit(tmp_path / "here", exp_decay_trace(duration=2.0), None, {"beacons": []}, "local", None)
    trace = exp_decay_trace(duration=2.0)
    trace.unpicklable = Local()
    w.submit(tmp_path / "here2", trace, None, None, "local", None)
    assert {p.name for p in (tmp_path / "here2").iterdir()} == EXPECTED     # already there: drawn in-process
    w.finish()
    assert {p.name for p in (tmp_path / "here").iterdir()} == EXPECTED
