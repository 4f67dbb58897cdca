"""A sweep run whose folder is not kept writes no trace or tlog, and the ideal twin is computed once per mission
in a process: neither changes a figure (issue 16, the sweep's cost per run)."""
import dataclasses
import json
import os

import pytest

from groundstation.control import ideal as ideal_mod
from groundstation.mission import find_mission, load_mission
from groundstation.runs import driver
from groundstation.runs.driver import RunOptions, run_one, simulate_ideal_rows
from groundstation.sweep.engine import physical


def _short(name: str, seconds: float = 4.0, **changes):
    m = load_mission(find_mission(name))
    return dataclasses.replace(m, duration=seconds, **changes)


@pytest.mark.parametrize("name", ["default", "heading_trial_proportional"])
def test_a_run_without_files_has_the_same_metrics_and_writes_only_metrics_json(tmp_path, name):
    m = _short(name)
    with_files = run_one(m, tmp_path / "a", RunOptions(out=str(tmp_path / "a"), plots=False, quiet=True))
    without = run_one(m, tmp_path / "b", RunOptions(out=str(tmp_path / "b"), plots=False, quiet=True, files=False))
    assert sorted(os.listdir(tmp_path / "a")) == ["ideal_trace.csv", "metrics.json", "telemetry.tlog", "trace.csv"]
    assert os.listdir(tmp_path / "b") == ["metrics.json"]
    assert physical(without.metrics) == physical(with_files.metrics)
    # what metrics.json holds is the metrics the run returned, the timing entries aside
    on_disk = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert physical(on_disk) == json.loads(json.dumps(physical(without.metrics)))


def test_the_ideal_twin_is_computed_once_per_mission_and_handed_out_as_copies(monkeypatch):
    calls = []
    real = ideal_mod.simulate_ideal

    def counted(*args, **kwargs):
        calls.append(args[3])
        return real(*args, **kwargs)

    monkeypatch.setattr(ideal_mod, "simulate_ideal", counted)
    monkeypatch.setattr(driver, "_IDEAL_MEMO", {})
    a = _short("zero_velocity", 3.0, seed=1)
    b = _short("zero_velocity", 3.0, seed=2, link_profile="f2m-f2m-22k")   # the twin has no seed and no link
    rows_a = simulate_ideal_rows(a)
    rows_b = simulate_ideal_rows(b)
    assert len(calls) == 1
    assert rows_a == rows_b == driver._ideal_rows(a)     # the memo's rows are those of a fresh computation
    del calls[:]
    rows_a[0]["vx"] = 99.0                               # a caller's change does not reach the next caller
    assert simulate_ideal_rows(a)[0]["vx"] == rows_b[0]["vx"] != 99.0
    # another law parameter, another duration: another twin
    phases = [dataclasses.replace(a.phases[0], params={**a.phases[0].params, "k1": 2.0}), *a.phases[1:]]
    c = dataclasses.replace(a, phases=phases)
    rows_c = simulate_ideal_rows(c)
    simulate_ideal_rows(_short("zero_velocity", 2.0))
    assert calls == [3.0, 2.0]
    assert rows_c[-1]["vx"] != rows_a[-1]["vx"] or rows_c[-1]["omega"] != rows_b[-1]["omega"]


def test_a_realtime_run_neither_takes_nor_keeps_a_twin(monkeypatch):
    monkeypatch.setattr(driver, "_IDEAL_MEMO", {})
    m = _short("zero_velocity", 1.0)
    rows = simulate_ideal_rows(m, memo=False)
    assert driver._IDEAL_MEMO == {}
    assert rows == simulate_ideal_rows(m) and len(driver._IDEAL_MEMO) == 1


def test_the_memo_keeps_only_the_last_few_twins(monkeypatch):
    monkeypatch.setattr(driver, "_IDEAL_MEMO", {})
    for d in range(driver.IDEAL_MEMO_SIZE + 2):
        simulate_ideal_rows(_short("zero_velocity", 1.0 + 0.1 * d))
    assert len(driver._IDEAL_MEMO) == driver.IDEAL_MEMO_SIZE
    # the newest are kept
    assert driver._ideal_key(_short("zero_velocity", 1.0 + 0.1 * (driver.IDEAL_MEMO_SIZE + 1))) in driver._IDEAL_MEMO
    assert driver._ideal_key(_short("zero_velocity", 1.0)) not in driver._IDEAL_MEMO
