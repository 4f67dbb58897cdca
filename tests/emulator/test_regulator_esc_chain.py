"""The agent's RPM regulator on the emulated ESC: a forward set-point never becomes a reverse command.

The reversing ESC (thesis §4.2.1, the ESC block of §6.1.1) brakes 150 ms on reverse -> forward and resets the
brake on any reverse command latched meanwhile.  A PI integral wound up in reverse (here: a sagging battery,
the reason the thesis has the loop at all) used to turn small forward set-points into small reverse commands;
set-points alternating about that point (as the ground station's F_X servo sends them) then restarted the
brake at every flip and froze the integrator (the regulator's own brake window restarted too): no force for
over a second (measured once in a turn_fast run, seed 2, thesis-sim: 1.04 s, 30+ brakes).
"""
import pytest

from links.clock import VirtualClock
from vehicle_emulator.agent.config import load_config
from vehicle_emulator.agent.rpm_regulator import RpmRegulator
from vehicle_emulator.devices.emulated import make_emulated_world

DT = 0.020                      # the agent's control period (the ESC's 20 ms frame)
T_REVERSE = 6.0                 # s of reverse flight on the sagging battery before the switch
# forward set-points as the F_X servo sends them after a reversal (RPM): small ones (about 2,300) sit where a
# wound-up reverse integral outweighs the feedforward, large ones do not
FORWARD_SEQ = (2300.0, 2600.0, 2250.0, 2900.0, 6700.0, 3500.0)


def regulator():
    cfg = load_config(None)
    return RpmRegulator(kp=cfg.rpm.kp, ki=cfg.rpm.ki, cpr=cfg.actuators.encoder_cpr,
                        rpm_max=cfg.actuators.thrust_rpm_max, rpm_at_full_throttle=cfg.rpm.ff_rpm_at_full,
                        esc_brake_s=cfg.actuators.esc_brake_s, rpm_no_load=cfg.rpm.ff_rpm_no_load,
                        deadband=cfg.rpm.ff_deadband)


def fly(sag_per_min: float, seconds_forward: float = 2.0):
    """Reverse at -8000 RPM for T_REVERSE s, then FORWARD_SEQ repeated; returns what happened after the switch."""
    clock = VirtualClock()
    world = make_emulated_world(clock, {"seed": 0, "vehicle_overrides": {"motor": {
        "battery_sag_per_min": sag_per_min}}})
    reg = regulator()
    t, k = 0.0, 0
    out = {"throttles": [], "first_forward_s": None, "integral_at_switch": None}
    while t < T_REVERSE + seconds_forward - 1e-9:
        t += DT
        clock.run_until(t)
        if t < T_REVERSE - 1e-9:
            sp = -8000.0
        else:
            if out["integral_at_switch"] is None:
                out["integral_at_switch"] = reg._integral
                out["brakes_before"] = world.esc.brakes
            sp = FORWARD_SEQ[k % len(FORWARD_SEQ)]
            k += 1
            if out["first_forward_s"] is None and world.motor.rpm > 1000.0:
                out["first_forward_s"] = t - T_REVERSE
        reg.set_setpoint(sp)
        u = reg.step(world.encoder_count(), clock.now(), DT)
        world.esc.set_throttle(u)
        if sp > 0:
            out["throttles"].append(u)
    out["brakes"] = world.esc.brakes - out["brakes_before"]
    out["rpm"] = world.motor.rpm
    return out


def test_a_wound_up_reverse_integral_does_not_lock_the_fan_in_its_brake():
    r = fly(5.0)
    # the situation: the reverse integral is large enough to outweigh the small set-points' feedforward
    reg = regulator()
    assert reg.feedforward_for(FORWARD_SEQ[2]) + r["integral_at_switch"] < 0.0
    assert min(r["throttles"]) >= 0.0                    # never a reverse command for a forward set-point
    assert r["brakes"] == 1                              # one reversal, one 150 ms brake (thesis §6.1.1)
    # forward speed after the brake and the integral's unwinding (measured 0.36 s), not never
    assert r["first_forward_s"] is not None and r["first_forward_s"] < 0.5
    assert r["rpm"] > 1000.0


def test_without_sag_the_switch_costs_the_brake_and_the_motor_lag_only():
    r = fly(0.0)
    assert r["brakes"] == 1 and min(r["throttles"]) >= 0.0
    # the brake (150 ms) plus the ESC frame and one motor time constant's rise to 1000 RPM
    assert r["first_forward_s"] == pytest.approx(0.22, abs=0.041)


@pytest.mark.parametrize("sp, integral, measured", [(2300.0, -0.3, -600.0), (-2300.0, 0.3, 600.0),
                                                     (500.0, -1.0, 0.0), (-500.0, 1.0, 0.0)])
def test_the_throttle_keeps_the_set_points_direction(sp, integral, measured):
    reg = regulator()
    reg._integral, reg.measured_rpm = integral, measured
    reg.set_setpoint(sp)
    u = reg.output(1.0)
    assert u == 0.0                                      # held at zero, not the other way
    reg._integral = 0.0
    assert reg.output(1.1) * sp > 0.0                    # and the feedforward's direction once unwound
