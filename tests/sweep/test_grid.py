"""The sweep grid: --seeds and --set parsing (hypothesis: every text gets a value or a one-line GridError), the
cartesian product, and what a parameter name sets in a mission document."""
import math

import pytest
from hypothesis import example, given, settings, strategies as st

from groundstation.sweep import grid as g

SEEDS = st.lists(st.integers(0, 10_000), unique=True, max_size=40)


@given(SEEDS)
def test_seeds_round_trip(seeds):
    assert g.parse_seeds(g.format_seeds(seeds)) == seeds if seeds else True


def test_seed_ranges_by_hand():
    assert g.parse_seeds("1-10") == list(range(1, 11))
    assert g.parse_seeds("1-3,7, 9") == [1, 2, 3, 7, 9]
    assert g.format_seeds([1, 2, 3, 7, 9, 10]) == "1-3,7,9-10"
    for bad in ("", "3-1", "-1", "1,1", "1-3,2", "a", "1.5", "1-"):
        with pytest.raises(g.GridError):
            g.parse_seeds(bad)


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=40))
@example("0\n0=")                  # a name with a newline: once quoted as is, a two-line error
def test_any_text_is_a_grid_error_or_an_axis(text):
    for f in (g.parse_seeds, g.parse_set):
        try:
            f(text)
        except g.GridError as exc:
            assert "\n" not in str(exc)


SCALARS = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=False, allow_infinity=False, width=32),
                    st.booleans(), st.sampled_from(["smooth", "f2m-f2m-22k", "bang_bang"]))


@given(st.lists(SCALARS, min_size=1, max_size=6, unique_by=lambda v: (type(v), repr(v))))
def test_set_values_round_trip(values):
    def lit(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(v)
        return str(v)

    distinct = []
    for v in values:       # 1 and 1.0 are one value to the grid's duplicate check only if the types match
        if not any(v == d and type(v) is type(d) for d in distinct):
            distinct.append(v)
    axis = g.parse_set("k1=" + ",".join(lit(v) for v in distinct))
    assert axis.name == "k1"
    got = list(axis.labels)
    assert len(got) == len(distinct)
    for a, b in zip(got, distinct):
        assert type(a) is type(b) and (a == b or (isinstance(a, float) and math.isclose(a, b)))


def test_commas_inside_brackets_do_not_split():
    axis = g.parse_set('waypoints=[[0,0],[1,1]],[[2,2]],"a,b"')
    assert axis.labels == ([[0, 0], [1, 1]], [[2, 2]], "a,b")


@given(st.lists(st.integers(1, 4), min_size=0, max_size=4))
def test_points_are_the_cartesian_product(sizes):
    axes = [g.make_axis(f"a{i}", list(range(n)), "t") for i, n in enumerate(sizes)]
    pts = g.points(axes)
    assert len(pts) == math.prod(sizes)
    assert len({tuple(p.labels.items()) for p in pts}) == len(pts)
    assert [p.index for p in pts] == list(range(len(pts)))


def _doc():
    """A two-phase mission document (law 2.16, then the smooth heading law with a [phase.real] table)."""
    start = dict.fromkeys(("x", "y", "theta", "vx", "vy", "omega"), 0.0)
    return {"name": "m", "duration": 5.0, "initial": start,
            "phase": [{"law": "zero_velocity", "k1": 1.0, "until": 2.0},
                      {"law": "heading", "variant": "smooth", "heading": 1.0, "k1": 6.0, "until": "end",
                       "real": {"k1": 3.0}}]}


def test_names_and_what_they_set():
    doc = _doc()
    assert g.targets("k1", doc) == [("phase", 0, "k1"), ("phase", 1, "k1"), ("phase", 1, "real", "k1")]
    assert g.targets("heading", doc) == [("phase", 1, "heading")]
    assert g.targets("phase[0].k2", doc) == [("phase", 0, "k2")]
    assert g.targets("link_profile", doc) == [("link", "profile")]
    assert g.targets("alloc_direction", doc) == [("control", "allocation_direction")]
    assert g.targets("vehicle.motor.tau_s", doc) == [("vehicle", "motor", "tau_s")]
    new = g.apply(doc, {"k1": 2.0, "delay_compensation": "on", "initial.vx": 0.3})
    assert [p["k1"] for p in new["phase"]] == [2.0, 2.0] and new["phase"][1]["real"]["k1"] == 2.0
    assert new["control"]["delay_compensation"] is True and new["initial"]["vx"] == 0.3
    assert doc["phase"][0]["k1"] == 1.0 and "control" not in doc          # the original is untouched
    for bad in ("k9", "initial", "phase[2].k1", "nosuch.key"):
        with pytest.raises(g.GridError):
            g.targets(bad, doc)


def test_the_paths_the_help_and_docs_give_as_examples_are_accepted_by_a_shipped_mission():
    """`hover-gs sweep --help` and docs/sweeps.md name example paths; each must validate on the default mission
    with a value of its own kind (the help named vehicle.motor.tau_s, a key the vehicle does not have), and the
    value must reach the loaded mission."""
    import re
    from pathlib import Path

    from groundstation.mission import find_mission, read_mission_doc

    src = (Path(g.__file__).resolve().parents[1] / "commands" / "sweep.py").read_text()
    docs = (Path(g.__file__).resolve().parents[2] / "docs" / "sweeps.md").read_text()
    named = set(re.findall(r"a path \(([^)]*)\)", src)[0].replace(" ", "").split(","))
    named |= set(re.findall(r"`((?:initial|vehicle)\.[a-z_.]+)`", docs))
    assert {"initial.vx", "vehicle.motor.time_constant_s"} <= named
    path = find_mission("default")
    doc = read_mission_doc(path)
    for name in sorted(named):
        axis = g.make_axis(name, [0.123], "--set")
        _, _, loaded = g.validated_tasks([(path, doc)], [axis], [1])
        m = loaded[0]
        section, *keys = name.split(".")
        got = m.initial if section == "initial" else m.vehicle_overrides
        for k in keys:
            got = got[k]
        assert got == 0.123, name
