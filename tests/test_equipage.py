"""Equipage: only UAV 0 runs the law (law wrapper), on every simulator path and in campaigns."""
import json

import numpy as np
import pytest

from fwca_fdm.campaign.config import parse_campaign
from fwca_fdm.campaign.encounters import sample_chunk, to_scenarios
from fwca_fdm.campaign.executors import PoolExecutor
from fwca_fdm.campaign.runner import run_campaign
from fwca_fdm.cli import main
from fwca_fdm.law.equipage import Equipage, OwnshipEquipped, equipped
from fwca_fdm.law.interface import Law
from fwca_fdm.law.params import LawParams
from fwca_fdm.law.registry import get_law
from fwca_fdm.sim.batch import run_batch, run_batch_reference
from fwca_fdm.sim.registry import run_scenario

SMALL = {"name": "eq", "encounters": 60, "seed": 3, "chunk": 60, "duration_s": 20.0, "variants": ["combined"],
         "stats": {"resamples": 200},
         "encounter": {"t_cpa_min_s": 8.0, "t_cpa_max_s": 12.0, "min_start_separation_m": 210.0}}


def _cfg(**enc):
    data = json.loads(json.dumps(SMALL))
    data["encounter"].update(enc)
    return parse_campaign(data)


def test_wrapper_keeps_uav0_and_hands_the_others_back_to_their_paths():
    """Head-on pair inside R_c^i: UAV 0 gets the inner law's command, UAV 1 the saturated path command."""
    params = LawParams()
    law = get_law("combined")
    wrapped = OwnshipEquipped(law)
    assert isinstance(wrapped, Law) and wrapped.name == "combined@ownship" and wrapped.kind == "variant"
    pos = np.array([[0.0, 0.0], [50.0, 1.0]])
    vel = np.array([[19.0, 0.0], [-19.0, 0.0]])
    psi = np.array([0.0, np.pi])
    nb_pos, nb_vel = np.broadcast_to(pos, (2, 2, 2)), np.broadcast_to(vel, (2, 2, 2))
    valid = ~np.eye(2, dtype=bool)
    nominal = np.array([0.1, 2.0])  # UAV 1's path command beyond omega_max: saturated
    eff = law.effective_params(params)
    inner = law.decide(pos, vel, psi, nb_pos, nb_vel, valid, nominal, law.initial_state(2), eff)
    dec = wrapped.decide(pos, vel, psi, nb_pos, nb_vel, valid, nominal, wrapped.initial_state(2), eff)
    assert inner.danger.all()  # everyone equipped: both avoid
    assert dec.omega_cmd_rps[0] == inner.omega_cmd_rps[0] and dec.danger[0]
    assert dec.omega_cmd_rps[1] == eff.omega_max_rps and dec.omega_raw_rps[1] == 2.0
    assert not dec.danger[1] and dec.n_conflicts[1] == 0 and not dec.conflict[1].any()
    assert equipped(law, Equipage.ALL) is law


@pytest.mark.parametrize("name", ["combined", "mvp"])
def test_unequipped_intruder_flies_its_path_and_chunk_equals_reference(name):
    cfg = _cfg()
    enc = sample_chunk(cfg, 0).take(6)
    scenarios = to_scenarios(cfg, enc)
    law = OwnshipEquipped(get_law(name))
    ref = run_batch_reference(scenarios, "kinematic", law)
    fast = run_batch(scenarios, "kinematic", law)
    assert np.allclose(fast.min_separation_m, ref.min_separation_m, rtol=0, atol=1e-9)
    for sc in scenarios[:3]:
        own = run_scenario(sc, "kinematic", law)
        nominal = run_scenario(sc, "kinematic", get_law("none"))
        assert np.array_equal(own.pos_m[:, 1], nominal.pos_m[:, 1])  # the intruder never manoeuvres
        assert not own.danger[:, 1].any()


def test_ownship_equipage_raises_the_risk_ratio(tmp_path):
    """Only one of the two UAVs avoids: the risk ratio of combined is larger than with both equipped."""
    all_ = run_campaign(_cfg(), tmp_path / "a", executor=PoolExecutor(1), progress=False, write_report=False)
    own = run_campaign(_cfg(equipage="ownship"), tmp_path / "o", executor=PoolExecutor(1), progress=False,
                       write_report=False)
    ra, ro = (s["results"]["kinematic"]["combined"] for s in (all_, own))
    assert ra["nmac_count_nominal"] == ro["nmac_count_nominal"] > 0
    assert ro["risk_ratio"] > ra["risk_ratio"]


def test_cli_equipage_overrides_the_file_and_refuses_a_bad_value(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text('name = "eq"\nencounters = 20\nchunk = 20\nduration_s = 20.0\nvariants = ["combined"]\n'
                 '[encounter]\nt_cpa_min_s = 8.0\nt_cpa_max_s = 12.0\nmin_start_separation_m = 210.0\n'
                 'equipage = "all"\n')
    assert main(["campaign", str(f), "--out", str(tmp_path / "o"), "--workers", "1", "--equipage", "ownship",
                 "--json"]) == 0
    capsys.readouterr()
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["config"]["encounter"]["equipage"] == "ownship"
    assert main(["campaign", str(f), "--out", str(tmp_path / "p"), "--equipage", "some"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "encounter.equipage" in err[0] and "ownship" in err[0]
    assert not (tmp_path / "p").exists()
