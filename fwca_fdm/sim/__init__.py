"""One simulator interface, two backends (kinematic eq. 1, JSBSim 6-DOF), behind a registry."""
from fwca_fdm.sim.base import Backend, FlightState, Simulator, StepLog
from fwca_fdm.sim.registry import MODEL_TABLE, MODELS, make_backend, run_scenario

__all__ = ["Backend", "FlightState", "MODEL_TABLE", "MODELS", "Simulator", "StepLog", "make_backend",
           "run_scenario"]
