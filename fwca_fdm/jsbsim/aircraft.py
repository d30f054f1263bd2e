"""One JSBSim 6-DOF aircraft flown by the in-FDM heading-rate autopilot.

The autopilot is the JSBSim ``<system>`` ``fwca_autopilot`` (see
``aircraft/fwca_uav/Systems/fwca_autopilot.xml``); Python only writes the
three references once per control period and reads a handful of cached
property nodes, so the per-step hot loop is ``FGFDMExec.run`` alone.

Frames and units: SI throughout; north/east/down about one shared WGS84
tangent plane (:class:`GeodeticFrame`); heading ``psi`` clockwise from north,
equal to JSBSim ``attitude/psi-rad`` (which is relative to local north at
the aircraft; over a few km the difference to grid north is < 0.05 deg).
"""
from __future__ import annotations

import atexit
import contextlib
import enum
import math
import os
import shutil
import sys
import tempfile
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from fwca_fdm.jsbsim import properties as P
from fwca_fdm.jsbsim.realism import (
    IDEAL,
    Realism,
    RealismError,
    draw_sensor_biases,
    parse_realism_tables,
    realised_model,
    remove_model,
)
from fwca_fdm.resources import aircraft_dir

FT_M = 0.3048
G_MPS2 = 9.80665

# WGS84
_WGS84_A_M = 6378137.0
_WGS84_F = 1.0 / 298.257223563
_WGS84_E2 = _WGS84_F * (2.0 - _WGS84_F)


class AircraftError(ValueError):
    """Aircraft could not be loaded, trimmed or configured (one-line message)."""


class ModelSource(enum.Enum):
    """Where the JSBSim model XML comes from."""

    PROJECT = "project"  # aircraft/<model>/ in this repository (or aircraft_root)
    STOCK = "stock"  # the jsbsim wheel's aircraft/, augmented with the autopilot


class TurbulenceKind(enum.Enum):
    """JSBSim turbulence models that behave sensibly (see JSBSIM_NOTES)."""

    MILSPEC = "milspec"
    TUSTIN = "tustin"


@dataclass(frozen=True)
class AutopilotGains:
    """Gains of ``fwca_autopilot.xml``; "norm" is a normalised surface command.

    Parameters
    ----------
    phi_max_rad : float, rad
        Bank command limit.
    turn_ki_rad_per_rad : float, rad bank per rad of integrated heading-rate error
        Integral correction of the coordinated-turn bank.
    turn_int_max_rad : float, rad
        Clip of that correction.
    turn_int_gate_rad : float, rad
        Correction integrates only while ``|phi_cmd - phi|`` is below this.
    roll_kphi_per_rad, roll_kp_per_rps : float, norm/rad, norm/(rad/s)
        Aileron on bank error and on roll rate.
    alt_kp_rad_per_m, alt_ki_rad_per_m_s, alt_kd_rad_per_mps : float
        Pitch command on altitude error, its integral and on climb rate.
    theta_max_rad, alt_int_max_rad : float, rad
        Pitch-command clip and altitude-integrator clip.
    pitch_kth_per_rad, pitch_kq_per_rps : float, norm/rad, norm/(rad/s)
        Elevator on pitch error and on pitch-attitude rate (nose-up positive gains).
    pitch_kff_norm : float, norm
        Nose-up elevator per unit of ``1/cos(phi) - 1`` (lift demand in bank).
    speed_kp_per_mps, speed_ki_per_m : float, norm/(m/s), norm/m
        Throttle on airspeed error and its integral.
    speed_kff_norm : float, norm
        Throttle per unit of ``1/cos^2(phi) - 1`` (induced drag in bank).
    yaw_kbeta_per_rad, yaw_kibeta_per_rad_s : float
        Rudder on sideslip and its integral.
    yaw_kr_per_rps : float, norm/(rad/s)
        Rudder on yaw rate in excess of the coordinated-turn yaw rate.
    yaw_kari_norm : float, norm/norm
        Aileron-rudder interconnect.
    """

    phi_max_rad: float
    turn_ki_rad_per_rad: float
    turn_int_max_rad: float
    turn_int_gate_rad: float
    roll_kphi_per_rad: float
    roll_kp_per_rps: float
    alt_kp_rad_per_m: float
    alt_ki_rad_per_m_s: float
    alt_kd_rad_per_mps: float
    theta_max_rad: float
    alt_int_max_rad: float
    pitch_kth_per_rad: float
    pitch_kq_per_rps: float
    pitch_kff_norm: float
    speed_kp_per_mps: float
    speed_ki_per_m: float
    speed_kff_norm: float
    yaw_kbeta_per_rad: float
    yaw_kibeta_per_rad_s: float
    yaw_kr_per_rps: float
    yaw_kari_norm: float


@dataclass(frozen=True)
class AircraftConfig:
    """Per-aircraft limits and autopilot gains.

    Parameters
    ----------
    name : str
        Config name (``aircraft/<name>/fwca.toml`` or a built-in stock name).
    model : str
        JSBSim model name (``<model>/<model>.xml``).
    source : ModelSource
        Project folder or stock JSBSim model.
    cruise_speed_mps : float, m/s
        Design true airspeed.
    cruise_altitude_m : float, m
        Design altitude.
    omega_max_rps : float, rad/s
        Heading-rate limit the avoidance law may command.
    alpha_stall_deg : float, deg
        Stall angle of attack (health check reports ``'stall'`` above it).
    min_speed_mps : float, m/s
        Lowest speed the config accepts as a trim request.
    trim_alpha_max_deg : float, deg
        A trim with alpha above this is rejected.
    gains : AutopilotGains
        Autopilot gains.
    aircraft_root : pathlib.Path or None
        Folder holding ``<model>/<model>.xml``; ``None`` uses
        :func:`fwca_fdm.resources.aircraft_dir` (project) or the wheel (stock).
    realism : dict
        ``{level: {effect: spec}}`` from ``fwca.toml`` ``[realism.*]`` (see
        :mod:`fwca_fdm.jsbsim.realism`); empty for stock models.
    """

    name: str
    model: str
    source: ModelSource
    cruise_speed_mps: float
    cruise_altitude_m: float
    omega_max_rps: float
    alpha_stall_deg: float
    min_speed_mps: float
    trim_alpha_max_deg: float
    gains: AutopilotGains
    aircraft_root: Path | None = None
    realism: dict = field(default_factory=dict, hash=False)

    def with_root(self, aircraft_root: Path) -> "AircraftConfig":
        """Return a copy loading the model from another folder (tests, variants)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["aircraft_root"] = Path(aircraft_root)
        return AircraftConfig(**d)


@dataclass(frozen=True)
class Turbulence:
    """Atmospheric turbulence request.

    Parameters
    ----------
    kind : str or TurbulenceKind
        ``'milspec'`` or ``'tustin'`` (MIL-F-8785C / MIL-HDBK-1797 forms).
    windspeed_20ft_mps : float, m/s
        Mean wind speed at 20 ft AGL that sets the turbulence intensity.
    severity : int
        Milspec probability-of-exceedance index 1..7 (3 = moderate, 4 = severe).
    """

    kind: str = "milspec"
    windspeed_20ft_mps: float = 5.0
    severity: int = 3


@dataclass(frozen=True)
class AircraftState:
    """Aircraft state in the shared frame; plain floats, SI.

    ``psi_dot_rps`` is JSBSim's Euler heading rate ``velocities/psidot-rad_sec``
    (computed from body rates: (q sin(phi) + r cos(phi)) / cos(theta)).
    ``altitude_m`` is height above the WGS84 ellipsoid (``position/geod-alt-ft``),
    not ``-down`` of the tangent plane (they differ by ~d^2 / 2R, 2 m at 5 km).  Control positions are normalised
    surface positions (-1..1, throttle 0..1).
    """

    north_m: float
    east_m: float
    altitude_m: float
    psi_rad: float
    v_north_mps: float
    v_east_mps: float
    v_down_mps: float
    airspeed_mps: float
    groundspeed_mps: float
    phi_rad: float
    theta_rad: float
    psi_dot_rps: float
    alpha_rad: float
    load_factor: float
    throttle: float
    aileron: float
    elevator: float
    rudder: float
    beta_rad: float = 0.0
    time_s: float = 0.0


class GeodeticFrame:
    """WGS84 local tangent plane (north/east/down) shared by all aircraft.

    Parameters
    ----------
    lat0_deg, lon0_deg : float, deg
        Geodetic origin.
    h0_m : float, m
        Origin height above the ellipsoid.
    """

    def __init__(self, lat0_deg: float = 47.0, lon0_deg: float = 8.0, h0_m: float = 0.0):
        self.lat0_deg = float(lat0_deg)
        self.lon0_deg = float(lon0_deg)
        self.h0_m = float(h0_m)
        lat0 = math.radians(self.lat0_deg)
        lon0 = math.radians(self.lon0_deg)
        self._slat, self._clat = math.sin(lat0), math.cos(lat0)
        self._slon, self._clon = math.sin(lon0), math.cos(lon0)
        self._x0, self._y0, self._z0 = (float(v) for v in self._ecef(lat0, lon0, self.h0_m))
        # Rows: north, east, down unit vectors in ECEF.
        self._r = np.array(
            [
                [-self._slat * self._clon, -self._slat * self._slon, self._clat],
                [-self._slon, self._clon, 0.0],
                [-self._clat * self._clon, -self._clat * self._slon, -self._slat],
            ]
        )

    @staticmethod
    def _ecef(lat, lon, h):
        slat = np.sin(lat)
        n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * slat * slat)
        clat = np.cos(lat)
        return ((n + h) * clat * np.cos(lon), (n + h) * clat * np.sin(lon), (n * (1.0 - _WGS84_E2) + h) * slat)

    def ned_to_geodetic(self, north_m, east_m, down_m):
        """Local NED -> geodetic.

        Parameters
        ----------
        north_m, east_m, down_m : float or array_like, m, shape (n,)

        Returns
        -------
        lat_deg, lon_deg : float or ndarray, deg
        h_m : float or ndarray, m
            Height above the WGS84 ellipsoid.
        """
        ned = np.array([np.asarray(north_m, float), np.asarray(east_m, float), np.asarray(down_m, float)])
        shape = ned.shape[1:]
        ned = ned.reshape(3, -1)
        xyz = self._r.T @ ned
        x = xyz[0] + self._x0
        y = xyz[1] + self._y0
        z = xyz[2] + self._z0
        lon = np.arctan2(y, x)
        p = np.hypot(x, y)
        lat = np.arctan2(z, p * (1.0 - _WGS84_E2))
        # Fixed-point iteration converges to < 1e-12 rad in a few rounds near the surface.
        for _ in range(6):
            slat = np.sin(lat)
            n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * slat * slat)
            h = p / np.cos(lat) - n
            lat = np.arctan2(z, p * (1.0 - _WGS84_E2 * n / (n + h)))
        slat = np.sin(lat)
        n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * slat * slat)
        h = p / np.cos(lat) - n
        out = (np.degrees(lat).reshape(shape), np.degrees(lon).reshape(shape), h.reshape(shape))
        if shape == ():
            return tuple(float(v) for v in out)
        return out

    def geodetic_to_ned(self, lat_rad, lon_rad, h_m):
        """Geodetic -> local NED (numpy-vectorised).

        Parameters
        ----------
        lat_rad, lon_rad : float or array_like, rad
        h_m : float or array_like, m
            Height above the WGS84 ellipsoid.

        Returns
        -------
        north_m, east_m, down_m : float or ndarray, m
        """
        x, y, z = self._ecef(np.asarray(lat_rad, float), np.asarray(lon_rad, float), np.asarray(h_m, float))
        d = np.array([x - self._x0, y - self._y0, z - self._z0])
        shape = d.shape[1:]
        ned = self._r @ d.reshape(3, -1)
        if shape == ():
            return float(ned[0, 0]), float(ned[1, 0]), float(ned[2, 0])
        return ned[0].reshape(shape), ned[1].reshape(shape), ned[2].reshape(shape)

    def _geodetic_to_ned_scalar(self, lat, lon, h):
        # math-only copy of geodetic_to_ned for the per-period state read (numpy
        # costs ~10x more on scalars).
        slat = math.sin(lat)
        clat = math.cos(lat)
        n = _WGS84_A_M / math.sqrt(1.0 - _WGS84_E2 * slat * slat)
        dx = (n + h) * clat * math.cos(lon) - self._x0
        dy = (n + h) * clat * math.sin(lon) - self._y0
        dz = (n * (1.0 - _WGS84_E2) + h) * slat - self._z0
        a, b = self._slat, self._clat
        c, s = self._clon, self._slon
        north = -a * c * dx - a * s * dy + b * dz
        east = -s * dx + c * dy
        down = -b * c * dx - b * s * dy - a * dz
        return north, east, down


# ---------------------------------------------------------------------------
# configuration
# ---------------------------------------------------------------------------

# Tuned on the nonlinear step/reversal at 45 m/s, 300 m (c172p's rudder and
# yaw-rate signs are opposite to fwca_uav's, hence the negative yaw gains).
_C172P_GAINS = AutopilotGains(
    phi_max_rad=math.radians(45.0),
    turn_ki_rad_per_rad=0.5,
    turn_int_max_rad=0.1,
    turn_int_gate_rad=0.1,
    roll_kphi_per_rad=1.5,
    roll_kp_per_rps=0.3,
    alt_kp_rad_per_m=0.03,
    alt_ki_rad_per_m_s=0.001,
    alt_kd_rad_per_mps=0.03,
    theta_max_rad=math.radians(15.0),
    alt_int_max_rad=0.15,
    pitch_kth_per_rad=2.0,
    pitch_kq_per_rps=0.5,
    pitch_kff_norm=0.4,
    speed_kp_per_mps=0.1,
    speed_ki_per_m=0.02,
    speed_kff_norm=0.0,
    yaw_kbeta_per_rad=-4.0,
    yaw_kibeta_per_rad_s=0.0,
    yaw_kr_per_rps=-1.0,
    yaw_kari_norm=0.0,
)

#: Built-in configs for stock JSBSim models (no fwca.toml of their own).
BUILTIN_CONFIGS: dict[str, AircraftConfig] = {
    "c172p": AircraftConfig(
        name="c172p",
        model="c172p",
        source=ModelSource.STOCK,
        cruise_speed_mps=45.0,
        cruise_altitude_m=300.0,
        omega_max_rps=0.20,
        alpha_stall_deg=15.0,
        min_speed_mps=30.0,
        trim_alpha_max_deg=10.0,
        gains=_C172P_GAINS,
    ),
}


def _config_from_toml(name: str, path: Path) -> AircraftConfig:
    try:
        with path.open("rb") as fh:
            d = tomllib.load(fh)
        g = d.pop("gains")
        gains = AutopilotGains(**{k: float(v) for k, v in g.items()})
        d["realism"] = parse_realism_tables(d.pop("realism", {}))
        d.setdefault("name", name)
        d["source"] = ModelSource(d.get("source", "project"))
        for k in ("cruise_speed_mps", "cruise_altitude_m", "omega_max_rps", "alpha_stall_deg",
                  "min_speed_mps", "trim_alpha_max_deg"):
            d[k] = float(d[k])
        return AircraftConfig(gains=gains, **d)
    except RealismError as exc:
        raise AircraftError(f"aircraft {name!r}: bad config {path}: {exc}") from None
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise AircraftError(f"aircraft {name!r}: bad config {path}: {msg}") from None


def load_aircraft_config(name: str) -> AircraftConfig:
    """Return the config of aircraft ``name``.

    Parameters
    ----------
    name : str
        ``aircraft/<name>/fwca.toml`` in the project, or a key of
        :data:`BUILTIN_CONFIGS` (stock models).

    Returns
    -------
    config : AircraftConfig

    Raises
    ------
    AircraftError
        Unknown aircraft or malformed config.
    """
    path = aircraft_dir() / name / "fwca.toml"
    if name and "/" not in name and path.is_file():
        return _config_from_toml(name, path)
    if name in BUILTIN_CONFIGS:
        return BUILTIN_CONFIGS[name]
    known = sorted({p.parent.name for p in aircraft_dir().glob("*/fwca.toml")} | set(BUILTIN_CONFIGS))
    raise AircraftError(f"aircraft {name!r}: unknown (known: {', '.join(known)})")


# ---------------------------------------------------------------------------
# model folders
# ---------------------------------------------------------------------------

_STOCK_ROOTS: dict[str, Path] = {}


def _system_path(name: str) -> Path:
    return aircraft_dir() / "fwca_uav" / "Systems" / f"{name}.xml"


def _cleanup_tmp(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


def make_model_copy(src_root: Path, model: str, *, with_autopilot: bool) -> Path:
    """Copy ``src_root/<model>`` into a temporary aircraft root, adding or removing the autopilot.

    Stock models get ``<system file="fwca_autopilot"/>`` inserted before their
    ``<flight_control>`` (systems run before the FCS each frame, so the
    autopilot's commands are used in the same step) plus a copy of the system
    file.  ``with_autopilot=False`` strips the system line (bare benchmark).

    Returns
    -------
    root : pathlib.Path
        Temporary folder holding ``<model>/<model>.xml``; removed at exit.
    """
    tmp = Path(tempfile.mkdtemp(prefix=f"fwca_{model}_"))
    atexit.register(_cleanup_tmp, tmp)
    dst = tmp / model
    shutil.copytree(src_root / model, dst)
    xml = dst / f"{model}.xml"
    text = xml.read_text()
    names = (P.AP_SYSTEM_FILE,)
    for name in names:
        text = text.replace(f'<system file="{name}"/>', "")
    if with_autopilot:
        i = text.find("<flight_control")
        if i < 0:
            i = text.find("</fdm_config>")
        lines = "".join(f'<system file="{name}"/>\n  ' for name in names)
        text = text[:i] + lines + text[i:]
        (dst / "Systems").mkdir(exist_ok=True)
        for name in names:
            shutil.copy(_system_path(name), dst / "Systems" / f"{name}.xml")
    xml.write_text(text)
    return tmp


def _model_root(config: AircraftConfig) -> Path:
    if config.aircraft_root is not None:
        return config.aircraft_root
    if config.source is ModelSource.PROJECT:
        return aircraft_dir()
    if config.model not in _STOCK_ROOTS:
        import jsbsim

        stock = Path(jsbsim.get_default_root_dir()) / "aircraft"
        if not (stock / config.model / f"{config.model}.xml").is_file():
            raise AircraftError(f"aircraft {config.name!r}: stock model {config.model!r} not in the jsbsim wheel")
        _STOCK_ROOTS[config.model] = make_model_copy(stock, config.model, with_autopilot=True)
    return _STOCK_ROOTS[config.model]


@contextlib.contextmanager
def _quiet():
    """Silence C++ stdout/stderr (JSBSim prints load and trim chatter there)."""
    for s in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            s.flush()
    saved = []
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
            except OSError:
                pass
        yield
    finally:
        for fd, old in saved:
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)


def new_fdm(config: AircraftConfig, fdm_rate_hz: float, *, root: Path | None = None):
    """Create a quiet ``FGFDMExec`` with ``config``'s model loaded.

    Raises
    ------
    AircraftError
        Load failure.
    """
    import jsbsim

    root = _model_root(config) if root is None else root
    default_root = Path(jsbsim.get_default_root_dir())
    # Class-wide switch read by FGFDMExec's constructor: suppresses the banner.
    jsbsim.FGJSBBase().debug_lvl = 0
    with _quiet():
        try:
            fdm = jsbsim.FGFDMExec(str(root.parent), None)
            fdm.set_debug_level(0)
            # Before the load: each FCS component takes its dt (x its channel's
            # execrate) from the FDM step at load time, so a later set_dt alone
            # leaves every integrator and filter on JSBSim's default 1/120 s.
            fdm.set_dt(1.0 / float(fdm_rate_hz))
            ok = fdm.load_model_with_paths(
                config.model, str(root), str(default_root / "engine"), str(default_root / "systems")
            )
        except Exception as exc:  # JSBSim raises plain BaseException subclasses
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise AircraftError(f"aircraft {config.name!r}: JSBSim load failed: {msg}") from None
    if not ok:
        raise AircraftError(f"aircraft {config.name!r}: JSBSim could not load model {config.model!r} from {root}")
    if fdm.get_propulsion().get_num_engines() < 1:
        raise AircraftError(f"aircraft {config.name!r}: model {config.model!r} has no engine")
    fdm.set_dt(1.0 / float(fdm_rate_hz))
    return fdm


def new_fdm_with_realism(config: AircraftConfig, fdm_rate_hz: float, realism: Realism | None,
                         sensor_biases: dict | None = None):
    """:func:`new_fdm` on the model with ``realism``'s actuators, propeller and sensors filled in.

    An ideal (or ``None``) realism loads the shipped model itself.

    Raises
    ------
    AircraftError
        Load failure, or the model lacks what the realism fills in.
    """
    if realism is None or realism.model_is_ideal:
        return new_fdm(config, fdm_rate_hz)
    try:
        root = realised_model(_model_root(config), config.model, realism, sensor_biases or {})
    except RealismError as exc:
        raise AircraftError(f"aircraft {config.name!r}: {exc}") from None
    try:
        return new_fdm(config, fdm_rate_hz, root=root)
    finally:
        remove_model(root)  # JSBSim has read every file by now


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
    with _quiet():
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
