"""``hover-gs sweep`` through the real command line in a subprocess: bad names and values are one line naming the
parameter, exit 2, no traceback and no output folder; an unreachable cluster is one line, exit 1, within the
connect timeout."""
import subprocess
import time

import pytest

from sweep_helpers import PY, cli_env, short_missions


def hover_gs(args, cwd, timeout=120):
    return subprocess.run([PY, "-m", "groundstation.cli", *args], cwd=cwd, env=cli_env(), capture_output=True,
                          text=True, timeout=timeout)


def one_error_line(r, code):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == code, (r.returncode, r.stderr)
    assert len(lines) == 1 and lines[0].startswith("hover-gs: error: "), r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]


@pytest.mark.parametrize("args, names", [
    # the second point of the grid is bad: nothing runs, although the first is fine
    (["--set", "k1=1,-1"], ["k1", "must be > 0"]),
    (["--set", "k9=1,2"], ["k9", "zero_velocity: k1, k2"]),
    (["--set", "delay_compensation=on,maybe", "--seeds", "1-3"], ["delay_compensation", "maybe"]),
])
def test_bad_grid_is_one_line_exit_2_nothing_written(tmp_path, args, names):
    m = short_missions(tmp_path / "m")["zv_short"]
    out = tmp_path / "out"
    line = one_error_line(hover_gs(["sweep", str(m), *args, "--out", str(out), "--quiet"], tmp_path), 2)
    for n in names:
        assert n in line, line
    assert not out.exists()
    assert not (tmp_path / "runs").exists()


def test_unreachable_cluster_is_one_line_exit_1(tmp_path):
    import socket

    with socket.socket() as s:           # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    m = short_missions(tmp_path / "m")["zv_short"]
    out = tmp_path / "out"
    t0 = time.monotonic()
    r = hover_gs(["sweep", str(m), "--set", "k1=1,2", "--cluster", f"tcp://127.0.0.1:{port}",
                  "--connect-timeout", "2", "--out", str(out), "--quiet"], tmp_path)
    line = one_error_line(r, 1)
    assert f"127.0.0.1:{port}" in line and "cannot reach" in line, line
    assert time.monotonic() - t0 < 60
    assert not out.exists()


def test_an_axis_of_lists_is_tabled_and_plotted(tmp_path):
    """A sweep definition may give a parameter whose values are lists (an INS noise pair here): the table names
    each list, the plot draws one line per list (it once failed on grouping by an unhashable value)."""
    m = short_missions(tmp_path / "m")["zv_short"]
    spec = tmp_path / "lists.toml"
    spec.write_text(f'name = "lists"\nmission = "{m.as_posix()}"\nseeds = "1"\n\n[set]\n'
                    'k1 = [1.0, 2.0]\n"control.ins.Q1" = [[1e-6, 1e-9], [4e-6, 1e-9]]\n')
    out = tmp_path / "out"
    r = hover_gs(["sweep", str(spec), "--workers", "1", "--out", str(out), "--quiet"], tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    table = (out / "sweep.md").read_text()
    assert "[1e-06, 1e-09]" in table and "[4e-06, 1e-09]" in table, table
    assert (out / "sweep.png").stat().st_size > 1000
    assert len((out / "sweep.csv").read_text().splitlines()) == 1 + 4      # header + 2 x 2 points, one seed
