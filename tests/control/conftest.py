import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VEHICLE_PATH = ROOT / "missions" / "vehicles" / "hoverdemon.toml"


@pytest.fixture(scope="session")
def vehicle():
    return tomllib.loads(VEHICLE_PATH.read_text())


@pytest.fixture(scope="session")
def params(vehicle):
    from groundstation.control.state import VehicleParams

    return VehicleParams.from_vehicle(vehicle)


TURN_FAST_DURATION_S = 16.3     # turn_fast's 1.5 s still phase + the slow link's 4.8 s + its 10 s hold window


@pytest.fixture(scope="session")
def fly_turn_fast():
    """``fly(runs, variants) -> figures``: missions/turn_fast.toml in lockstep through the sweep engine (the runs
    of benchmarks/bench_control.py, delay compensation on), each (link profile, seed) of ``runs`` once per
    ``variants`` entry (name -> extra sweep settings); figures (``control_goals``) keyed (profile, seed, name).
    ``fly.meets(fig, profile)``: the whole turn goal, within 1.5x on the slow link."""
    from groundstation.sweep.engine import study_figures
    from groundstation.sweep.figures import FAST_LINK, SLOW_LINK_FACTOR, TURN_GOAL

    def fly(runs, variants):
        base = {"fidelity": "real", "delay_compensation": True, "duration": TURN_FAST_DURATION_S}
        jobs = [((prof, seed, name), "turn_fast", {**base, "link_profile": prof, **extra}, seed)
                for prof, seed in runs for name, extra in variants.items()]
        return study_figures(jobs, "control_goals", 2)

    def meets(fig, prof):
        f = 1.0 if prof == FAST_LINK else SLOW_LINK_FACTOR
        return all(fig[k] <= v * f for k, v in TURN_GOAL.items())

    fly.meets = meets
    return fly
