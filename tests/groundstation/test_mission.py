"""Mission schema and loader (issue 7): shipped missions carry the thesis's numbers; every bad input is one
MissionError naming the file and the field."""
from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from groundstation.errors import MissionError, UserError
from groundstation.mission import (
    DEFAULT_ALIAS_OF, find_mission, list_missions, load_mission, missions_dir,
)

from gsdata_helpers import BASE_MISSION, D, J, M, write_mission

REPO = Path(__file__).resolve().parents[2]


# -- shipped missions ------------------------------------------------------------------------------------------
def test_every_shipped_mission_loads():
    paths = list_missions(include_default=True)
    names = {p.stem for p in paths}
    expected = {"zero_velocity", "forward_velocity", "reverse_velocity", "spin", "heading_nonzero_bang_bang",
                "heading_nonzero_proportional", "heading_rest_bang_bang", "heading_rest_proportional",
                "heading_trial_bang_bang", "heading_trial_proportional", "waypoints", "default"}
    assert expected <= names
    for p in paths:
        m = load_mission(p)
        assert m.name == p.stem
        assert m.phases and m.phases[-1].until == "end"
        assert m.phase_windows()[-1][1] == m.duration
        assert m.vehicle["body"]["mass_kg"] == M
        assert len(m.room["beacons"]) >= 3


def test_list_missions_skips_the_default_copy():
    assert "default" not in {p.stem for p in list_missions()}
    assert find_mission("default").name == "default.toml"


def _by_name(name):
    return load_mission(find_mission(name))


def test_table_6_1_zero_velocity():
    m = _by_name("zero_velocity")
    assert (m.initial["vx"], m.initial["vy"], m.initial["omega"]) == (0.2, -0.7, 6.4)
    p = m.phases[0]
    assert p.law == "zero_velocity" and (p.params["k1"], p.params["k2"]) == (1.0, 2.5)


def test_table_6_2_forward_is_1_077_mps():
    m = _by_name("forward_velocity")
    p = m.phases[0].params
    assert p["px"] / M == pytest.approx(1.077, abs=5e-4)   # "1.1 m/s" of section 6.1.3
    assert (p["k1"], p["k2"]) == (1.0, 4.0)
    assert all(m.initial[k] == 0.0 for k in ("vx", "vy", "omega"))


def test_table_6_3_reverse_beta_above_stability_bound():
    m = _by_name("reverse_velocity")
    p = m.phases[0].params
    assert p["px"] / M == pytest.approx(-0.7615, abs=5e-4)
    assert p["beta"] == 1.44 and p["beta"] > J / (D * D * M)   # eq. 2.33: beta > J/(d^2 m) = 0.361
    assert (m.initial["vy"], m.initial["omega"]) == (-0.1, 0.1)


def test_table_6_4_spin_is_3_radps():
    m = _by_name("spin")
    p = m.phases[0].params
    assert p["pi"] / J == pytest.approx(3.0)
    assert (p["k1"], p["k2"]) == (0.5, 3.5)


@pytest.mark.parametrize("stem,target,variant", [
    ("heading_nonzero_bang_bang", 5.0, "bang_bang"), ("heading_nonzero_proportional", 5.0, "proportional"),
    ("heading_rest_bang_bang", 1.0, "bang_bang"), ("heading_rest_proportional", 1.0, "proportional"),
    ("heading_trial_bang_bang", math.pi / 2, "bang_bang"),
    ("heading_trial_proportional", math.pi / 2, "proportional"),
])
def test_heading_scenarios(stem, target, variant):
    m = _by_name(stem)
    ideal = dataclasses.replace(m, fidelity="ideal").phases[0].params
    p = m.phases[0].params                       # the file's fidelity: real
    assert m.fidelity == "real"
    assert p["variant"] == variant and p["heading"] == pytest.approx(target)
    if variant == "bang_bang":
        # real fidelity: the sweep's choice (docs/control.md, "Heading at real fidelity"), delay compensation on
        assert (p["tolerance_deg"], p["omega"], p["k2"]) == (3.0, 0.5, 10.0)
        assert m.control["delay_compensation"] is True
        if "trial" not in stem:   # §6.1.6: the thesis's simulator parameters stay the ideal ones
            assert (ideal["tolerance_deg"], ideal["omega"], ideal["k2"]) == (1.0, 1.5, 2.5)
            assert set(m.phases[0].overridden) == {"tolerance_deg", "omega", "k2"}
        else:                     # §6.2.2.5 states none: the mission's own are the real ones
            assert ideal == p and m.phase_sets == {}
    else:
        # real fidelity: the proportional sweep's best (docs/control.md, "The proportional law at real fidelity")
        real = (p["tolerance_deg"], p["k"], p["k1"], p["k2"], p["stillness_tau_s"])
        assert real == (3.0, 2.0, 6.0, 10.0, 0.25)
        assert m.control["delay_compensation"] is True
        if "trial" not in stem:   # §6.1.6: the thesis's k = 1.0 and 1 deg stay the ideal ones
            assert (ideal["tolerance_deg"], ideal["k"], ideal["k1"], ideal["k2"]) == (1.0, 1.0, 1.0, 2.5)
            assert "stillness_tau_s" not in ideal
            assert set(m.phases[0].overridden) == {"tolerance_deg", "k", "k1", "k2", "stillness_tau_s"}
        else:
            assert ideal == p and m.phase_sets == {}
    if "nonzero" in stem:
        assert all(m.initial[k] != 0.0 for k in ("vx", "vy", "omega"))
    elif "rest" in stem:
        assert all(m.initial[k] == 0.0 for k in ("theta", "vx", "vy", "omega"))
    else:  # section 6.2.2.5: at rest, pointing opposite the 90 deg target
        assert abs(abs(m.initial["theta"] - target) - math.pi) < 1e-12


def test_default_is_the_second_6_1_6_scenario():
    a, b = _by_name("default"), _by_name(DEFAULT_ALIAS_OF)
    for attr in ("duration", "fidelity", "seed", "initial", "link_profile", "control", "vehicle_overrides"):
        assert getattr(a, attr) == getattr(b, attr), attr
    assert [(p.law, p.params, p.until) for p in a.phases] == [(p.law, p.params, p.until) for p in b.phases]
    assert b.phases[0].params["heading"] == 1.0


def test_missions_dir_env(tmp_path, monkeypatch):
    write_mission(tmp_path, name="mine.toml")
    monkeypatch.setenv("HOVER_MISSIONS", str(tmp_path))
    assert missions_dir() == tmp_path
    assert find_mission("mine") == tmp_path / "mine.toml"
    assert [p.stem for p in list_missions()] == ["mine"]
    # vehicle and room files fall back to $HOVER_MISSIONS/..., which has none: the error names the field
    with pytest.raises(MissionError) as ei:
        load_mission(tmp_path / "mine.toml")
    assert ei.value.field == "vehicle.file"


def test_find_mission_unknown_name():
    with pytest.raises(UserError) as ei:
        find_mission("no_such_mission")
    assert "no_such_mission" in str(ei.value) and "zero_velocity" in str(ei.value)


def test_relative_data_files_resolve_against_missions_dir(tmp_path):
    p = write_mission(tmp_path, BASE_MISSION + '\n[vehicle]\nfile = "vehicles/hoverdemon.toml"\n'
                                              '[room]\nfile = "rooms/lab.toml"\n')
    m = load_mission(p)
    assert m.vehicle_path == (missions_dir() / "vehicles/hoverdemon.toml").resolve()
    assert m.room_path == (missions_dir() / "rooms/lab.toml").resolve()


def test_overrides_and_inline_room(tmp_path):
    p = write_mission(tmp_path, BASE_MISSION + """
[vehicle.thrust]
c2_N_per_krpm2 = 0.014
[vehicle.dissipation]
preset = "lab"
[room]
beacon_height_m = 2.0
beacons = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
[control]
delay_compensation = true
estimator = "range_ekf"
""")
    m = load_mission(p)
    assert m.vehicle_overrides == {"thrust": {"c2_N_per_krpm2": 0.014}, "dissipation": {"preset": "lab"}}
    assert m.vehicle["thrust"]["c2_N_per_krpm2"] == 0.0153   # the belief is the file, untouched
    assert m.room["beacons"][1] == [1.0, 0.0] and m.room_path is None
    assert m.control == {"delay_compensation": True, "estimator": "range_ekf", "ins": None,
                         "allocation_direction": None}


def test_belief_overrides_change_the_ground_stations_vehicle_and_not_the_truth(tmp_path):
    # a craft built otherwise than the file: the units moved, said to both ends in their own tables
    p = write_mission(tmp_path, BASE_MISSION + """
[vehicle.cricket]
units = [[0.3, 0.0], [-0.3, 0.0]]
[vehicle.belief.cricket]
units = [[0.3, 0.0], [-0.3, 0.0]]
[vehicle.belief.body]
mass_kg = 2.7
""")
    m = load_mission(p)
    assert m.vehicle["cricket"]["units"] == [[0.3, 0.0], [-0.3, 0.0]]
    assert m.vehicle["body"]["mass_kg"] == 2.7 and m.vehicle["body"]["inertia_kgm2"] == J   # the rest kept
    assert m.vehicle["cricket"]["slot_s"] == 0.1
    assert m.vehicle_overrides == {"cricket": {"units": [[0.3, 0.0], [-0.3, 0.0]]}}        # no "belief" in it
    assert m.vehicle_belief == {"cricket": {"units": [[0.3, 0.0], [-0.3, 0.0]]}, "body": {"mass_kg": 2.7}}
    from groundstation.ins.config import geometry_from
    assert geometry_from(m.vehicle, m.room).units == ((0.3, 0.0), (-0.3, 0.0))
    (tmp_path / "plain").mkdir()
    plain = load_mission(write_mission(tmp_path / "plain", BASE_MISSION))
    assert plain.vehicle["cricket"]["units"] == [[0.1016, 0.0], [-0.1016, 0.0]] and plain.vehicle_belief == {}


def test_phase_windows(tmp_path):
    text = BASE_MISSION.replace('until = "end"', "until = 4.0") + '\n[[phase]]\nlaw = "zero_velocity"\n' \
        'k1 = 1.0\nk2 = 2.5\nuntil = "end"\n'
    m = load_mission(write_mission(tmp_path, text))
    assert m.phase_windows() == [(0.0, 4.0), (4.0, 10.0)]
    assert m.phase_index_at(3.99) == 0 and m.phase_index_at(4.0) == 1 and m.phase_index_at(99) == 1


# -- bad input: structure --------------------------------------------------------------------------------------
def _sub(old, new):
    assert old in BASE_MISSION
    return BASE_MISSION.replace(old, new, 1)


BAD_STRUCTURE = [
    ("syntax", _sub('name = "t"', 'name = "t'), None, "TOML syntax error"),
    ("no name", _sub('name = "t"\n', ""), "name", "missing"),
    ("no duration", _sub("duration = 10.0\n", ""), "duration", "missing"),
    ("duration text", _sub("duration = 10.0", 'duration = "10"'), "duration", "must be a number"),
    ("duration zero", _sub("duration = 10.0", "duration = 0"), "duration", "must be >"),
    ("fidelity", _sub('fidelity = "real"', 'fidelity = "perfect"'), "fidelity", "must be one of"),
    ("seed float", _sub("seed = 0", "seed = 1.5"), "seed", "must be an integer"),
    ("seed negative", _sub("seed = 0", "seed = -1"), "seed", ">= 0"),
    ("extra top key", "colour = 3\n" + BASE_MISSION, "colour", "unknown key"),
    ("no initial", _sub("[initial]\nx = 0.0\ny = 0.0\ntheta = 0.0\nvx = 0.2\nvy = -0.7\nomega = 6.4\n", ""),
     "initial", "missing table"),
    ("initial missing key", _sub("omega = 6.4\n", ""), "initial.omega", "missing"),
    ("initial extra key", _sub("omega = 6.4\n", "omega = 6.4\nz = 1.0\n"), "initial.z", "unknown key"),
    ("initial mistyped", _sub("vx = 0.2", 'vx = "fast"'), "initial.vx", "must be a number"),
    ("initial bool", _sub("vx = 0.2", "vx = true"), "initial.vx", "must be a number"),
    ("initial out of range", _sub("vx = 0.2", "vx = 99.0"), "initial.vx", "must be <="),
    ("no phase", BASE_MISSION[: BASE_MISSION.index("[[phase]]")], "phase", "missing"),
    ("phase without law", _sub('law = "zero_velocity"\n', ""), "phase[0].law", "missing"),
    ("unknown law", _sub('law = "zero_velocity"', 'law = "teleport"'), "phase[0].law", "unknown law"),
    ("until missing", _sub('until = "end"\n', ""), "phase[0].until", "missing"),
    ("until mistyped", _sub('until = "end"', 'until = "later"'), "phase[0].until", "must be a time"),
    ("last phase short", _sub('until = "end"', "until = 5.0"), "phase[0].until", "must run to the end"),
    ("until past duration", _sub('until = "end"', "until = 50.0"), "phase[0].until", "must be in"),
    ("end not last", BASE_MISSION + '[[phase]]\nlaw = "zero_velocity"\nk1 = 1.0\nk2 = 2.5\nuntil = "end"\n',
     "phase[0].until", "only allowed on the last phase"),
    ("link profile", BASE_MISSION + '[link]\nprofile = "carrier-pigeon"\n', "link.profile", "unknown link profile"),
    ("link extra", BASE_MISSION + '[link]\nprofile = "none"\nbaud = 9600\n', "link.baud", "unknown key"),
    ("vehicle file", BASE_MISSION + '[vehicle]\nfile = "vehicles/nope.toml"\n', "vehicle.file", "no such vehicle"),
    ("vehicle override not a table", BASE_MISSION + "[vehicle]\nmass_kg = 3.0\n", "vehicle.mass_kg",
     "must be a table"),
    ("vehicle override mistyped", BASE_MISSION + '[vehicle.body]\nmass_kg = "heavy"\n', "vehicle.body.mass_kg",
     "must be number"),
    ("belief not a table", BASE_MISSION + "[vehicle]\nbelief = 3\n", "vehicle.belief", "must be a table of tables"),
    ("belief unknown table", BASE_MISSION + "[vehicle.belief.cricketz]\nunits = []\n", "vehicle.belief.cricketz",
     "has no [cricketz] table"),
    ("belief unknown key", BASE_MISSION + "[vehicle.belief.cricket]\nunit = 1\n", "vehicle.belief.cricket.unit",
     "has no cricket.unit"),
    ("belief mistyped", BASE_MISSION + '[vehicle.belief.cricket]\nunits = "wide"\n',
     "vehicle.belief.cricket.units", "must be array"),
    ("belief body", BASE_MISSION + "[vehicle.belief.body]\nmass_kg = -2.6\n", "vehicle.belief.body.mass_kg",
     "positive"),
    ("room file", BASE_MISSION + '[room]\nfile = "rooms/attic.toml"\n', "room.file", "no such room"),
    ("room beacons", BASE_MISSION + "[room]\nbeacons = [[0.0, 0.0]]\n", "room.beacons", "at least 3"),
    ("room beacon mistyped", BASE_MISSION + '[room]\nbeacons = [[0.0, 0.0], [1.0, "a"], [0.0, 1.0]]\n',
     "room.beacons", "entry 1"),
    ("room height", BASE_MISSION + "[room]\nbeacons = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]\n"
                                   "beacon_height_m = -1.0\n", "room.beacon_height_m", "must be a number in"),
    ("control estimator", BASE_MISSION + '[control]\nestimator = "crystal_ball"\n', "control.estimator",
     "must be one of"),
    ("control delay comp", BASE_MISSION + '[control]\ndelay_compensation = "yes"\n',
     "control.delay_compensation", "true or false"),
    ("control extra", BASE_MISSION + "[control]\ngain = 2\n", "control.gain", "unknown key"),
    ("thesis mistyped", BASE_MISSION + "[thesis]\nok = true\n", "thesis.ok", "number or a string"),
]


@pytest.mark.parametrize("case,text,field,reason", BAD_STRUCTURE, ids=[c[0] for c in BAD_STRUCTURE])
def test_bad_structure(tmp_path, case, text, field, reason):
    p = write_mission(tmp_path, text)
    with pytest.raises(MissionError) as ei:
        load_mission(p)
    err = ei.value
    assert err.field == field
    assert reason in err.reason
    line = str(err)
    assert "\n" not in line
    assert line.startswith(f"{p}: ")
    if field:
        assert f": {field}: " in line


# -- bad input: law parameters (the control registry) ----------------------------------------------------------
BAD_LAW = [
    ("missing heading", _sub('law = "zero_velocity"\nk1 = 1.0\nk2 = 2.5',
                             'law = "heading"\nvariant = "bang_bang"\ntolerance_deg = 1.0'), "phase[0].heading"),
    ("missing waypoints", _sub('law = "zero_velocity"\nk1 = 1.0\nk2 = 2.5', 'law = "goto"'),
     "phase[0].waypoints"),
    ("extra param", _sub("k2 = 2.5\n", "k2 = 2.5\nk3 = 1.0\n"), "phase[0].k3"),
    ("mistyped k1", _sub("k1 = 1.0", 'k1 = "one"'), "phase[0].k1"),
    ("k1 out of range", _sub("k1 = 1.0", "k1 = -1.0"), "phase[0].k1"),
    ("reverse beta below J/(d^2 m)", _sub('law = "zero_velocity"\nk1 = 1.0\nk2 = 2.5',
                                          'law = "constant_px"\npx = -1.98\nk1 = 1.5\nk2 = 1.0\nbeta = 0.30'),
     "phase[0].beta"),
    ("heading variant", _sub('law = "zero_velocity"\nk1 = 1.0\nk2 = 2.5',
                             'law = "heading"\nvariant = "wobble"\nheading = 1.0\ntolerance_deg = 1.0'),
     "phase[0].variant"),
]


@pytest.mark.parametrize("case,text,field", BAD_LAW, ids=[c[0] for c in BAD_LAW])
def test_bad_law_params(tmp_path, case, text, field):
    p = write_mission(tmp_path, text)
    with pytest.raises(MissionError) as ei:
        load_mission(p)
    assert ei.value.field == field, str(ei.value)
    assert str(ei.value).startswith(f"{p}: {field}: ")


def test_table_6_2_k2_below_px_over_d_is_a_warning_not_an_error():
    m = _by_name("forward_velocity")   # k2 = 4.0 < Px/d = 8.75 (law 2.24): stable all the same
    assert m.warnings and "phase[0]" in m.warnings[0]


# -- through the command line -----------------------------------------------------------------------------------
def test_cli_bad_mission_one_line_exit_2(tmp_path):
    p = write_mission(tmp_path, _sub('law = "zero_velocity"', 'law = "teleport"'))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "groundstation.cli", "sim", str(p), "--out", str(out)],
                       cwd=REPO, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert str(p) in lines[0] and "phase[0].law" in lines[0] and "unknown law" in lines[0]
    assert not out.exists()   # nothing written
