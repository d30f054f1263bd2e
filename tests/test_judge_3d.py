"""Vertical judging volumes (issue 20 item 1, judging only): NMAC and well clear as cylinders."""
import math

import numpy as np
import pytest

from fwca_fdm.errors import InputError
from fwca_fdm.law.params import LawParams
from fwca_fdm.scenario.judge import Judge, loss_of_well_clear_3d, nmac_3d


def test_defaults_are_unbounded_and_reproduce_planar_judging_exactly():
    j = Judge.for_params(LawParams())
    assert j.planar and j.nmac_vertical_m == math.inf and j.well_clear_vertical_m == math.inf
    rng = np.random.default_rng(0)
    h = rng.uniform(0, 200, size=1000)
    v = rng.uniform(-5000, 5000, size=1000)
    v[:10] = np.nan                                   # a planar judge never looks at it
    np.testing.assert_array_equal(nmac_3d(h, v, j), h < j.nmac_m)
    np.testing.assert_array_equal(loss_of_well_clear_3d(h, v, j), h < j.well_clear_m)


def test_vertical_separation_prevents_an_nmac():
    j = Judge.for_params(LawParams(), nmac_vertical_m=15.0, well_clear_vertical_m=60.0)
    assert not j.planar and j.nmac_m == 30.0
    assert nmac_3d(0.0, 50.0, j).item() is False          # 50 m above, straight over the top
    assert nmac_3d(0.0, -50.0, j).item() is False         # below: the sign does not matter
    assert nmac_3d(0.0, 14.9, j).item() is True
    assert nmac_3d(0.0, 15.0, j).item() is False          # strict, like the horizontal bar
    assert nmac_3d(30.0, 0.0, j).item() is False
    assert loss_of_well_clear_3d(0.0, 50.0, j).item() is True and loss_of_well_clear_3d(0.0, 60.0, j).item() is False


def test_nmac_needs_both_at_the_same_time():
    # horizontal minimum while 100 m apart vertically; vertically level later, when 400 m apart
    j = Judge(30.0, 55.0, nmac_vertical_m=15.0)
    t = np.linspace(0, 60, 601)
    horizontal = np.abs(20.0 * (t - 20.0))
    vertical = 100.0 - 2.0 * t
    assert horizontal.min() < j.nmac_m and np.abs(vertical).min() < j.nmac_vertical_m
    assert not nmac_3d(horizontal, vertical, j).any()
    assert nmac_3d(horizontal, np.zeros_like(vertical), j).any()


def test_broadcasting_over_pairs():
    j = Judge(30.0, 55.0, nmac_vertical_m=15.0)
    out = nmac_3d(np.zeros((4, 3)), np.array([0.0, 20.0, -5.0]), j)
    assert out.shape == (4, 3) and out[:, 0].all() and not out[:, 1].any() and out[:, 2].all()


@pytest.mark.parametrize("kw,key", [({"nmac_vertical_m": 0.0}, "nmac_vertical_m"),
                                    ({"nmac_vertical_m": -3.0}, "nmac_vertical_m"),
                                    ({"nmac_vertical_m": math.nan}, "nmac_vertical_m"),
                                    ({"nmac_vertical_m": 20000.0}, "nmac_vertical_m"),
                                    ({"well_clear_vertical_m": -math.inf}, "well_clear_vertical_m"),
                                    ({"nmac_vertical_m": True}, "nmac_vertical_m"),
                                    ({"nmac_vertical_m": 30.0, "well_clear_vertical_m": 20.0},
                                     "well_clear_vertical_m")])
def test_bad_vertical_bounds_are_refused(kw, key):
    with pytest.raises(InputError) as e:
        Judge(30.0, 55.0, **kw)
    assert e.value.key == key
