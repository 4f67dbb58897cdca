"""filterpy's ``KalmanFilter`` class, without the cost of ``import filterpy`` (issue 16, start-up).

``import filterpy.kalman`` first runs filterpy's package ``__init__``, which imports every sub-package:
``filterpy.stats`` pulls in ``scipy.stats``, ``filterpy.common`` ``scipy.linalg``, ``discrete_bayes``
``scipy.ndimage`` — about 1.3 CPU s on this project's reference machine, more than the whole control loop of
a 20 s mission.  The class itself needs numpy, two helpers of ``filterpy/common/helpers.py`` and
``filterpy.stats.logpdf``, the last only for its log-likelihood properties, which the INS never reads.

So, when filterpy has not been imported already, :func:`kalman_filter_class` executes filterpy's own
installed ``kalman/kalman_filter.py`` and ``common/helpers.py`` (the files as shipped, nothing edited) as
private modules.  While that one file executes, ``filterpy``, ``filterpy.common`` and ``filterpy.stats``
are light stand-ins in ``sys.modules`` (the helpers, and a ``logpdf`` that imports the real
``filterpy.stats`` on its first call); afterwards ``sys.modules`` is exactly as before, so any later
``import filterpy`` anywhere gets the complete, real package.  If filterpy is already imported, or its
layout is not the one expected, the class comes from ``filterpy.kalman`` the ordinary way.
"""
from __future__ import annotations

import importlib.util
import os
import sys
import types

_STAND_INS = ("filterpy", "filterpy.common", "filterpy.stats")
_cached: type | None = None


def _exec_file(name: str, path: str) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _logpdf_on_demand(*args, **kwargs):
    """filterpy.stats.logpdf, imported (with scipy) when first needed."""
    from filterpy.stats import logpdf
    return logpdf(*args, **kwargs)


def _light_class() -> type:
    spec = importlib.util.find_spec("filterpy")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("filterpy is not installed")
    root = list(spec.submodule_search_locations)[0]
    helpers = _exec_file(__name__ + "._helpers", os.path.join(root, "common", "helpers.py"))
    package = types.ModuleType("filterpy")
    package.__path__ = []          # a package with no files of its own: nothing else resolves through it
    common = types.ModuleType("filterpy.common")
    common.pretty_str, common.reshape_z = helpers.pretty_str, helpers.reshape_z
    stats = types.ModuleType("filterpy.stats")
    stats.logpdf = _logpdf_on_demand
    saved = {name: sys.modules.get(name) for name in _STAND_INS}
    sys.modules.update({"filterpy": package, "filterpy.common": common, "filterpy.stats": stats})
    try:
        module = _exec_file(__name__ + "._kalman_filter", os.path.join(root, "kalman", "kalman_filter.py"))
    finally:
        for name, previous in saved.items():
            if previous is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = previous
    return module.KalmanFilter


def kalman_filter_class() -> type:
    """filterpy's KalmanFilter class (see the module docstring for how it is loaded)."""
    global _cached
    if _cached is None:
        if "filterpy" in sys.modules:
            from filterpy.kalman import KalmanFilter
            _cached = KalmanFilter
        else:
            try:
                _cached = _light_class()
            except (ImportError, OSError, AttributeError, SyntaxError):
                from filterpy.kalman import KalmanFilter
                _cached = KalmanFilter
    return _cached
