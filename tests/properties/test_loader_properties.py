"""Property-based tests of every loader a user's file reaches (issue 13, item 6): for thousands of generated
inputs — raw bytes, text, deeply nested arrays and TOML documents made by random edits of real ones — each
loader gives a valid result or its module's one-line error, never another exception.  Each test counts what
it tried (``strategies.TRIED``; printed with ``-s``) and asserts the count."""
from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from strategies import TRIED, VALUES, dumps, edited, inputs

REPO = Path(__file__).resolve().parents[2]
MISSIONS = sorted((REPO / "missions").glob("*.toml"))
VEHICLE_FILE = REPO / "missions" / "vehicles" / "hoverdemon.toml"
EXAMPLES = int(os.environ.get("HOVER_PROPERTY_EXAMPLES", "800"))   # per property (< 20 s each, loaded)
PROP = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("props")


def _one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text and "\n" not in text, repr(text)
    assert "Traceback" not in text


def _report(name: str) -> None:
    kinds = {k.split(":", 1)[1]: n for k, n in TRIED.items() if k.startswith(name + ":")}
    print(f"\n{name}: {sum(kinds.values())} inputs tried: {dict(sorted(kinds.items()))}")


# -- groundstation.mission.load_mission ----------------------------------------------------------------------
MISSION_DOCS = [tomllib.loads(p.read_text()) for p in MISSIONS]


@PROP
@given(st.sampled_from(MISSION_DOCS).flatmap(inputs))
def _mission_property(folder, case):
    from groundstation.errors import UserError
    from groundstation.mission import load_mission

    kind, data = case
    path = folder / "m.toml"
    path.write_bytes(data)
    try:
        m = load_mission(path)
    except UserError as exc:           # MissionError is one
        _one_line(exc)
        TRIED[f"mission:{kind}:error"] += 1
        return
    TRIED[f"mission:{kind}:valid"] += 1
    assert Path(m.name).name == m.name and ".." not in m.name and "/" not in m.name
    assert 0 < m.duration <= 3600 and math.isfinite(m.duration)
    assert m.phases and all(math.isfinite(v) for v in m.initial.values())


def test_mission_loader_never_raises_anything_else(folder):
    _mission_property(folder)
    n = sum(v for k, v in TRIED.items() if k.startswith("mission:"))
    _report("mission")
    assert n >= EXAMPLES * 0.9
    assert TRIED["mission:toml:valid"] > 0 and TRIED["mission:toml:error"] > 0


# -- vehicle_emulator.world.vehicle_truth: the vehicle file and a mission's overrides ----------------------
VEHICLE_DOC = tomllib.loads(VEHICLE_FILE.read_text())


@settings(PROP, max_examples=3 * EXAMPLES // 4)   # each reads and checks a whole vehicle file
@given(inputs(VEHICLE_DOC), st.sampled_from([None, {}, {"body": {"mass_kg": 2.7}}]))
def _vehicle_file_property(folder, case, overrides):
    from vehicle_emulator.world.vehicle_truth import VehicleSpecError, load_vehicle_truth

    kind, data = case
    path = folder / "v.toml"
    path.write_bytes(data)
    try:
        truth = load_vehicle_truth(path, overrides)
    except VehicleSpecError as exc:
        _one_line(exc)
        TRIED[f"vehicle:{kind}:error"] += 1
        return
    TRIED[f"vehicle:{kind}:valid"] += 1
    assert truth.mass > 0 and truth.inertia > 0 and truth.lever_arm > 0


@settings(PROP, max_examples=EXAMPLES // 2)       # each reads the vehicle file and builds its truth
@given(edited({"body": dict(VEHICLE_DOC["body"]), "motor": dict(VEHICLE_DOC.get("motor", {}))}))
def _vehicle_override_property(folder, overrides):
    from vehicle_emulator.world.vehicle_truth import VehicleSpecError, load_vehicle_truth

    try:
        truth = load_vehicle_truth(VEHICLE_FILE, overrides)
    except VehicleSpecError as exc:
        _one_line(exc)
        TRIED["overrides:edited:error"] += 1
        return
    TRIED["overrides:edited:valid"] += 1
    assert truth.mass > 0 and truth.inertia > 0 and math.isfinite(truth.mass)


def test_vehicle_file_loader_never_raises_anything_else(folder):
    _vehicle_file_property(folder)
    _report("vehicle")
    assert sum(v for k, v in TRIED.items() if k.startswith("vehicle:")) >= 3 * EXAMPLES // 4 * 0.9
    assert TRIED["vehicle:toml:valid"] > 0 and TRIED["vehicle:toml:error"] > 0


def test_vehicle_overrides_never_raise_anything_else(folder):
    _vehicle_override_property(folder)
    _report("overrides")
    assert TRIED["overrides:edited:valid"] + TRIED["overrides:edited:error"] >= EXAMPLES // 2 * 0.9
    assert TRIED["overrides:edited:valid"] > 0 and TRIED["overrides:edited:error"] > 0


# -- vehicle_emulator.agent.config.load_config -----------------------------------------------------------------
def _agent_doc() -> dict:
    from vehicle_emulator.agent.config import AgentConfig

    def clean(v):   # TOML has no None
        return {k: clean(x) for k, x in v.items() if x is not None} if isinstance(v, dict) else v

    d = clean(dataclasses.asdict(AgentConfig()))
    return {k: v for k, v in d.items() if k not in ("room_dir", "signing_key", "signing_key_file", "uid")}


@PROP
@given(inputs(_agent_doc()))
def _agent_config_property(folder, case):
    from vehicle_emulator.agent.config import ConfigError, load_config

    kind, data = case
    path = folder / "agent.toml"
    path.write_bytes(data)
    try:
        cfg = load_config(path)
    except ConfigError as exc:
        _one_line(exc)
        TRIED[f"agent:{kind}:error"] += 1
        return
    TRIED[f"agent:{kind}:valid"] += 1
    assert 1 <= cfg.sysid <= 254


def test_agent_config_loader_never_raises_anything_else(folder):
    _agent_config_property(folder)
    _report("agent")
    assert sum(v for k, v in TRIED.items() if k.startswith("agent:")) >= EXAMPLES * 0.9
    assert TRIED["agent:toml:valid"] > 0 and TRIED["agent:toml:error"] > 0


# -- links.urls.parse_url -------------------------------------------------------------------------------------
_URL_TEXT = st.text(st.characters(exclude_categories=("Cs",)), max_size=40)
_PORTS = st.one_of(st.integers(-5, 70000), st.sampled_from([0, 1, 65535, 65536, 99999, 10 ** 30]),
                   st.text("0123456789+-_ x", max_size=8))
_HOSTS = st.sampled_from(["127.0.0.1", "0.0.0.0", "localhost", "[::1]", "", ":", "host name", "é.example"])
_QUERY = st.lists(st.tuples(st.sampled_from(["profile", "seed", "baud", "listen", "connect", "mode", "prefix",
                                             "scouting", "lowlatency", "bogus", ""]),
                            st.one_of(_URL_TEXT, st.sampled_from(["thesis-sim", "f2m-linksys", "-1", "1",
                                                                  "tcp/127.0.0.1:99999", "peer", "multicast"]))),
                  max_size=3).map(lambda kv: "&".join(f"{k}={v}" for k, v in kv))


@st.composite
def urls(draw):
    kind = draw(st.sampled_from(["text", "hostport", "zenoh", "serial", "rfcomm"]))
    if kind == "text":
        return kind, draw(_URL_TEXT)
    q = draw(_QUERY)
    q = f"?{q}" if q and draw(st.booleans()) else ""
    if kind == "hostport":
        scheme = draw(st.sampled_from(["udpin", "udp", "udpout", "tcp", "tcpin", "UDPOUT"]))
        return kind, f"{scheme}:{draw(_HOSTS)}:{draw(_PORTS)}{q}"
    if kind == "zenoh":
        scheme = draw(st.sampled_from(["zenoh", "zenoh-client", "zenoh-router"]))
        proto = draw(st.sampled_from(["tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "carrier"]))
        eps = ",".join(f"{proto}/{draw(_HOSTS)}:{draw(_PORTS)}" for _ in range(draw(st.integers(0, 2))))
        return kind, f"{scheme}:{eps}{q}"
    if kind == "serial":
        dev = draw(st.sampled_from(["/dev/ttyUSB0", "/dev/rfcomm0", "./x", "/", ""]))
        form = draw(st.sampled_from(["serial:{d}:{b}", "{d},{b}", "serial:{d}", "{d}"]))
        return kind, form.format(d=dev, b=draw(_PORTS)) + q
    addr = ":".join(draw(st.lists(st.text("0123456789ABCDEFabcdefxyz", min_size=1, max_size=2), min_size=1,
                                  max_size=7)))
    return kind, f"rfcomm:{addr}{q}"


@settings(PROP, max_examples=2 * EXAMPLES)     # the parser is cheap: twice the inputs
@given(urls())
def _url_property(case):
    from links.transport import LinkError
    from links.urls import parse_url

    kind, url = case
    try:
        spec = parse_url(url)
    except LinkError as exc:
        _one_line(exc) if "\n" not in url and "\r" not in url else None   # the URL is quoted in the line
        TRIED[f"url:{kind}:error"] += 1
        return
    TRIED[f"url:{kind}:valid"] += 1
    assert spec.kind in ("serial", "udp", "tcp", "zenoh", "rfcomm")
    if spec.port is not None:
        assert 0 <= spec.port <= 65535
    for e in spec.endpoints:
        port = e.rpartition(":")[2].split("#")[0]
        if port.isdigit() and e.split("/")[0] in ("tcp", "udp", "tls", "quic", "ws"):
            assert int(port) <= 65535


def test_url_parser_never_raises_anything_else():
    _url_property()
    _report("url")
    assert sum(v for k, v in TRIED.items() if k.startswith("url:")) >= 2 * EXAMPLES * 0.9
    assert TRIED["url:hostport:valid"] > 0 and TRIED["url:hostport:error"] > 0


# -- groundstation.mission [control.ins]: an estimator setting that loads is one the estimator can run ---------
from groundstation.ins.config import DEFAULTS as INS_DEFAULTS  # noqa: E402
def _ins_values():
    like_defaults = st.sampled_from([v for v in INS_DEFAULTS.values() if v is not None])
    numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-3, 10**6))
    return st.one_of(VALUES, like_defaults, numbers, st.lists(numbers, max_size=9),
                     st.lists(st.integers(-2, 4), max_size=3))


@settings(PROP, max_examples=EXAMPLES // 2)       # each builds an estimator and feeds it a second of data
@given(st.sampled_from(sorted(INS_DEFAULTS)), _ins_values(), st.sampled_from(["thesis", "range_ekf"]))
def _ins_setting_property(folder, key, value, kind):
    from groundstation.errors import UserError
    from groundstation.ins import make_estimator
    from groundstation.mission import load_mission

    doc = tomllib.loads((REPO / "missions" / "zero_velocity.toml").read_text())
    doc.setdefault("control", {}).update(estimator=kind, ins={key: value})
    path = folder / "ins.toml"
    try:
        path.write_text(dumps(doc))
    except (TypeError, ValueError):   # a value the test's writer cannot write
        return
    try:
        m = load_mission(path)
    except UserError as exc:
        _one_line(exc)
        assert "control.ins" in str(exc), str(exc)
        TRIED["ins:error"] += 1
        return
    TRIED["ins:valid"] += 1
    est = make_estimator(kind, m.vehicle, m.room, m.control["ins"], dict(m.initial))
    dt = 0.0065536
    for k in range(160):               # a second of samples at rest, a fix of each unit and ranges on the way
        est.on_imu(k * dt, (0.0, 0.0, -9.81), (0.0, 0.0, 0.001), (0.2, 0.0, 0.4))
        if k in (40, 41):
            est.on_cricket_fix(k - 40, k * dt, 0.1 * (k - 40), 0.0)
        if k == 80:
            est.on_cricket_ranges(0, k * dt, [1, 2, 3], [2.0, 2.1, 2.2])
        est.estimate()


def test_an_estimator_setting_that_loads_runs(folder):
    _ins_setting_property(folder)
    _report("ins")
    assert TRIED["ins:valid"] + TRIED["ins:error"] >= EXAMPLES // 2 * 0.8
    assert TRIED["ins:valid"] > 0 and TRIED["ins:error"] > 0
