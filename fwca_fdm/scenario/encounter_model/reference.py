"""The slow truth of :mod:`.sampler`: one attempt of one track, scalar Python loops.

Written from the description in :mod:`.sampler` (not from its code), on the same
uniforms and the same tables; the tests hold the vectorised sampler equal to it
(bins and rates bit for bit, positions at 1e-9, since ``math.cos`` and ``np.cos``
may differ in the last bit).
"""
from __future__ import annotations

import math

from fwca_fdm.scenario.encounter_model.reader import Quantity
from fwca_fdm.scenario.encounter_model.sampler import RATES, ZeroBin
from fwca_fdm.scenario.encounter_model.tables import Tables


def _pick(row, u: float) -> int:
    if math.isnan(row[-1]):
        raise ValueError("draw from a configuration without counts")
    b = 0
    while u >= row[b]:
        b += 1
    return b


def _config(network, i: int, bins: list) -> int:
    j, stride = 0, 1
    for p in network.parents[i]:
        j += bins[p] * stride
        stride *= network.bins[p]
    return j


def _value(edges, b: int, u: float, zero_bin: ZeroBin, dynamic: bool) -> float:
    lo, hi = float(edges[b]), float(edges[b + 1])
    if zero_bin is ZeroBin.ZERO and dynamic and lo < 0 < hi:
        return 0.0
    return lo + (hi - lo) * u


def reference_track(tables: Tables, u, n_seconds: int, substeps: int, zero_bin: ZeroBin) -> dict:
    """One attempt of one track.

    Parameters
    ----------
    tables : Tables
    u : sequence of float, shape (uniforms_per_track(model, n_seconds),)
    n_seconds : int
    substeps : int
    zero_bin : ZeroBin

    Returns
    -------
    track : dict
        ``initial_bins``, ``initial_values`` (lists, per variable), ``rate_bins`` and
        ``rates`` (K lists of 3, RATES order), ``north_m``, ``east_m``, ``altitude_m``,
        ``speed_mps``, ``heading_rad`` (lists of K * substeps + 1), ``accepted`` (bool).
    """
    model = tables.model
    net0, net1 = model.initial, model.transition
    n = len(model.quantities)
    u = [float(x) for x in u]
    bins = [0] * n
    for i in net0.order:
        bins[i] = _pick(tables.initial[i][_config(net0, i, bins)], u[i])
    initial = list(bins)
    values = []
    for i, q in enumerate(model.quantities):
        edges = model.edges_si[i]
        values.append(float(bins[i]) if edges is None else _value(edges, bins[i], u[n + i], zero_bin, q.dynamic))
    tmap = dict(model.temporal_map)
    dyn = [model.index_of(q) for q in RATES]
    rate_bins = [[bins[i] for i in dyn]]
    rates = [[values[i] for i in dyn]]
    pos = 2 * n
    d = len(RATES)
    for _ in range(1, n_seconds):
        draw_bin, draw_keep, draw_value = u[pos:pos + d], u[pos + d:pos + 2 * d], u[pos + 2 * d:pos + 3 * d]
        pos += 3 * d
        x = bins + [0] * (len(net1.labels) - n)
        for j in net1.order:
            if j >= n:
                c = [tmap[i] for i in dyn].index(j)
                x[j] = _pick(tables.transition[j][_config(net1, j, x)], draw_bin[c])
        new_bins, new_rates = [], []
        for c, i in enumerate(dyn):
            b = x[tmap[i]]
            if b != rate_bins[-1][c] or draw_keep[c] < model.resample_rate_per_s[i]:
                new_rates.append(_value(model.edges_si[i], b, draw_value[c], zero_bin, True))
            else:
                new_rates.append(rates[-1][c])
            new_bins.append(b)
            bins[i] = b
        rate_bins.append(new_bins)
        rates.append(new_rates)
    dt = 1.0 / substeps
    north, east = [0.0], [0.0]
    alt = [values[model.index_of(Quantity.ALTITUDE)]]
    speed = [values[model.index_of(Quantity.AIRSPEED)]]
    psi = [0.0]
    for s in range(n_seconds * substeps):
        a, h, w = rates[s // substeps]
        north.append(north[-1] + speed[-1] * math.cos(psi[-1]) * dt)
        east.append(east[-1] + speed[-1] * math.sin(psi[-1]) * dt)
        alt.append(alt[-1] + h * dt)
        speed.append(speed[-1] + a * dt)
        psi.append(psi[-1] + w * dt)
    lo, hi = float(model.airspeed_edges_mps[0]), float(model.airspeed_edges_mps[-1])
    ok = all(lo < v < hi for v in speed) and all(z >= 0.0 for z in alt)
    return {"initial_bins": initial, "initial_values": values, "rate_bins": rate_bins,
            "rates": rates, "north_m": north, "east_m": east, "altitude_m": alt, "speed_mps": speed,
            "heading_rad": psi, "accepted": ok}

