"""Control: the laws of thesis ch. 2, hybrid heading and waypoint laws, pilot in the loop, force allocation
with the calibration tables of §4.3, the ideal model (eq. 2.11) and delay compensation.  See docs/control.md."""
from .state import ControlOutput, State, VehicleParams, wrap_pi  # noqa: F401

