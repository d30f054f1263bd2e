"""Level-flight trim, the propeller spin-up before it, and arming the in-FDM autopilot."""
from __future__ import annotations

import math

from fwca_fdm.jsbsim import properties as P
from fwca_fdm.jsbsim.config import AircraftConfig, AircraftError, AutopilotGains
from fwca_fdm.jsbsim.frames import FT_M
from fwca_fdm.jsbsim.model_files import quiet


def trim_level(fdm, config: AircraftConfig, *, lat_deg: float, lon_deg: float, h_m: float,
               heading_rad: float, speed_mps: float) -> None:
    """Set level-flight ICs and run JSBSim's full trim; validate the result.

    Raises
    ------
    AircraftError
        Speed outside the config's range, trim failure, or implausible trim.
    """
    import jsbsim

    if not (math.isfinite(speed_mps) and speed_mps >= config.min_speed_mps):
        raise AircraftError(
            f"aircraft {config.name!r}: cannot trim at {speed_mps:.3g} m/s (minimum {config.min_speed_mps:.3g} m/s)"
        )
    fdm[P.IC_LAT_GEOD_DEG] = lat_deg
    fdm[P.IC_LONG_GC_DEG] = lon_deg
    fdm[P.IC_H_SL_FT] = h_m / FT_M
    fdm[P.IC_VT_FPS] = speed_mps / FT_M
    fdm[P.IC_PSI_TRUE_DEG] = math.degrees(heading_rad) % 360.0
    fdm[P.IC_GAMMA_DEG] = 0.0
    fdm[P.AP_ENABLE] = 0.0
    has_prop = fdm.get_property_manager().hasNode(P.PROP_RPM)
    with quiet():
        try:
            fdm.run_ic()
            fdm.get_propulsion().init_running(-1)
            if has_prop:
                _spin_up_propeller(fdm)
            fdm.do_trim(1)  # jsbsim.TrimMode.FULL
        except jsbsim.TrimFailureError:
            raise AircraftError(
                f"aircraft {config.name!r}: trim failed at {speed_mps:.3g} m/s, {h_m:.4g} m"
            ) from None
        except Exception as exc:
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise AircraftError(f"aircraft {config.name!r}: trim error at {speed_mps:.3g} m/s: {msg}") from None
    alpha_deg = math.degrees(fdm[P.AERO_ALPHA_RAD])
    thr = fdm[P.FCS_THROTTLE_CMD]
    if not (math.isfinite(alpha_deg) and -5.0 < alpha_deg < config.trim_alpha_max_deg):
        raise AircraftError(
            f"aircraft {config.name!r}: trim alpha {alpha_deg:.3g} deg at {speed_mps:.3g} m/s outside "
            f"(-5, {config.trim_alpha_max_deg:.3g}) deg"
        )
    if not (math.isfinite(thr) and 0.0 <= thr < 0.999):
        raise AircraftError(f"aircraft {config.name!r}: trim throttle {thr:.3g} at {speed_mps:.3g} m/s not in [0, 1)")


#: FDM steps of the propeller spin-up before trim, and the throttle it uses.
PROP_SPINUP_STEPS = 360
PROP_SPINUP_THROTTLE = 0.4


def _spin_up_propeller(fdm) -> None:
    """Bring a propeller near its running rpm, the aircraft held at its initial condition.

    JSBSim's trim searches the engine's steady state with a 0.5 s time step
    (FGPropulsion::GetSteadyState) starting from the propeller's current rpm;
    from 0 rpm an electric motor's torque P/omega is unbounded and the search
    diverges (JSBSIM_NOTES: "trim always failed").  Running the model while
    re-applying the initial condition after every step spins the propeller up
    at the FDM step and leaves the airframe where it was.
    """
    t0 = fdm.get_sim_time()
    fdm[P.FCS_THROTTLE_CMD] = PROP_SPINUP_THROTTLE
    for _ in range(PROP_SPINUP_STEPS):
        fdm.run()
        fdm.run_ic()
    # The spin-up is not flight time: the run starts at the same clock as an ideal one.
    fdm.set_sim_time(t0)


def apply_gains(fdm, gains: AutopilotGains) -> None:
    """Write every autopilot gain property."""
    for fname, prop in P.AP_GAIN_PROPS.items():
        fdm[prop] = float(getattr(gains, fname))


def arm_autopilot(fdm, *, altitude_ref_m: float, speed_ref_mps: float, psi_dot_cmd_rps: float = 0.0) -> None:
    """Latch the trim values into the autopilot and switch it on (after trim)."""
    fdm[P.AP_TRIM_THROTTLE] = fdm[P.FCS_THROTTLE_CMD]
    fdm[P.AP_TRIM_ELEVATOR] = fdm[P.FCS_ELEVATOR_CMD]
    fdm[P.AP_TRIM_AILERON] = fdm[P.FCS_AILERON_CMD]
    fdm[P.AP_TRIM_RUDDER] = fdm[P.FCS_RUDDER_CMD]
    fdm[P.AP_TRIM_THETA_RAD] = fdm[P.ATT_THETA_RAD]
    fdm[P.AP_ALTITUDE_REF_M] = altitude_ref_m
    fdm[P.AP_SPEED_REF_MPS] = speed_ref_mps
    fdm[P.AP_PSI_DOT_CMD_RPS] = psi_dot_cmd_rps
    fdm[P.AP_ENABLE] = 1.0
