"""Find the embedded emulated vehicle through its entry point, never by importing ``vehicle_emulator``
(docs/design.md: the two packages meet only through MAVLink and data files)."""
from __future__ import annotations

import functools
from importlib.metadata import entry_points

from ..errors import UserError

GROUP = "hovercraft_gs.embedded_vehicle"


@functools.cache
def load_embedded_vehicle(name: str = "emulated"):
    """The ``start_embedded_vehicle(clock, transport, spec)`` callable registered under ``name`` (looked up
    once per process: scanning the installed distributions' entry points costs tens of milliseconds)."""
    for ep in entry_points(group=GROUP):
        if ep.name == name:
            return ep.load()
    raise UserError(
        f"no embedded vehicle '{name}' is installed (entry point group {GROUP}); "
        "install the project with `python -m pip install -e .`",
        exit_code=1,
    )
