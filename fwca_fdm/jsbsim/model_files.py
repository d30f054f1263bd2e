"""JSBSim model folders (project or stock model, with or without the autopilot) and loading a quiet FDM."""
from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

from fwca_fdm.jsbsim import properties as P
from fwca_fdm.jsbsim.config import AircraftConfig, AircraftError, ModelSource
from fwca_fdm.jsbsim.realism import Realism, RealismError, realised_model, remove_model
from fwca_fdm.resources import aircraft_dir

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
def quiet():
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
    with quiet():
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
