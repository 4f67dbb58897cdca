"""Command authority with real processes on loopback (issue 12): ``hover-vehicle`` as its own process,
``hover-gs run`` as another, zenoh sessions between them, and a forger that is a third zenoh session
publishing on the vehicle's uplink key with pymavlink-built frames.

Signing per the MAVLink 2 signing spec (SHA-256 over key + frame, first 48 bits; 10 µs timestamps since
2015-01-01): the forger builds frames with pymavlink's own signing code and changes what a forger would."""
from __future__ import annotations

import json
import os
import re
import stat
import struct
import subprocess
import threading
import time

import pytest

from e2e_helpers import HOVER_VEHICLE, ZERO_VELOCITY, env, free_tcp_port, hover_gs, write_mission
from e2e_helpers import HOVER_GS
from links.mavlink_dialect import dialect
from links.signing import setup_signing, signing_timestamp_now

M = dialect()


def start_vehicle(tmp_path, url, *extra):
    log = open(tmp_path / "vehicle.log", "w")
    proc = subprocess.Popen(HOVER_VEHICLE + ["--hardware", "emulated", "--link", url, *extra], stdout=log,
                            stderr=subprocess.STDOUT, env=env(), cwd=tmp_path, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    return proc, log


def stop_vehicle(proc, log):
    if proc.poll() is None:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait(5)
    log.close()


def start_run(*args):
    return subprocess.Popen(HOVER_GS + [str(a) for a in args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env(), stdin=subprocess.DEVNULL)


class ZenohTap:
    """A third zenoh peer on the link: records the downlink and the uplink, and publishes on the uplink."""

    def __init__(self, port: int, sysid: int = 1) -> None:
        import zenoh

        cfg = zenoh.Config()
        cfg.insert_json5("mode", '"peer"')
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
        self.session = zenoh.open(cfg)
        self.down: list[bytes] = []
        self.up: list[bytes] = []
        self.lock = threading.Lock()
        self._subs = [self.session.declare_subscriber(f"hover/{sysid}/mavlink/down", self._rx(self.down)),
                      self.session.declare_subscriber(f"hover/{sysid}/mavlink/up", self._rx(self.up))]
        self.pub = self.session.declare_publisher(f"hover/{sysid}/mavlink/up")

    def _rx(self, store):
        def cb(sample):
            with self.lock:
                store.append(sample.payload.to_bytes())
        return cb

    def messages(self, which: str, key: bytes | None = None):
        mav = M.MAVLink(None, 250, 1)
        mav.robust_parsing = True
        if key is not None:
            setup_signing(mav, key, sign_outgoing=False)
        with self.lock:
            frames = list(self.down if which == "down" else self.up)
        out = []
        for f in frames:
            try:
                m = mav.decode(bytearray(f))
            except Exception:
                continue
            out.append((f, m))
        return out

    def close(self):
        for s in self._subs:
            s.undeclare()
        self.pub.undeclare()
        self.session.close()


def forged_command(key: bytes | None, session: int, seq: int, *, timestamp=None, link_id=0, junk=False):
    """A HOVER_ACTUATOR_CMD as 255/190 would send it: full left rudder, full reverse thrust."""
    mav = M.MAVLink(None, 255, 190)
    if key is not None:
        setup_signing(mav, key, link_id=link_id,
                      initial_timestamp=signing_timestamp_now() if timestamp is None else timestamp)
    frame = bytearray(mav.hover_actuator_cmd_encode(0, 1, 1, seq, 1000.0, -12000.0, 1, session).pack(mav))
    if junk:
        frame[-6:] = b"\x13\x37\x13\x37\x13\x37"
    return bytes(frame)


def with_link_id(frame: bytes, link_id: int) -> bytes:
    f = bytearray(frame)
    f[-13] = link_id
    return bytes(f)


@pytest.mark.timeout(240)
def test_forged_frames_leave_the_signed_session_in_control(tmp_path):
    key_path = tmp_path / "link.key"
    p = hover_gs("keygen", key_path)
    assert p.returncode == 0, p.stderr
    assert stat.S_IMODE(os.stat(key_path).st_mode) == 0o600
    key = bytes.fromhex(key_path.read_text().strip())
    wrong = bytes(32 * [7])
    port = free_tcp_port()
    url = f"zenoh:tcp/127.0.0.1:{port}"
    mission = write_mission(tmp_path, "signed", 7.0, [ZERO_VELOCITY], seed=2)
    proc, log = start_vehicle(tmp_path, url, "--signing-key", key_path)
    tap = ZenohTap(port)
    try:
        time.sleep(1.0)
        run = start_run("run", mission, "--link", url, "--signing-key", key_path, "--out", tmp_path / "out",
                        "--no-plots", "--quiet")
        t0 = time.monotonic()
        while time.monotonic() - t0 < 30:           # wait until the real GS flies (its session is granted)
            sess = [m for _, m in tap.messages("down", key) if m.get_type() == "HOVER_CONTROL_SESSION"
                    and m.holder_system == 255 and m.armed]
            if sess:
                break
            time.sleep(0.1)
        assert sess, "the signed ground station never got control"
        session = sess[-1].session_id
        real_up = [f for f, m in tap.messages("up", key) if m.get_type() == "HOVER_ACTUATOR_CMD"]
        assert real_up
        kinds = {
            "unsigned": lambda s: forged_command(None, session, s),
            "junk signature, timestamp near 2^48": lambda s: forged_command(key, session, s,
                                                                              timestamp=2**48 - 10, junk=True),
            "wrong key": lambda s: forged_command(wrong, session, s),
            "far-future timestamp, right key": lambda s: forged_command(key, session, s,
                                                                        timestamp=signing_timestamp_now() + 10**9),
            "replayed frame": lambda s: real_up[s % len(real_up)],
            "foreign link id": lambda s: with_link_id(real_up[s % len(real_up)], 77),
        }
        for k in range(300):                         # 3 s of forgery, all kinds interleaved, seq ahead
            for make in kinds.values():
                tap.pub.put(make((60000 + k) % 65536))
            time.sleep(0.01)
        out, err = run.communicate(timeout=90)
    finally:
        downs = tap.messages("down", key)
        tap.close()
        stop_vehicle(proc, log)
    vlog = (tmp_path / "vehicle.log").read_text()
    # 0, or 3 (degraded) when a loaded machine stalls the stream; never 4 (abandoned: control lost)
    assert run.returncode in (0, 3), (err, vlog)
    status = [m for _, m in downs if m.get_type() == "HOVER_ACTUATOR_STATUS"]
    # the forged full-left rudder with full reverse never reached the outputs
    bad = [(m.rudder_pulse_us, m.rpm_cmd) for m in status if m.rudder_pulse_us == 1000.0 and m.rpm_cmd == -12000.0]
    assert status and not bad, bad
    sessions = [m for _, m in downs if m.get_type() == "HOVER_CONTROL_SESSION"]
    granted = [m for m in sessions if m.holder_system == 255]
    assert granted and all(m.session_id == session for m in granted)       # one session throughout
    assert max(m.takeovers for m in sessions) == 0 and max(m.sessions for m in sessions) == 1
    met = json.loads((tmp_path / "out" / "metrics.json").read_text())
    texts = met["meta"]["vehicle_statustext"]
    assert not any("TAKEN OVER" in t or "refused to" in t for t in texts), texts
    assert met["meta"]["supervision"]["verdict"] != "abandoned"
    # the agent says at exit what it refused and why
    m = re.search(r"signing: refused (.*)", vlog)
    assert m, vlog
    refused = dict(kv.split("=") for kv in m.group(1).split())
    assert int(refused["unsigned"]) >= 290
    assert int(refused["bad_signature"]) >= 3 * 290      # junk, wrong key, foreign link id
    assert int(refused["far_future"]) >= 290 and int(refused["replay"]) >= 290


def test_a_world_readable_key_is_refused(tmp_path):
    key_path = tmp_path / "open.key"
    key_path.write_text("00" * 32 + "\n")
    os.chmod(key_path, 0o644)
    mission = write_mission(tmp_path, "m", 1.0, [ZERO_VELOCITY])
    p = hover_gs("sim", mission, "--signing-key", key_path, "--out", tmp_path / "out", "--no-plots")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "readable by others" in p.stderr
    assert not (tmp_path / "out").exists()
    p = hover_gs("keygen", key_path)
    assert p.returncode == 2 and "exists" in p.stderr


def test_signed_lockstep_sim_flies(tmp_path):
    key_path = tmp_path / "k.key"
    assert hover_gs("keygen", key_path).returncode == 0
    mission = write_mission(tmp_path, "m", 2.0, [ZERO_VELOCITY], seed=4)
    p = hover_gs("sim", mission, "--signing-key", key_path, "--out", tmp_path / "out", "--no-plots")
    assert p.returncode == 0, p.stderr
    met = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert "first command received" in met["meta"]["vehicle_statustext"]
    assert met["link"]["vehicle"]["bad_signature_refused"] == 0 and met["link"]["vehicle"]["unsigned_refused"] == 0


@pytest.mark.timeout(240)
def test_second_run_gets_control_and_a_concurrent_one_is_refused_unless_it_takes_over(tmp_path):
    port = free_tcp_port()
    url = f"zenoh:tcp/127.0.0.1:{port}"
    # the short mission names a shaper profile, which a run on a real link does not apply (nor claim)
    short = write_mission(tmp_path, "short", 2.0, [ZERO_VELOCITY], seed=3, extra='[link]\nprofile = "thesis-sim"')
    long_ = write_mission(tmp_path, "long", 40.0, [ZERO_VELOCITY], seed=3)
    proc, log = start_vehicle(tmp_path, url)
    tap = ZenohTap(port)
    try:
        first = hover_gs("run", short, "--link", url, "--out", tmp_path / "r1", "--no-plots", timeout=90)
        second = hover_gs("run", short, "--link", url, "--out", tmp_path / "r2", "--no-plots", timeout=90)
        flying = start_run("run", long_, "--link", url, "--out", tmp_path / "r3", "--no-plots", "--quiet")
        n_before = len(tap.messages("down"))
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:           # until the third run has armed the vehicle
            if any(m.get_type() == "HOVER_CONTROL_SESSION" and m.armed and m.sessions == 3
                   for _, m in tap.messages("down")[n_before:]):
                break
            time.sleep(0.1)
        refused = hover_gs("run", short, "--link", url, "--out", tmp_path / "r4", "--no-plots", timeout=90)
        taker = hover_gs("run", short, "--link", url, "--take-control", "--out", tmp_path / "r5", "--no-plots",
                         timeout=90)
        out3, err3 = flying.communicate(timeout=90)
    finally:
        tap.close()
        stop_vehicle(proc, log)
    vlog = (tmp_path / "vehicle.log").read_text()
    for p in (first, second, taker):
        assert p.returncode in (0, 3), (p.args[-4:], p.stderr, vlog)     # 3: degraded (loaded machine), still flown
    for d in ("r1", "r2", "r5"):
        met = json.loads((tmp_path / d / "metrics.json").read_text())
        c = met["meta"]["control"]
        assert c["granted_after_s"] < 1.0, (d, c)          # from the ground station ready to fly (link open)
        assert c["armed_after_s"] > c["granted_after_s"]   # armed after aligning from the sensors
        assert met["meta"]["alignment"]["source"] == "sensors" and met["meta"]["alignment"]["still"]
        assert "first command received" in met["meta"]["vehicle_statustext"]
        assert met["meta"]["realtime"] is True and met["meta"]["link_profile"] is None, (d, met["meta"])
    assert f"link {url}," in first.stdout and "thesis-sim" not in first.stdout, first.stdout
    # the concurrent run without --take-control: one line naming the holder, exit 1, no outputs left behind
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    assert "refused control" in refused.stderr and "held by 255/190 session" in refused.stderr
    assert "--take-control" in refused.stderr and not (tmp_path / "r4").exists()
    # the run that was taken over says so and does not exit 0
    assert flying.returncode != 0 and "taken over" in err3.lower(), err3
    t5 = json.loads((tmp_path / "r5" / "metrics.json").read_text())["meta"]["vehicle_statustext"]
    assert any("TAKEN OVER by 255/190" in t for t in t5)


@pytest.mark.timeout(240)
def test_run_aligns_from_the_sensors_and_refuses_a_start_far_from_initial(tmp_path):
    """The agent's emulated vehicle sits at the room's origin at rest; a mission whose [initial] says 2 m away
    is refused (exit 1, one line) unless --from-here; the INS then starts where the Cricket fixes put it."""
    port = free_tcp_port()
    url = f"zenoh:tcp/127.0.0.1:{port}"
    far = write_mission(tmp_path, "far", 1.5, [ZERO_VELOCITY], seed=3, initial={"x": 2.0, "y": 1.0})
    proc, log = start_vehicle(tmp_path, url)
    try:
        refused = hover_gs("run", far, "--link", url, "--out", tmp_path / "a", "--no-plots", timeout=90)
        here = hover_gs("run", far, "--link", url, "--from-here", "--out", tmp_path / "b", "--no-plots", timeout=90)
    finally:
        stop_vehicle(proc, log)
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    assert "--from-here" in refused.stderr and "from the mission's [initial]" in refused.stderr
    assert not (tmp_path / "a").exists()
    assert here.returncode in (0, 3), here.stderr
    met = json.loads((tmp_path / "b" / "metrics.json").read_text())
    al = met["meta"]["alignment"]
    assert al["source"] == "sensors" and al["still"]
    assert abs(al["x"]) < 0.05 and abs(al["y"]) < 0.05 and abs(al["theta"]) < 0.1    # the truth: origin, 0 rad
    assert al["scatter_m"] < 0.03 and min(al["fixes"].values()) >= 3
