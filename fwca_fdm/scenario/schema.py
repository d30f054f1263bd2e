"""The scenario format's public names, kept here so code written against this module still imports.

The code lives in :mod:`~fwca_fdm.scenario.spec` (dataclasses), :mod:`~fwca_fdm.scenario.parse`
(validation) and :mod:`~fwca_fdm.scenario.files` (file I/O); import from those (issue 16: this
re-export goes once every branch imports them).
"""
from fwca_fdm.jsbsim.realism import REALISM_EFFECTS, REALISM_LEVELS
from fwca_fdm.scenario.files import (
    bundled_scenarios,
    load_scenario,
    resolve_scenario_path,
)
from fwca_fdm.scenario.parse import (
    ALTITUDE_BAND_RS,
    parse_scenario,
)
from fwca_fdm.scenario.spec import (
    CommsConfig,
    FdmConfig,
    GuidanceConfig,
    MpcConfig,
    Scenario,
    TurbulenceConfig,
    UavSpec,
    ValidationConfig,
)

__all__ = [
    "ALTITUDE_BAND_RS",
    "CommsConfig",
    "FdmConfig",
    "GuidanceConfig",
    "MpcConfig",
    "REALISM_EFFECTS",
    "REALISM_LEVELS",
    "Scenario",
    "TurbulenceConfig",
    "UavSpec",
    "ValidationConfig",
    "bundled_scenarios",
    "load_scenario",
    "parse_scenario",
    "resolve_scenario_path",
]
