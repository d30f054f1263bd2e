"""Placing sampled intruder tracks at CPA (the LL uncorrelated pairing geometry)."""
import math

import numpy as np
import pytest

from fwca_fdm.scenario.encounter_model.pairing import place_at_cpa
from fwca_fdm.scenario.encounter_model.reader import read_model
from fwca_fdm.scenario.encounter_model.sampler import integrate_tracks, sample_intruder_tracks


def _own(n, t_cpa, speed, heading):
    vel = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    return np.array([[100.0, -50.0]] * n), vel


def test_straight_tracks_meet_at_exactly_the_drawn_miss_distance_at_t_cpa():
    n, k, sub = 4, 60, 10
    rates = np.zeros((n, k, 3))
    north, east, alt, speed, psi = integrate_tracks(np.array([30.0, 45.0, 20.0, 60.0]), np.full(n, 300.0), rates, sub)
    t = np.arange(k * sub + 1) / sub
    t_cpa = np.array([20.0, 30.0, 25.5, 40.0])
    own_speed, own_psi = np.array([18.0, 22.0, 15.0, 20.0]), np.radians([0.0, 75.0, 200.0, -120.0])
    own_pos, own_vel = _own(n, t_cpa, own_speed, own_psi)
    chi = np.radians([90.0, 180.0, -45.0, 10.0])
    hmd, vmd = np.array([40.0, -120.0, 0.0, 250.0]), np.array([15.0, -30.0, 0.0, 100.0])
    p = place_at_cpa(t, north, east, alt, psi, speed, t_cpa_s=t_cpa, own_position_m=own_pos,
                     own_velocity_mps=own_vel, own_altitude_m=np.full(n, 120.0), approach_angle_rad=chi,
                     hmd_m=hmd, vmd_m=vmd)
    own_n = own_pos[:, :1] + own_vel[:, :1] * (t - t_cpa[:, None])
    own_e = own_pos[:, 1:] + own_vel[:, 1:] * (t - t_cpa[:, None])
    d = np.hypot(p.north_m - own_n, p.east_m - own_e)
    k_cpa = np.rint(t_cpa * sub).astype(int)
    rows = np.arange(n)
    np.testing.assert_allclose(d[rows, k_cpa], np.abs(hmd), atol=1e-9)
    assert np.all(d >= np.abs(hmd)[:, None] - 1e-9)                       # the closest approach
    np.testing.assert_allclose(np.angle(np.exp(1j * (p.heading_rad[rows, k_cpa] - own_psi - chi))), 0.0, atol=1e-12)
    np.testing.assert_allclose(p.altitude_m[rows, k_cpa], 120.0 + vmd, atol=1e-12)
    # the sign of hmd: along (-v_rel_east, v_rel_north)
    v_int = speed[rows, k_cpa][:, None] * np.stack([np.cos(own_psi + chi), np.sin(own_psi + chi)], axis=1)
    v_rel = v_int - own_vel
    rel = np.stack([p.north_m[rows, k_cpa] - own_pos[:, 0], p.east_m[rows, k_cpa] - own_pos[:, 1]], axis=1)
    np.testing.assert_allclose(rel[:, 0] * -v_rel[:, 1] + rel[:, 1] * v_rel[:, 0],
                               hmd * np.linalg.norm(v_rel, axis=1), atol=1e-7)


def test_placement_is_a_rigid_motion_of_a_sampled_track():
    m = read_model("uncor_1200only_rotorcraft_v1p2")
    tr = sample_intruder_tracks(m, 20, 90, 0.5, np.random.default_rng(2))
    n = len(tr)
    rng = np.random.default_rng(3)
    t_cpa = rng.integers(10, 80, size=n).astype(float)
    own_pos, own_vel = _own(n, t_cpa, np.full(n, 19.0), rng.uniform(0, 2 * np.pi, n))
    p = place_at_cpa(tr.t_s, tr.north_m, tr.east_m, tr.altitude_m, tr.heading_rad, tr.speed_mps, t_cpa_s=t_cpa,
                     own_position_m=own_pos, own_velocity_mps=own_vel, own_altitude_m=np.full(n, 100.0),
                     approach_angle_rad=rng.uniform(-np.pi, np.pi, n), hmd_m=rng.uniform(-300, 300, n),
                     vmd_m=rng.uniform(-50, 50, n))
    step = lambda a, b: np.hypot(np.diff(a, axis=1), np.diff(b, axis=1))
    np.testing.assert_allclose(step(p.north_m, p.east_m), step(tr.north_m, tr.east_m), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.diff(p.heading_rad, axis=1), np.diff(tr.heading_rad, axis=1), atol=1e-12)
    np.testing.assert_allclose(np.diff(p.altitude_m, axis=1), np.diff(tr.altitude_m, axis=1), atol=1e-9)
    # the direction of motion follows the rotated heading (a rotation, not a reflection)
    heading_of_steps = np.arctan2(np.diff(p.east_m, axis=1), np.diff(p.north_m, axis=1))
    moving = tr.speed_mps[:, :-1] > 1.0
    err = np.angle(np.exp(1j * (heading_of_steps - p.heading_rad[:, :-1])))
    assert np.all(np.abs(err[moving]) < 1e-9)


def test_bad_placements_are_refused():
    rates = np.zeros((1, 10, 3))
    north, east, alt, speed, psi = integrate_tracks(np.array([20.0]), np.array([100.0]), rates, 1)
    t = np.arange(11.0)
    kw = dict(own_position_m=[[0.0, 0.0]], own_altitude_m=[100.0], hmd_m=[10.0], vmd_m=[0.0])
    with pytest.raises(ValueError, match="sample times"):
        place_at_cpa(t, north, east, alt, psi, speed, t_cpa_s=[4.5], own_velocity_mps=[[20.0, 0.0]],
                     approach_angle_rad=[math.pi / 2], **kw)
    with pytest.raises(ValueError, match="no relative motion"):
        place_at_cpa(t, north, east, alt, psi, speed, t_cpa_s=[5.0], own_velocity_mps=[[20.0, 0.0]],
                     approach_angle_rad=[0.0], **kw)
