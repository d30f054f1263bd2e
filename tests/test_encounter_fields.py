"""The encounter model's optional fields: approach-angle range, relative-speed acceptance, one-sided miss,
per-UAV speed ranges; each validated at the boundary and documented with the code's range."""
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from fwca_fdm.campaign.config import (
    ENCOUNTER_CHOICES,
    ENCOUNTER_FLAGS,
    ENCOUNTER_KEYS,
    SPEED_RANGE_MPS,
    parse_campaign,
)
from fwca_fdm.campaign.encounters import sample_chunk
from fwca_fdm.cli import main
from fwca_fdm.errors import InputError

DOCS = (Path(__file__).resolve().parents[1] / "docs" / "campaigns.md").read_text()
BASE = {"name": "f", "seed": 5, "chunk": 4000}


def cfg(**enc):
    return parse_campaign({**json.loads(json.dumps(BASE)), "encounter": enc})


def test_default_stream_is_unchanged_by_the_new_fields():
    """Setting every new key to its default draws the very same encounters (old campaigns stay valid)."""
    a = sample_chunk(cfg(), 0)
    b = sample_chunk(cfg(approach_angle_min_deg=0.0, approach_angle_max_deg=180.0, relative_speed_acceptance=True,
                         miss_one_sided=False, equipage="all"), 0)
    c = sample_chunk(cfg(speed_ranges_mps=[[15.0, 23.0], [15.0, 23.0]]), 0)
    for f in a.__dataclass_fields__:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
        assert np.array_equal(getattr(a, f), getattr(c, f)), f
    assert cfg().config_hash() == cfg(miss_one_sided=False, equipage="all").config_hash()
    assert cfg().config_hash() != cfg(miss_one_sided=True).config_hash()


def test_approach_angle_range():
    enc = sample_chunk(cfg(approach_angle_min_deg=120.0, approach_angle_max_deg=150.0), 0)
    assert enc.approach_angle_deg.min() >= 120.0 - 1e-9 and enc.approach_angle_deg.max() <= 150.0 + 1e-9
    assert enc.approach_angle_deg.min() < 123.0 and enc.approach_angle_deg.max() > 147.0
    # both signs of the relative heading (intruder from the left and from the right)
    rel = np.mod(enc.psi_rad[:, 1] - enc.psi_rad[:, 0], 2 * math.pi)
    assert 0.4 < np.mean(rel < math.pi) < 0.6


def test_relative_speed_acceptance_switch():
    """On: the angle density is proportional to |v_rel| (few same-heading encounters); off: uniform."""
    on = sample_chunk(cfg(min_start_separation_m=35.0), 0).approach_angle_deg
    off = sample_chunk(cfg(min_start_separation_m=35.0, relative_speed_acceptance=False), 0).approach_angle_deg
    # with equal speeds |v_rel| = 2 v sin(chi/2): P(chi < 30 deg) is ~3.4 % weighted, 1/6 uniform
    assert abs(np.mean(off < 30.0) - 1.0 / 6.0) < 0.025
    assert np.mean(on < 30.0) < 0.07
    assert abs(np.mean(off) - 90.0) < 3.0 and np.mean(on) > 105.0


def test_one_sided_miss_distance():
    enc = sample_chunk(cfg(miss_one_sided=True), 0)
    assert (enc.miss_m >= 0.0).all()
    # the weights stay unbiased for the one-sided real density: E[w] = 1, E[w 1{hmd < 30}] = 30 / 500
    assert abs(enc.weight.mean() - 1.0) < 4 * enc.weight.std() / math.sqrt(len(enc))
    hit = enc.weight * (enc.miss_m[:, 0] < 30.0)
    assert abs(hit.mean() - 0.06) < 4 * hit.std() / math.sqrt(len(enc))
    two = sample_chunk(cfg(), 0)
    assert (two.miss_m < 0).any()


def test_per_uav_speed_ranges():
    enc = sample_chunk(cfg(speed_ranges_mps=[[15.0, 16.0], [22.0, 23.0]]), 0)
    assert enc.speed_mps[:, 0].min() >= 15.0 and enc.speed_mps[:, 0].max() <= 16.0
    assert enc.speed_mps[:, 1].min() >= 22.0 and enc.speed_mps[:, 1].max() <= 23.0
    conv = parse_campaign({**BASE, "chunk": 200, "encounter": {"n_uav": 3, "min_start_separation_m": 60.0,
                                                              "speed_ranges_mps": [[15, 16], [18, 19], [22, 23]]}})
    v = sample_chunk(conv, 0).speed_mps
    for i, (lo, hi) in enumerate([(15, 16), (18, 19), (22, 23)]):
        assert v[:, i].min() >= lo and v[:, i].max() <= hi


BAD = [
    ({"approach_angle_min_deg": -1.0}, "encounter.approach_angle_min_deg", "must be in"),
    ({"approach_angle_max_deg": 181.0}, "encounter.approach_angle_max_deg", "must be in"),
    ({"approach_angle_min_deg": 100.0, "approach_angle_max_deg": 90.0}, "encounter.approach_angle_min_deg", "exceeds"),
    ({"relative_speed_acceptance": 1}, "encounter.relative_speed_acceptance", "true or false"),
    ({"miss_one_sided": "yes"}, "encounter.miss_one_sided", "true or false"),
    ({"speed_ranges_mps": [[15.0, 23.0]]}, "encounter.speed_ranges_mps", "2 [low, high] pairs"),
    ({"speed_ranges_mps": [[15.0, 23.0], [20.0, 19.0]]}, "encounter.speed_ranges_mps[1]", "low <= high"),
    ({"speed_ranges_mps": [[15.0, 23.0], [0.5, 19.0]]}, "encounter.speed_ranges_mps[1]", "1 <= low"),
    ({"speed_ranges_mps": [[15.0, 23.0], [15.0, 23.0]], "speed_min_mps": 15.0}, "encounter.speed_ranges_mps",
     "not both"),
    ({"equipage": "half"}, "encounter.equipage", "one of"),
    ({"n_uav": 3, "min_start_separation_m": 60.0, "approach_angle_max_deg": 90.0},
     "encounter.approach_angle_max_deg", "pairwise"),
]


@pytest.mark.parametrize("table, key, problem", BAD)
def test_bad_values_are_refused_with_their_key(table, key, problem, tmp_path, capsys):
    with pytest.raises(InputError) as err:
        cfg(**table)
    assert key in str(err.value) and problem in str(err.value)
    f = tmp_path / "bad.toml"
    lines = [f"{k} = {json.dumps(v)}" for k, v in table.items()]
    f.write_text('name = "bad"\n[encounter]\n' + "\n".join(lines).replace("True", "true") + "\n")
    assert main(["campaign", str(f), "--out", str(tmp_path / "o")]) == 2
    out = capsys.readouterr().err.strip().splitlines()
    assert len(out) == 1 and key in out[0]
    assert not (tmp_path / "o").exists()


def test_docs_state_the_codes_ranges():
    rows = {m.group(1): m.group(0) for m in re.finditer(r"\| `\[encounter\]` `(\w+)` \|[^\n]*", DOCS)}
    for key in ("approach_angle_min_deg", "approach_angle_max_deg"):
        default, (lo, hi), _ = ENCOUNTER_KEYS[key]
        assert f"| {default:g} | {lo:g} – {hi:g}°" in rows[key], rows[key]
    for key, default in ENCOUNTER_FLAGS.items():
        assert f"| {str(default).lower()} | true / false" in rows[key]
    enum, default = ENCOUNTER_CHOICES["equipage"]
    assert f'| `"{default.value}"` | ' + ", ".join(f'`"{e.value}"`' for e in enum) in rows["equipage"]
    assert f"{SPEED_RANGE_MPS[0]:g} ≤ low ≤ high ≤ {SPEED_RANGE_MPS[1]:g} m/s" in rows["speed_ranges_mps"]
