"""Pilot input (groundstation/pilot.py) into the real ManualLaw: MANUAL_CONTROL, RC override, console keys, an
evdev gamepad (a recorded event stream: this kernel has no /dev/uinput), and the law's timeout fallback."""
import os
import tomllib
from pathlib import Path

import pytest
from evdev import InputEvent, ecodes

from groundstation.control.registry import make_law
from groundstation.pilot import (HOLD_REFRESH_S, GamepadMapper, KeyboardStick, PilotInput, pump_events,
                                 rc_pulse_to_axis)
from links.clock import VirtualClock
from links.mavlink_dialect import dialect

ROOT = Path(__file__).resolve().parents[2]
VEHICLE = tomllib.loads((ROOT / "missions" / "vehicles" / "hoverdemon.toml").read_text())
MOD = dialect()
MAV = MOD.MAVLink(None, srcSystem=245, srcComponent=190)


@pytest.fixture
def rig():
    clock = VirtualClock()
    law = make_law("manual", {}, VEHICLE)
    pilot = PilotInput(clock, lambda: law, clock.now, vehicle_sysid=1)
    return clock, law, pilot


def test_manual_control_drives_the_references(rig):
    clock, law, pilot = rig
    assert pilot.on_mavlink(MAV.manual_control_encode(1, 1000, 0, 500, -500, 0))
    px, om = law.references(clock.now())
    assert px == pytest.approx(law.px_max) and om == pytest.approx(-law.omega_max * (0.5 - 0.05) / 0.95)
    # addressed to another vehicle: ignored
    assert not pilot.on_mavlink(MAV.manual_control_encode(7, 0, 0, 500, 0, 0))
    assert law.references(clock.now())[0] == pytest.approx(law.px_max)


def test_input_that_stops_falls_back_after_the_timeout(rig):
    clock, law, pilot = rig
    pilot.on_mavlink(MAV.manual_control_encode(1, 600, 0, 500, 0, 0))
    clock.run_until(law.timeout_s * 0.9)
    assert law.references(clock.now())[0] > 0
    clock.run_until(law.timeout_s * 1.1)
    assert law.references(clock.now()) == (0.0, 0.0)      # released: the law holds the heading


def test_rc_override_channels(rig):
    clock, law, pilot = rig
    assert rc_pulse_to_axis(1500) == 0 and rc_pulse_to_axis(2000) == 1000 and rc_pulse_to_axis(1000) == -1000
    assert rc_pulse_to_axis(2200) == 1000 and rc_pulse_to_axis(0) is None and rc_pulse_to_axis(65535) is None
    ch = [0] * 18
    ch[0], ch[2] = 1750, 2000            # steering half right, throttle full forward
    assert pilot.on_mavlink(MAV.rc_channels_override_encode(1, 0, *ch))
    assert law.axes == (1000.0, 0.0, 0.0, 500.0)
    # all released: no fresh sample, the law's timeout takes over
    assert not pilot.on_mavlink(MAV.rc_channels_override_encode(1, 0, *([0] * 18)))


def test_keys_are_held_until_centred(rig):
    clock, law, pilot = rig
    keys = KeyboardStick(pilot)
    for ch in "ww" "d":
        assert keys.key(ch)
    assert not keys.key("x")
    assert law.axes == (500.0, 0.0, 0.0, 250.0)
    clock.run_until(5 * law.timeout_s)     # held: re-applied every HOLD_REFRESH_S, never stale
    assert law.references(clock.now())[0] > 0
    assert pilot.samples >= int(5 * law.timeout_s / HOLD_REFRESH_S)
    keys.key(" ")
    n = pilot.samples
    clock.run_until(clock.now() + 1.0)
    assert pilot.samples == n and law.references(clock.now()) == (0.0, 0.0)


def _frame(t, **axes):
    out = [InputEvent(int(t), int((t % 1) * 1e6), ecodes.EV_ABS, getattr(ecodes, k), v) for k, v in axes.items()]
    return out + [InputEvent(int(t), int((t % 1) * 1e6), ecodes.EV_SYN, ecodes.SYN_REPORT, 0)]


def test_gamepad_recorded_stream(rig):
    clock, law, pilot = rig
    mapper = GamepadMapper({ecodes.ABS_Y: (-32768, 32767), ecodes.ABS_RX: (-32768, 32767)})
    events = (_frame(0.00, ABS_Y=-32768) + _frame(0.05, ABS_RX=32767)
              + [InputEvent(0, 60000, ecodes.EV_KEY, ecodes.BTN_SOUTH, 1)] + _frame(0.10, ABS_Y=0, ABS_RX=-16384))
    frames = []
    assert pump_events(events, mapper, frames.append) == 3
    assert frames[0][0] == pytest.approx(1000, abs=0.1) and frames[0][3] == 0
    assert frames[1][3] == pytest.approx(1000, abs=0.1)
    assert frames[2][0] == pytest.approx(0, abs=0.1) and frames[2][3] == pytest.approx(-500, abs=0.1)
    pilot.hold("gamepad", frames[0])
    clock.run_until(2.0)                     # a stick resting off-centre sends nothing: held
    assert law.references(clock.now())[0] == pytest.approx(law.px_max)
    pilot.release("gamepad")                 # unplugged
    clock.run_until(2.0 + 1.1 * law.timeout_s)
    assert law.references(clock.now()) == (0.0, 0.0)


@pytest.mark.skipif(not os.path.exists("/dev/uinput"), reason="no /dev/uinput on this kernel")
def test_gamepad_virtual_device(rig):
    import time

    from evdev import AbsInfo, UInput

    from groundstation.pilot import start_gamepad

    clock, law, pilot = rig
    caps = {ecodes.EV_ABS: [(ecodes.ABS_Y, AbsInfo(0, -32768, 32767, 0, 0, 0)),
                            (ecodes.ABS_RX, AbsInfo(0, -32768, 32767, 0, 0, 0))]}
    with UInput(caps, name="hover-test-pad") as ui:
        time.sleep(0.5)
        start_gamepad(ui.device.path, pilot, clock)
        ui.write(ecodes.EV_ABS, ecodes.ABS_Y, -32768)
        ui.syn()
        deadline = time.monotonic() + 5
        while pilot.samples == 0 and time.monotonic() < deadline:
            clock.run_until(clock.now() + 0.05)
            time.sleep(0.05)
    assert law.axes[0] == pytest.approx(1000, abs=0.1)


def test_no_manual_law_running_ignores_samples():
    clock = VirtualClock()
    pilot = PilotInput(clock, lambda: object(), clock.now)
    assert not pilot.on_mavlink(MAV.manual_control_encode(1, 100, 0, 0, 0, 0))
    assert pilot.ignored == 1
