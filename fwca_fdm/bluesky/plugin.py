"""fwca's law as a BlueSky conflict-resolution method (``RESO FWCA``), BlueSky 1.1.1.

Loaded in BlueSky through the plugin file ``fwca export --bluesky`` writes into
``plugins/fwca.py`` (BlueSky finds plugins by reading the source of the files
in its plugin folders, so that file holds a literal ``init_plugin``; importing
this module defines :class:`Fwca`, which registers ``RESO FWCA``). What a BlueSky user types is in ``docs/bluesky.md``.

What the method does at each ASAS update (``Traffic.update`` calls
``cr.update`` every ``asas`` timer interval):

* **detection is the law's own.** :meth:`Fwca.update` replaces
  ``ConflictResolution.update``: it ignores BlueSky's conflict list (whose
  zone, look-ahead and method are BlueSky's settings) and asks the law
  (:meth:`fwca_fdm.law.variants.Variant.decide`: Theorem 1 inside R_d, the
  R_c^i/R_c^o buffer of Algorithm 1) on BlueSky's traffic arrays, converted once
  by :func:`fwca_fdm.bluesky.frames.law_inputs`.
* **safe mode is BlueSky's own route following** (LNAV to the active
  waypoint). The law is asked with a NaN path command; a NaN in its answer
  marks exactly the aircraft the law leaves to path following (Algorithm 1's
  safe mode, or the buffer with ``buffer_path``), so no rule of the law is
  restated here. Those aircraft are released to BlueSky's autopilot
  (``active = False``), with the bank limit they had before.
* **a heading-rate command becomes a heading and a bank set-point**: the
  heading ``psi + omega dt`` at the end of the ASAS interval ``dt`` and the bank
  ``atan(|omega| V / g)`` at which BlueSky turns at ``|omega|`` (it turns at
  ``g tan(bank) / V`` up to the set-point, with the leg's bank ``ap.turnphi``
  when set, else the bank limit ``ap.bankdef``: both get the set-point, both
  are restored on release). omega is already saturated by
  eq. (2), so the bank never exceeds that of ``omega_max`` (49.3 deg at
  0.6 rad/s and 19 m/s). Speed and altitude stay the autopilot's.

``NORESO`` (aircraft nobody avoids) and ``RESOOFF`` (aircraft that avoid
nobody) are honoured.
"""
import math
from dataclasses import fields, replace

import numpy as np
from bluesky import stack
from bluesky.core.simtime import Timer
from bluesky.traffic.asas import ConflictResolution

from fwca_fdm.bluesky.frames import bank_for_rate_deg, law_inputs
from fwca_fdm.errors import InputError
from fwca_fdm.law.params import LawParams
from fwca_fdm.law.variants import VARIANTS, get_variant

#: the BlueSky release this plugin is written against (resume-navigation still in ConflictResolution)
BLUESKY_VERSION = "1.1.1"
#: name of BlueSky's ASAS timer (``Traffic.asastimer``); the stack's ``DT ASAS x`` cannot reach it
#: in 1.1.1 (the command upper-cases the name), so ``FWCA PARAM control_period_s`` sets it
ASAS_TIMER = "asas"
#: law parameters ``FWCA PARAM`` accepts, besides ``heading_lag_s``
PARAM_KEYS: tuple = tuple(f.name for f in fields(LawParams))


class Fwca(ConflictResolution):
    """The paper's law (or a named variant) as BlueSky's conflict resolution."""

    def __init__(self):
        super().__init__()
        self._defaults()

    def _defaults(self) -> None:
        self.variant = get_variant("paper")
        self.base_params = LawParams()
        self.heading_lag_s = 0.0  # BlueSky banks instantly: no heading-rate lag (for the rc_lag variants)
        self.params = self.variant.effective_params(self.base_params, heading_lag_s=self.heading_lag_s)
        self._ids: list = []
        self._state = self.variant.initial_state(0)
        self._saved_bank_rad = np.zeros(0)  # bank limit and leg bank of each commanded aircraft at takeover
        self._saved_turnphi_rad = np.zeros(0)
        #: what the law did at the last update, per aircraft (for logging and tests)
        self.last_danger = np.zeros(0, dtype=bool)
        self.last_omega_rps = np.zeros(0)

    def reset(self):
        super().reset()
        self._defaults()
        self._apply_period()

    # ------------------------------------------------------------------ settings

    def _apply_period(self) -> None:
        timer = Timer.gettimer(ASAS_TIMER)
        if timer is not None and ConflictResolution.selected() is Fwca:
            timer.setdt(self.params.control_period_s)

    def _set_variant(self, name: str):
        if name not in VARIANTS:
            return False, (f"FWCA: {name!r} is not a variant of the paper's law (known: {', '.join(VARIANTS)}); "
                           "BlueSky's own methods (MVP, ...) are selected with RESO")
        self.variant = get_variant(name)
        return self._refresh()

    def _set_param(self, key: str, text: str):
        try:
            value = float(text)
        except ValueError:
            return False, f"FWCA PARAM {key}: not a number: {text!r}"
        if key == "heading_lag_s":
            if not (math.isfinite(value) and value >= 0.0):
                return False, f"FWCA PARAM heading_lag_s: must be finite and >= 0, got {value}"
            self.heading_lag_s = value
            return self._refresh()
        if key not in PARAM_KEYS:
            return False, f"FWCA PARAM: unknown key {key!r} (known: {', '.join(PARAM_KEYS + ('heading_lag_s',))})"
        try:
            base = replace(self.base_params, **{key: value})
        except InputError as exc:
            return False, f"FWCA PARAM {key}: {exc}"
        self.base_params = base
        return self._refresh()

    def _refresh(self):
        try:
            self.params = self.variant.effective_params(self.base_params, heading_lag_s=self.heading_lag_s)
        except InputError as exc:
            return False, f"FWCA: {exc}"
        # a new law starts in safe mode everywhere (aircraft it commands are released at the next update,
        # with the bank limits kept in _saved_bank_rad)
        self._state = self.variant.initial_state(len(self._ids))
        self._apply_period()
        return True, self.describe()

    def describe(self) -> str:
        """One line: variant and the parameters it flies with."""
        p = self.params
        timer = Timer.gettimer(ASAS_TIMER)
        dt = f"{float(timer.dt_act):g} s" if timer is not None else "?"
        return (f"FWCA variant {self.variant.name}: v {p.speed_mps:g} m/s, omega_max {p.omega_max_rps:g} rad/s, "
                f"R_s {p.r_safe_m:g} m, R_d {p.r_detect_m:g} m, R_c^i {p.r_conflict_in_m:g} m, "
                f"R_c^o {p.r_conflict_out_m:g} m, T {p.control_period_s:g} s (ASAS interval {dt}), "
                f"heading lag {self.heading_lag_s:g} s")

    @stack.command(name="FWCA", annotations="[txt,word,word]")
    def fwca(self, what: str = "", key: str = "", value: str = ""):
        """FWCA [VARIANT name | PARAM key value]: the fwca law's variant and parameters.

        Without arguments: show them. PARAM keys: speed_mps, omega_max_rps, r_safe_m,
        r_detect_m, r_conflict_in_m, r_conflict_out_m, control_period_s (also sets the
        ASAS interval), heading_lag_s. Select the method with RESO FWCA."""
        if not what:
            return True, self.describe()
        if what == "VARIANT" and key:
            return self._set_variant(key.lower())
        if what == "PARAM" and key and value:
            return self._set_param(key.lower(), value)
        return False, "FWCA [VARIANT name | PARAM key value]"

    # ------------------------------------------------------------------ per-aircraft memory

    def _sync(self, ids: list) -> None:
        """Carry the law's memory over when aircraft were created or deleted (matched by callsign)."""
        if ids == self._ids:
            return
        n = len(ids)
        state = self.variant.initial_state(n)
        saved, saved_phi = np.full(n, np.nan), np.full(n, np.nan)
        old = {acid: k for k, acid in enumerate(self._ids)}
        new_k = np.array([k for k, acid in enumerate(ids) if acid in old], dtype=int)
        old_k = np.array([old[ids[k]] for k in new_k], dtype=int)
        if new_k.size:
            state.latch[np.ix_(new_k, new_k)] = self._state.latch[np.ix_(old_k, old_k)]
            state.last_emergency_rps[new_k] = self._state.last_emergency_rps[old_k]
            saved[new_k] = self._saved_bank_rad[old_k]
            saved_phi[new_k] = self._saved_turnphi_rad[old_k]
        self._ids, self._state = list(ids), state
        self._saved_bank_rad, self._saved_turnphi_rad = saved, saved_phi

    # ------------------------------------------------------------------ the resolution

    def update(self, conf, ownship, intruder):
        """One ASAS update: the law's detection and command (BlueSky's ``conf`` is not used)."""
        if ConflictResolution.selected() is not Fwca or ownship.ntraf == 0:
            return
        self._sync(list(ownship.id))
        own_pos, own_vel, psi, nb_pos, nb_vel = law_inputs(ownship.lat, ownship.lon, ownship.gsnorth,
                                                           ownship.gseast, ownship.hdg)
        n = ownship.ntraf
        valid = ~np.eye(n, dtype=bool) & ~np.asarray(self.noresoac, dtype=bool)[None, :]
        nominal = np.full(n, np.nan)  # safe mode is BlueSky's LNAV: NaN marks where the law hands over to it
        d = self.variant.decide(own_pos, own_vel, psi, nb_pos, nb_vel, valid, nominal, self._state, self.params)
        self._state = d.state
        commanded = np.isfinite(d.omega_cmd_rps) & ~np.asarray(self.resooffac, dtype=bool)
        omega = np.where(commanded, d.omega_cmd_rps, 0.0)
        self.last_danger, self.last_omega_rps = np.asarray(d.danger, dtype=bool), omega

        # BlueSky turns at the leg's bank ap.turnphi when it is set (route following sets it to the bank
        # limit at every waypoint), else at the bank limit ap.bankdef: the set-point goes into both
        ap = ownship.ap
        was = np.asarray(self.active, dtype=bool)
        taking = commanded & ~was
        self._saved_bank_rad[taking] = ap.bankdef[taking]
        self._saved_turnphi_rad[taking] = ap.turnphi[taking]
        releasing = was & ~commanded & np.isfinite(self._saved_bank_rad)
        ap.bankdef[releasing] = self._saved_bank_rad[releasing]
        ap.turnphi[releasing] = self._saved_turnphi_rad[releasing]
        self._saved_bank_rad[~commanded] = np.nan
        self._saved_turnphi_rad[~commanded] = np.nan
        bank = np.radians(bank_for_rate_deg(omega[commanded], ownship.tas[commanded]))
        ap.bankdef[commanded] = bank
        ap.turnphi[commanded] = bank

        timer = Timer.gettimer(ASAS_TIMER)
        dt = float(timer.dt_act) if timer is not None else self.params.control_period_s
        self.active = commanded
        # a track set-point (what the autopilot takes); without wind BlueSky's track is its heading
        self.trk = np.where(commanded, (ownship.trk + np.degrees(omega * dt)) % 360.0, ap.trk)
        self.tas = np.array(ap.tas, dtype=float)
        self.alt = np.array(ap.alt, dtype=float)
        self.vs = np.array(ap.vs, dtype=float)
