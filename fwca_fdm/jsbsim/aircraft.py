"""One JSBSim 6-DOF aircraft flown by the in-FDM heading-rate autopilot.

The autopilot is the JSBSim ``<system>`` ``fwca_autopilot`` (see
``aircraft/fwca_uav/Systems/fwca_autopilot.xml``); Python only writes the
three references once per control period and reads a handful of cached
property nodes, so the per-step hot loop is ``FGFDMExec.run`` alone. The configuration
(:mod:`~fwca_fdm.jsbsim.config`), the model folders (:mod:`~fwca_fdm.jsbsim.model_files`)
and the trim (:mod:`~fwca_fdm.jsbsim.trim`) live in their own modules.

Frames and units: SI throughout; north/east/down about one shared WGS84
tangent plane (:class:`~fwca_fdm.jsbsim.frames.GeodeticFrame`); heading ``psi`` clockwise from north,
equal to JSBSim ``attitude/psi-rad`` (which is relative to local north at
the aircraft; over a few km the difference to grid north is < 0.05 deg).
"""
from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from fwca_fdm.jsbsim import properties as P
from fwca_fdm.jsbsim.config import AircraftConfig, AircraftError, AircraftState, Turbulence, TurbulenceKind
from fwca_fdm.jsbsim.frames import FT_M, GeodeticFrame
from fwca_fdm.jsbsim.model_files import new_fdm_with_realism
from fwca_fdm.jsbsim.realism import IDEAL, Realism, draw_sensor_biases
from fwca_fdm.jsbsim.trim import apply_gains, arm_autopilot, trim_level

_STATE_FIELDS = tuple(f.name for f in fields(AircraftState))
_new = object.__new__

_STATE_PROPS = (
    P.POS_LAT_GEOD_RAD, P.POS_LONG_GC_RAD, P.POS_GEOD_ALT_FT, P.ATT_PSI_RAD,
    P.VEL_V_NORTH_FPS, P.VEL_V_EAST_FPS, P.VEL_V_DOWN_FPS, P.VEL_VT_FPS, P.VEL_VG_FPS,
    P.ATT_PHI_RAD, P.ATT_THETA_RAD, P.VEL_PSIDOT_RPS, P.AERO_ALPHA_RAD, P.FORCES_LOAD_FACTOR,
    P.FCS_THROTTLE_POS, P.FCS_AILERON_POS, P.FCS_ELEVATOR_POS, P.FCS_RUDDER_POS, P.AERO_BETA_RAD,
)


class JSBSimAircraft:
    """One trimmed JSBSim aircraft under the ``fwca_autopilot`` system.

    Parameters
    ----------
    config : AircraftConfig
    frame : GeodeticFrame
        Shared local frame.
    north_m, east_m : float, m
        Initial position in ``frame``.
    altitude_m : float, m
        Initial height above the ellipsoid (frame ``-down`` for ``h0_m = 0``).
    heading_rad : float, rad
        Initial heading, clockwise from north.
    speed_mps : float, m/s
        Trim true airspeed.
    fdm_rate_hz : float, Hz
        FDM (and autopilot) rate.
    wind_ned_mps : tuple of float, m/s, shape (3,)
        Steady wind (direction the air moves toward), applied after trim.
    turbulence : Turbulence or None
    seed : int
        Turbulence and sensor-noise random seed (JSBSim: 0 and 1 give the same
        sequence); also seeds the per-aircraft sensor biases.
    realism : Realism or None
        Actuator, propeller and sensor figures (:mod:`fwca_fdm.jsbsim.realism`);
        ``None`` or an ideal one flies the shipped model unchanged.
        Navigation is not the aircraft's business (see the backend).

    Raises
    ------
    AircraftError
        Load or trim failure, bad parameters.
    """

    def __init__(self, config: AircraftConfig, frame: GeodeticFrame, *, north_m: float, east_m: float,
                 altitude_m: float, heading_rad: float, speed_mps: float, fdm_rate_hz: float = 120.0,
                 wind_ned_mps=(0.0, 0.0, 0.0), turbulence: Turbulence | None = None, seed: int = 1,
                 realism: Realism | None = None):
        if not (math.isfinite(fdm_rate_hz) and fdm_rate_hz > 0):
            raise AircraftError(f"aircraft {config.name!r}: bad fdm_rate_hz {fdm_rate_hz!r}")
        wind = tuple(float(w) for w in wind_ned_mps)
        if len(wind) != 3 or not all(math.isfinite(w) for w in wind):
            raise AircraftError(f"aircraft {config.name!r}: bad wind_ned_mps {wind_ned_mps!r}")
        self.config = config
        self.frame = frame
        self.realism = IDEAL if realism is None else realism
        # Biases from their own stream so the turbulence/noise seed stays JSBSim's.
        self.sensor_biases = draw_sensor_biases(self.realism.sensors, np.random.default_rng([int(seed), 0xB1A5]))
        self._fdm = fdm = new_fdm_with_realism(config, fdm_rate_hz, self.realism, self.sensor_biases)
        # altitude_m is height above the ellipsoid, not -down (the tangent plane
        # drops below the ellipsoid by ~2 m at 5 km): solve for the down that
        # puts the aircraft at that height above (north, east).
        down = frame.h0_m - altitude_m
        for _ in range(3):
            lat, lon, h = frame.ned_to_geodetic(north_m, east_m, down)
            down += h - altitude_m
        h = altitude_m
        trim_level(fdm, config, lat_deg=lat, lon_deg=lon, h_m=h, heading_rad=heading_rad, speed_mps=speed_mps)
        apply_gains(fdm, config.gains)
        # The AP holds altitude on h-sl; the frame uses ellipsoid height.  Hold
        # the trimmed h-sl so the reference offset (if any) stays constant.
        self._h_sl_offset_m = fdm[P.POS_H_SL_M] - fdm[P.POS_GEOD_ALT_FT] * FT_M
        arm_autopilot(fdm, altitude_ref_m=altitude_m + self._h_sl_offset_m, speed_ref_mps=speed_mps)
        # Wind and turbulence only after trim: set before, trim resets them.
        fdm[P.WIND_NORTH_FPS] = wind[0] / FT_M
        fdm[P.WIND_EAST_FPS] = wind[1] / FT_M
        fdm[P.WIND_DOWN_FPS] = wind[2] / FT_M
        fdm[P.SIM_RANDOMSEED] = int(seed)
        if turbulence is not None:
            try:
                kind = TurbulenceKind(turbulence.kind)
            except ValueError:
                raise AircraftError(f"aircraft {config.name!r}: unknown turbulence kind {turbulence.kind!r}") from None
            if not 1 <= int(turbulence.severity) <= 7:
                raise AircraftError(f"aircraft {config.name!r}: turbulence severity {turbulence.severity} not in 1..7")
            fdm[P.TURB_TYPE] = P.TURB_TYPE_MILSPEC if kind is TurbulenceKind.MILSPEC else P.TURB_TYPE_TUSTIN
            fdm[P.TURB_MILSPEC_WIND20_FPS] = float(turbulence.windspeed_20ft_mps) / FT_M
            fdm[P.TURB_MILSPEC_SEVERITY] = int(turbulence.severity)
        pm = fdm.get_property_manager()
        self._set_cmd = pm.get_node(P.AP_PSI_DOT_CMD_RPS).set_double_value
        self._set_alt = pm.get_node(P.AP_ALTITUDE_REF_M).set_double_value
        self._set_spd = pm.get_node(P.AP_SPEED_REF_MPS).set_double_value
        self._getters = tuple(pm.get_node(p).get_double_value for p in _STATE_PROPS)
        self._run = fdm.run
        self._get_time = fdm.get_sim_time
        self._alpha_stall_rad = math.radians(config.alpha_stall_deg)
        self._dt_s = 1.0 / float(fdm_rate_hz)

    @property
    def dt_s(self) -> float:
        """FDM step, s."""
        return self._dt_s

    @property
    def fdm(self):
        """The underlying ``jsbsim.FGFDMExec`` (for diagnostics; do not re-trim)."""
        return self._fdm

    def command(self, psi_dot_cmd_rps: float, altitude_ref_m: float, speed_ref_mps: float) -> None:
        """Set the autopilot references (held until the next call).

        Parameters
        ----------
        psi_dot_cmd_rps : float, rad/s
            Commanded heading rate (positive = turn right).
        altitude_ref_m : float, m
            Altitude reference in the frame (height above the ellipsoid).
        speed_ref_mps : float, m/s
            True-airspeed reference.
        """
        self._set_cmd(psi_dot_cmd_rps)
        self._set_alt(altitude_ref_m + self._h_sl_offset_m)
        self._set_spd(speed_ref_mps)

    def run_steps(self, n: int) -> None:
        """Advance ``n`` FDM steps."""
        run = self._run
        for _ in range(n):
            run()

    def state(self) -> AircraftState:
        """Current state in the shared frame (reads 19 cached property nodes, ~3 us)."""
        (lat, lon, h_ft, psi, vn, ve, vd, vt, vg, phi, theta, psid, alpha, nz,
         thr, ail, ele, rud, beta) = [g() for g in self._getters]
        h = h_ft * FT_M
        n, e, _ = self.frame._geodetic_to_ned_scalar(lat, lon, h)
        # Bypass the frozen dataclass __init__ (20 object.__setattr__ calls,
        # ~2 us, the largest cost of the per-period read); same object results.
        st = _new(AircraftState)
        st.__dict__.update(zip(_STATE_FIELDS, (
            n, e, h, psi, vn * FT_M, ve * FT_M, vd * FT_M, vt * FT_M, vg * FT_M,
            phi, theta, psid, alpha, nz, thr, ail, ele, rud, beta, self._get_time(),
        )))
        return st

    def health(self) -> str | None:
        """``None`` if flying normally, else ``'nan'`` or ``'stall'``."""
        vals = [g() for g in self._getters]
        if not all(math.isfinite(v) for v in vals):
            return "nan"
        if vals[12] > self._alpha_stall_rad:
            return "stall"
        return None
