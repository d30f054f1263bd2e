"""One simulator interface, two backends (kinematic eq. 1, JSBSim 6-DOF)."""
from .base import Backend, FlightState, Simulator, StepLog, make_backend, run_scenario

__all__ = ["Backend", "FlightState", "Simulator", "StepLog", "make_backend", "run_scenario"]
