"""Issue 13's list of inputs that gave a traceback (or were accepted when they should not be), through the real
command lines: one line naming the file, field or flag, exit 2 (1 for a link that cannot be opened), no
traceback, and nothing written — not even into an output folder that already exists."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from e2e_helpers import (HOVER_VEHICLE, ZERO_VELOCITY, assert_one_error_line, env, hover_gs, mission_toml,
                         write_mission)

GOOD = mission_toml("good", 2.0, [ZERO_VELOCITY])
HEADING = mission_toml("gain", 2.0, [{"law": "heading", "variant": "smooth", "heading": 1.0, "tolerance_deg": 1.0,
                                      "k": 1.0, "omega": 1.5, "until": "end"}])


def _with_vehicle(table: str) -> str:
    return GOOD.replace("[initial]", f"{table}\n\n[initial]")


# (case id, file bytes, words the error line must contain)
MISSION_CASES = [
    ("binary", b"\xff\xfe\x00\x01binary\x00", ["m.toml", "UTF-8"]),
    ("latin-1", 'name = "café"\n'.encode("latin-1") + GOOD.encode(), ["m.toml", "UTF-8", "0xe9"]),
    ("deep-array", ("x = " + "[" * 3000 + "]" * 3000 + "\n").encode(), ["m.toml", "nested too deeply"]),
    ("gain-over-float32", HEADING.replace("k = 1.0", "k = 1e39").encode(), ["phase[0].k", "MAVLink float"]),
    ("gain-that-overflows-the-forces", GOOD.replace("k1 = 1.0", "k1 = 1e38").encode(), ["phase[0].k1", "1e+38"]),
    ("mass-negative", _with_vehicle("[vehicle.body]\nmass_kg = -1.0").encode(), ["vehicle.body.mass_kg"]),
    ("inertia-zero", _with_vehicle("[vehicle.body]\ninertia_kgm2 = 0.0").encode(), ["vehicle.body.inertia_kgm2"]),
    ("truth-override-refused-by-the-emulator", _with_vehicle("[vehicle.motor]\ntime_constant_s = 0.0").encode(),
     ["vehicle", "motor.time_constant_s"]),
    ("name-dot-dot", GOOD.replace('name = "good"', 'name = "../escape"').encode(), ["name", "folder name"]),
    ("name-separator", GOOD.replace('name = "good"', 'name = "a/b"').encode(), ["name", "folder name"]),
    ("name-dots-only", GOOD.replace('name = "good"', 'name = ".."').encode(), ["name", "folder name"]),
]


@pytest.mark.parametrize("case,data,needles", MISSION_CASES, ids=[c[0] for c in MISSION_CASES])
def test_bad_mission_file_is_one_line_and_writes_nothing(tmp_path, case, data, needles):
    mission = tmp_path / "m.toml"
    mission.write_bytes(data)
    out = tmp_path / "out"
    out.mkdir()                                       # an existing output folder must stay empty too
    p = hover_gs("sim", mission, "--out", out, "--no-plots", cwd=tmp_path, timeout=60)
    assert_one_error_line(p, *needles, code=2)
    assert list(out.iterdir()) == []
    assert sorted(q.name for q in tmp_path.iterdir()) == ["m.toml", "out"]   # nothing beside it either


def test_a_binary_vehicle_file_named_by_a_mission(tmp_path):
    (tmp_path / "v.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    mission = tmp_path / "m.toml"
    mission.write_text(_with_vehicle('[vehicle]\nfile = "v.toml"'))
    p = hover_gs("sim", mission, "--out", tmp_path / "out", "--no-plots", cwd=tmp_path, timeout=60)
    assert_one_error_line(p, "v.toml", "UTF-8", code=2)
    assert not (tmp_path / "out").exists()


def test_a_mission_name_never_leads_out_of_the_runs_folder(tmp_path):
    # without --out the folder is runs/<date-time>-<name>: "../x" would have landed beside runs/
    mission = tmp_path / "m.toml"
    mission.write_text(GOOD.replace('name = "good"', 'name = "../../escaped"'))
    p = hover_gs("sim", mission, "--no-plots", cwd=tmp_path, timeout=60)
    assert_one_error_line(p, "name", code=2)
    assert sorted(q.name for q in tmp_path.iterdir()) == ["m.toml"]
    assert not list(tmp_path.parent.glob("*escaped*"))


@pytest.mark.parametrize("args,needles,code", [
    (["run", "default", "--link", ""], ["--link", "empty"], 2),
    (["run", "default", "--link", "   "], ["--link", "empty"], 2),
    (["vehicles", "--link", ""], ["--link", "empty"], 2),
    (["latency", "--link", ""], ["--link", "empty"], 2),
    (["run", "default", "--link", "udpout:127.0.0.1:70000"], ["70000", "65535"], 2),
    (["run", "default", "--link", "tcp:127.0.0.1:65536"], ["65536"], 2),
    (["run", "default", "--link", "zenoh:tcp/127.0.0.1:70000"], ["70000", "65535"], 2),
    (["run", "default", "--link", "zenoh:?connect=tcp/127.0.0.1:99999"], ["99999"], 2),
    (["sim", "default", "--forward", "udpout:127.0.0.1:123456"], ["123456"], 2),
    (["vehicles", "--link", "udpin:127.0.0.1:0", "--wait", "nan"], ["--wait"], 2),
    (["latency", "--timeout", "inf"], ["--timeout"], 2),
], ids=["run-empty-link", "run-blank-link", "vehicles-empty-link", "latency-empty-link", "udp-port", "tcp-port",
        "zenoh-port", "zenoh-connect-port", "forward-port", "wait-nan", "timeout-inf"])
def test_bad_flags_of_hover_gs(tmp_path, args, needles, code):
    out = ["--out", tmp_path / "out"] if args[0] in ("run", "sim") else []
    p = hover_gs(*args, *out, cwd=tmp_path, timeout=60)
    assert_one_error_line(p, *needles, code=code)
    assert not (tmp_path / "out").exists() and list(tmp_path.iterdir()) == []


def _vehicle(*args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(HOVER_VEHICLE + [str(a) for a in args], capture_output=True, text=True, timeout=60,
                          cwd=cwd, env=env(), stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("flag,data,needles", [
    ("--config", b"\xff\xfe\x00binary", ["UTF-8"]),
    ("--config", 'link = "caf\xe9"\n'.encode("latin-1"), ["UTF-8", "0xe9"]),
    ("--config", ("x = " + "[" * 3000 + "]" * 3000 + "\n").encode(), ["nested too deeply"]),
    ("--spec", b"\x00\x01\xfe\xff", ["UTF-8"]),
    ("--spec", ("[" * 100000 + "]" * 100000).encode(), ["nested too deeply"]),
], ids=["config-binary", "config-latin-1", "config-deep", "spec-binary", "spec-deep"])
def test_bad_files_of_hover_vehicle(tmp_path, flag, data, needles):
    f = tmp_path / "f.bin"
    f.write_bytes(data)
    p = _vehicle(flag, f, "--link", "udpout:127.0.0.1:9", cwd=tmp_path)
    assert_one_error_line(p, "f.bin", *needles, code=2)


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0"])
def test_hover_vehicle_duration_must_be_finite_and_positive(tmp_path, value):
    p = _vehicle("--link", "udpout:127.0.0.1:9", "--duration", value, cwd=tmp_path)
    assert_one_error_line(p, "--duration", code=2)
