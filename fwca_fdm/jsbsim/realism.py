"""FDM realism: servo actuators, a propeller, sensors and navigation.

The shipped aircraft model is *ideal*: perfect actuators (JSBSim
``<actuator>`` with no lag or limits), a thrust source that does not depend
on airspeed, perfect ``<sensor>``\\ s feeding the autopilot, and the law
reading the true state. A realism level (``ideal`` / ``nominal`` /
``degraded``) switches four effects on, each with the figures of the
aircraft's class from ``aircraft/<name>/fwca.toml`` ``[realism.<level>.*]``
(documented in ``docs/realism.md``):

``actuators``
    Servo first-order lag, rate limit, deadband and hysteresis on elevator,
    aileron and rudder; lag and rate limit on the throttle (ESC).
``propeller``
    The electric motor drives a fixed-pitch ``<propeller>`` (C_T, C_P
    tables against advance ratio) instead of the direct thruster, so
    thrust falls with airspeed.
``sensors``
    Noise, bias, lag and quantisation on what the in-FDM autopilot reads
    (attitude, rates, sideslip, airspeed, altitude, climb rate).
``navigation``
    What the law, the guidance and the broadcast see: GPS position and
    velocity at a fixed rate with noise, a Gauss-Markov bias and latency,
    held or dead-reckoned between fixes, and an AHRS heading with bias and
    noise (:mod:`fwca_fdm.sim.navigation`).

The first three change the JSBSim model: :func:`realised_model` writes a
generated copy of the aircraft folder with the figures filled in (the copy
is deleted once JSBSim has read it). Random per-aircraft values (sensor
biases) are drawn from a generator the caller seeds from the scenario seed.
"""
from __future__ import annotations

import math
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

#: FDM realism levels (``[fdm] realism``); figures per aircraft, see docs/realism.md (the scenario schema validates against these).
REALISM_LEVELS = ("ideal", "nominal", "degraded")
#: Non-idealities a realism level switches on (``[fdm] realism_effects`` picks a subset).
REALISM_EFFECTS = ("actuators", "propeller", "sensors", "navigation")

FT_M = 0.3048


class RealismError(ValueError):
    """Realism data missing or malformed (one-line message)."""


# ---------------------------------------------------------------------------
# specifications
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ActuatorSpec:
    """Servo and ESC figures (normalised command units: surfaces -1..1, throttle 0..1).

    Parameters
    ----------
    servo_lag_s : float, s
        First-order time constant of each surface servo.
    servo_rate_norm_per_s : float, norm/s
        Surface rate limit (full throw is 1 norm each way).
    servo_deadband_norm : float, norm
        Full width of the servo's deadband (with gear and linkage slop): the
        surface does not move until the command leaves a band of this width
        about its present position.  That is JSBSim's ``hysteresis_width``;
        JSBSim's ``deadband_width`` is a dead zone about zero, which on a servo
        would offset every trimmed position by half the width.
    esc_lag_s : float, s
        Time constant of the throttle (ESC) response.
    esc_rate_norm_per_s : float, 1/s
        Throttle slew limit.
    """

    servo_lag_s: float
    servo_rate_norm_per_s: float
    servo_deadband_norm: float
    esc_lag_s: float
    esc_rate_norm_per_s: float


@dataclass(frozen=True)
class PropellerSpec:
    """Propeller build of the propulsion.

    Parameters
    ----------
    engine : str
        Engine file (``Engines/<engine>.xml``, an ``electric_engine``).
    propeller : str
        Propeller file (``Engines/<propeller>.xml``).
    motor_power_w : float, W
        Shaft power at full throttle.
    """

    engine: str
    propeller: str
    motor_power_w: float


@dataclass(frozen=True)
class SensorChannel:
    """One sensed quantity, SI units of the quantity.

    Parameters
    ----------
    noise_sd : float
        Standard deviation of white Gaussian noise added every FDM step.
    bias_sd : float
        Standard deviation of the constant bias drawn once per aircraft.
    lag_s : float, s
        First-order lag of the sensor / its filter (0: none).
    quantum : float
        Resolution (0: none); JSBSim quantises over ``[-range, range]``.
    """

    noise_sd: float = 0.0
    bias_sd: float = 0.0
    lag_s: float = 0.0
    quantum: float = 0.0


#: sensor channel -> (JSBSim sensor name, SI -> property unit factor, quantiser half range in SI, sensed property)
SENSOR_CHANNELS: dict = {
    "phi": ("fwca/sense/phi-rad", 1.0, math.pi, "attitude/phi-rad"),
    "theta": ("fwca/sense/theta-rad", 1.0, math.pi / 2, "attitude/theta-rad"),
    "p": ("fwca/sense/p-rad_sec", 1.0, 35.0, "velocities/p-rad_sec"),
    "r": ("fwca/sense/r-rad_sec", 1.0, 35.0, "velocities/r-rad_sec"),
    "psidot": ("fwca/sense/psidot-rad_sec", 1.0, 35.0, "velocities/psidot-rad_sec"),
    "thetadot": ("fwca/sense/thetadot-rad_sec", 1.0, 35.0, "velocities/thetadot-rad_sec"),
    "beta": ("fwca/sense/beta-rad", 1.0, math.pi / 2, "aero/beta-rad"),
    "airspeed": ("fwca/sense/vt-fps", 1.0 / FT_M, 80.0, "velocities/vt-fps"),
    "altitude": ("fwca/sense/h-sl-meters", 1.0, 5000.0, "position/h-sl-meters"),
    "climb_rate": ("fwca/sense/h-dot-fps", 1.0 / FT_M, 50.0, "velocities/h-dot-fps"),
}
SENSOR_SYSTEM_FILE = "fwca_sensors"
AUTOPILOT_SYSTEM_FILE = "fwca_autopilot"


@dataclass(frozen=True)
class SensorSpec:
    """Sensor figures per channel (keys of :data:`SENSOR_CHANNELS`)."""

    channels: tuple  # ((name, SensorChannel), ...), sorted by name

    def channel(self, name: str) -> SensorChannel:
        return dict(self.channels).get(name, SensorChannel())


@dataclass(frozen=True)
class NavigationSpec:
    """GPS / AHRS navigation figures (what the law and the broadcast see).

    Parameters
    ----------
    rate_hz : float, Hz
        GPS fix rate (fixes are taken at control instants, every
        ``round(1 / (rate_hz T))`` control periods).
    latency_s : float, s
        Age of a fix when it becomes available.
    position_noise_m : float, m
        White noise per horizontal axis and fix.
    position_bias_m : float, m
        Stationary standard deviation of a first-order Gauss-Markov bias per axis.
    position_bias_tau_s : float, s
        Its correlation time.
    velocity_noise_mps : float, m/s
        White noise per horizontal axis and fix.
    heading_noise_rad : float, rad
        White noise of the AHRS heading per control period.
    heading_bias_rad : float, rad
        Standard deviation of the constant heading bias per aircraft.
    dead_reckon : bool
        Propagate the last fix with its velocity to the present (else hold it).
    """

    rate_hz: float
    latency_s: float
    position_noise_m: float
    position_bias_m: float
    position_bias_tau_s: float
    velocity_noise_mps: float
    heading_noise_rad: float
    heading_bias_rad: float
    dead_reckon: bool


@dataclass(frozen=True)
class Realism:
    """The non-idealities of one run; ``None`` means ideal for that effect."""

    actuators: ActuatorSpec | None = None
    propeller: PropellerSpec | None = None
    sensors: SensorSpec | None = None
    navigation: NavigationSpec | None = None

    @property
    def model_is_ideal(self) -> bool:
        """True when the JSBSim model is the shipped one (navigation is outside JSBSim)."""
        return self.actuators is None and self.propeller is None and self.sensors is None

    @property
    def is_ideal(self) -> bool:
        return self.model_is_ideal and self.navigation is None


IDEAL = Realism()


# ---------------------------------------------------------------------------
# fwca.toml [realism.<level>.<effect>]
# ---------------------------------------------------------------------------

def _num(table: dict, key: str, where: str, *, positive: bool = False) -> float:
    if key not in table:
        raise RealismError(f"{where}.{key}: missing")
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise RealismError(f"{where}.{key}: must be a finite number, got {v!r}")
    v = float(v)
    if v < 0.0 or (positive and v == 0.0):
        raise RealismError(f"{where}.{key}: must be {'positive' if positive else 'non-negative'}, got {v}")
    return v


def _only(table: dict, allowed, where: str) -> None:
    bad = sorted(set(table) - set(allowed))
    if bad:
        raise RealismError(f"{where}.{bad[0]}: unknown key (allowed: {', '.join(sorted(allowed))})")


def _parse_effect(effect: str, table: dict, where: str):
    if not isinstance(table, dict):
        raise RealismError(f"{where}: must be a table")
    if effect == "actuators":
        names = [f.name for f in fields(ActuatorSpec)]
        _only(table, names, where)
        spec = ActuatorSpec(**{n: _num(table, n, where) for n in names})
        if spec.servo_rate_norm_per_s == 0.0 or spec.esc_rate_norm_per_s == 0.0:
            raise RealismError(f"{where}: rate limits must be positive")
        return spec
    if effect == "propeller":
        _only(table, {"engine", "propeller", "motor_power_w"}, where)
        for k in ("engine", "propeller"):
            if not isinstance(table.get(k), str) or not table[k].strip() or "/" in table[k]:
                raise RealismError(f"{where}.{k}: must be a file name without folder")
        return PropellerSpec(table["engine"], table["propeller"], _num(table, "motor_power_w", where, positive=True))
    if effect == "sensors":
        _only(table, SENSOR_CHANNELS, where)
        chans = []
        for name in sorted(table):
            sub = table[name]
            w = f"{where}.{name}"
            if not isinstance(sub, dict):
                raise RealismError(f"{w}: must be a table")
            cf = [f.name for f in fields(SensorChannel)]
            _only(sub, cf, w)
            chans.append((name, SensorChannel(**{k: _num(sub, k, w) for k in cf if k in sub})))
        return SensorSpec(tuple(chans))
    if effect == "navigation":
        names = [f.name for f in fields(NavigationSpec)]
        _only(table, names, where)
        if not isinstance(table.get("dead_reckon"), bool):
            raise RealismError(f"{where}.dead_reckon: must be true or false")
        vals = {n: _num(table, n, where, positive=n in ("rate_hz", "position_bias_tau_s"))
                for n in names if n != "dead_reckon"}
        return NavigationSpec(dead_reckon=table["dead_reckon"], **vals)
    raise RealismError(f"{where}: unknown effect (known: {', '.join(REALISM_EFFECTS)})")


def parse_realism_tables(tables: dict, where: str = "realism") -> dict:
    """Validate ``[realism.<level>.<effect>]`` tables; returns ``{level: {effect: spec}}``.

    Raises
    ------
    RealismError
        Unknown level/effect/key, missing or bad values.
    """
    out = {}
    if not isinstance(tables, dict):
        raise RealismError(f"{where}: must be a table")
    for level, effects in tables.items():
        if level not in REALISM_LEVELS or level == "ideal":
            raise RealismError(f"{where}.{level}: unknown level (allowed: nominal, degraded)")
        if not isinstance(effects, dict):
            raise RealismError(f"{where}.{level}: must be a table")
        _only(effects, REALISM_EFFECTS, f"{where}.{level}")
        out[level] = {e: _parse_effect(e, t, f"{where}.{level}.{e}") for e, t in effects.items()}
    return out


def realism_for(config, level: str, effects=REALISM_EFFECTS) -> Realism:
    """The :class:`Realism` of ``config`` at ``level`` with only ``effects`` switched on.

    Parameters
    ----------
    config : fwca_fdm.jsbsim.config.AircraftConfig
    level : str
        One of :data:`REALISM_LEVELS`.
    effects : iterable of str
        Effects that take the level; the others stay ideal.

    Raises
    ------
    RealismError
        Unknown level or effect, or the aircraft has no data for them.
    """
    if level not in REALISM_LEVELS:
        raise RealismError(f"unknown realism level {level!r} (known: {', '.join(REALISM_LEVELS)})")
    effects = tuple(effects)
    for e in effects:
        if e not in REALISM_EFFECTS:
            raise RealismError(f"unknown realism effect {e!r} (known: {', '.join(REALISM_EFFECTS)})")
    if level == "ideal" or not effects:
        return IDEAL
    data = config.realism.get(level, {})
    missing = [e for e in effects if e not in data]
    if missing:
        raise RealismError(f"aircraft {config.name!r} has no [realism.{level}.{missing[0]}] data")
    return Realism(**{e: data[e] for e in effects})


# ---------------------------------------------------------------------------
# generated JSBSim model
# ---------------------------------------------------------------------------

def _text(parent, tag: str, value, **attrib):
    el = ET.SubElement(parent, tag, attrib)
    el.text = f"{value:.12g}" if isinstance(value, float) else str(value)
    return el


def _set_actuator(act, lag_s: float, rate: float, deadband: float) -> None:
    # JSBSim's <lag> is the pole C1 = 1/tau of C1/(s + C1); rate_limit in output units per second.
    if lag_s > 0.0:
        _text(act, "lag", 1.0 / lag_s)
    if rate > 0.0:
        _text(act, "rate_limit", rate)
    if deadband > 0.0:
        _text(act, "hysteresis_width", deadband)


def _apply_actuators(root, spec: ActuatorSpec) -> None:
    fcs = root.find("flight_control")
    found = 0
    for act in fcs.iter("actuator"):
        if act.get("name") in ("fcs/elevator-actuator", "fcs/aileron-actuator", "fcs/rudder-actuator"):
            _set_actuator(act, spec.servo_lag_s, spec.servo_rate_norm_per_s, spec.servo_deadband_norm)
            found += 1
    if found != 3:
        raise RealismError("model has no fcs/{elevator,aileron,rudder}-actuator to fill in")
    # The shipped model has no throttle actuator: JSBSim copies the throttle
    # command to its position itself, and an explicit pass-through changes the
    # ideal trajectories in the last bits.  Added only when it does something.
    ch = ET.SubElement(fcs, "channel", {"name": "Throttle"})
    act = ET.SubElement(ch, "actuator", {"name": "fcs/throttle-actuator"})
    _text(act, "input", "fcs/throttle-cmd-norm[0]")
    _set_actuator(act, spec.esc_lag_s, spec.esc_rate_norm_per_s, 0.0)
    clip = ET.SubElement(act, "clipto")
    _text(clip, "min", 0)
    _text(clip, "max", 1)
    _text(act, "output", "fcs/throttle-pos-norm[0]")


def _apply_propeller(root, model_dir: Path, spec: PropellerSpec) -> None:
    eng = root.find("propulsion/engine")
    thr = eng.find("thruster") if eng is not None else None
    if thr is None:
        raise RealismError("model has no <propulsion><engine><thruster> to replace")
    for name in (spec.engine, spec.propeller):
        if not (model_dir / "Engines" / f"{name}.xml").is_file():
            raise RealismError(f"propeller build: no Engines/{name}.xml")
    eng.set("file", spec.engine)
    thr.set("file", spec.propeller)
    path = model_dir / "Engines" / f"{spec.engine}.xml"
    tree = ET.parse(path)
    power = tree.getroot().find("power")
    if power is None:
        raise RealismError(f"Engines/{spec.engine}.xml has no <power>")
    power.set("unit", "WATTS")
    power.text = f"{spec.motor_power_w:.12g}"
    tree.write(path)


def _apply_sensors(sys_root, spec: SensorSpec, biases: dict) -> None:
    sensors = {s.get("name"): s for s in sys_root.iter("sensor")}
    for name, ch in spec.channels:
        prop, factor, half_range, _ = SENSOR_CHANNELS[name]
        el = sensors.get(prop)
        if el is None:
            raise RealismError(f"sensor system has no {prop}")
        if ch.lag_s > 0.0:
            _text(el, "lag", 1.0 / ch.lag_s)
        if ch.noise_sd > 0.0:
            _text(el, "noise", ch.noise_sd * factor, variation="ABSOLUTE", distribution="GAUSSIAN")
        b = biases.get(name, 0.0)
        if b != 0.0:
            _text(el, "bias", b * factor)
        if ch.quantum > 0.0:
            q = ET.SubElement(el, "quantization", {"name": prop + "-quantized"})
            _text(q, "bits", quantizer_bits(ch.quantum, half_range))
            _text(q, "min", -half_range * factor)
            _text(q, "max", half_range * factor)


def _wire_sensors(root, model_dir: Path) -> None:
    """Load the sensor system before the autopilot and point the autopilot's inputs at it."""
    systems = list(root.iter("system"))
    ap = [s for s in systems if s.get("file") == AUTOPILOT_SYSTEM_FILE]
    spath = model_dir / "Systems" / f"{SENSOR_SYSTEM_FILE}.xml"
    if not ap or not spath.is_file():
        raise RealismError(f"sensors need <system file=\"{AUTOPILOT_SYSTEM_FILE}\"/> and "
                           f"Systems/{SENSOR_SYSTEM_FILE}.xml in the model")
    i = list(root).index(ap[0])
    root.insert(i, ET.Element("system", {"file": SENSOR_SYSTEM_FILE}))
    ap_path = model_dir / "Systems" / f"{AUTOPILOT_SYSTEM_FILE}.xml"
    text = ap_path.read_text()
    for sense, _, _, true in SENSOR_CHANNELS.values():
        # whole property names only (an input may carry a leading '-')
        text, n = re.subn(rf"(?<![\w/]){re.escape(true)}(?![\w/-])", sense, text)
        if n == 0:
            raise RealismError(f"autopilot does not read {true}")
    ap_path.write_text(text)


def quantizer_bits(quantum: float, half_range: float) -> int:
    """Bits of a quantiser over ``[-half_range, half_range]`` whose step is at most ``quantum``."""
    return math.ceil(math.log2(2.0 * half_range / quantum + 1.0))


def quantizer_step(quantum: float, half_range: float) -> float:
    """Step actually used for ``quantum`` (JSBSim: range / (2^bits - 1))."""
    return 2.0 * half_range / (2 ** quantizer_bits(quantum, half_range) - 1)


def draw_sensor_biases(spec: SensorSpec | None, rng: np.random.Generator) -> dict:
    """Constant sensor biases of one aircraft, ``{channel: bias}`` (SI), drawn in channel order."""
    if spec is None:
        return {}
    return {name: float(rng.normal(0.0, ch.bias_sd)) if ch.bias_sd > 0.0 else 0.0 for name, ch in spec.channels}


def realised_model(src_root: Path, model: str, realism: Realism, sensor_biases: dict) -> Path:
    """Write a copy of ``src_root/<model>`` with ``realism``'s figures filled in.

    Parameters
    ----------
    src_root : pathlib.Path
        Folder holding ``<model>/<model>.xml`` (the shipped, ideal model).
    model : str
    realism : Realism
    sensor_biases : dict of str -> float
        Per-aircraft bias per sensor channel (SI), see :func:`draw_sensor_biases`.

    Returns
    -------
    root : pathlib.Path
        A new temporary folder holding ``<model>/``; the caller removes it
        (:func:`remove_model`) once JSBSim has loaded the model.

    Raises
    ------
    RealismError
        The model lacks the components the realism fills in.
    """
    tmp = Path(tempfile.mkdtemp(prefix=f"fwca_{model}_realism_"))
    try:
        dst = tmp / model
        shutil.copytree(src_root / model, dst)
        xml = dst / f"{model}.xml"
        tree = ET.parse(xml)
        root = tree.getroot()
        if realism.actuators is not None:
            _apply_actuators(root, realism.actuators)
        if realism.propeller is not None:
            _apply_propeller(root, dst, realism.propeller)
        if realism.sensors is not None:
            _wire_sensors(root, dst)
            spath = dst / "Systems" / f"{SENSOR_SYSTEM_FILE}.xml"
            stree = ET.parse(spath)
            _apply_sensors(stree.getroot(), realism.sensors, sensor_biases)
            stree.write(spath)
        tree.write(xml)
    except Exception:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return tmp


def remove_model(root: Path) -> None:
    """Delete a folder made by :func:`realised_model`."""
    shutil.rmtree(root, ignore_errors=True)
