"""Aircraft configuration: autopilot gains, limits, turbulence, the state record; ``fwca.toml`` or built-in."""
from __future__ import annotations

import enum
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from fwca_fdm.jsbsim.realism import RealismError, parse_realism_tables
from fwca_fdm.resources import aircraft_dir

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
