"""control/tables.py: the scalar look-ups give numpy's values bit for bit (the allocator's tables)."""
import math

import numpy as np
from hypothesis import given, strategies as st

from groundstation.control.tables import first_at_least, interp

finite = st.floats(-1e4, 1e4, allow_nan=False)


@given(st.lists(finite, min_size=2, max_size=30, unique=True), st.lists(finite, min_size=30, max_size=30),
       st.lists(finite | st.just(math.nan), min_size=1, max_size=20))
def test_interp_is_numpys_bit_for_bit(xs, ys, queries):
    xs = sorted(xs)
    ys = ys[:len(xs)]
    queries = queries + xs[:3] + [xs[-1], xs[0] - 1.0, xs[-1] + 1.0]
    for q in queries:
        want = float(np.interp(q, np.array(xs), np.array(ys)))
        got = interp(q, xs, ys)
        assert (math.isnan(want) and math.isnan(got)) or got == want, (q, got, want)


@given(st.lists(finite, min_size=0, max_size=40), finite)
def test_first_at_least_is_searchsorted_left(c, v):
    c = sorted(c)
    assert first_at_least(len(c), c.__getitem__, v) == int(np.searchsorted(np.array(c, float), v))


@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.sampled_from([1.0, -1.0]), st.sampled_from(["clip", "project"]),
       st.floats(-13000.0, 13000.0), st.floats(900.0, 2100.0))
def test_the_allocators_scalar_tables_give_the_array_paths_bits(fx, fy, sign, mode, rpm, pulse):
    """The shipped tables through the scalar look-ups and through numpy's arrays: the same LUT and RLUT."""
    fast, slow = _allocators()
    assert fast.lut(fx, fy, sign, angle_mode=mode) == slow.lut(fx, fy, sign, angle_mode=mode)
    assert fast.applied_force(pulse, rpm) == slow.applied_force(pulse, rpm)
    assert fast.rpm_for(fx * 10.0, fy) == slow.rpm_for(fx * 10.0, fy)


_ALLOC = []


def _allocators():
    if not _ALLOC:
        from groundstation.control.allocation import Allocator
        from groundstation.mission import find_mission, load_mission

        m = load_mission(find_mission("default"))
        fast = Allocator.from_vehicle(m.vehicle, m.vehicle_path)
        slow = Allocator.from_vehicle(m.vehicle, m.vehicle_path)
        assert fast._scalar_rows and fast._monotone_rows and fast._scalar_pulse and fast._scalar_rudder
        slow._scalar_rows = slow._monotone_rows = slow._scalar_pulse = slow._scalar_rudder = False
        _ALLOC.extend([fast, slow])
    return _ALLOC
