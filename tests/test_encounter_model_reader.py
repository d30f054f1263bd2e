"""The encounter-model reader: the vendored files, SI edges, and precise errors on malformed files."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fwca_fdm.errors import InputError
from fwca_fdm.resources import encounter_models_dir
from fwca_fdm.scenario.encounter_model.reader import (SECTIONS, Quantity, bundled_models, parse_model,
                                                      read_model)
from fwca_fdm.scenario.encounter_model.validation import count_marginals, network_joint, network_marginals
from fwca_fdm.scenario.encounter_model.tables import DirichletPrior

BUNDLED = ("glider_v1", "paraglider_v1", "paramotor_v1", "uncor_1200only_fwse_v1p2",
           "uncor_1200only_rotorcraft_v1p2")

# A small valid model: L -> v, three independent rates, each t+1 rate depends on its own value at t.
TINY = r'''# labels_initial
"L", "v", "\dot v", "\dot h", "\dot \psi"
# G_initial
0 1 0 0 0
0 0 0 0 0
0 0 0 0 0
0 0 0 0 0
0 0 0 0 0
# r_initial
2 2 3 3 3
# N_initial
30 70 5 25 60 40 10 80 10 10 80 10 10 80 10
# labels_transition
"L", "v", "\dot v(t)", "\dot h(t)", "\dot \psi(t)", "\dot v(t+1)", "\dot h(t+1)", "\dot \psi(t+1)"
# G_transition
0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 0
0 0 0 0 0 1 0 0
0 0 0 0 0 0 1 0
0 0 0 0 0 0 0 1
0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 0
# r_transition
2 2 3 3 3 3 3 3
# N_transition
90 10 0 5 90 5 0 10 90 90 10 0 5 90 5 0 10 90 90 10 0 5 90 5 0 10 90
# boundaries
0 500 1000
10 20 40
-1 -0.5 0.5 1
-600 -300 300 600
-6 -3 3 6
# resample_rates
0 0 0.1 0.2 0.3
'''


def write(tmp_path, text, name="model.txt"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_tiny_model_parses_into_the_documented_structure(tmp_path):
    m = read_model(write(tmp_path, TINY))
    assert m.name == "model"
    assert m.initial.labels == ("L", "v", "\\dot v", "\\dot h", "\\dot \\psi")
    assert m.initial.parents == ((), (0,), (), (), ())
    assert m.initial.bins == (2, 2, 3, 3, 3)
    # v's block is stored column by column: the counts of v given L = bin 0, then given L = bin 1
    np.testing.assert_array_equal(m.initial.counts[1], [[5, 25], [60, 40]])
    assert m.temporal_map == ((2, 5), (3, 6), (4, 7))
    assert m.transition.parents[5] == (2,) and m.transition.counts[2] is None
    np.testing.assert_array_equal(m.transition.counts[5], [[90, 10, 0], [5, 90, 5], [0, 10, 90]])
    assert m.resample_rate_per_s == (0.0, 0.0, 0.1, 0.2, 0.3)
    assert m.edges_si[0] is not None and not m.initial.counts[0].flags.writeable


def test_si_edges_are_the_file_edges_converted_once():
    m = read_model("uncor_1200only_fwse_v1p2")
    assert m.quantities[:2] == (Quantity.GEOGRAPHIC_DOMAIN, Quantity.AIRSPACE_CLASS)
    assert m.edges_si[0] is None and m.edges_si[1] is None
    np.testing.assert_allclose(m.altitude_edges_m, np.array([50, 500, 1200, 3000, 5000]) * 0.3048, rtol=1e-15)
    assert m.airspeed_edges_mps[-1] == pytest.approx(300 * 1852 / 3600, rel=1e-15)
    assert m.acceleration_edges_mps2[0] == pytest.approx(-2 * 1852 / 3600, rel=1e-15)
    assert m.vertical_rate_edges_mps[-1] == pytest.approx(2000 * 0.3048 / 60, rel=1e-15)   # 10.16 m/s
    assert m.turn_rate_edges_radps[-1] == pytest.approx(math.radians(8), rel=1e-15)
    np.testing.assert_array_equal(m.edges_file[3], [0, 30, 60, 90, 120, 140, 165, 250, 300])


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_files_read_and_their_tables_agree_with_each_other(name):
    m = read_model(name)
    n = len(m.quantities)
    assert len(m.temporal_map) == 3 and len(m.transition.labels) == n + 3
    for i in range(n):
        assert m.initial.counts[i].shape == (m.initial.n_configs(i), m.initial.bins[i])
    # every block counts the same tracks, and the network implies the normalised counts
    totals = {int(c.sum()) for c in m.initial.counts}
    assert len(totals) == 1
    for exact, counted in zip(network_marginals(m.initial, DirichletPrior.NONE), count_marginals(m.initial)):
        np.testing.assert_allclose(exact, counted, rtol=0, atol=1e-12)


def test_bundled_folder_ships_the_licence_and_is_in_the_wheel():
    folder = encounter_models_dir()
    assert {p.stem for p in bundled_models()} == set(BUNDLED)
    assert "BSD 2-Clause" in (folder / "LICENSE").read_text()
    assert (folder / "DISTRIBUTION.md").is_file() and (folder / "README.md").is_file()
    pyproject = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())
    include = pyproject["tool"]["hatch"]["build"]["targets"]["wheel"]["force-include"]
    assert include["encounter_models"] == "fwca_fdm/_data/encounter_models"


def test_unknown_model_names_the_bundled_ones(tmp_path):
    with pytest.raises(InputError, match="not a bundled model.*glider_v1") as e:
        read_model("no_such_model")
    assert e.value.file == "no_such_model"
    with pytest.raises(InputError, match="no such file"):
        read_model(tmp_path / "missing.txt")


def _edit(old, new, count=1):
    assert TINY.count(old) >= count, old
    return TINY.replace(old, new, count)


N_INIT = "30 70 5 25 60 40 10 80 10 10 80 10 10 80 10"
BAD = {
    "missing_section": (_edit("# r_initial\n2 2 3 3 3\n", ""), "r_initial", "missing"),
    "unknown_section": (_edit("# boundaries", "# edges"), "edges", "unknown section"),
    "duplicate_section": (TINY + "# resample_rates\n0 0 0 0 0\n", "resample_rates", "appears twice"),
    "text_before_header": ("hello\n" + TINY, "labels_initial", "before the first section"),
    "unquoted_label": (_edit('"L", "v"', 'L, "v"'), "labels_initial", "quoted"),
    "duplicate_label": (_edit('"L", "v", "\\dot v"', '"L", "L", "\\dot v"'), "labels_initial", "appears twice"),
    "unknown_label": (_edit('"L", "v", "\\dot v", "\\dot h"', '"L", "w", "\\dot v", "\\dot h"'),
                      "labels_initial", "unknown variable 'w'"),
    "graph_not_binary": (_edit("0 1 0 0 0\n", "0 2 0 0 0\n"), "G_initial", "integer 0..1"),
    "graph_short_row": (_edit("0 1 0 0 0\n", "0 1 0 0\n"), "G_initial", "expected 5 entries"),
    "graph_cycle": (_edit("0 1 0 0 0\n0 0 0 0 0\n", "0 1 0 0 0\n1 0 0 0 0\n"), "G_initial", "cycle"),
    "graph_missing_row": (_edit("0 0 0 0 0\n# r_initial", "# r_initial"), "G_initial", "expected 5 lines"),
    "bins_fraction": (_edit("# r_initial\n2 2 3", "# r_initial\n2 2.5 3"), "r_initial", "integer 1..1000"),
    "bins_zero": (_edit("# r_initial\n2 2 3", "# r_initial\n0 2 3"), "r_initial", "integer 1..1000"),
    "counts_short": (_edit(N_INIT, N_INIT[:-3]), "N_initial", "expected 15 counts"),
    "counts_negative": (_edit(N_INIT, N_INIT.replace("30 70", "30 -70")), "N_initial", "integer >= 0"),
    "counts_text": (_edit(N_INIT, N_INIT.replace("30 70", "30 x")), "N_initial", "'x' is not a number"),
    "counts_nan": (_edit(N_INIT, N_INIT.replace("30 70", "30 nan")), "N_initial", "not finite"),
    "counts_all_zero": (_edit(N_INIT, "30 70 5 25 60 40 0 0 0 10 80 10 10 80 10"), "N_initial", "no counts at all"),
    "transition_label": (_edit('"\\dot v(t)", "\\dot h(t)"', '"\\dot v", "\\dot h(t)"'), "labels_transition",
                         "expected '\\dot v(t)'"),
    "transition_missing_next": (_edit('"\\dot v(t+1)"', '"\\dot w(t+1)"'), "labels_transition",
                                "no '\\dot v(t+1)'"),
    "parent_of_given": (_edit("0 0 0 0 0 0 0 0\n0 0 0 0 0 0 0 0\n0 0 0 0 0 1",
                              "0 0 1 0 0 0 0 0\n0 0 0 0 0 0 0 0\n0 0 0 0 0 1"), "G_transition", "cannot have parents"),
    "transition_bins": (_edit("2 2 3 3 3 3 3 3", "2 2 3 3 3 3 3 2"), "r_transition", "has 2 bins"),
    "edges_count": (_edit("10 20 40\n", "10 20 40 50\n"), "boundaries", "3 edges are needed, got 4"),
    "edges_order": (_edit("10 20 40\n", "10 40 20\n"), "boundaries", "strictly increasing"),
    "edges_star": (_edit("10 20 40\n", "*\n"), "boundaries", "not categorical"),
    "edges_lines": (_edit("-6 -3 3 6\n", ""), "boundaries", "expected 5 lines"),
    "rates_range": (_edit("0 0 0.1 0.2 0.3", "0 0 0.1 0.2 1.3"), "resample_rates", "in [0, 1]"),
    "rates_count": (_edit("0 0 0.1 0.2 0.3", "0 0 0.1 0.2"), "resample_rates", "expected 5 rates"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_file_names_file_section_and_problem(case, tmp_path):
    text, section, problem = BAD[case]
    path = write(tmp_path, text)
    with pytest.raises(InputError) as e:
        read_model(path)
    msg = str(e.value)
    assert e.value.file == str(path) and e.value.key == section, msg
    assert msg.startswith(f"{path}: {section}: ") and problem in msg, msg
    assert "\n" not in msg


def test_every_section_is_required():
    for name in SECTIONS:
        start = TINY.index(f"# {name}\n")
        nxt = TINY.find("# ", start + 2)
        text = TINY[:start] + (TINY[nxt:] if nxt >= 0 else "")
        with pytest.raises(InputError) as e:
            parse_model(text, path="m.txt")
        assert e.value.key == name and "missing" in e.value.problem, str(e.value)


def test_windows_line_endings_and_blank_lines_are_accepted():
    a = parse_model(TINY, path="a.txt")
    b = parse_model(TINY.replace("\n", "\r\n").replace("# boundaries", "\n# boundaries"), path="a.txt")
    for x, y in zip(a.initial.counts, b.initial.counts):
        np.testing.assert_array_equal(x, y)
    assert a.resample_rate_per_s == b.resample_rate_per_s


@pytest.mark.parametrize("name", BUNDLED)
def test_transition_blocks_are_read_with_the_files_own_configuration_order(name):
    # A t+1 rate whose parents are all time-t variables counts its parent configurations on
    # (nearly) the same data as the initial network, so those counts, indexed first parent
    # fastest, must reproduce the initial network's joint of the parents; any other reading of
    # the blocks (last parent fastest) is far off.
    m = read_model(name)
    n = len(m.quantities)
    joint = network_joint(m.initial, DirichletPrior.NONE)
    checked = 0
    for _, j in m.temporal_map:
        parents = m.transition.parents[j]
        if any(p >= n for p in parents):
            continue
        totals = m.transition.counts[j].sum(axis=1) / m.transition.counts[j].sum()
        marginal = joint.sum(axis=tuple(k for k in range(n) if k not in parents))
        assert 0.5 * np.abs(marginal.ravel(order="F") - totals).sum() < 0.02
        assert 0.5 * np.abs(marginal.ravel(order="C") - totals).sum() > 0.5
        checked += 1
    assert checked >= 1
