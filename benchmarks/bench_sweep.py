"""``hover-gs sweep`` on one core, two cores and a local Dask cluster, side by side in one run (issue 16 item 4).

Not a test: ``python benchmarks/bench_sweep.py [--mission zero_velocity] [--set k1=1,2,4 --set k2=2.5,10
--set duration=10] [--seeds 1-4] [--cluster-workers 2]`` (the default: 24 lockstep runs of 10 s).

The same grid is flown three (or four) times, each as the whole command a user runs (a ``hover-gs sweep``
subprocess, start-up, forkserver and worker imports included): ``--workers 1``, ``--workers 2``, and
``--cluster`` on a ``distributed.LocalCluster`` of 2 worker processes that this script starts.  It prints each wall time, the speed-up
against one worker (the goal: >= 1.8x for 2 workers on two cores), the runs per second, and checks that the three
sweep.csv files agree but for the timing columns (the runs are deterministic).  The machine's load average is
printed beside: other work on a shared machine takes cores from the workers; ``--repeat N`` interleaves N rounds
and prints each row's best wall time beside all of them.  Last, the machine's own ceiling: how much more work two
CPU-bound processes do side by side than one (:func:`parallel_ceiling`; less than 2 where two vCPUs share a
physical core).  The cluster is started once, before the first round
(its workers import the flight code on their first task: cold in round 1, warm after).
"""
from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def sweep_cmd(a, out: Path, *extra) -> list[str]:
    cmd = [sys.executable, "-m", "groundstation.cli", "sweep", a.mission, "--seeds", a.seeds, "--out", str(out),
           "--quiet", "--no-plots"]
    for s in a.sets:
        cmd += ["--set", s]
    return cmd + list(extra)


def timed(cmd, env) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"bench_sweep: {' '.join(cmd[3:6])} failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    return wall


def rows(out: Path) -> list[dict]:
    from groundstation.sweep.engine import is_timing

    with open(out / "sweep.csv") as fh:
        return [{k: v for k, v in r.items() if not is_timing(k)} for r in csv.DictReader(fh)]


_SPIN = "x = 0\nfor i in range(8_000_000): x += i"


def parallel_ceiling(n: int = 2) -> float:
    """The machine's own speed-up for ``n`` CPU-bound processes side by side (a pure-Python loop, in processes
    like the workers): n x the loop's time alone over its time when n run at once.  Two vCPUs that share a
    physical core's units give less than 2 whatever the sweep engine does."""
    def run(k: int) -> float:
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", _SPIN]) for _ in range(k)]
        for p in procs:
            p.wait()
        return time.perf_counter() - t0
    alone = min(run(1) for _ in range(2))
    together = min(run(n) for _ in range(2))
    return n * alone / together


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="zero_velocity")
    ap.add_argument("--set", dest="sets", action="append", default=None, metavar="NAME=V1,V2")
    ap.add_argument("--seeds", default="1-4")
    ap.add_argument("--cluster-workers", type=int, default=2)
    ap.add_argument("--no-cluster", action="store_true", help="skip the Dask row")
    ap.add_argument("--repeat", type=int, default=1, help="interleaved repetitions; each row's best wall "
                    "(the least disturbed by other work on a shared machine) and all of them are printed")
    a = ap.parse_args(argv)
    a.sets = a.sets or ["k1=1,2,4", "k2=2.5,10", "duration=10"]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    walls: dict = {}
    outs: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        tmp = Path(tmp)
        load0 = os.getloadavg()
        cluster = None
        if not a.no_cluster:
            import distributed

            cluster = distributed.LocalCluster(n_workers=a.cluster_workers, threads_per_worker=1, processes=True,
                                               dashboard_address=None, host="127.0.0.1")
        try:
            for rep in range(a.repeat):         # interleaved: a burst of other work hits every row alike
                for w in (1, 2):
                    key = f"{w} worker{'s' if w > 1 else ''}"
                    outs[key] = tmp / f"w{w}-{rep}"
                    walls.setdefault(key, []).append(timed(sweep_cmd(a, outs[key], "--workers", str(w)), env))
                if cluster is not None:
                    key = f"Dask LocalCluster ({a.cluster_workers} workers)"
                    outs[key] = tmp / f"dask-{rep}"
                    walls.setdefault(key, []).append(
                        timed(sweep_cmd(a, outs[key], "--cluster", cluster.scheduler_address), env))
        finally:
            if cluster is not None:
                cluster.close()
        load1 = os.getloadavg()
        ceiling = parallel_ceiling(2)
        base_rows = rows(outs["1 worker"])
        n = len(base_rows)
        same = {k: rows(out) == base_rows for k, out in outs.items()}
    base = min(walls["1 worker"])
    print(f"grid: {a.mission} {' '.join('--set ' + s for s in a.sets)} --seeds {a.seeds}: {n} lockstep runs; "
          f"{os.cpu_count()} cores, load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    print(f"{'engine':34s} {'wall s':>8s} {'speed-up':>9s} {'runs/s':>7s}  same rows as 1 worker  (every wall s)")
    for k, ws in walls.items():
        wall = min(ws)
        print(f"{k:34s} {wall:8.1f} {base / wall:8.2f}x {n / wall:7.2f}  {'yes' if same[k] else 'NO':21s} "
              f"({', '.join(f'{x:.1f}' for x in ws)})")
    print(f"the machine's ceiling: two CPU-bound processes side by side do {ceiling:.2f}x the work of one")
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
