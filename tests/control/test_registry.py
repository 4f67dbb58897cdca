import pytest

from groundstation.control.registry import LAW_NAMES, LawParamError, make_law, validate_law_params


def test_law_names():
    assert set(LAW_NAMES) == {"zero_velocity", "constant_px", "constant_pi", "heading", "goto", "manual", "stop",
                              "idle"}


def test_defaults_and_normalisation(vehicle):
    q = validate_law_params("zero_velocity", {}, vehicle)
    assert q == {"k1": 1.0, "k2": 2.5, "warnings": []}
    q = validate_law_params("constant_px", {"vx": 1.0}, vehicle)
    assert q["px"] == pytest.approx(2.6) and "vx" not in q
    q = validate_law_params("constant_pi", {"omega": 3}, vehicle)
    assert q["pi"] == pytest.approx(0.288)
    q = validate_law_params("heading", {"heading": 1, "variant": "proportional"}, vehicle)
    assert q["k"] == 1.0 and "omega" not in q
    q = validate_law_params("constant_px", {"px": -1.98}, vehicle)
    assert q["beta"] == 1.44 and q["k2"] == 1.0
    q = validate_law_params("constant_px", {"px": 2.8, "form": "2.29"}, vehicle)
    assert q["k2"] == pytest.approx(2.8 / 0.64)


def test_table_6_2_k2_is_a_warning_not_an_error(vehicle):
    q = validate_law_params("constant_px", {"px": 2.8, "k1": 1.0, "k2": 4.0}, vehicle)
    assert q["warnings"] and "P̄x/d" in q["warnings"][0]
    assert validate_law_params("constant_px", {"px": 2.8, "k2": 9.0}, vehicle)["warnings"] == []


@pytest.mark.parametrize("law,params,field", [
    ("nope", {}, "law"),
    ("zero_velocity", {"k3": 1.0}, "k3"),                          # unknown / extra
    ("zero_velocity", {"k1": "1"}, "k1"),                          # mistyped
    ("zero_velocity", {"k1": True}, "k1"),
    ("zero_velocity", {"k1": -1.0}, "k1"),                         # out of range
    ("zero_velocity", {"k2": float("nan")}, "k2"),
    ("constant_px", {}, "px"),                                     # missing
    ("constant_px", {"px": 1.0, "vx": 1.0}, "px"),
    ("constant_px", {"px": 0.0}, "px"),
    ("constant_px", {"px": -1.98, "beta": 0.3}, "beta"),           # β ≤ J/(d²m) = 0.3606
    ("constant_px", {"px": 2.8, "beta": 2.0}, "beta"),
    ("constant_px", {"px": 2.8, "form": "2.29", "k2": 3.0}, "k2"),
    ("constant_px", {"px": 2.8, "form": "2.30"}, "form"),
    ("constant_pi", {}, "pi"),
    ("heading", {}, "heading"),
    ("heading", {"heading": 1.0, "variant": "fancy"}, "variant"),
    ("heading", {"heading": 1.0, "variant": "bang_bang", "k": 1.0}, "k"),
    ("heading", {"heading": 1.0, "variant": "proportional", "omega": 1.5}, "omega"),
    ("heading", {"heading": 1.0, "tolerance_deg": 0.0}, "tolerance_deg"),
    ("heading", {"heading": 1.0, "variant": "smooth", "stillness_tau_s": 0.25}, "stillness_tau_s"),
    ("heading", {"heading": 1.0, "variant": "proportional", "stillness_tau_s": -0.1}, "stillness_tau_s"),
    ("goto", {}, "waypoints"),
    ("goto", {"waypoints": []}, "waypoints"),
    ("goto", {"waypoints": [[1.0]]}, "waypoints[0]"),
    ("goto", {"waypoints": [[1.0, "a"]]}, "waypoints[0][1]"),
    ("goto", {"waypoints": [[1.0, 2.0]], "variant": "teleport"}, "variant"),
    ("manual", {"deadband": 1.5}, "deadband"),
    ("manual", {"beta": 0.1}, "beta"),
])
def test_errors_name_the_field(vehicle, law, params, field):
    with pytest.raises(LawParamError) as ei:
        validate_law_params(law, params, vehicle)
    assert ei.value.field == field
    assert isinstance(ei.value, ValueError)


def test_shipped_missions_validate(vehicle):
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "missions"
    n = n_real = 0
    for f in root.glob("*.toml"):
        doc = tomllib.loads(f.read_text())
        for ph in doc.get("phase", []):
            params = {k: v for k, v in ph.items() if k not in ("law", "until", "real")}
            make_law(ph["law"], params, vehicle)
            n += 1
            if "real" in ph:  # the real-fidelity set: the phase's parameters with [phase.real] laid over them
                make_law(ph["law"], {**params, **ph["real"]}, vehicle)
                n_real += 1
    assert n >= 5 and n_real >= 2


def test_stillness_filter_reaches_the_hybrid_law(vehicle):
    law = make_law("heading", {"heading": 1.0, "variant": "proportional", "stillness_tau_s": 0.25}, vehicle)
    assert law.stillness_tau_s == 0.25
    default = make_law("heading", {"heading": 1.0, "variant": "bang_bang"}, vehicle)
    assert default.stillness_tau_s == type(default).STILLNESS_TAU_S["bang_bang"]


def test_make_law_accepts_normalised_params(vehicle):
    q = validate_law_params("heading", {"heading": 1.0, "variant": "smooth"}, vehicle)
    q.pop("warnings")
    law = make_law("heading", q, vehicle)
    assert law.law_id == 5


def test_the_missions_doc_table_is_generated_from_the_specs():
    """docs/missions.md carries the table parameter_table_markdown() makes from LAWS (regenerate it with
    `python -m groundstation.control.registry` after changing a spec)."""
    from pathlib import Path

    from groundstation.control.registry import parameter_table_markdown

    doc = (Path(__file__).resolve().parents[2] / "docs" / "missions.md").read_text()
    assert parameter_table_markdown() in doc


def test_every_default_passes_its_own_check_and_every_law_builds_from_the_spec(vehicle):
    from groundstation.control.registry import LAWS
    from groundstation.control.spec import REQUIRED

    needed = {"heading": {"heading": 1.0}, "goto": {"waypoints": [[1.0, 0.0]]}, "constant_px": {"px": 1.0},
              "constant_pi": {"omega": 1.0}}
    built = 0
    for s in LAWS:
        for v in [None] + [v.name for v in s.variants]:
            for q in s.params_of(v):
                if q.default is not None and q.default is not REQUIRED:
                    assert q.check(q.default) == q.default, (s.name, q.name)
            given = dict(needed.get(s.name, {}), **({"variant": v} if v else {}))
            law = make_law(s.name, given, vehicle)
            assert law.law_id in s.link_ids
            built += 1
    assert built == len(LAWS) + 4              # the heading law once by default and once per variant


def test_idle_gives_no_force_and_takes_no_parameter(vehicle):
    """law "idle" (HOVER_LAW_NONE): zero force whatever the state, and any parameter is refused by name."""
    from groundstation.control.spec import LawId
    from groundstation.control.state import State

    law = make_law("idle", {}, vehicle)
    for s in (State(), State(omega=3.0, vx=0.5, vy=-0.2, theta=1.0)):
        out = law.step(0.02, s)
        assert (out.fx, out.fy, out.law_id, out.mode) == (0.0, 0.0, LawId.NONE, "idle")
    with pytest.raises(LawParamError) as e:
        validate_law_params("idle", {"k1": 1.0}, vehicle)
    assert e.value.field == "k1" and "takes none" in str(e.value)
