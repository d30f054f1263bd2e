"""Fly a BlueSky scenario file headless and record the traffic (BlueSky in a child process).

BlueSky keeps its simulation in module-level singletons, installs its own
signal handlers in ``run()``, prints to stdout and creates files in its working
directory (``settings.cfg``, ``cache/``, ``output/``, ``scenario/ic.scn``). So
:func:`fly_scns` runs it in a child Python (``python -m fwca_fdm.bluesky.flight``)
whose working directory and BlueSky working directory are the folder given,
and reads back one ``.npz``. Nothing is written outside that folder.

The child loads the file with ``IC`` (what ``--scenfile`` does), steps
``bs.sim.step()`` until the file's ``QUIT`` and records every step. Every
command that BlueSky answers with an error is collected (in detached mode
BlueSky drops its echo messages); a file that does not run cleanly is an error.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fwca_fdm.errors import InputError

#: steps after which a file that never reaches its QUIT is abandoned
MAX_STEPS = 2_000_000
#: a child run taking longer than this is killed, s
TIMEOUT_S = 1800.0


@dataclass(frozen=True)
class Flight:
    """What BlueSky flew.

    Attributes
    ----------
    t_s : ndarray, s, shape (K,)
        Simulation time after each step.
    ids : list of str, length n
        Callsigns.
    lat_deg, lon_deg, hdg_deg : ndarray, deg, shape (K, n)
    active : ndarray of bool, shape (K, n)
        The resolution method commanded the aircraft during the step.
    omega_rps : ndarray, rad/s, shape (K, n)
        The plugin's heading-rate command in force during the step (0 where it does not command;
        NaN when the plugin is not the method).
    errors : list of str
        Commands BlueSky refused (empty for a clean run).
    asas_dt_s : float, s
        ASAS interval at the end of the run.
    bank_limit_deg : ndarray, deg, shape (n,)
        Bank limits at the end of the run.
    variant : str
        ``FWCA`` variant at the end of the run ("" when the plugin was not selected).
    """

    t_s: np.ndarray
    ids: list
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    hdg_deg: np.ndarray
    active: np.ndarray
    omega_rps: np.ndarray
    errors: list
    asas_dt_s: float
    bank_limit_deg: np.ndarray
    variant: str


def _fly_one(bs, scn: str, out: str, errors: list) -> None:
    """Load ``scn`` with IC, step until its QUIT, write the record to ``out`` (.npz)."""
    from bluesky.core.simtime import Timer

    errors.clear()
    bs.stack.stack(f"IC {scn}")
    t, lat, lon, hdg, act, omega = [], [], [], [], [], []
    steps = 0
    while bs.sim.state != bs.END and steps < MAX_STEPS:
        bs.sim.step()
        steps += 1
        if bs.traf.ntraf and bs.sim.state == bs.OP:
            t.append(bs.sim.simt)
            lat.append(np.array(bs.traf.lat))
            lon.append(np.array(bs.traf.lon))
            hdg.append(np.array(bs.traf.hdg))
            act.append(np.array(bs.traf.cr.active, dtype=bool))
            cmd = getattr(bs.traf.cr, "last_omega_rps", None)
            omega.append(np.array(cmd, dtype=float) if cmd is not None and len(cmd) == bs.traf.ntraf
                         else np.full(bs.traf.ntraf, np.nan))
    if bs.sim.state != bs.END:
        errors.append(f"no QUIT after {MAX_STEPS} steps")
    variant = getattr(bs.traf.cr, "variant", None)
    meta = {"errors": list(errors), "ids": list(bs.traf.id),
            "asas_dt_s": float(Timer.gettimer("asas").dt_act),
            "variant": variant.name if variant is not None else ""}
    np.savez(out, t_s=np.array(t), lat_deg=np.array(lat), lon_deg=np.array(lon), hdg_deg=np.array(hdg),
             active=np.array(act), omega_rps=np.array(omega), bank_limit_deg=np.degrees(np.array(bs.traf.ap.bankdef)),
             meta=np.array(json.dumps(meta)))


def _child(workdir: str, out_prefix: str, *scns: str) -> None:
    """In the child: fly each file in BlueSky (working directory ``workdir``); write ``<out_prefix><k>.npz``."""
    import bluesky as bs

    bs.init(mode="sim", detached=True, workdir=workdir)
    errors: list = []
    send = bs.net.send

    def capture(topic, data="", to_group=b""):
        if topic in ("ECHO", b"ECHO") and isinstance(data, dict) and data.get("flags", 0):
            errors.append(str(data.get("text", "")))
        return send(topic, data, to_group)

    bs.net.send = capture  # detached BlueSky drops echoes; keep the refusals
    for k, scn in enumerate(scns):
        _fly_one(bs, scn, f"{out_prefix}{k}.npz", errors)
        bs.sim.state = bs.INIT  # QUIT ended the run; the next IC starts a new one


def fly_scns(workdir: Path, scn_names: list, *, timeout_s: float = TIMEOUT_S, strict: bool = True) -> list:
    """Fly each ``workdir/scenario/<name>`` in one headless BlueSky (a child process); one record each.

    Parameters
    ----------
    workdir : pathlib.Path
        A BlueSky working directory (an ``fwca export --bluesky`` folder: ``plugins/fwca.py``,
        ``scenario/*.scn``); BlueSky writes its own files there.
    scn_names : list of str
        File names inside ``scenario/``, flown one after the other (BlueSky starts once: ~8 s).
    timeout_s : float, s
    strict : bool
        Raise when BlueSky refused a command of a file (else the refusals are in ``Flight.errors``).

    Returns
    -------
    flights : list of Flight

    Raises
    ------
    InputError
        The child failed, or BlueSky refused a command of a file.
    """
    workdir = Path(workdir).absolute()
    prefix = workdir / f".fwca-flight-{os.getpid()}-"
    outs = [Path(f"{prefix}{k}.npz") for k in range(len(scn_names))]
    log = Path(f"{prefix}log")
    env = dict(os.environ)
    # the child must import this fwca_fdm, wherever the caller runs from
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    flights = []
    try:
        with open(log, "w", encoding="utf-8") as fh:
            proc = subprocess.run([sys.executable, "-m", "fwca_fdm.bluesky.flight", str(workdir), str(prefix),
                                   *scn_names], cwd=workdir, env=env, stdout=fh, stderr=subprocess.STDOUT,
                                  timeout=timeout_s, stdin=subprocess.DEVNULL)
        if proc.returncode != 0:
            tail = log.read_text(encoding="utf-8", errors="replace").strip().splitlines()[-3:]
            raise InputError(f"BlueSky run failed (exit {proc.returncode}): {' | '.join(tail)}",
                             key="bluesky", file=str(workdir))
        for name, out in zip(scn_names, outs):
            with np.load(out, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                flights.append(Flight(t_s=z["t_s"], ids=meta["ids"], lat_deg=z["lat_deg"], lon_deg=z["lon_deg"],
                                      hdg_deg=z["hdg_deg"], active=z["active"], omega_rps=z["omega_rps"],
                                      errors=meta["errors"],
                                      asas_dt_s=meta["asas_dt_s"], bank_limit_deg=z["bank_limit_deg"],
                                      variant=meta["variant"]))
            if strict and meta["errors"]:
                raise InputError(f"BlueSky refused: {meta['errors'][0]}", key="bluesky", file=name)
    finally:
        for f in (*outs, log):
            try:
                f.unlink()
            except FileNotFoundError:
                pass
    return flights


if __name__ == "__main__":  # the child of fly_scns
    _child(*sys.argv[1:])
