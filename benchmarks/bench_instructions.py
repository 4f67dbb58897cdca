"""Machine instructions of a lockstep mission, this checkout against another commit (issue 16), counted by
valgrind's callgrind: a count that does not depend on the machine's load, so two versions compare on a busy
shared machine where CPU seconds swing by tens of percent between runs of the same command.

    python benchmarks/bench_instructions.py [--base REV] [--seconds 10 30] [--mission default]

Each tree (``--base`` checked out in a temporary worktree, and this checkout as it is) flies ``hover-gs sim
MISSION --no-plots`` at two durations under callgrind (``PYTHONHASHSEED=0``, the same interpreter), after a
warm-up run outside it (the modules' bytecode and the dialect's cache written, as on a user's second run).  The
difference of the two counts over the difference of the durations is the cost per simulated second at the
margin; the shorter run less its seconds at that cost is the start-up.  The ratios base / this are printed side
by side, with whether the two trees flew the same trace (``trace.csv`` compared byte for byte).  Needs valgrind
(Debian: ``apt install valgrind``); callgrind runs the interpreter about 50x slower, so the default durations are
short.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def count(tree: Path, mission: Path, out: Path) -> int:
    """Instructions callgrind collected for one ``hover-gs sim`` of ``mission`` run from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONHASHSEED": "0"}
    r = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
                        "-m", "groundstation.cli", "sim", str(mission), "--no-plots", "--quiet", "--out", str(out)],
                       cwd=tree, env=env, capture_output=True, text=True)
    m = re.search(r"Collected : (\d+)", r.stderr)
    if r.returncode != 0 or m is None:
        raise SystemExit(f"bench_instructions: the run in {tree} failed:\n{r.stderr[-2000:]}")
    return int(m.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="HEAD~1", help="the commit to compare with (default HEAD~1)")
    ap.add_argument("--seconds", type=float, nargs=2, default=(10.0, 30.0), metavar=("SHORT", "LONG"))
    ap.add_argument("--mission", default="default", help="a shipped mission name")
    a = ap.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("bench_instructions: valgrind is not installed (Debian: apt install valgrind)")
    short, long_ = sorted(a.seconds)
    if long_ <= short:
        raise SystemExit("bench_instructions: --seconds needs two different durations")
    base_rev = subprocess.run(["git", "rev-parse", "--short", a.base], cwd=REPO, capture_output=True,
                              text=True).stdout.strip()
    if not base_rev:
        raise SystemExit(f"bench_instructions: --base {a.base}: not a commit of this repository")
    text = (REPO / "missions" / f"{a.mission}.toml").read_text()
    with tempfile.TemporaryDirectory(prefix="bench-instr-") as tmp:
        work = Path(tmp)
        base_tree = work / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(base_tree), base_rev], cwd=REPO, check=True,
                       capture_output=True)
        try:
            missions = {}
            for d in (short, long_):
                missions[d] = work / f"{a.mission}_{d:g}s.toml"
                missions[d].write_text(re.sub(r"(?m)^duration = .*$", f"duration = {float(d)!r}", text))
            for tree in (base_tree, REPO):      # bytecode and the dialect's cache in place: start-up as a user's
                subprocess.run([sys.executable, "-m", "compileall", "-q", "groundstation", "links",
                                "vehicle_emulator"], cwd=tree, capture_output=True)
                subprocess.run([sys.executable, "-m", "groundstation.cli", "sim", str(missions[short]), "--no-plots",
                                "--quiet", "--out", str(work / "warm")], cwd=tree, capture_output=True,
                               env={**os.environ, "PYTHONPATH": str(tree)})
            jobs = {(name, d): (tree, missions[d], work / f"out-{name}-{d:g}")
                    for name, tree in (("base", base_tree), ("this", REPO)) for d in (short, long_)}
            with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
                futs = {k: pool.submit(count, *v) for k, v in jobs.items()}
                n = {k: f.result() for k, f in futs.items()}
            same = all((work / f"out-base-{d:g}" / "trace.csv").read_bytes()
                       == (work / f"out-this-{d:g}" / "trace.csv").read_bytes() for d in (short, long_))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=REPO, capture_output=True)
    rows = {}
    for name in ("base", "this"):
        per_s = (n[(name, long_)] - n[(name, short)]) / (long_ - short)
        rows[name] = (n[(name, short)], n[(name, long_)], per_s, n[(name, short)] - short * per_s)
    print(f"{a.mission}: hover-gs sim --no-plots under callgrind, {short:g} s and {long_:g} s; base {base_rev}")
    print(f"{'tree':6s} {'at ' + format(short, 'g') + ' s':>14s} {'at ' + format(long_, 'g') + ' s':>14s} "
          f"{'per sim. s':>12s} {'start-up':>12s}   (instructions, 1e9)")
    for name, (s, l, p, st) in rows.items():
        print(f"{name:6s} {s / 1e9:14.3f} {l / 1e9:14.3f} {p / 1e9:12.4f} {st / 1e9:12.3f}")
    b, t = rows["base"], rows["this"]
    print(f"base / this: marginal {b[2] / t[2]:.3f}x, start-up {b[3] / t[3]:.3f}x, "
          f"{long_:g} s command {b[1] / t[1]:.3f}x; traces identical: {'yes' if same else 'no'}")


if __name__ == "__main__":
    main()
