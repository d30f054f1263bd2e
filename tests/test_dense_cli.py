"""`fwca generate --dense N` and the dense path of `fwca run` (automatic above DENSE_AUTO_N, or forced)."""
import json

import numpy as np
import pytest

from fwca_fdm.cli.main import main
from fwca_fdm.errors import InputError
from fwca_fdm.scenario.files import load_scenario
from fwca_fdm.scenario.parse import parse_scenario
from fwca_fdm.sim.dense import DENSE_AUTO_N


def test_generate_dense_writes_seeded_loadable_file(tmp_path, capsys):
    assert main(["generate", "--dense", "300", "--out", str(tmp_path / "a"), "--seed", "4",
                 "--density-per-km2", "30", "--duration-s", "5"]) == 0
    assert main(["generate", "--dense", "300", "--out", str(tmp_path / "b"), "--seed", "4",
                 "--density-per-km2", "30", "--duration-s", "5"]) == 0
    fa, fb = tmp_path / "a" / "dense_300_s4.toml", tmp_path / "b" / "dense_300_s4.toml"
    assert fa.read_bytes() == fb.read_bytes()
    sc = load_scenario(fa)
    assert sc.n == 300 and sc.duration_s == 5.0 and sc.seed == 4
    # density: 300 UAVs / 30 per km^2 = 10 km^2, a square of side sqrt(10) km
    assert np.abs(sc.positions_m()).max() <= np.sqrt(10.0) * 500.0
    assert np.abs(sc.positions_m()).max() > 0.9 * np.sqrt(10.0) * 500.0


def test_generate_dense_bad_count_exits_2(tmp_path, capsys):
    assert main(["generate", "--dense", "0", "--out", str(tmp_path)]) == 2
    assert "dense" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_run_takes_dense_path_automatically_above_threshold(tmp_path, capsys):
    main(["generate", "--dense", str(DENSE_AUTO_N + 1), "--out", str(tmp_path), "--duration-s", "3"])
    capsys.readouterr()
    scen = tmp_path / f"dense_{DENSE_AUTO_N + 1}_s0.toml"
    out = tmp_path / "run"
    assert main(["run", str(scen), "--variant", "combined", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["path"] == "dense" and summary["n_uav"] == DENSE_AUTO_N + 1
    assert (out / "summary.json").is_file() and (out / "pairs.csv").is_file()
    traj = np.load(out / "trajectory.npz")
    assert traj["pos_m"].shape == (4, DENSE_AUTO_N + 1, 2)  # t = 0, 1, 2, 3 s
    # --no-dense flies the one-scenario simulator: its metrics, its files.
    out2 = tmp_path / "run2"
    assert main(["run", str(scen), "--variant", "combined", "--out", str(out2), "--json", "--no-dense"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert "path" not in metrics and (out2 / "metrics.json").is_file()
    assert metrics["min_separation_m"] == summary["min_separation_m"]


def test_run_dense_forced_on_small_scenario_and_log_off(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "crossing_90", "--dense", "--log-interval-s", "-1", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["path"] == "dense" and summary["n_uav"] == 2
    assert np.load(out / "trajectory.npz")["pos_m"].shape[0] == 0
    assert main(["run", "crossing_90", "--dense", "--model", "fdm", "--out", str(tmp_path / "f")]) == 2


def test_schema_start_distance_check_reports_first_pair():
    """The k-d tree check reports the same (first) offending UAV as the old double loop."""
    uav = lambda k, x: {"id": f"U{k}", "position_m": [x, 0.0], "heading_deg": 0.0,  # noqa: E731
                        "path_m": [[x, 0.0], [x + 100.0, 0.0]]}
    data = {"duration_s": 1.0, "uav": [uav(0, 0.0), uav(1, 100.0), uav(2, 210.0), uav(3, 120.0), uav(4, 25.0)]}
    with pytest.raises(InputError) as exc:
        parse_scenario(data)
    # pairs within 30 m: (3, 1) at 20 m and (4, 0) at 25 m; the loop meets i = 3 first
    assert exc.value.key == "uav[3].position_m" and "'U1'" in exc.value.problem
    data["uav"][3]["position_m"] = [130.0, 0.0]  # exactly 2 R_s from U1: still rejected (<=)
    with pytest.raises(InputError, match="30.0 m from 'U1'"):
        parse_scenario(data)
