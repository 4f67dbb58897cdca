"""Our fast heading law (variant "fast") and its pieces: the braking-curve rate reference, the torque-first cone
request, the error latch across ±180°, the registry entry, and the ideal twin of a 180° turn."""
import math

import pytest

from groundstation.control.heading import FastHeadingLaw, braking_rate_reference, cone_force
from groundstation.control.ideal import simulate_ideal
from groundstation.control.registry import LawParamError, make_law, validate_law_params
from groundstation.control.state import State


def test_braking_reference_is_linear_near_the_target_and_the_braking_curve_far_from_it():
    k, alpha = 2.5, 2.0
    e = 1e-6
    assert braking_rate_reference(e, k, alpha, 10.0) == pytest.approx(-k * e, rel=1e-5)
    assert braking_rate_reference(-e, k, alpha, 10.0) == pytest.approx(k * e, rel=1e-5)
    assert braking_rate_reference(0.0, k, alpha, 10.0) == 0.0
    # far from the target: sqrt(2 alpha |e|) - alpha/k to first order (the blend's offset)
    big = 2.0
    r = -braking_rate_reference(big, k, alpha, 10.0)
    assert r == pytest.approx(math.sqrt(2 * alpha * big + (alpha / k) ** 2) - alpha / k)
    assert abs(r - math.sqrt(2 * alpha * big)) < alpha / k
    # capped, odd, monotonic
    assert braking_rate_reference(3.0, k, alpha, 1.5) == -1.5
    xs = [i * 0.05 for i in range(1, 60)]
    vals = [-braking_rate_reference(x, k, alpha, 10.0) for x in xs]
    assert all(b > a for a, b in zip(vals, vals[1:]))


def test_braking_reference_stops_within_the_deceleration():
    """Following Ω = Ω_ref(θ) exactly needs |dΩ/dt| = |dΩ_ref/dθ · Ω| ≤ alpha (the curve is the braking
    parabola shifted inward): checked numerically along the curve."""
    k, alpha = 2.5, 2.0
    for i in range(1, 300):
        e = i * 0.01
        h = 1e-6
        w = braking_rate_reference(e, k, alpha, 10.0)
        dw = (braking_rate_reference(e + h, k, alpha, 10.0) - braking_rate_reference(e - h, k, alpha, 10.0)) / (2 * h)
        assert abs(dw * w) <= alpha * (1 + 1e-6)


def test_cone_force_keeps_the_lateral_force_and_serves_it_forward_when_reverse_cannot():
    cone = math.radians(23.0)
    fx, fy = cone_force(0.0, 0.6, cone, 0.3)           # lateral beyond reverse's reach: forward, on the edge
    assert fy == 0.6 and fx == pytest.approx(0.6 / math.tan(cone))
    fx, fy = cone_force(-1.0, 0.6, cone, 0.3)          # even when F_X asks reverse
    assert fx == pytest.approx(0.6 / math.tan(cone))
    fx, fy = cone_force(-0.05, 0.2, cone, 0.3)         # small: on the side of F_X
    assert fy == 0.2 and fx == pytest.approx(-0.2 / math.tan(cone))
    fx, fy = cone_force(1.0, 0.1, cone, 0.3)           # inside the cone: untouched
    assert (fx, fy) == (1.0, 0.1)
    # the current side is kept unless F_X is beyond the hysteresis on the other one
    fx, _ = cone_force(-0.05, 0.2, cone, 0.3, side=1.0, side_hysteresis_N=0.1)
    assert fx > 0
    fx, _ = cone_force(-0.15, 0.2, cone, 0.3, side=1.0, side_hysteresis_N=0.1)
    assert fx < 0


def test_error_is_latched_across_180_degrees(params):
    law = make_law("heading", {"heading": math.pi, "variant": "fast", "latch_deg": 30.0}, params)
    # start exactly opposite: the first error is +pi (wrap), and INS noise across the seam does not flip it
    f0 = law.force(State(theta=0.0))
    assert law._err == pytest.approx(math.pi)
    law.force(State(theta=-0.001))      # wrapped error would be -pi + ...: latched stays near +pi
    assert law._err == pytest.approx(math.pi - 0.001)
    law.force(State(theta=+0.001))      # the other side of the seam: continuous, beyond pi
    assert law._err == pytest.approx(math.pi + 0.001)
    fx1, fy1 = law.force(State(theta=+0.002))
    assert math.copysign(1, fy1) == math.copysign(1, f0[1])       # same turn direction throughout
    law.force(State(theta=math.radians(40.0)))                   # beyond pi + latch: re-wrapped
    assert abs(law._err) <= math.pi


def test_registry_fast_variant(vehicle):
    q = validate_law_params("heading", {"heading": 1.0, "variant": "fast"}, vehicle)
    assert q["k"] == 3.0 and q["alpha"] == 1.5 and q["omega"] == 3.0 and q["cone_deg"] == 23.0
    assert isinstance(make_law("heading", {"heading": 1.0, "variant": "fast"}, vehicle), FastHeadingLaw)
    with pytest.raises(LawParamError) as e:
        validate_law_params("heading", {"heading": 1.0, "variant": "fast", "cone_deg": 95.0}, vehicle)
    assert e.value.field == "cone_deg"
    with pytest.raises(LawParamError) as e:
        validate_law_params("heading", {"heading": 1.0, "variant": "smooth", "alpha": 2.0}, vehicle)
    assert e.value.field == "alpha"
    with pytest.raises(LawParamError) as e:
        validate_law_params("heading", {"heading": 1.0, "variant": "fast", "alpha": 0.0}, vehicle)
    assert e.value.field == "alpha"


def test_ideal_twin_turns_180_degrees_faster_than_the_smooth_law(vehicle):
    """Ideal model (eq. 2.11, forces as asked): the fast law turns 180° from rest within 1° sooner than the
    smooth law with its shipped parameters and ends there still."""
    def first_within(res, deg):
        err = [abs(math.degrees(math.remainder(th - math.pi, 2 * math.pi))) for th in res["theta"]]
        return next(t for t, e in zip(res["t"], err) if e <= deg), err[-1]

    fast = make_law("heading", {"heading": math.pi, "variant": "fast", "k": 2.5, "alpha": 2.0}, vehicle)
    smooth = make_law("heading", {"heading": math.pi, "variant": "smooth", "k": 1.0, "omega": 1.5}, vehicle)
    t_fast, e_fast = first_within(simulate_ideal(fast, State(), vehicle, 8.0), 1.0)
    t_smooth, e_smooth = first_within(simulate_ideal(smooth, State(), vehicle, 8.0), 1.0)
    assert t_fast < 0.75 * t_smooth
    assert e_fast < 0.05
    # the bound of the issue: 180 deg in no less than ~2.1 s with the actuators' angular acceleration
    assert t_fast > 2.0


def test_first_order_low_pass_is_the_exact_step_response():
    from groundstation.control.heading import FirstOrderLowPass

    tau, dt = 0.06, 0.02
    lp = FirstOrderLowPass(tau)
    assert lp.update(0.0, 0.0) == 0.0                 # the first call returns its input
    for i in range(1, 20):                             # a unit step from t = 0: 1 - exp(-t/tau)
        assert lp.update(i * dt, 1.0) == pytest.approx(1.0 - math.exp(-i * dt / tau), rel=1e-12)
    off = FirstOrderLowPass(0.0)
    assert [off.update(t, u) for t, u in ((0.0, 1.0), (0.02, -3.0))] == [1.0, -3.0]


def test_band_excess_and_hold_weight(params):
    from groundstation.control.heading import band_excess

    assert [band_excess(x, 0.1) for x in (-0.3, -0.1, 0.0, 0.05, 0.25)] == pytest.approx([-0.2, 0, 0, 0, 0.15])
    assert band_excess(0.2, 0.0) == 0.2
    law = make_law("heading", {"heading": 1.0, "variant": "fast", "hold_deg": 2.0}, params)
    w = [law.hold_weight(math.radians(d)) for d in (0.0, -2.0, 3.0, -4.0, 10.0)]
    assert w == pytest.approx([1.0, 1.0, 0.5, 0.0, 0.0])
    # the rate counts as the error does, against k * hold_deg (k 3, the default): 1.5x that -> 0.5, 2x -> 0
    r = 3.0 * math.radians(2.0)
    assert [law.hold_weight(0.0, om) for om in (0.5 * r, -1.5 * r, 2.0 * r)] == pytest.approx([1.0, 0.5, 0.0])
    assert law.hold_weight(math.radians(3.0), 0.5 * r) == pytest.approx(0.5)
    assert make_law("heading", {"heading": 1.0, "variant": "fast"}, params).hold_weight(3.0) == 1.0


def test_hold_settings_default_off(vehicle):
    """The hold's parameters are off by default: the fast law's force is the same with them given as off."""
    q = validate_law_params("heading", {"heading": 1.0, "variant": "fast"}, vehicle)
    assert q["omega_tau_s"] == 0.0 and q["vx_band"] == 0.0 and q["hold_deg"] == 0.0 and q.get("k_omega_hold") is None
    a = make_law("heading", {"heading": 1.0, "variant": "fast"}, vehicle)
    b = make_law("heading", {"heading": 1.0, "variant": "fast", "omega_tau_s": 0.0, "vx_band": 0.0,
                             "hold_deg": 0.0, "k_omega_hold": 6.0}, vehicle)
    for i, s in enumerate((State(theta=0.3, omega=0.2, vx=0.05), State(theta=0.9, omega=-0.4, vy=0.02))):
        assert a.step(0.02 * i, s).fx == b.step(0.02 * i, s).fx


def test_turn_fast_meets_the_turn_goal_on_tuning_seeds_and_the_rest_alignment_is_why(fly_turn_fast):
    """Lockstep through the sweep engine (the runs of benchmarks/bench_control.py): missions/turn_fast.toml on
    two tuning seeds, one per link (thesis-sim seed 12; f2m-f2m-22k with delay compensation, seed 15, goal
    1.5x), meets the whole turn goal; the same runs without the EKF's rest alignment (rest_s 0) have an
    estimate at least 1.5x worse over the hold."""
    runs = (("thesis-sim", 12), ("f2m-f2m-22k", 15))
    figs = fly_turn_fast(runs, {"shipped": {}, "no_rest": {"control.ins.rest_s": 0.0}})
    for prof, seed in runs:
        got = figs[(prof, seed, "shipped")]
        assert fly_turn_fast.meets(got, prof), (prof, seed, got)
        assert figs[(prof, seed, "no_rest")]["est_rms_deg"] >= 1.5 * got["est_rms_deg"]
