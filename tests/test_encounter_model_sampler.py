"""The encounter-model sampler: the files' own counts, bin edges, the slow reference, determinism."""
import dataclasses
import math
from functools import lru_cache

import numpy as np
import pytest

from fwca_fdm.errors import InputError
from fwca_fdm.scenario.encounter_model import sampler
from fwca_fdm.scenario.encounter_model.reader import Quantity, parse_model, read_model
from fwca_fdm.scenario.encounter_model.reference import reference_track
from fwca_fdm.scenario.encounter_model.sampler import (RATES, ZeroBin, accepted, integrate_tracks,
                                                       sample_initial_bins, sample_intruder_tracks, sample_rates,
                                                       uniforms_per_track)
from fwca_fdm.scenario.encounter_model.tables import DirichletPrior, Tables, probabilities
from fwca_fdm.scenario.encounter_model.validation import (count_marginals, marginal_chi_square,
                                                          network_joint)
from test_encounter_model_reader import BUNDLED, TINY

#: samples per file for the goodness-of-fit checks; with a fixed seed the verdict is fixed,
#: and P_ALPHA is small enough that a correct sampler passes at practically every seed
N_SAMPLES = 200_000
P_ALPHA = 1e-4
SEED = 20261217


@lru_cache(maxsize=None)
def model(name):
    return read_model(name)


@lru_cache(maxsize=None)
def initial_samples(name):
    return sample_initial_bins(model(name), N_SAMPLES, np.random.default_rng(SEED))


# --------------------------------------------------------------------------- initial network

@pytest.mark.parametrize("name", BUNDLED)
def test_initial_marginals_match_the_normalised_counts(name):
    m, bins = model(name), initial_samples(name)
    for i, p in enumerate(count_marginals(m.initial)):
        res = marginal_chi_square(bins[:, i], p)
        assert res.n_samples == N_SAMPLES and res.dof >= 1
        assert res.p_value > P_ALPHA, (m.initial.labels[i], res)


@pytest.mark.parametrize("name", BUNDLED)
def test_the_marginal_check_fails_against_a_shuffled_table(name):
    m, bins = model(name), initial_samples(name)
    rng = np.random.default_rng(1)
    for i, p in enumerate(count_marginals(m.initial)):
        shuffled = rng.permutation(p)
        while np.allclose(shuffled, p):
            shuffled = rng.permutation(p)
        assert marginal_chi_square(bins[:, i], shuffled).p_value < 1e-12, m.initial.labels[i]


@pytest.mark.parametrize("name", BUNDLED)
def test_initial_joint_matches_the_network(name):
    # the marginals alone would pass a sampler that ignores the parents
    m, bins = model(name), initial_samples(name)
    joint = network_joint(m.initial, DirichletPrior.BDE)
    flat = np.ravel_multi_index(tuple(bins.T), joint.shape)
    assert marginal_chi_square(flat, joint.ravel()).p_value > P_ALPHA
    rng = np.random.default_rng(2)
    independent = np.stack([rng.choice(len(p), size=N_SAMPLES, p=p) for p in count_marginals(m.initial)], axis=1)
    flat = np.ravel_multi_index(tuple(independent.T), joint.shape)
    assert marginal_chi_square(flat, joint.ravel()).p_value < 1e-12


def test_a_sampler_drawing_from_a_shuffled_table_fails_the_check():
    m = model("paramotor_v1")
    i = m.index_of(Quantity.AIRSPEED)  # airspeed given the altitude layer
    counts = list(m.initial.counts)
    counts[i] = counts[i][:, ::-1].copy()
    wrong = dataclasses.replace(m, initial=dataclasses.replace(m.initial, counts=tuple(counts)))
    bins = sample_initial_bins(wrong, 50_000, np.random.default_rng(SEED))
    assert marginal_chi_square(bins[:, i], count_marginals(m.initial)[i]).p_value < 1e-12
    assert marginal_chi_square(bins[:, i], count_marginals(wrong.initial)[i]).p_value > P_ALPHA


def test_bde_prior_makes_an_unseen_configuration_uniform_and_none_refuses_it(tmp_path):
    # \dot v(t) = bin 2 is common initially, but its transition column is all zero
    text = TINY.replace("90 10 0 5 90 5 0 10 90 90", "90 10 0 5 90 5 0 0 0 90", 1)
    m = parse_model(text, path=str(tmp_path / "unseen.txt"))
    p = probabilities(m.transition, 5, DirichletPrior.BDE)
    np.testing.assert_allclose(p[2], [1 / 3] * 3, rtol=1e-15)
    np.testing.assert_allclose(p[0], (np.array([90, 10, 0]) + 1 / 9) / (100 + 3 / 9), rtol=1e-15)
    np.testing.assert_allclose(probabilities(m.transition, 5, DirichletPrior.ONE)[0], np.array([91, 11, 1]) / 103,
                               rtol=1e-15)
    np.testing.assert_allclose(probabilities(m.transition, 5, DirichletPrior.NONE)[0], [0.9, 0.1, 0.0], rtol=1e-15)
    assert np.isnan(probabilities(m.transition, 5, DirichletPrior.NONE)[2]).all()
    tracks = sample_intruder_tracks(m, 50, 10, 1.0, np.random.default_rng(0))
    assert (tracks.rate_bins[:, 0, 0] == 2).any()
    with pytest.raises(InputError, match="parent configuration 2 has no counts") as e:
        sample_intruder_tracks(m, 50, 10, 1.0, np.random.default_rng(0), prior=DirichletPrior.NONE)
    assert e.value.key == "N_transition" and e.value.file == str(tmp_path / "unseen.txt")


# --------------------------------------------------------------------------- tracks

@pytest.mark.parametrize("name", BUNDLED)
def test_track_rates_stay_inside_their_bins_and_the_model_edges(name):
    m = model(name)
    tr = sample_intruder_tracks(m, 100, 90, 0.5, np.random.default_rng(3))
    assert tr.north_m.shape == (100, 181) and tr.acceleration_mps2.shape == (100, 90)
    np.testing.assert_array_equal(tr.t_s, np.arange(181) * 0.5)
    for c, q in enumerate(RATES):
        values = (tr.acceleration_mps2, tr.vertical_rate_mps, tr.turn_rate_radps)[c]
        edges = m.edges_si[m.index_of(q)]
        b = tr.rate_bins[:, :, c]
        assert np.all(values >= edges[0]) and np.all(values <= edges[-1])
        zero = (edges[b] < 0) & (edges[b + 1] > 0)
        assert np.all(values[zero] == 0.0)                         # the reference's zero bin
        assert np.all((values[~zero] >= edges[b][~zero]) & (values[~zero] <= edges[b + 1][~zero]))
    v = m.airspeed_edges_mps
    assert np.all((tr.speed_mps > v[0]) & (tr.speed_mps < v[-1])) and np.all(tr.altitude_m >= 0)
    alt = m.altitude_edges_m
    assert np.all((tr.altitude_m[:, 0] >= alt[0]) & (tr.altitude_m[:, 0] <= alt[-1]))
    assert np.all(tr.attempts >= 1)
    # the track is the integral of its rates (dt = 0.5 s, rates held over each second)
    np.testing.assert_allclose(np.diff(tr.speed_mps, axis=1), 0.5 * np.repeat(tr.acceleration_mps2, 2, axis=1),
                               atol=1e-12)
    np.testing.assert_allclose(np.diff(tr.heading_rad, axis=1), 0.5 * np.repeat(tr.turn_rate_radps, 2, axis=1),
                               atol=1e-12)
    step = np.hypot(np.diff(tr.north_m, axis=1), np.diff(tr.east_m, axis=1))
    np.testing.assert_allclose(step, 0.5 * tr.speed_mps[:, :-1], rtol=1e-12)


def test_zero_bin_option_uniform_draws_inside_the_zero_bin():
    m = model("uncor_1200only_fwse_v1p2")
    zero = sample_intruder_tracks(m, 100, 30, 1.0, np.random.default_rng(4))
    uni = sample_intruder_tracks(m, 100, 30, 1.0, np.random.default_rng(4), zero_bin=ZeroBin.UNIFORM)
    edges = m.turn_rate_edges_radps
    in_zero_bin = uni.rate_bins[:, :, 2] == int(np.flatnonzero((edges[:-1] < 0) & (edges[1:] > 0))[0])
    assert in_zero_bin.mean() > 0.5 and np.all(zero.turn_rate_radps[zero.rate_bins[:, :, 2] == 3] == 0.0)
    w = uni.turn_rate_radps[in_zero_bin]
    assert np.all(w != 0.0) and np.all(np.abs(w) < math.radians(1.5)) and w.std() > math.radians(0.5)


def test_resample_rate_redraws_within_the_bin_at_its_rate():
    # high and only speeding up: no track is rejected, so none biases the counts below
    text = TINY.replace("0 500 1000\n", "10000 20000 30000\n").replace("10 20 40\n", "100 200 4000\n")
    m = parse_model(text.replace("-1 -0.5 0.5 1\n", "0.01 0.02 0.03 0.04\n"), path="tiny.txt")
    tr = sample_intruder_tracks(m, 200, 200, 1.0, np.random.default_rng(5), zero_bin=ZeroBin.UNIFORM)
    assert np.all(tr.attempts == 1)
    for c, rate in enumerate((0.1, 0.2, 0.3)):
        b, x = tr.rate_bins[:, :, c], (tr.acceleration_mps2, tr.vertical_rate_mps, tr.turn_rate_radps)[c]
        same_bin = b[:, 1:] == b[:, :-1]
        changed = x[:, 1:] != x[:, :-1]
        assert np.all(changed[~same_bin])                        # a new bin always brings a new value
        frac = changed[same_bin].mean()                         # else redrawn with the file's rate
        n = same_bin.sum()
        assert abs(frac - rate) < 5 * math.sqrt(rate * (1 - rate) / n), (c, frac, n)


def test_same_seed_same_tracks_and_track_i_does_not_depend_on_n():
    m = model("paramotor_v1")
    a = sample_intruder_tracks(m, 8, 40, 0.25, np.random.default_rng(9))
    b = sample_intruder_tracks(m, 8, 40, 0.25, np.random.default_rng(9))
    c = sample_intruder_tracks(m, 3, 40, 0.25, np.random.default_rng(9))
    d = sample_intruder_tracks(m, 8, 40, 0.25, np.random.default_rng(10))
    for f in ("north_m", "east_m", "altitude_m", "speed_mps", "heading_rad", "turn_rate_radps", "initial_bins",
              "attempts"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
        assert np.array_equal(getattr(a, f)[:3], getattr(c, f)), f
    assert not np.array_equal(a.north_m, d.north_m)


@pytest.mark.parametrize("name,zero_bin", [("paramotor_v1", ZeroBin.ZERO), ("uncor_1200only_fwse_v1p2", ZeroBin.ZERO),
                                           ("glider_v1", ZeroBin.UNIFORM)])
def test_vectorised_sampler_equals_the_one_track_reference(name, zero_bin):
    m = model(name)
    tables = Tables(m, DirichletPrior.BDE)
    k, substeps = 25, 4
    u = np.random.default_rng(11).random((6, uniforms_per_track(m, k)))
    rs = sample_rates(tables, u, k, zero_bin)
    track = integrate_tracks(rs.initial_values[:, m.index_of(Quantity.AIRSPEED)],
                             rs.initial_values[:, m.index_of(Quantity.ALTITUDE)], rs.rates, substeps)
    ok = accepted(m, track[3], track[2])
    for j in range(u.shape[0]):
        ref = reference_track(tables, u[j], k, substeps, zero_bin)
        assert rs.initial_bins[j].tolist() == ref["initial_bins"]
        assert rs.initial_values[j].tolist() == ref["initial_values"]            # bit for bit
        assert rs.rate_bins[j].tolist() == ref["rate_bins"]
        assert rs.rates[j].tolist() == ref["rates"]
        for c, key in enumerate(("north_m", "east_m", "altitude_m", "speed_mps", "heading_rad")):
            np.testing.assert_allclose(track[c][j], ref[key], rtol=0, atol=1e-9)
        assert bool(ok[j]) == ref["accepted"]


# --------------------------------------------------------------------------- integration, rejection, arguments

def test_integration_against_analytic_motion():
    v0, h0 = np.array([20.0]), np.array([100.0])
    k = 30
    straight = np.zeros((1, k, 3))
    n, e, h, v, psi = integrate_tracks(v0, h0, straight, 10)
    t = np.arange(k * 10 + 1) / 10
    np.testing.assert_allclose(n[0], 20.0 * t, rtol=1e-12)
    assert np.all(e == 0) and np.all(h == 100.0) and np.all(v == 20.0)
    climb_accel = np.zeros((1, k, 3))
    climb_accel[..., 0], climb_accel[..., 1] = 0.5, 2.0
    n, e, h, v, psi = integrate_tracks(v0, h0, climb_accel, 10)
    np.testing.assert_allclose(v[0], 20.0 + 0.5 * t, rtol=1e-12)
    np.testing.assert_allclose(h[0], 100.0 + 2.0 * t, rtol=1e-12)
    # Euler: sum of v_j dt = v0 t + a t^2 / 2 - a t dt / 2
    np.testing.assert_allclose(n[0], 20.0 * t + 0.25 * t ** 2 - 0.025 * t, rtol=1e-12, atol=1e-9)
    turn = np.zeros((1, k, 3))
    turn[..., 2] = math.radians(6.0)                             # a right turn
    w, fine = math.radians(6.0), 1000
    n, e, h, v, psi = integrate_tracks(v0, h0, turn, fine)
    t = np.arange(k * fine + 1) / fine
    r = 20.0 / w
    assert np.max(np.hypot(n[0] - r * np.sin(w * t), e[0] - r * (1 - np.cos(w * t)))) < 20.0 * 30 / fine
    assert e[0, -1] > 0 and psi[0, -1] == pytest.approx(w * 30, rel=1e-12)


def test_rejection_of_tracks_leaving_the_airspeed_range_or_the_ground():
    m = model("glider_v1")
    lo, hi = m.airspeed_edges_mps[0], m.airspeed_edges_mps[-1]
    speed = np.full((4, 3), 10.0)
    alt = np.full((4, 3), 50.0)
    speed[1, 2], speed[2, 1], alt[3, 2] = lo, hi, -0.1
    assert accepted(m, speed, alt).tolist() == [True, False, False, False]


def test_a_model_whose_tracks_are_always_rejected_is_an_error(monkeypatch):
    monkeypatch.setattr(sampler, "accepted", lambda m, speed, alt: np.zeros(speed.shape[0], dtype=bool))
    monkeypatch.setattr(sampler, "MAX_ATTEMPTS", 20)
    with pytest.raises(InputError, match="in 20 draws") as e:
        sample_intruder_tracks(model("paramotor_v1"), 2, 5, 1.0, np.random.default_rng(0))
    assert e.value.file == model("paramotor_v1").path


@pytest.mark.parametrize("kwargs,key", [({"n": 0}, "n"), ({"n": 2.5}, "n"), ({"duration_s": 0}, "duration_s"),
                                        ({"duration_s": 10.5}, "duration_s"), ({"dt_s": 0.3}, "dt_s"),
                                        ({"dt_s": 0.0}, "dt_s"), ({"dt_s": 2.0}, "dt_s"),
                                        ({"dt_s": 1e-4}, "dt_s"), ({"n": True}, "n")])
def test_bad_arguments_are_input_errors(kwargs, key):
    args = {"n": 2, "duration_s": 10, "dt_s": 0.1} | kwargs
    with pytest.raises(InputError) as e:
        sample_intruder_tracks(model("paramotor_v1"), args["n"], args["duration_s"], args["dt_s"],
                               np.random.default_rng(0))
    assert e.value.key == key


def test_sampled_arrays_are_read_only():
    tr = sample_intruder_tracks(model("paramotor_v1"), 2, 5, 1.0, np.random.default_rng(0))
    with pytest.raises(ValueError):
        tr.north_m[0, 0] = 1.0
    assert len(tr) == 2 and tr.model_name == "paramotor_v1"


def _exact_next(m, prior, current):
    """P(t+1 bins in RATES order | bins at t), by enumerating the transition network."""
    import itertools

    n = len(m.quantities)
    dyn = [dict(m.temporal_map)[m.index_of(q)] for q in RATES]
    net = m.transition
    p = np.zeros([net.bins[j] for j in dyn])
    table = {j: probabilities(net, j, prior) for j in dyn}
    for combo in itertools.product(*(range(net.bins[j]) for j in dyn)):
        x = list(current) + [0] * (len(net.labels) - n)
        for j, b in zip(dyn, combo):
            x[j] = b
        prob = 1.0
        for j in dyn:
            config = sum(x[q] * s for q, s in zip(net.parents[j], net.strides(j)))
            prob *= table[j][config, x[j]]
        p[combo] = prob
    return p


@pytest.mark.parametrize("name", ["uncor_1200only_fwse_v1p2", "glider_v1", "paramotor_v1"])
def test_one_second_transitions_match_the_transition_counts(name):
    m = model(name)
    tables = Tables(m, DirichletPrior.BDE)
    states = initial_samples(name)
    state = states[0]                                # a state the model actually produces
    exact = _exact_next(m, DirichletPrior.BDE, state)
    assert exact.sum() == pytest.approx(1.0, abs=1e-12)
    draws = 50_000
    nxt = sampler.transition_bins(tables, np.tile(state, (draws, 1)), np.random.default_rng(SEED).random((draws, 3)))
    flat = np.ravel_multi_index(tuple(nxt.T), exact.shape)
    assert marginal_chi_square(flat, exact.ravel()).p_value > P_ALPHA
    # the check fails against the transitions of another state (a sampler reading the wrong column)
    other = next(s for s in states if tuple(s) != tuple(state))
    assert marginal_chi_square(flat, _exact_next(m, DirichletPrior.BDE, other).ravel()).p_value < 1e-12
    if any(p >= len(m.quantities) for j in (dict(m.temporal_map)[m.index_of(q)] for q in RATES)
           for p in m.transition.parents[j]):
        # ... and against independent rates where a t+1 rate depends on another one
        independent = np.einsum("i,j,k->ijk", exact.sum((1, 2)), exact.sum((0, 2)), exact.sum((0, 1)))
        assert marginal_chi_square(flat, independent.ravel()).p_value < 1e-5
