"""Sweep definitions (missions/sweeps/*.toml): the shipped ones load into the grids of their studies; any TOML
document is a sweep or one line naming the file and field (hypothesis)."""
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from groundstation.sweep import grid as g
from groundstation.sweep.spec import load_spec

from sweep_helpers import REPO


def test_shipped_definitions_load_into_their_grids():
    dc = load_spec("delay_compensation")
    assert [a.name for a in dc.axes] == ["start", "gains", "delay_compensation"]
    assert dc.seeds == [1, 2, 3] and dc.figures == "delay_compensation"
    # k2 = 2.5 k1 on every gain but the pair
    assert sum(1 for s in dc.axes[1].settings if s["k2"] != 2.5 * s["k1"]) == 1
    assert dc.doc["link"]["profile"] == "f2m-f2m-22k" and dc.doc["duration"] == 40.0
    assert dc.axes[0].settings[2] == {f"initial.{k}": 0.0 for k in ("x", "y", "theta", "vx", "vy", "omega")}
    ad = load_spec(REPO / "missions" / "sweeps" / "allocation_direction.toml")
    shipped = sorted(p.stem for p in (REPO / "missions").glob("*.toml") if p.stem != "default")
    assert sorted(p.stem for p, _ in ad.missions) == shipped
    assert ad.axes[0].labels == ("hysteresis", "best")


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("body, where", [
    ('mission = "zero_velocity"\n[set]\nk9 = [1]', "k9"),
    ('mission = "zero_velocity"\n[set]\nk1 = 1', "set.k1"),
    ('mission = "zero_velocity"\n[set]\nk1 = []', "set.k1"),
    ('mission = "nope"', "mission"),
    ('mission = "zero_velocity"\nseeds = "3-1"', "seeds"),
    ('mission = "zero_velocity"\nseeds = [-1]', "seeds"),
    ('mission = "zero_velocity"\nfigures = "x"', "figures"),
    ('mission = "zero_velocity"\nbogus = 1', "bogus"),
    ('mission = "zero_velocity"\n[fixed]\nseed = 3', "seed"),
    ('mission = "zero_velocity"\n[set]\ng = [{k1 = 1}, {k2 = 2}]', "set.g[1]"),
    ('seeds = "1"', "mission"),
    ('mission = "zero_velocity"\n[set', "TOML"),
])
def test_bad_definitions_name_the_field(tmp_path, body, where):
    p = _write(tmp_path, body)
    with pytest.raises(g.GridError) as exc:
        load_spec(p)
    msg = str(exc.value)
    assert where in msg and "\n" not in msg and str(p) in msg, msg


VALUES = st.one_of(st.integers(-5, 50), st.floats(-10, 100, allow_nan=False), st.booleans(),
                   st.sampled_from(["f2m-f2m-22k", "none", "best", "x"]))
KEYS = st.sampled_from(["k1", "k2", "link_profile", "delay_compensation", "alloc_direction", "initial.vx",
                        "duration", "fidelity", "omega", "phase[0].k1", "seed", "nope"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sets=st.dictionaries(KEYS, st.lists(VALUES, min_size=0, max_size=3), max_size=3),
       seeds=st.one_of(st.none(), st.integers(-2, 5), st.text("0123456789-,", max_size=6)),
       junk=st.dictionaries(st.sampled_from(["name", "figures", "metrics", "fixed", "other"]),
                            st.one_of(st.integers(), st.text(max_size=5)), max_size=2))
def test_any_definition_loads_or_is_one_line(tmp_path, sets, seeds, junk):
    """Whatever the file holds: a sweep whose every grid point validates as a mission, or one GridError line."""
    from groundstation.sweep.run import prepared

    def lit(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v + '"'
        return repr(v)

    lines = ['mission = "zero_velocity"']
    if seeds is not None:
        lines.append(f"seeds = {lit(seeds)}")
    lines += [f"{k} = {lit(v)}" for k, v in junk.items()]
    lines.append("[set]")
    lines += [f'"{k}" = [{", ".join(lit(v) for v in vs)}]' for k, vs in sets.items()]
    p = _write(tmp_path, "\n".join(lines) + "\n")
    try:
        tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError:
        return
    try:
        sweep = load_spec(p)
        pts, tasks, _ = prepared(sweep)
    except g.GridError as exc:
        assert "\n" not in str(exc)
        return
    n = 1
    for a in sweep.axes:
        n *= len(a.labels)
    assert len(pts) == n and len(tasks) == n * len(sweep.seeds or [1])
