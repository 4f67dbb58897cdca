"""Issue 7's bad input through the real command line: one line naming the file, the field and the reason, exit 2
for a mission, exit 1 for a link that cannot be opened, no traceback, nothing written.  And ``hover-vehicle``'s
own bad input (issue 6)."""
from __future__ import annotations

import subprocess

import pytest

from e2e_helpers import (HOVER_VEHICLE, ZERO_VELOCITY, assert_one_error_line, env, hover_gs, mission_toml,
                         vehicle_body, write_mission)


def _beta_min() -> float:
    """J/(d^2 m), the local-stability bound of law 2.30 (eq. 2.33), from the vehicle file."""
    b = vehicle_body()
    return b["J"] / (b["d"] ** 2 * b["m"])


def _reverse(beta: float) -> dict:
    return {"law": "constant_px", "px": -1.98, "k1": 1.5, "k2": 1.0, "beta": beta, "until": "end"}  # Table 6.3


GOOD = mission_toml("bad", 3.0, [ZERO_VELOCITY])

# (case id, mission text, field named in the error, a word of the reason)
CASES = [
    ("toml-syntax", GOOD.replace("k2 = 2.5", "k2 = "), "TOML", "line"),
    ("toml-unclosed-table", GOOD.replace("[initial]", "[initial"), "TOML", "line"),
    ("unknown-law", mission_toml("bad", 3.0, [{**ZERO_VELOCITY, "law": "fly_fast"}]), "phase[0].law", "fly_fast"),
    ("missing-law-param", mission_toml("bad", 3.0, [{"law": "heading", "variant": "bang_bang",
                                                     "tolerance_deg": 1.0, "until": "end"}]),
     "phase[0].heading", "missing"),
    ("missing-px", mission_toml("bad", 3.0, [{"law": "constant_px", "k1": 1.0, "k2": 5.0, "until": "end"}]),
     "phase[0].px", "px"),
    ("missing-initial", GOOD.replace("vy = 0.0\n", ""), "initial.vy", "missing"),
    ("missing-name", GOOD.replace('name = "bad"\n', ""), "name", "missing"),
    ("missing-phase", GOOD.split("[[phase]]")[0], "phase", ""),
    ("extra-law-param", mission_toml("bad", 3.0, [{**ZERO_VELOCITY, "k3": 1.0}]), "phase[0].k3", "unknown"),
    ("extra-top-level", GOOD.replace('seed = 1', 'seed = 1\nspeed = 3.0'), "speed", "unknown"),
    ("extra-initial", GOOD.replace("omega = 0.0", "omega = 0.0\nz = 1.0"), "initial.z", ""),
    ("mistyped-gain", mission_toml("bad", 3.0, [{**ZERO_VELOCITY, "k1": "one"}]), "phase[0].k1", "number"),
    ("mistyped-bool", mission_toml("bad", 3.0, [{**ZERO_VELOCITY, "k1": True}]), "phase[0].k1", "number"),
    ("mistyped-duration", GOOD.replace("duration = 3.0", 'duration = "3 s"'), "duration", "number"),
    ("negative-gain", mission_toml("bad", 3.0, [{**ZERO_VELOCITY, "k1": -1.0}]), "phase[0].k1", "> 0"),
    ("negative-duration", GOOD.replace("duration = 3.0", "duration = -3.0"), "duration", "> 0"),
    ("until-past-end", mission_toml("bad", 3.0, [{**ZERO_VELOCITY, "until": 5.0}]), "phase[0].until", "5"),
    ("fidelity", GOOD.replace('fidelity = "real"', 'fidelity = "perfect"'), "fidelity", "perfect"),
    ("link-profile", GOOD.replace('seed = 1', 'seed = 1\n[link]\nprofile = "nope"'), "link.profile", "nope"),
    ("reverse-beta-below-bound", mission_toml("bad", 3.0, [_reverse(0.95 * _beta_min())]), "phase[0].beta",
     f"{_beta_min():.4g}"),
    ("reverse-beta-at-bound", mission_toml("bad", 3.0, [_reverse(round(_beta_min(), 6) - 1e-6)]),
     "phase[0].beta", "2.30"),
    ("beta-on-forward", mission_toml("bad", 3.0, [{"law": "constant_px", "px": 1.3, "k1": 1.0, "k2": 5.0,
                                                   "beta": 1.44, "until": "end"}]), "phase[0].beta", ""),
]


@pytest.mark.parametrize("case,text,field,reason", CASES, ids=[c[0] for c in CASES])
def test_bad_mission(tmp_path, case, text, field, reason):
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    out = tmp_path / "out"
    p = hover_gs("sim", path, "--out", out, "--no-plots", timeout=60)
    line = assert_one_error_line(p, str(path), field, reason, code=2)
    assert line.startswith("hover-gs: error: ")
    assert not out.exists()          # nothing written
    assert p.stdout.strip() == ""    # nothing flown


def test_bad_mission_stops_before_any_flies(tmp_path):
    """Several missions: all are checked before the first flies, so a bad second one writes nothing."""
    good = write_mission(tmp_path, "good", 1.0, [ZERO_VELOCITY])
    bad = tmp_path / "bad.toml"
    bad.write_text(mission_toml("bad", 3.0, [{**ZERO_VELOCITY, "k2": 0.0}]))
    out = tmp_path / "out"
    p = hover_gs("sim", good, bad, "--out", out, "--no-plots", timeout=60)
    assert_one_error_line(p, str(bad), "phase[0].k2", "> 0", code=2)
    assert not out.exists()


def test_beta_just_above_bound_flies(tmp_path):
    """The other side of eq. 2.33's bound is accepted: the refusal above is the bound, not the law."""
    path = tmp_path / "ok.toml"
    path.write_text(mission_toml("ok", 0.5, [_reverse(1.05 * _beta_min())]))
    p = hover_gs("sim", path, "--out", tmp_path / "out", "--no-plots", timeout=60)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "out" / "trace.csv").is_file()


def test_unknown_mission_name(tmp_path):
    p = hover_gs("sim", "no_such_mission", "--out", tmp_path / "out", timeout=60)
    assert_one_error_line(p, "no_such_mission", code=2)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("url,needle,code", [
    ("serial:/dev/does-not-exist", "/dev/does-not-exist", 1),     # a link that will not open
    ("bogus:xyz", "bogus", 2),                                    # the user's typing (README, Exit codes)
    ("udpout:127.0.0.1:notaport", "notaport", 2),
    ("tcp:127.0.0.1", "HOST:PORT", 2),
])
def test_run_link_cannot_open(tmp_path, url, needle, code):
    mission = write_mission(tmp_path, "m", 1.0, [ZERO_VELOCITY])
    out = tmp_path / "out" / "run"
    p = hover_gs("run", mission, "--link", url, "--out", out, "--no-plots", timeout=60)
    assert_one_error_line(p, needle, code=code)
    assert not (tmp_path / "out").exists()   # a failed run leaves no folder behind


def test_forward_url_malformed(tmp_path):
    mission = write_mission(tmp_path, "m", 1.0, [ZERO_VELOCITY])
    p = hover_gs("sim", mission, "--forward", "udpout:nope", "--out", tmp_path / "out", "--no-plots", timeout=60)
    assert_one_error_line(p, "udpout:nope", code=2)
    assert not (tmp_path / "out").exists()


def test_link_profile_option_unknown(tmp_path):
    """``--link-profile`` on the command line is checked like the mission's [link] profile: one line, exit 2,
    before the mission flies (it used to end in a KeyError traceback from the shaper mid-run)."""
    mission = write_mission(tmp_path, "m", 1.0, [ZERO_VELOCITY])
    p = hover_gs("sim", mission, "--link-profile", "nope", "--out", tmp_path / "out", "--no-plots", timeout=60)
    assert_one_error_line(p, "--link-profile", "nope", "f2m-linksys", code=2)
    assert not (tmp_path / "out").exists()
    assert p.stdout.strip() == ""


def test_out_folder_cannot_be_created(tmp_path):
    """``--out`` below a plain file: one line naming the folder, exit 1, no traceback."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    mission = write_mission(tmp_path, "m", 1.0, [ZERO_VELOCITY])
    p = hover_gs("sim", mission, "--out", blocker / "out", "--no-plots", timeout=60)
    assert_one_error_line(p, str(blocker / "out"), "output folder", code=1)


def _vehicle(*args, tmp_path) -> subprocess.CompletedProcess:
    return subprocess.run(HOVER_VEHICLE + [str(a) for a in args], capture_output=True, text=True, timeout=60,
                          env=env(), cwd=tmp_path, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("args,needle,code", [
    (["--link", "bogus:1"], "bogus", 2),
    (["--link", "serial:/dev/does-not-exist"], "/dev/does-not-exist", 1),
    (["--link", "udpout:127.0.0.1"], "HOST:PORT", 2),
])
def test_vehicle_bad_url(tmp_path, args, needle, code):
    p = _vehicle(*args, tmp_path=tmp_path)
    line = assert_one_error_line(p, needle, code=code)
    assert line.startswith("hover-vehicle: error: ")


def test_vehicle_bad_truth_link_exits(tmp_path):
    """A bad --truth-link after the main zenoh link opened: one line and the process ends (the open zenoh
    session used to keep it alive after the error line)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    p = subprocess.run(HOVER_VEHICLE + ["--link", f"zenoh:tcp/127.0.0.1:{port}", "--truth-link", "bogus:1"],
                       capture_output=True, text=True, timeout=30, env=env(), cwd=tmp_path, stdin=subprocess.DEVNULL)
    assert_one_error_line(p, "bogus:1", code=2)


@pytest.mark.parametrize("name,text,needle", [
    ("type.toml", 'sysid = "x"\n', "sysid"),
    ("syntax.toml", "sysid = \n", "TOML"),
    ("key.toml", "bogus_key = 1\n", "bogus_key"),
    ("spec.json", '{"seed": ', "JSON"),
])
def test_vehicle_bad_config(tmp_path, name, text, needle):
    path = tmp_path / name
    path.write_text(text)
    opt = "--spec" if name.endswith(".json") else "--config"
    p = _vehicle("--link", "udpout:127.0.0.1:9", opt, path, tmp_path=tmp_path)
    assert p.returncode != 0
    assert_one_error_line(p, str(path), needle, code=p.returncode)


def test_vehicle_missing_config(tmp_path):
    p = _vehicle("--link", "udpout:127.0.0.1:9", "--config", tmp_path / "none.toml", tmp_path=tmp_path)
    assert p.returncode != 0
    assert_one_error_line(p, "none.toml", code=p.returncode)
