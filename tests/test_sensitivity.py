"""fwca sensitivity: the shift/gap arithmetic, files, options, bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fwca_fdm.cli.pipeline import run_sensitivity
from fwca_fdm.errors import InputError
from fwca_fdm.experiments.sensitivity import configurations, default_variants, summarise
from fwca_fdm.jsbsim.realism import REALISM_EFFECTS
from fwca_fdm.report.sensitivity import plot_tornado


def _rec(s, v, model, config, sep, failed=False):
    return {"scenario": s, "variant": v, "model": model, "config": config, "min_separation_m": sep,
            "failed": failed, "status": "fdm_stall" if failed else "ok", "status_reason": ""}


def test_summarise_shift_and_gap():
    configs = configurations("nominal")
    recs = [
        _rec("a", "paper", "kinematic", "-", 30.0), _rec("b", "paper", "kinematic", "-", 20.0),
        _rec("a", "paper", "fdm", "ideal", 28.0), _rec("b", "paper", "fdm", "ideal", 15.0),
        _rec("a", "paper", "fdm", "sensors", 25.0), _rec("b", "paper", "fdm", "sensors", 16.0),
        _rec("a", "paper", "fdm", "all", 10.0), _rec("b", "paper", "fdm", "all", 1.0, failed=True),
    ]
    out = summarise(recs, ["a", "b"], ["paper"], configs)["paper"]
    assert out["ideal"]["shift_m"] == {"mean": 0.0, "min": 0.0, "max": 0.0, "n": 2}
    assert out["ideal"]["gap_m"]["mean"] == pytest.approx(3.5)
    assert out["sensors"]["shift_m"] == {"mean": -1.0, "min": -3.0, "max": 1.0, "n": 2}
    assert out["sensors"]["gap_m"]["mean"] == pytest.approx(4.5)
    # a failed run is counted, not averaged
    assert out["all"]["failed"] == 1 and out["all"]["shift_m"]["n"] == 1 and out["all"]["shift_m"]["mean"] == -18.0
    assert out["actuators"]["shift_m"]["n"] == 0 and out["actuators"]["failed"] == 0


def test_configurations_and_variants():
    labels = [c[0] for c in configurations("degraded")]
    assert labels == ["ideal", *REALISM_EFFECTS, "all"]
    assert all(c[1] == "degraded" for c in configurations("degraded")[1:])
    assert default_variants()[:2] == ["paper", "combined"]
    with pytest.raises(InputError, match="level"):
        configurations("ideal")


@pytest.mark.fdm
@pytest.mark.slow
def test_run_writes_tornado_table_and_json(tmp_path):
    out = tmp_path / "sens"
    res = run_sensitivity(out, scenarios=["crossing_90"], variants=["combined"], envelope_angles_deg=(150.0,),
                          jobs=1)
    for f in ("sensitivity.md", "sensitivity.json", "tornado.png"):
        assert (out / f).stat().st_size > 0
    data = json.loads((out / "sensitivity.json").read_text())
    assert data["settings"]["scenarios"] == ["crossing_90", "env_a150"]
    assert len(data["records"]) == 2 * (1 + 6)
    s = res["summary"]["combined"]
    assert s["ideal"]["shift_m"]["mean"] == 0.0
    # at least one effect moves the minimum separation
    assert any(abs(s[e]["shift_m"]["mean"]) > 0.01 for e in REALISM_EFFECTS)
    md = (out / "sensitivity.md").read_text()
    for e in (*REALISM_EFFECTS, "all"):
        assert f"| {e} |" in md
    assert "env_a150" in md and "tornado.png" in md


@pytest.mark.fdm
@pytest.mark.slow
def test_seeds_make_cases_per_realisation(tmp_path):
    res = run_sensitivity(tmp_path / "s", scenarios=["crossing_90"], variants=["paper"], envelope_angles_deg=(),
                          seeds=2, jobs=1)
    assert res["settings"]["scenarios"] == ["crossing_90@s0", "crossing_90@s1"]
    recs = {(r["scenario"], r["config"]): r["min_separation_m"] for r in res["records"] if r["model"] == "fdm"}
    # ideal FDM does not depend on the seed; sensor noise does
    assert recs[("crossing_90@s0", "ideal")] == recs[("crossing_90@s1", "ideal")]
    assert recs[("crossing_90@s0", "sensors")] != recs[("crossing_90@s1", "sensors")]
    assert res["summary"]["paper"]["sensors"]["shift_m"]["n"] == 2


@pytest.mark.slow
def test_cli_bad_input_exit_2(tmp_path):
    for args in (["--level", "ideal"], ["--jobs", "0"], ["--envelope-angles", "200"], ["--variants", "nope"],
                 ["--seeds", "0"]):
        r = subprocess.run([sys.executable, "-m", "fwca_fdm.cli", "sensitivity", "--scenarios", "crossing_90",
                            "--out", str(tmp_path / "o"), *args], capture_output=True, text=True, check=False)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "o").exists()


def test_tornado_uses_one_order_for_all_panels(tmp_path):
    def st(mean):
        return {"shift_m": {"mean": mean, "min": mean - 1, "max": mean + 1, "n": 1}, "gap_m": {"mean": 0.0}, "failed": 0}

    configs = configurations("nominal")
    a = {"ideal": st(0.0), "actuators": st(-5.0), "propeller": st(0.1), "sensors": st(1.0), "navigation": st(0.0),
         "all": st(-2.0)}
    b = {"ideal": st(0.0), "actuators": st(0.0), "propeller": st(-4.0), "sensors": st(1.0), "navigation": st(0.5),
         "all": st(-2.0)}
    order = plot_tornado({"A": a, "B": b}, ["A", "B"], configs, tmp_path / "t.png", level="nominal")
    # mean |shift| over the variants: actuators 2.5, propeller 2.05, all 2.0, sensors 1.0, navigation 0.25
    assert order == ["navigation", "sensors", "all", "propeller", "actuators"]
    assert (tmp_path / "t.png").stat().st_size > 0
