"""speed_aware variants: R_c^i of eq. (25) from the broadcast speeds, per pair."""
import math

import numpy as np
import pytest

from fwca_fdm.campaign.config import parse_campaign
from fwca_fdm.campaign.encounters import sample_chunk, to_scenarios
from fwca_fdm.law.decide import decide, pair_radii
from fwca_fdm.law.params import RC_SPEED_SCALE_MAX, LawParams
from fwca_fdm.law.variants import get_variant
from fwca_fdm.sim.batch import run_batch, run_batch_reference

P = LawParams()
TAU_TURN = (math.pi / 4.0) / P.omega_max_rps


def _head_on(distance_m, speed_mps):
    pos = np.array([[0.0, 0.0], [distance_m, 0.0]])
    vel = np.array([[speed_mps, 0.0], [-speed_mps, 0.0]])
    return pos, vel, np.array([0.0, math.pi])


def _danger(variant, distance_m, speed_mps):
    pos, vel, psi = _head_on(distance_m, speed_mps)
    eff = variant.effective_params(P)
    d = decide(pos, vel, psi, np.broadcast_to(pos, (2, 2, 2)), np.broadcast_to(vel, (2, 2, 2)),
               ~np.eye(2, dtype=bool), np.zeros(2), variant.initial_state(2), eff, variant)
    return bool(d.danger[0])


def test_radius_is_eq_25_with_the_broadcast_speeds():
    v = get_variant("speed_aware")
    eff = v.effective_params(P)
    own = np.array([[19.0, 0.0], [0.0, 23.0], [15.0, 0.0]])
    nb = np.broadcast_to(own, (3, 3, 2))
    r_in, r_out = pair_radii(own, nb, eff, v)
    speeds = np.linalg.norm(own, axis=-1)
    expected = 2 * P.r_safe_m + TAU_TURN * np.maximum(speeds[:, None] + speeds[None, :], 2 * P.speed_mps)
    assert np.allclose(r_in, expected, rtol=0, atol=1e-9)
    assert np.allclose(r_out - r_in, P.r_conflict_out_m - P.r_conflict_in_m, atol=1e-12)
    # at the nominal speed it is rc_closing's 79.74 m; the flown parameters carry the ceiling
    assert r_in[0, 0] == pytest.approx(get_variant("rc_closing").effective_params(P).r_conflict_in_m, abs=1e-9)
    assert eff.r_conflict_out_m >= r_out.max() and eff.r_detect_m >= eff.r_conflict_out_m
    cap = 2 * P.r_safe_m + TAU_TURN * 2 * P.speed_mps * RC_SPEED_SCALE_MAX
    assert eff.r_conflict_in_m == pytest.approx(cap, abs=1e-9)


def test_radius_grows_with_the_broadcast_speed():
    """Head-on at 85 m: inside eq. (25) for two 23 m/s UAVs (90.2 m), outside it at 19 m/s (79.7 m)."""
    fast, closing = get_variant("speed_aware"), get_variant("rc_closing")
    assert _danger(fast, 85.0, 23.0) and not _danger(closing, 85.0, 23.0)
    assert not _danger(fast, 85.0, 19.0)
    # the lag-aware stack grows the same way over combined_rc_lag's radius
    lag = 0.2666
    stacked, base = get_variant("combined_speed_lag"), get_variant("combined_rc_lag")
    eff = stacked.effective_params(P, heading_lag_s=lag)
    own = np.array([[23.0, 0.0], [-23.0, 0.0]])
    r_in, _ = pair_radii(own, np.broadcast_to(own, (2, 2, 2)), eff, stacked)
    assert r_in[0, 1] == pytest.approx(2 * P.r_safe_m + (TAU_TURN + lag) * 46.0, abs=1e-9)
    assert r_in[0, 1] > base.effective_params(P, heading_lag_s=lag).r_conflict_in_m


def test_chunk_equals_reference_for_speed_aware():
    cfg = parse_campaign({"name": "s", "seed": 4, "chunk": 8, "duration_s": 20.0,
                          "encounter": {"t_cpa_min_s": 8.0, "t_cpa_max_s": 12.0, "min_start_separation_m": 210.0,
                                        "hmd_max_m": 60.0, "proposal_edges_m": [30.0], "proposal_weights": [0.5, 0.5]}})
    scenarios = to_scenarios(cfg, sample_chunk(cfg, 0))
    law = get_variant("speed_aware")
    ref = run_batch_reference(scenarios, "kinematic", law)
    fast = run_batch(scenarios, "kinematic", law)
    assert np.allclose(fast.min_separation_m, ref.min_separation_m, rtol=0, atol=1e-9)
    assert np.allclose(fast.danger_time_s, ref.danger_time_s, rtol=0, atol=1e-9)


def test_stacks_differ_in_their_one_place():
    from dataclasses import fields

    def diff(a, b):
        return {f.name for f in fields(a) if f.name not in ("name", "summary", "departs_from")
                and getattr(a, f.name) != getattr(b, f.name)}

    assert diff(get_variant("speed_aware"), get_variant("rc_closing")) == {"rc_speed"}
    assert diff(get_variant("combined_speed_lag"), get_variant("combined_rc_lag")) == {"rc_speed"}
    assert diff(get_variant("combined_speed_lag_margin"), get_variant("combined_speed_lag")) == {"miss_margin_m"}
    assert get_variant("combined_speed_lag_margin").miss_margin_m == get_variant("margin").miss_margin_m
