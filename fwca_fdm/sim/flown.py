"""The law parameters a variant flies with on a scenario's aircraft."""
from __future__ import annotations

from fwca_fdm.errors import InputError
from fwca_fdm.law.interface import Law
from fwca_fdm.law.params import LawParams
from fwca_fdm.scenario.spec import Scenario


def scenario_heading_lag_s(scenario: Scenario) -> float:
    """Largest measured heading-rate lag among the scenario's aircraft, s.

    One R_c^i serves every UAV, so it is sized for the slowest aircraft. The
    same number is used in every model: the law does not know which model it
    flies in.

    Raises
    ------
    InputError
        The JSBSim backend is missing (the lag is measured on the aircraft model).
    """
    try:
        from fwca_fdm.jsbsim.lag import measured_heading_lag_s  # needs the jsbsim wheel
    except ImportError:
        raise InputError("this variant sizes R_c from the aircraft's measured heading-rate lag, which needs "
                         "the JSBSim backend", key="variant") from None
    names = sorted({u.aircraft or scenario.fdm.aircraft for u in scenario.uavs})
    try:
        return max(measured_heading_lag_s(n) for n in names)
    except Exception as exc:  # noqa: BLE001 - an aircraft that will not load is bad input here
        raise InputError(f"cannot measure the heading-rate lag: {exc}", key="fdm.aircraft",
                         file=scenario.source or None) from None


def flown_params(scenario: Scenario, law: Law) -> LawParams:
    """``law.effective_params`` of the scenario, with the aircraft's lag when the law needs it.

    The lag is measured only for a law that needs it (it costs a JSBSim run the first time per aircraft).
    """
    lag = scenario_heading_lag_s(scenario) if law.needs_heading_lag else None
    return law.effective_params(scenario.params, heading_lag_s=lag)
