"""filterpy's KalmanFilter loaded without filterpy's package import (groundstation/ins/kalman_filter_class.py).

Each check runs in a fresh interpreter, since what is asserted is what a process has imported."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

_PROBE = r"""
import json, sys
import numpy as np
from groundstation.ins import make_estimator
from groundstation.ins.kalman_filter_class import kalman_filter_class
est = make_estimator("thesis", {}, None, initial={"x": 0.0, "y": 0.0, "theta": 0.0})
light = kalman_filter_class()
after_build = sorted(m for m in ("scipy", "scipy.stats", "filterpy", "filterpy.stats") if m in sys.modules)
rng = np.random.default_rng(7)
def run(cls):
    kf = cls(dim_x=3, dim_z=2)
    kf.x = np.array([0.1, -0.2, 0.3]); kf.P = np.diag([1.0, 2.0, 0.5])
    kf.F = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]]); kf.Q = np.eye(3) * 1e-3
    kf.H = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]); kf.R = np.diag([0.04, 0.09])
    out = []
    for z in zs:
        kf.predict(); kf.update(z)
        out.append(kf.x.tolist() + kf.P.ravel().tolist())
    return out
zs = [rng.normal(size=2) for _ in range(50)]
ours = run(light)
import filterpy.kalman, filterpy.stats
real = run(filterpy.kalman.KalmanFilter)
print(json.dumps({"after_build": after_build, "ours": ours, "real": real,
                  "light_module": light.__module__, "real_module": filterpy.kalman.KalmanFilter.__module__,
                  "stats_is_real": hasattr(filterpy.stats, "multivariate_gaussian")}))
"""


def test_the_thesis_filters_start_without_scipy_and_compute_what_filterpy_computes():
    r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["after_build"] == [], "building the thesis INS imported " + ", ".join(out["after_build"])
    assert out["light_module"] != out["real_module"]
    # the same file's class, so the same numbers to the last bit; the real package still imports in full after
    assert np.array_equal(np.array(out["ours"]), np.array(out["real"]))
    assert out["stats_is_real"]


def test_an_already_imported_filterpy_is_used_as_it_is():
    probe = ("import filterpy.kalman\n"
             "from groundstation.ins.kalman_filter_class import kalman_filter_class\n"
             "print(kalman_filter_class() is filterpy.kalman.KalmanFilter)")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "True"
