"""The model registry: one list of model names, one place that builds a backend.

Backends import :mod:`fwca_fdm.sim.base`; nothing in ``base`` imports a backend,
so arrows point one way (registry -> backends -> base).
"""
from __future__ import annotations

from fwca_fdm.errors import InputError
from fwca_fdm.law.interface import Law
from fwca_fdm.scenario import bounds as B
from fwca_fdm.scenario.spec import Scenario
from fwca_fdm.sim.base import Backend, Simulator
from fwca_fdm.sim.flown import flown_params
from fwca_fdm.sim.jsbsim_backend import FdmBackend
from fwca_fdm.sim.kinematic import KinematicBackend
from fwca_fdm.sim.result import RunResult

#: every model name the harness knows, in report order
MODELS: tuple = ("kinematic", "fdm")


def make_backend(model: str, scenario: Scenario, variant: Law) -> Backend:
    """Backend by model name (one of :data:`MODELS`)."""
    params = flown_params(scenario, variant)
    # the parse may have left the stored-log and FDM bounds to the run (a dense-path scenario);
    # this path keeps every sample, so check them before anything is built
    B.check_work(duration_s=scenario.duration_s, control_period_s=params.control_period_s,
                 n_uav=scenario.n, fdm_rate_hz=scenario.fdm.rate_hz, stored_log=True, fdm=model == "fdm")
    if model == "kinematic":
        return KinematicBackend(scenario.positions_m(), scenario.headings_rad(), scenario.speeds_mps())
    if model == "fdm":
        return FdmBackend(scenario, params)
    raise InputError(f"unknown model {model!r} (known: {', '.join(MODELS)})", key="model")


def run_scenario(scenario: Scenario, model: str, variant: Law, *, progress=None,
                 log_rate_hz: float = 100.0) -> RunResult:
    """Build the backend, fly the scenario, return the result."""
    backend = make_backend(model, scenario, variant)
    try:
        return Simulator(scenario, backend, variant, log_rate_hz=log_rate_hz).run(progress)
    finally:
        close = getattr(backend, "close", None)
        if close is not None:
            close()
