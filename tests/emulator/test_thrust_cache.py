"""The world's thrust (actuators/thrust.ThrustOfRudder, the rudder's part kept for the last angle) against
:func:`thrust_force` of eq. 4.3/4.4 and Fig. 4.5: the same floats for any sequence of RPMs and angles, the
angle repeated or not."""
from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings, strategies as st

from vehicle_emulator.world.actuators.thrust import ThrustOfRudder, thrust_force
from vehicle_emulator.world.vehicle_truth import load_vehicle_truth

TRUTH = load_vehicle_truth(str(Path(__file__).resolve().parents[2] / "missions" / "vehicles" / "hoverdemon.toml"))
rpm = st.one_of(st.just(0.0), st.floats(-20000.0, 20000.0))
angle = st.floats(-0.7, 0.7)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(rpm, angle, st.booleans()), min_size=1, max_size=30))
def test_thrust_of_rudder_is_thrust_force_bit_for_bit(steps):
    f = ThrustOfRudder(TRUTH)
    last = 0.0
    for r, a, repeat in steps:
        phi = last if repeat else a        # the servo at rest: the same angle again
        assert f(r, phi) == thrust_force(r, phi, TRUTH)
        last = phi


def test_reverse_thrust_is_weaker_and_opposite():
    """Eq. 4.4: reverse thrust at the same |RPM| and a centred rudder is forward thrust times the ratio < 1."""
    f = ThrustOfRudder(TRUTH)
    fwd = f(8000.0, 0.0)
    rev = f(-8000.0, 0.0)
    assert fwd[0] > 0.0 > rev[0]
    assert 0.0 < -rev[0] / fwd[0] < 1.0
