"""The per-period stages of the kinematic chunk, compiled for one encounter (numba).

Each function is the scalar form of one numpy stage, with the same floating-point
expressions in the same order so that the kernel's trajectories follow the numpy
reference's to rounding (the tests hold the results to 1e-9 m):

* :func:`l1_uav` -- :func:`~fwca_fdm.sim.guidance.advance_segments`,
  :func:`~fwca_fdm.sim.guidance.l1_command` and
  :func:`~fwca_fdm.sim.guidance.l1_heading_rate` for one UAV;
* :func:`law_step` -- :func:`~fwca_fdm.law.decide.decide` (Algorithm 1 with every reading
  rule of :mod:`fwca_fdm.law.rules`) for the n UAVs of one encounter under perfect broadcast;
* :func:`arc_at` -- :func:`~fwca_fdm.sim.kinematic.arc_samples` (eq. 1 flown exactly);
* :func:`cross_track` -- :func:`~fwca_fdm.sim.guidance.cross_track_m` for one position.

The numpy functions stay the truth: a change there needs the same change here, and the
equality tests (``tests/test_kernel.py``) fail until it is made.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# Integer codes of the reading rules (fwca_fdm.law.rules), shared with fwca_fdm.sim.kernel.
TURN_PRINTED, TURN_AWAY, TURN_GEOMETRIC = 0, 1, 2
TIE_PRINTED, TIE_SNAP = 0, 1
BUFFER_STRAIGHT, BUFFER_PATH, BUFFER_HOLD = 0, 1, 2
MULTI_MIN, MULTI_MAX = 0, 1
SHARE_HALF, SHARE_FULL = 0, 1

# Layout of the law's scalar parameters (``fp``) and rule codes (``ip``) handed to law_step.
FP_WMAX, FP_R_DETECT, FP_R_SAFE, FP_R_IN, FP_R_OUT, FP_K_PSI, FP_TIE_TOL, FP_HORIZON = range(8)
IP_AVOID, IP_TURN, IP_TIE, IP_BUFFER, IP_MULTI, IP_SHARE, IP_HAS_HORIZON = range(7)

_TINY = 1e-12
_TWO_PI = 2.0 * np.pi


@njit(cache=True)
def clip(x, lo, hi):
    """``np.clip`` of a scalar."""
    return min(max(x, lo), hi)


@njit(cache=True)
def l1_uav(px, py, vx, vy, seg, start, direction, length, cum, n_seg, a, i, l1_m, wmax):
    """L1 command of UAV ``i`` of encounter ``a`` and its (advanced) active segment.

    Parameters
    ----------
    px, py, vx, vy : float, m and m/s
    seg : int
        Active segment before this period.
    start, direction : ndarray, shape (E, n, K, 2)
        :meth:`~fwca_fdm.sim.guidance.PathSet.segments` (indexed in place: a view per call costs
        reference counting).
    length : ndarray, m, shape (E, n, K)
    cum : ndarray, m, shape (E, n, K + 1)
        :attr:`~fwca_fdm.sim.guidance.PathSet.cumulative_m`.
    n_seg : ndarray of int, shape (E, n)
    a, i : int
    l1_m, wmax : float, m and rad/s

    Returns
    -------
    omega_rps : float
    seg : int
    """
    last = n_seg[a, i] - 1
    while seg < last:
        along = ((px - start[a, i, seg, 0]) * direction[a, i, seg, 0]
                 + (py - start[a, i, seg, 1]) * direction[a, i, seg, 1])
        if along >= length[a, i, seg]:
            seg += 1
        else:
            break
    along = (px - start[a, i, seg, 0]) * direction[a, i, seg, 0] + (py - start[a, i, seg, 1]) * direction[a, i, seg, 1]
    s_target = cum[a, i, seg] + max(along, 0.0) + l1_m
    count = 0
    for m in range(1, cum.shape[2]):
        if s_target >= cum[a, i, m]:
            count += 1
    tseg = min(count, last)
    off = s_target - cum[a, i, tseg]
    tx = start[a, i, tseg, 0] + direction[a, i, tseg, 0] * off
    ty = start[a, i, tseg, 1] + direction[a, i, tseg, 1] * off
    lx, ly = tx - px, ty - py
    speed = math.sqrt(vx * vx + vy * vy)
    cross = vx * ly - vy * lx
    dot = vx * lx + vy * ly
    if dot > 0.0 and abs(cross) < 1e-9 * dot:
        eta = cross / dot  # atan2 and sin of an angle below 1e-9 rad: the angle (to rounding)
        sin_eta = eta
    else:
        eta = math.atan2(cross, dot)
        sin_eta = math.sin(eta)
    dist = max(math.sqrt(lx * lx + ly * ly), 1e-6)
    if abs(eta) < np.pi / 2.0:
        omega = 2.0 * speed * sin_eta / dist
    else:
        omega = np.sign(eta) * wmax
    return clip(omega, -wmax, wmax), seg


@njit(cache=True)
def cos_sin(angle, cache, i):
    """``(cos, sin)`` of ``angle``, kept per UAV in ``cache[i] = [angle, cos, sin]``.

    In straight flight the heading (and an arc's mid heading) repeats to the bit period after
    period; its cosine and sine are then reused, not recomputed (the same values).
    """
    if angle != cache[i, 0]:
        cache[i, 0], cache[i, 1], cache[i, 2] = angle, math.cos(angle), math.sin(angle)
    return cache[i, 1], cache[i, 2]


@njit(cache=True)
def arc_at(px, py, psi, omega, speed, tau, cache, i):
    """State of eq. (1) ``tau`` s into a period flown at constant ``omega``: ``(x, y, psi)``.

    ``cache`` as :func:`cos_sin` (UAV ``i``).
    """
    half = 0.5 * omega * tau
    x = np.pi * (half / np.pi)
    if x == 0.0:
        ratio = 1.0  # np.sinc's eps: sin(eps) / eps
    elif abs(x) < 1e-8:
        ratio = 1.0  # sin(x) rounds to x below 2**-26 (the libm's own fast path): x / x
    else:
        ratio = math.sin(x) / x
    chord = speed * tau * ratio
    c, s = cos_sin(psi + half, cache, i)
    h = psi + omega * tau
    if not 0.0 <= h < _TWO_PI:  # within [0, 2 pi) the floor modulo returns h itself
        h = h % _TWO_PI
    return px + chord * c, py + chord * s, h


@njit(cache=True)
def cross_track(px, py, start, delta, len2, upper, real, a, i):
    """Distance of one position to the polyline of UAV ``i`` of encounter ``a`` (last segment extended), m.

    ``start, delta`` of shape (E, n, K, 2), ``len2, upper, real`` of shape (E, n, K):
    :attr:`~fwca_fdm.sim.guidance.PathSet.feet`.
    """
    best = np.inf
    for s in range(start.shape[2]):
        if not real[a, i, s]:
            continue
        rx, ry = px - start[a, i, s, 0], py - start[a, i, s, 1]
        t = (rx * delta[a, i, s, 0] + ry * delta[a, i, s, 1]) / len2[a, i, s]
        t = min(max(t, 0.0), upper[a, i, s])
        ex, ey = rx - t * delta[a, i, s, 0], ry - t * delta[a, i, s, 1]
        d = math.sqrt(ex * ex + ey * ey)
        if d < best:
            best = d
    return best


@njit(cache=True)
def _gamma(px, py, vx, vy):
    """:func:`~fwca_fdm.law.geometry.gamma` of one pair, rad."""
    pn = math.sqrt(px * px + py * py)
    vn = math.sqrt(vx * vx + vy * vy)
    if pn > _TINY and vn > _TINY:
        return math.acos(clip((px * vx + py * vy) / (pn * vn), -1.0, 1.0))
    return np.pi / 2.0


@njit(cache=True)
def _rho(px, py, vx, vy, psi_i, ip, fp):
    """:func:`~fwca_fdm.law.decide.turn_direction` of one pair, +-1."""
    psi_rho = math.atan2(-py, -px) - psi_i
    printed = 1.0 if psi_rho % _TWO_PI < np.pi else -1.0
    rel = (psi_rho + np.pi) % _TWO_PI - np.pi
    tol = fp[FP_TIE_TOL]
    turn = ip[IP_TURN]
    if turn == TURN_GEOMETRIC:
        pn = math.sqrt(px * px + py * py)
        vn = math.sqrt(vx * vx + vy * vy)
        pd = pn if pn > 0 else 1.0
        vd = vn if vn > 0 else 1.0
        phx, phy, vhx, vhy = px / pd, py / pd, vx / vd, vy / vd
        c = phx * vhx + phy * vhy
        a = psi_i + np.pi / 2.0
        s = (phx - c * vhx) * math.cos(a) + (phy - c * vhy) * math.sin(a)
        if abs(s) < math.sin(tol):
            return 1.0 if abs(rel) <= np.pi / 2.0 else -1.0
        return 1.0 if s > 0 else -1.0
    rho = printed if turn == TURN_PRINTED else -printed
    if ip[IP_TIE] == TIE_SNAP:
        if abs(rel) < tol:
            rho = 1.0
        if abs(rel) > np.pi - tol:
            rho = -1.0
    return rho


@njit(cache=True)
def law_step(pos, vel, psi, omega_nom, latch, last, fp, ip, cmd, dist, conflict):
    """One control period of Algorithm 1 for the n UAVs of one encounter (perfect broadcast).

    Parameters
    ----------
    pos, vel : ndarray, m and m/s, shape (n, 2)
    psi, omega_nom : ndarray, rad and rad/s, shape (n,)
    latch : ndarray of bool, shape (n, n)
        The law's latch, updated in place.
    last : ndarray, rad/s, shape (n,)
        Last emergency command, updated in place.
    fp, ip : ndarray
        Scalar parameters and rule codes (``FP_*``, ``IP_*``).
    cmd : ndarray, rad/s, shape (n,)
        Out: the saturated command.
    dist : ndarray, m, shape (n, n); conflict : ndarray of bool, shape (n, n)
        Scratch.

    Returns
    -------
    n_danger : int
        UAVs in danger mode after this period.
    """
    n = pos.shape[0]
    wmax = fp[FP_WMAX]
    r_safe2 = 2.0 * fp[FP_R_SAFE]
    for i in range(n):
        for j in range(n):
            conflict[i, j] = False
            px, py = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
            d = math.sqrt(px * px + py * py)
            dist[i, j] = d
            if i == j or not d <= fp[FP_R_DETECT]:
                dist[i, j] = np.nan  # not valid: never a threat (every test below is False)
                continue
            vx, vy = vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1]
            g_lim = np.pi - math.asin(clip(fp[FP_R_SAFE] * 2.0 / max(d, _TINY), 0.0, 1.0))
            c = not (d > r_safe2 and _gamma(px, py, vx, vy) <= g_lim)
            if c and ip[IP_HAS_HORIZON] == 1:
                vv = vx * vx + vy * vy
                t_cpa = -(px * vx + py * vy) / vv if vv > _TINY else 0.0
                c = t_cpa <= fp[FP_HORIZON]
            conflict[i, j] = c
    if ip[IP_AVOID] == 0:
        for i in range(n):
            cmd[i] = clip(omega_nom[i], -wmax, wmax)
        return 0
    n_danger = 0
    for i in range(n):
        was = False
        for j in range(n):
            was = was or latch[i, j]
        entry = fp[FP_R_OUT] if was else fp[FP_R_IN]
        danger = False
        n_pos, n_neg, n_active = 0, 0, 0
        u_plus = np.inf if ip[IP_MULTI] == MULTI_MIN else 0.0
        u_minus = u_plus
        for j in range(n):
            d = dist[i, j]
            # valid pairs only (dist is NaN otherwise, so every comparison is False)
            keep = (latch[i, j] or (conflict[i, j] and d <= entry)) and d <= fp[FP_R_OUT]
            latch[i, j] = keep
            danger = danger or keep
            if keep and conflict[i, j]:
                n_active += 1
                px, py = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
                vx, vy = vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1]
                rho = _rho(px, py, vx, vy, psi[i], ip, fp)
                g = _gamma(px, py, vx, vy)
                share = g - np.pi / 2.0 if ip[IP_SHARE] == SHARE_FULL else 0.5 * g - np.pi / 4.0
                mag = abs(rho * fp[FP_K_PSI] * share)
                if rho > 0:
                    n_pos += 1
                    u_plus = min(u_plus, mag) if ip[IP_MULTI] == MULTI_MIN else max(u_plus, mag)
                elif rho < 0:
                    n_neg += 1
                    u_minus = min(u_minus, mag) if ip[IP_MULTI] == MULTI_MIN else max(u_minus, mag)
        balance = n_pos - n_neg
        if balance > 0:
            emergency = u_plus if np.isfinite(u_plus) else 0.0
        elif balance < 0:
            emergency = -(u_minus if np.isfinite(u_minus) else 0.0)
        else:
            emergency = 0.0
        if ip[IP_BUFFER] == BUFFER_STRAIGHT:
            in_buffer = 0.0
        elif ip[IP_BUFFER] == BUFFER_PATH:
            in_buffer = omega_nom[i]
        else:
            in_buffer = last[i]
        if danger and n_active > 0:
            raw = emergency
            last[i] = emergency
        elif danger:
            raw = in_buffer
        else:
            raw = omega_nom[i]
        cmd[i] = clip(raw, -wmax, wmax)
        n_danger += 1 if danger else 0
    return n_danger
