"""The goto law's guards for real fidelity: the turn primitive settles on a low-passed Ω (the INS's Ω is noisy),
a move stops when the aim passes beside the craft, and the steering rate while moving is capped."""
import math
import random

import pytest

from groundstation.control.goto import GotoLaw, _SmoothTurn
from groundstation.control.registry import law_spec, make_law
from groundstation.control.state import State

_SMOOTH = {q.name: q.default for q in law_spec("heading").variant("smooth").params}


def test_smooth_turn_settles_under_ins_noise(params):
    """White Ω noise of σ = 0.04 rad/s (the INS's at rest) low-passed with τ = 0.25 s at 50 Hz has
    σ·√(a/(2 − a)), a = 0.02/0.25: 0.008 rad/s, far below the 0.05 rad/s threshold; the raw |Ω| is above it a
    fifth of the time (2Φ(−1.25) = 0.21), so an unfiltered test would rarely see 0.5 s of stillness."""
    a = 0.02 / _SmoothTurn.TAU_S
    assert 0.04 * math.sqrt(a / (2 - a)) == pytest.approx(0.00816, abs=1e-4)
    turn = _SmoothTurn(params, 1.0, math.radians(3.0), _SMOOTH)
    rng = random.Random(3)
    modes = []
    for i in range(200):
        turn.step(0.02 * i, State(theta=1.0, omega=rng.gauss(0.0, 0.04)))
        modes.append(turn.mode)
    assert modes[50:].count("stop") == 150          # settled after the filter's first second


def test_smooth_turn_is_not_still_while_turning(params):
    turn = _SmoothTurn(params, 1.0, math.radians(3.0), _SMOOTH)
    for i in range(100):                             # inside the tolerance but still turning at 0.1 rad/s
        turn.step(0.02 * i, State(theta=1.0, omega=0.1))
    assert turn.mode == "turn"


def _moving(vehicle, x, y, theta=0.0):
    law = make_law("goto", {"waypoints": [[1.0, 0.0]]}, vehicle)
    law._go("move", 0.0)
    law.aim, law.dir = (1.0, 0.0), 1.0
    out = law.step(0.02, State(x=x, y=y, theta=theta, vx=0.3))
    return law, out


def test_move_stops_when_the_aim_passes_beside(vehicle):
    law, _ = _moving(vehicle, 0.9, 0.5)              # aim at atan2(-0.5, 0.1) = -79 deg off the nose
    assert law.mode == "stop"
    law, _ = _moving(vehicle, 0.0, 0.05)             # 2.9 deg off, 1 m to go: keep moving
    assert law.mode == "move"


def test_steering_rate_is_capped(vehicle, params):
    # 1 m ahead, 50 deg to the left of the nose: the heading term asks k_steer * 50 deg = 1.31 rad/s, capped at
    # STEER_OMEGA_MAX; at rest law 2.24's F_Y = -4 (P_Y/m - d (Π - Π_h)/J) is then -4 d Ω_h
    b = math.radians(50.0)
    law = make_law("goto", {"waypoints": [[1.0, 0.0]]}, vehicle)
    law._go("move", 0.0)
    law.aim, law.dir = (math.cos(b), math.sin(b)), 1.0
    out = law.step(0.02, State())
    assert law.mode == "move"
    assert out.fy == pytest.approx(-4.0 * params.d * GotoLaw.STEER_OMEGA_MAX, rel=1e-9)


# -- issue 18: the goto settings of missions/waypoints_fast.toml ---------------------------------------------
def _at(law, mode, x, vx=0.0, t=0.02):
    if mode is not None:
        law._go(mode, 0.0)
    return law.step(t, State(x=x, vx=vx))


def test_pass_m_counts_a_waypoint_the_estimate_passed(vehicle):
    """A stop that slid 0.12 m past a waypoint (tolerance 0.1 m): without pass_m the law goes round again; with
    it, having passed within 0.05 m while braking, the waypoint is reached; never closer than 0.08 m, it is
    not (the stop ends at rest: V of eq. 2.14 below that of 0.02 m/s)."""
    wps = [[1.0, 0.0], [1.0, 1.0]]
    for pass_m, x_pass, reached in ((None, 0.95, False), (0.07, 0.95, True), (0.07, 0.92, False)):
        q = {"waypoints": wps} if pass_m is None else {"waypoints": wps, "pass_m": pass_m}
        law = make_law("goto", q, vehicle)
        _at(law, "stop", x_pass, vx=0.3)              # braking past the waypoint
        assert law.mode == "stop"
        _at(law, None, 1.12, t=0.04)                  # at rest 0.12 m beyond it
        assert (law.idx, law.mode) == ((1, "align") if reached else (0, "align"))
        assert [i for _, i in law.reached] == ([0] if reached else [])


def test_pass_m_does_not_apply_to_a_waypoint_with_a_heading(vehicle):
    law = make_law("goto", {"waypoints": [[1.0, 0.0, 1.0], [2.0, 0.0]], "pass_m": 0.07}, vehicle)
    law._passed(State(x=1.0))
    assert law.closest == math.inf


@pytest.mark.parametrize("approach_k, v", [(None, 0.4 * 0.3), (1.2, 0.36), (3.0, 0.4)])
def test_approach_k_sets_the_speed_near_the_aim(vehicle, approach_k, v):
    """0.3 m from the aim at rest: law 2.24's F_X = -k1 (P_X - m v)/m = K1_MOVE v with v = min(speed,
    approach_k x distance) (speed 0.4 m/s; approach_k 0.4 1/s by default)."""
    q = {"waypoints": [[1.0, 0.0]]}
    if approach_k is not None:
        q["approach_k"] = approach_k
    law = make_law("goto", q, vehicle)
    law._go("move", 0.0)
    law.aim, law.dir = (1.0, 0.0), 1.0
    out = law.step(0.02, State(x=0.7))
    assert law.mode == "move"
    assert out.fx == pytest.approx(GotoLaw.K1_MOVE * v, rel=1e-9)


# -- issue 18, third round: the alignment turn's end (align_omega, align_settle_s) ----------------------------
def _aligned(vehicle, q, omega, steps):
    """A goto law aligned on its aim (waypoint 1 m ahead, heading 0), turning at a constant ``omega`` (rad/s)
    for ``steps`` controller steps: the mode it is in after each."""
    law = make_law("goto", dict({"waypoints": [[1.0, 0.0], [1.0, 1.0]]}, **q), vehicle)
    modes = []
    for i in range(1, steps + 1):
        law.step(0.02 * i, State(omega=omega))
        modes.append(law.mode)
    return law, modes


def test_align_omega_ends_the_alignment_turn_on_a_slow_creep(vehicle):
    """Inside the tolerance and creeping at 0.1 rad/s (the smooth turn's creep in the dead zone): the default
    turn waits for |Ω| < 0.05 rad/s, with align_omega 0.2 the move starts once the low-passed Ω (τ 0.25 s,
    from 0.1 at the first step: it stays 0.1) has been inside the tolerance for SETTLE_S."""
    law, modes = _aligned(vehicle, {}, 0.1, 100)
    assert set(modes) == {"align"}
    law, modes = _aligned(vehicle, {"align_omega": 0.2}, 0.1, 100)
    first = modes.index("move")
    assert 0.02 * first == pytest.approx(GotoLaw.SETTLE_S, abs=0.021)   # SETTLE_S after the first step (± 1 step)
    assert law.sub is None                           # the move has no turn primitive


def test_align_settle_s_and_the_point_turn(vehicle):
    law, modes = _aligned(vehicle, {"align_omega": 0.2, "align_settle_s": 0.0}, 0.1, 3)
    assert modes[:2] == ["align", "move"]            # at the first step after the turn's first (stopped) step
    # the turn at a waypoint's heading keeps the default stillness threshold and settle time
    law = make_law("goto", {"waypoints": [[0.0, 0.0, 1.0]], "align_omega": 0.2, "align_settle_s": 0.0}, vehicle)
    law._go("point", 0.0)
    law.step(0.02, State())
    assert law.mode == "point" and law.sub.omega_still == _SmoothTurn.OMEGA_STILL
    assert law._settle_s == GotoLaw.SETTLE_S
