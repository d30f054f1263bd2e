"""Sampling tracks from an encounter model: pure numpy, an explicit Generator, SI units.

One track, as the model's authors sample it (``docs/encounter_models.md``):

1. **Initial state**: the initial network's variables in topological order, each
   bin drawn from its table row of the parents' bins (:mod:`.tables`); each value
   uniform within its bin's edges (a rate bin spanning 0 gives exactly 0 under
   ``ZeroBin.ZERO``, the reference implementation's choice); categorical variables
   keep the bin.
2. **Every following second** k = 1 .. K-1: each t+1 rate's bin is drawn from the
   transition network given the current bins (and the t+1 rates drawn before it).
   A rate whose bin changed takes a new value in the new bin; one whose bin stayed
   is redrawn within the bin with probability ``resample_rate_per_s`` (else kept).
   Altitude layer and airspeed enter only through their initial values.
3. **Integration** (forward Euler, the reference's scheme at ``dt_s = 1``; finer steps
   hold the rates over each second): speed += a dt, altitude += h' dt,
   heading += psi' dt, north += v cos(psi) dt, east += v sin(psi) dt, from the
   origin, heading 0 (north). The campaign layer places and rotates a track.
4. **Rejection** (as the reference): a track whose speed leaves the open airspeed
   range of the model or whose altitude goes below 0 m AGL is drawn again, from
   its own stream.

Randomness: every track has its own Generator seeded from the caller's ``rng``
(128 bits each), and each attempt of a track consumes one flat vector of
uniforms (:func:`uniforms_per_track`), so the work is vectorised over tracks and
still equal, value for value, to the one-track reference
(:mod:`.reference`), and the same ``rng`` state gives the same tracks bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from fwca_fdm.errors import InputError
from fwca_fdm.scenario.encounter_model.reader import EncounterModel, Quantity
from fwca_fdm.scenario.encounter_model.tables import DirichletPrior, Tables

#: the rates of a track, in the column order of :class:`SampledTracks` arrays
RATES = (Quantity.ACCELERATION, Quantity.VERTICAL_RATE, Quantity.TURN_RATE)
#: bounds of :func:`sample_intruder_tracks`
MAX_TRACKS = 1_000_000
MAX_DURATION_S = 36_000
MAX_SUBSTEPS = 1000
#: attempts per track before the sampler gives up (a model whose tracks nearly always
#: leave the airspeed range or hit the ground)
MAX_ATTEMPTS = 1000
#: tracks drawn and integrated together (memory bound; results do not depend on it)
_BATCH = 512


class ZeroBin(Enum):
    """Value of a rate drawn in a bin whose edges straddle 0."""

    #: exactly 0 (the reference implementation: straight, level, constant-speed flight)
    ZERO = "zero"
    #: uniform within the bin's edges like every other bin
    UNIFORM = "uniform"


def zero_bins(model: EncounterModel, zero_bin: ZeroBin) -> tuple:
    """Index of the bin straddling 0 per initial variable (-1: none, or ``ZeroBin.UNIFORM``)."""
    out = []
    for q, edges in zip(model.quantities, model.edges_si):
        z = -1
        if zero_bin is ZeroBin.ZERO and q.dynamic:
            hit = np.flatnonzero((edges[:-1] < 0) & (edges[1:] > 0))
            z = int(hit[0]) if hit.size else -1
        out.append(z)
    return tuple(out)


def uniforms_per_track(model: EncounterModel, n_seconds: int) -> int:
    """Length of the uniform vector one attempt of one track consumes.

    Layout: ``n`` initial-bin draws and ``n`` initial-value draws (by variable index),
    then for each second k = 1 .. K-1 three blocks of ``d`` draws (d = dynamic rates,
    in :data:`RATES` order): the t+1 bin, the within-bin resample decision, the value.
    """
    n = len(model.quantities)
    return 2 * n + 3 * len(RATES) * (n_seconds - 1)


def _draw(cdf: np.ndarray, config: np.ndarray, u: np.ndarray, tables: Tables, net: str, label: str) -> np.ndarray:
    rows = cdf[config]
    bad = np.isnan(rows[:, -1])
    if np.any(bad):
        raise tables.unseen(net, label, int(config[np.argmax(bad)]))
    return (u[:, None] >= rows).sum(axis=1)


def _config(network, i: int, bins: np.ndarray) -> np.ndarray:
    j = np.zeros(bins.shape[0], dtype=np.int64)
    for p, s in zip(network.parents[i], network.strides(i)):
        j += bins[:, p] * s
    return j


def _dequantise(edges: np.ndarray, bins: np.ndarray, u: np.ndarray, zero: int) -> np.ndarray:
    lo, hi = edges[bins], edges[bins + 1]
    x = lo + (hi - lo) * u
    return np.where(bins == zero, 0.0, x)


def initial_bins(tables: Tables, u: np.ndarray) -> np.ndarray:
    """Ancestral sampling of the initial network.

    Parameters
    ----------
    tables : Tables
    u : ndarray, shape (m, n)
        Uniforms in [0, 1), one per track and variable (by variable index).

    Returns
    -------
    bins : ndarray of int64, shape (m, n)
    """
    net = tables.model.initial
    bins = np.zeros(u.shape, dtype=np.int64)
    for i in net.order:
        bins[:, i] = _draw(tables.initial[i], _config(net, i, bins), u[:, i], tables, "initial", net.labels[i])
    return bins


def sample_initial_bins(model: EncounterModel, n: int, rng: np.random.Generator, *,
                        prior: DirichletPrior = DirichletPrior.BDE) -> np.ndarray:
    """``n`` independent initial states (bins) of the initial network, nothing else.

    Parameters
    ----------
    model : EncounterModel
    n : int
    rng : numpy.random.Generator
        Consumes ``rng.random((n, n_variables))``.
    prior : DirichletPrior

    Returns
    -------
    bins : ndarray of int64, shape (n, n_variables)
    """
    return initial_bins(Tables(model, prior), rng.random((n, len(model.quantities))))


def transition_bins(tables: Tables, current: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One second of the transition network: the t+1 bins of the rates given the bins at t.

    Parameters
    ----------
    tables : Tables
    current : ndarray of int, shape (m, n)
        Bins of the initial variables at time t.
    u : ndarray, shape (m, 3)
        Uniforms, columns in :data:`RATES` order.

    Returns
    -------
    bins : ndarray of int64, shape (m, 3)
        In :data:`RATES` order.
    """
    return _transition_bins(tables, current, u, _dynamic_map(tables.model))


def _transition_bins(tables: Tables, current: np.ndarray, u: np.ndarray, dyn: list) -> np.ndarray:
    net = tables.model.transition
    n = current.shape[1]
    x = np.zeros((current.shape[0], len(net.labels)), dtype=np.int64)
    x[:, :n] = current
    col = {j: k for k, (_, j) in enumerate(dyn)}
    for j in net.order:
        if j >= n:
            x[:, j] = _draw(tables.transition[j], _config(net, j, x), u[:, col[j]], tables, "transition",
                            net.labels[j])
    return np.stack([x[:, j] for _, j in dyn], axis=1)


def _dynamic_map(model: EncounterModel) -> list:
    tmap = dict(model.temporal_map)
    return [(model.index_of(q), tmap[model.index_of(q)]) for q in RATES]


@dataclass(frozen=True)
class RateSamples:
    """Initial state and per-second rates of m tracks (before integration).

    Attributes
    ----------
    initial_bins : ndarray of int64, shape (m, n)
    initial_values : ndarray, SI, shape (m, n)
        Values of the initial variables (categorical: the bin index).
    rate_bins : ndarray of int64, shape (m, K, 3)
        Bins of the rates in :data:`RATES` order, second by second.
    rates : ndarray, SI (m/s^2, m/s, rad/s), shape (m, K, 3)
        The rates, held over [k, k + 1) s.
    """

    initial_bins: np.ndarray
    initial_values: np.ndarray
    rate_bins: np.ndarray
    rates: np.ndarray


def sample_rates(tables: Tables, u: np.ndarray, n_seconds: int, zero_bin: ZeroBin) -> RateSamples:
    """Steps 1-2 of the module docstring for m tracks at once.

    Parameters
    ----------
    tables : Tables
    u : ndarray, shape (m, uniforms_per_track(model, n_seconds))
    n_seconds : int
        K, number of one-second rate holds.
    zero_bin : ZeroBin

    Returns
    -------
    samples : RateSamples
    """
    model = tables.model
    n, d = len(model.quantities), len(RATES)
    m = u.shape[0]
    zeros = zero_bins(model, zero_bin)
    dyn = _dynamic_map(model)
    b0 = initial_bins(tables, u[:, :n])
    v0 = np.empty((m, n))
    for i, (q, edges) in enumerate(zip(model.quantities, model.edges_si)):
        v0[:, i] = b0[:, i] if edges is None else _dequantise(edges, b0[:, i], u[:, n + i], zeros[i])
    steps = u[:, 2 * n:].reshape(m, n_seconds - 1, 3, d)
    rate_bins = np.empty((m, n_seconds, d), dtype=np.int64)
    rates = np.empty((m, n_seconds, d))
    rate_bins[:, 0] = b0[:, [i for i, _ in dyn]]
    rates[:, 0] = v0[:, [i for i, _ in dyn]]
    current = b0.copy()
    resample = np.array([model.resample_rate_per_s[i] for i, _ in dyn])
    for k in range(1, n_seconds):
        new = _transition_bins(tables, current, steps[:, k - 1, 0], dyn)
        redraw = (new != rate_bins[:, k - 1]) | (steps[:, k - 1, 1] < resample)
        for c, (i, _) in enumerate(dyn):
            fresh = _dequantise(model.edges_si[i], new[:, c], steps[:, k - 1, 2, c], zeros[i])
            rates[:, k, c] = np.where(redraw[:, c], fresh, rates[:, k - 1, c])
            current[:, i] = new[:, c]
        rate_bins[:, k] = new
    return RateSamples(b0, v0, rate_bins, rates)


def integrate_tracks(speed0_mps: np.ndarray, altitude0_m: np.ndarray, rates: np.ndarray,
                     substeps: int) -> tuple:
    """Forward-Euler integration of tracks from per-second rates (step 3).

    Parameters
    ----------
    speed0_mps : ndarray, m/s, shape (m,)
    altitude0_m : ndarray, m, shape (m,)
    rates : ndarray, shape (m, K, 3)
        Acceleration (m/s^2), vertical rate (m/s), turn rate (rad/s), each held
        over one second.
    substeps : int
        Integration steps per second (dt = 1 / substeps s).

    Returns
    -------
    north_m, east_m, altitude_m, speed_mps, heading_rad : ndarray, shape (m, K * substeps + 1)
        From north = east = 0, heading 0 (north, clockwise positive).
    """
    m, k_s = rates.shape[:2]
    dt = 1.0 / substeps
    steps = k_s * substeps
    out = [np.empty((m, steps + 1)) for _ in range(5)]
    north, east, alt, speed, psi = out
    north[:, 0] = 0.0
    east[:, 0] = 0.0
    alt[:, 0] = altitude0_m
    speed[:, 0] = speed0_mps
    psi[:, 0] = 0.0
    for s in range(steps):
        a, h, w = (rates[:, s // substeps, c] for c in range(3))
        north[:, s + 1] = north[:, s] + speed[:, s] * np.cos(psi[:, s]) * dt
        east[:, s + 1] = east[:, s] + speed[:, s] * np.sin(psi[:, s]) * dt
        alt[:, s + 1] = alt[:, s] + h * dt
        speed[:, s + 1] = speed[:, s] + a * dt
        psi[:, s + 1] = psi[:, s] + w * dt
    return north, east, alt, speed, psi


def accepted(model: EncounterModel, speed_mps: np.ndarray, altitude_m: np.ndarray) -> np.ndarray:
    """Step 4: True for tracks whose speed stays inside the open airspeed range and altitude >= 0.

    Parameters
    ----------
    model : EncounterModel
    speed_mps, altitude_m : ndarray, shape (m, k)

    Returns
    -------
    ok : ndarray of bool, shape (m,)
    """
    lo, hi = model.airspeed_edges_mps[0], model.airspeed_edges_mps[-1]
    return np.all((speed_mps > lo) & (speed_mps < hi), axis=1) & np.all(altitude_m >= 0.0, axis=1)


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SampledTracks:
    """n tracks sampled from one model (arrays read-only).

    Attributes
    ----------
    model_name : str
    t_s : ndarray, s, shape (k,)
        Sample times 0, dt, ..., duration.
    north_m, east_m, altitude_m : ndarray, m, shape (n, k)
        Position (altitude above ground level).
    speed_mps : ndarray, m/s, shape (n, k)
    heading_rad : ndarray, rad, shape (n, k)
        Clockwise from north, unwrapped (starts at 0).
    rate_t_s : ndarray, s, shape (K,)
        Start of each one-second rate hold.
    acceleration_mps2, vertical_rate_mps, turn_rate_radps : ndarray, shape (n, K)
    rate_bins : ndarray of int, shape (n, K, 3)
        Bins of the three rates (:data:`RATES` order).
    initial_bins : ndarray of int, shape (n, n_variables)
    initial_values : ndarray, SI, shape (n, n_variables)
    attempts : ndarray of int, shape (n,)
        Draws until the track was accepted (step 4).
    """

    model_name: str
    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    altitude_m: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray
    rate_t_s: np.ndarray
    acceleration_mps2: np.ndarray
    vertical_rate_mps: np.ndarray
    turn_rate_radps: np.ndarray
    rate_bins: np.ndarray
    initial_bins: np.ndarray
    initial_values: np.ndarray
    attempts: np.ndarray

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                _read_only(value)

    def __len__(self) -> int:
        return self.north_m.shape[0]


def substeps_of(dt_s: float) -> int:
    """Integration steps per second for ``dt_s``; 1 / dt_s must be a whole number 1..1000.

    Raises
    ------
    InputError
        Key ``dt_s``.
    """
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float)) or not 0 < dt_s <= 1:
        raise InputError(f"must be in (0, 1] s, got {dt_s!r}", key="dt_s")
    m = round(1.0 / dt_s)
    if not 1 <= m <= MAX_SUBSTEPS or abs(m * dt_s - 1.0) > 1e-9:
        raise InputError(f"must divide 1 s into a whole number of steps (1 s / {MAX_SUBSTEPS} at the finest), "
                         f"got {dt_s!r}", key="dt_s")
    return m


def _whole(value, key: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer)) or value != int(value) \
            or not lo <= value <= hi:
        raise InputError(f"must be a whole number in {lo}..{hi}, got {value!r}", key=key)
    return int(value)


def sample_intruder_tracks(model: EncounterModel, n: int, duration_s: float, dt_s: float,
                           rng: np.random.Generator, *, prior: DirichletPrior = DirichletPrior.BDE,
                           zero_bin: ZeroBin = ZeroBin.ZERO) -> SampledTracks:
    """Sample ``n`` tracks of ``duration_s`` seconds from ``model`` (the campaign layer's entry).

    Parameters
    ----------
    model : EncounterModel
    n : int
        Number of tracks, 1 .. :data:`MAX_TRACKS`.
    duration_s : float, s
        Whole seconds, 1 .. :data:`MAX_DURATION_S` (the model steps at 1 s).
    dt_s : float, s
        Integration step; 1 s / dt_s a whole number (1 .. 1000).
    rng : numpy.random.Generator
        Consumes ``rng.integers(0, 2**32, size=(n, 4))`` (one seed per track) and nothing
        else; the same state gives the same tracks bit for bit.
    prior : DirichletPrior
        Added to both networks' counts (default BDe, the authors' choice).
    zero_bin : ZeroBin
        Value of a rate in the bin straddling 0 (default exactly 0, as the reference).

    Returns
    -------
    tracks : SampledTracks

    Raises
    ------
    InputError
        An argument out of range; a track that is rejected :data:`MAX_ATTEMPTS` times
        (file of the model); a draw from an unseen configuration under ``prior=NONE``.
    """
    n = _whole(n, "n", 1, MAX_TRACKS)
    n_seconds = _whole(duration_s, "duration_s", 1, MAX_DURATION_S)
    substeps = substeps_of(dt_s)
    tables = Tables(model, prior)
    length = uniforms_per_track(model, n_seconds)
    seeds = rng.integers(0, 2**32, size=(n, 4), dtype=np.uint64)
    streams: dict = {}  # generators of tracks drawn but not yet accepted (memory: a batch + rejects)
    n_var, k_pts = len(model.quantities), n_seconds * substeps + 1
    res = {"init_b": np.empty((n, n_var), dtype=np.int64), "init_v": np.empty((n, n_var)),
           "rate_b": np.empty((n, n_seconds, 3), dtype=np.int64), "rates": np.empty((n, n_seconds, 3)),
           "track": np.empty((5, n, k_pts))}
    attempts = np.zeros(n, dtype=np.int64)
    pending = np.arange(n)
    while pending.size:
        still = []
        for start in range(0, pending.size, _BATCH):
            idx = pending[start:start + _BATCH]
            gens = [streams.pop(int(i)) if int(i) in streams else np.random.default_rng(seeds[i]) for i in idx]
            u = np.stack([g.random(length) for g in gens])
            rs = sample_rates(tables, u, n_seconds, zero_bin)
            track = integrate_tracks(rs.initial_values[:, model.index_of(Quantity.AIRSPEED)],
                                     rs.initial_values[:, model.index_of(Quantity.ALTITUDE)], rs.rates, substeps)
            ok = accepted(model, track[3], track[2])
            attempts[idx] += 1
            good = idx[ok]
            res["init_b"][good], res["init_v"][good] = rs.initial_bins[ok], rs.initial_values[ok]
            res["rate_b"][good], res["rates"][good] = rs.rate_bins[ok], rs.rates[ok]
            for c in range(5):
                res["track"][c, good] = track[c][ok]
            still.append(idx[~ok])
            streams.update((int(i), g) for i, g, keep in zip(idx, gens, ok) if not keep)
        pending = np.concatenate(still)
        if pending.size and attempts[pending].max() >= MAX_ATTEMPTS:
            raise InputError(f"no track of {n_seconds} s keeps its speed inside the airspeed edges and its altitude "
                             f"above ground in {MAX_ATTEMPTS} draws", file=model.path)
    north, east, alt, speed, psi = res["track"]
    rates = res["rates"]
    return SampledTracks(model_name=model.name, t_s=np.arange(k_pts) / substeps, north_m=north, east_m=east,
                         altitude_m=alt, speed_mps=speed, heading_rad=psi,
                         rate_t_s=np.arange(n_seconds, dtype=float), acceleration_mps2=rates[:, :, 0].copy(),
                         vertical_rate_mps=rates[:, :, 1].copy(), turn_rate_radps=rates[:, :, 2].copy(),
                         rate_bins=res["rate_b"], initial_bins=res["init_b"], initial_values=res["init_v"],
                         attempts=attempts)
