"""A sweep's runs are the same wherever they run: in this process, in 2 worker processes, on a local Dask cluster
(issue 16: a grid point's metrics are identical with 1 worker, 2 workers or the cluster; only the timing entries
differ).  And ``hover-gs sim`` with several missions in worker processes writes the same report.md and metrics as
one after the other."""
import csv
import math

import pytest

from groundstation.sweep.engine import is_timing, physical
from groundstation.sweep.run import run_sweep, sweep_for_mission

from sweep_helpers import short_missions

GRID = (["k1=1,4"], "1-2")          # 2 points x 2 seeds of a 0.5 s law 2.16 mission


@pytest.fixture(scope="module")
def missions(tmp_path_factory):
    return short_missions(tmp_path_factory.mktemp("missions"), duration=0.5)


def _sweep(missions, out, **kw):
    res = run_sweep(sweep_for_mission(str(missions["zv_short"]), *GRID), out=str(out), quiet=True, **kw)
    assert not res["failed"], res["failed"]
    return res


@pytest.fixture(scope="module")
def one_worker(missions, tmp_path_factory):
    return _sweep(missions, tmp_path_factory.mktemp("w1") / "sweep", workers=1, plots=False)


def _same_runs(a, b):
    assert [(r["point"], r["seed"]) for r in a["results"]] == [(r["point"], r["seed"]) for r in b["results"]]
    for ra, rb in zip(a["results"], b["results"]):
        assert ra["verdict"] == rb["verdict"] == "clean"
        assert physical(ra["metrics"]) == physical(rb["metrics"]), (ra["run"], ra["settings"], ra["seed"])


def test_two_workers_give_the_same_metrics(missions, one_worker, tmp_path):
    two = _sweep(missions, tmp_path / "sweep", workers=2)
    assert len({r["pid"] for r in two["results"]}) == 2          # both workers flew, none in this process
    _same_runs(one_worker, two)
    # the seeds differ and so do the gains: the runs themselves are not all alike
    finals = {(r["settings"]["k1"], r["seed"]): r["metrics"]["final"]["vx"] for r in two["results"]}
    assert len(set(finals.values())) == 4
    # sweep.csv: one row per run with the set value, the seed and the flattened metrics, equal but for timing
    rows = [list(csv.DictReader(open(res["out"] / "sweep.csv"))) for res in (one_worker, two)]
    assert [(r["k1"], r["seed"]) for r in rows[1]] == [("1", "1"), ("1", "2"), ("4", "1"), ("4", "2")]
    for a, b in zip(*rows):
        assert {k: v for k, v in a.items() if not is_timing(k)} == {k: v for k, v in b.items() if not is_timing(k)}
        assert float(a["phases.0.final.vx"]) == finals[(float(a["k1"]), int(a["seed"]))]
    assert (two["out"] / "sweep.png").stat().st_size > 1000
    md = (two["out"] / "sweep.md").read_text()
    # the table's median over the two seeds, computed here from the CSV rows
    for k1 in ("1", "4"):
        vals = [float(r["summary.steady_rms_error.vx"]) for r in rows[1] if r["k1"] == k1]
        med, worst = (vals[0] + vals[1]) / 2, max(vals)
        assert f"| {k1} | 2 |" in md and f"{med:.4g} / {worst:.4g}" in md, md


def test_local_dask_cluster_gives_the_same_metrics(missions, one_worker, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        res = _sweep(missions, tmp_path / "sweep", cluster=cluster.scheduler_address, plots=False)
    from groundstation.sweep.cluster import close_all

    close_all()
    _same_runs(one_worker, res)


def test_sim_missions_in_workers_write_the_same_report(missions, tmp_path):
    from groundstation.mission import load_mission
    from groundstation.runs.driver import RunOptions, run_missions

    ms = [load_mission(p) for p in missions.values()]
    got = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        outcomes = run_missions(ms, RunOptions(out=str(out), plots=False, quiet=True, report=True, workers=workers))
        got[workers] = ((out / "report.md").read_text().replace(str(out), "OUT"),
                        [physical(o.metrics) for o in outcomes], [o.out_dir.name for o in outcomes])
    assert got[1] == got[2]
    assert got[1][2] == ["zv_short", "spin_short"]
    assert not any(math.isnan(v) for m in got[1][1] for v in m["final"].values())
