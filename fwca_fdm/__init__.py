"""fwca-fdm: kinematic vs JSBSim evaluation of an emergency collision-avoidance law."""
__version__ = "0.1.0"
