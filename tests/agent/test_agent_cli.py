"""``hover-vehicle`` as a real subprocess over a real link, heard by pymavlink's mavutil; and its errors."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "vehicle_emulator.agent.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_hover_vehicle_over_udp_heard_by_mavutil():
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    mavutil.set_dialect("common")
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    proc = subprocess.Popen([sys.executable, "-m", "vehicle_emulator.agent.cli", "--hardware", "emulated",
                             "--link", f"udpout:127.0.0.1:{port}", "--sysid", "7", "--duration", "30"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=20)
        assert hb is not None, "no HEARTBEAT from hover-vehicle"
        assert hb.get_srcSystem() == 7 and hb.type == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
        imu = []
        t_end = time.monotonic() + 10
        while len(imu) < 250 and time.monotonic() < t_end:
            m = conn.recv_match(type="HIGHRES_IMU", blocking=True, timeout=1)
            if m is not None:
                imu.append(m)
        assert len(imu) >= 250
        # IMU stamps on the vehicle's clock advance by one 3DM-GX1 tick (6.5536 ms) per sample on average
        # (the first ones may come in a burst while the world catches up with the wall clock)
        late = imu[100:]
        mean_dt = (late[-1].time_usec - late[0].time_usec) / (len(late) - 1)
        assert mean_dt == pytest.approx(6553.6, rel=0.02)
        # at rest: no rotation to speak of, and the first message's stamp is the vehicle clock's (monotonic, s)
        assert all(abs(m.zgyro) < 0.2 for m in imu)
        # the vehicle answers a TIMESYNC probe over the same link
        conn.mav.timesync_send(0, 4242)
        ts = conn.recv_match(type="TIMESYNC", blocking=True, timeout=5)
        assert ts is not None and ts.ts1 == 4242 and ts.tc1 > 0
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=20)
        conn.close()
    assert proc.returncode == 0, err
    assert "Traceback" not in err


@pytest.mark.parametrize("args,code,needle", [
    (["--link", "udpout:127.0.0.1:99999"], 2, "port 99999"),      # a malformed URL: the user's mistake
    (["--link", "nonsense:x"], 2, "unknown scheme"),
    (["--config", "/nonexistent/agent.toml"], 2, "no such configuration file"),
    (["--sysid", "0"], 2, "sysid"),
    (["--hardware", "pi", "--truth-link", "udpout:127.0.0.1:1"], 2, "truth"),
])
def test_bad_input_is_one_line_no_traceback(args, code, needle):
    r = run_cli(*args)
    assert r.returncode == code
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("hover-vehicle: error:")


def test_bad_config_keys_and_missing_pi_devices(tmp_path):
    bad = tmp_path / "agent.toml"
    bad.write_text('sysid = 3\n[agent]\nfailsafe_timeout = 0.3\n')
    r = run_cli("--config", str(bad))
    assert r.returncode == 2 and "unknown key 'failsafe_timeout'" in r.stderr and "Traceback" not in r.stderr
    cfg = tmp_path / "pi.toml"
    cfg.write_text(f'hardware = "pi"\n[pi]\npin_factory = "mock"\nimu_port = "{tmp_path}/ttyNONE"\n')
    r = run_cli("--config", str(cfg), "--link", "udpout:127.0.0.1:14555", "--duration", "1")
    assert r.returncode == 1 and "IMU port" in r.stderr and "Traceback" not in r.stderr


def test_two_agents_share_one_zenoh_network():
    import threading

    from links.clock import WallClock
    from links.urls import open_endpoint
    from links.zenoh_transport import ZenohRouter

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    router = ZenohRouter(f"tcp/127.0.0.1:{port}")
    url = f"zenoh-client:tcp/127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "vehicle_emulator.agent.cli", "--link", url, "--sysid", str(n),
                               "--duration", "30"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for n in (1, 2)]
    clock = WallClock()
    got = {1: [], 2: []}
    eps = {}
    for n in (1, 2):
        eps[n] = open_endpoint(url, clock, role="gs", src_system=255, src_component=190, sysid=n)
        eps[n].on_message(lambda m, t, n=n: got[n].append(m))
    th = threading.Thread(target=clock.run_until, args=(float("inf"),), daemon=True)
    th.start()
    try:
        t_end = time.monotonic() + 30
        def ready():
            return all(sum(m.get_type() == "HEARTBEAT" for m in got[n]) >= 2 for n in (1, 2))
        while time.monotonic() < t_end and not ready():
            time.sleep(0.1)
        assert ready(), {n: len(v) for n, v in got.items()}
        # each ground-station endpoint hears only its vehicle (the zenoh keys carry the sysid)
        assert {m.get_srcSystem() for m in got[1]} == {1} and {m.get_srcSystem() for m in got[2]} == {2}
        assert sum(m.get_type() == "HIGHRES_IMU" for m in got[1]) > 50
        lister = getattr(eps[1].transport, "list_vehicles", None)
        if lister is not None:
            assert set(lister()) >= {1, 2}
    finally:
        for p in procs:
            p.terminate()
        errs = [p.communicate(timeout=20)[1] for p in procs]
        clock.call_soon_threadsafe(clock.stop)
        th.join(timeout=5)
        for ep in eps.values():
            ep.close()
        router.close()
    assert all(p.returncode == 0 for p in procs), errs


def test_strobe_pin_and_room_on_the_command_line(tmp_path):
    cfg = tmp_path / "agent.toml"
    cfg.write_text('[pi]\npin_factory = "mock"\n')
    r = run_cli("--config", str(cfg), "--link", "udpout:127.0.0.1:14557", "--strobe-pin", "23", "--duration", "1")
    assert r.returncode == 0 and "strobe on GPIO23" in r.stderr, r.stderr
    r = run_cli("--config", str(cfg), "--link", "udpout:127.0.0.1:14557", "--strobe-pin", "18", "--duration", "1")
    assert r.returncode == 2 and r.stderr.strip() == \
        "hover-vehicle: error: command line: pi.strobe_pin: GPIO18 is already pi.servo_pin"
    bad_room = tmp_path / "pi.toml"
    bad_room.write_text('hardware = "pi"\nroom = "no-such-room.toml"\n')
    r = run_cli("--config", str(bad_room), "--link", "udpout:127.0.0.1:14557", "--duration", "1")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "room: no room file 'no-such-room.toml'" in lines[0]
