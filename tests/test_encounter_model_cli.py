"""``fwca encounter-model``: summary, sampled tracks as CSV under the output contract, bad input."""
import csv
import json

import numpy as np
import pytest

from fwca_fdm.cli import main
from fwca_fdm.output import MANIFEST
from test_encounter_model_reader import TINY


def run(capsys, *args):
    rc = main(["encounter-model", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def rows(folder):
    with open(folder / "tracks.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_summary_and_json(capsys):
    rc, out, err = run(capsys, "uncor_1200only_rotorcraft_v1p2")
    assert rc == 0 and err == ""
    assert "\\dot \\psi" in out and "rad/s" in out and "categorical" in out
    rc, out, _ = run(capsys, "glider_v1", "--json")
    obj = json.loads(out)
    assert rc == 0 and obj["model"] == "glider_v1" and len(obj["variables"]) == 5
    v = next(x for x in obj["variables"] if x["label"] == "v")
    assert v["unit"] == "m/s" and v["edges_si"][-1] == pytest.approx(130 * 1852 / 3600)


def test_sample_writes_tracks_reproducibly(capsys, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        rc, text, err = run(capsys, "paramotor_v1", "--sample", 4, "--duration-s", 20, "--dt-s", 0.5,
                            "--seed", 7, "--out", out)
        assert rc == 0, err
        assert "4 tracks of 20 s from paramotor_v1 (seed 7" in text
    names = sorted(p.name for p in a.iterdir() if not p.name.startswith("."))
    assert names == [f"track_{i:06d}.csv" for i in range(4)] + ["tracks.csv"]
    assert json.loads((a / MANIFEST).read_text())["command"] == "encounter_model"
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes()
    data = np.loadtxt(a / "track_000002.csv", delimiter=",", skiprows=1)
    assert (a / "track_000002.csv").read_text().splitlines()[0] == "t_s,north_m,east_m,altitude_m"
    assert data.shape == (41, 4)
    np.testing.assert_allclose(data[:, 0], np.arange(41) * 0.5)
    summary = rows(a)
    assert [r["file"] for r in summary] == names[:-1]
    assert float(summary[2]["altitude0_m"]) == pytest.approx(data[0, 3], abs=1e-6)
    rc, text, _ = run(capsys, "paramotor_v1", "--sample", 2, "--duration-s", 20, "--seed", 8, "--out", a, "--json")
    assert rc == 0 and not (a / "track_000003.csv").exists()     # its own earlier output is replaced
    obj = json.loads(text)
    assert obj["tracks"] == 2 and obj["out"] == str(a) and obj["seed"] == 8 and obj["rejected_draws"] >= 0


def test_zero_bin_and_prior_flags(capsys, tmp_path):
    zeros = {}
    for mode in ("zero", "uniform"):
        out = tmp_path / mode
        rc, _, err = run(capsys, "uncor_1200only_fwse_v1p2", "--sample", 40, "--duration-s", 5, "--zero-bin", mode,
                         "--out", out)
        assert rc == 0, err
        zeros[mode] = sum(float(r["turn_rate0_radps"]) == 0.0 for r in rows(out))
    assert zeros["zero"] > 20 and zeros["uniform"] == 0
    unseen = tmp_path / "unseen.txt"
    unseen.write_text(TINY.replace("90 10 0 5 90 5 0 10 90 90", "90 10 0 5 90 5 0 0 0 90", 1))
    for prior in ("bde", "one"):
        rc, _, err = run(capsys, unseen, "--sample", 50, "--duration-s", 10, "--prior", prior,
                         "--out", tmp_path / prior)
        assert rc == 0, err
    rc, _, err = run(capsys, unseen, "--sample", 50, "--duration-s", 10, "--prior", "none", "--out", tmp_path / "none")
    assert rc == 2 and f"{unseen}: N_transition: " in err and not (tmp_path / "none").exists()


BAD = {
    "sample_zero": (["paramotor_v1", "--sample", "0"], "--sample", "must be in 1..10000"),
    "sample_big": (["paramotor_v1", "--sample", "10001"], "--sample", "must be in 1..10000"),
    "sample_text": (["paramotor_v1", "--sample", "many"], "encounter-model", "invalid int value"),
    "duration_zero": (["paramotor_v1", "--sample", "2", "--duration-s", "0"], "--duration-s", "1..3600"),
    "duration_fraction": (["paramotor_v1", "--sample", "2", "--duration-s", "2.5"], "--duration-s", "whole number"),
    "duration_nan": (["paramotor_v1", "--sample", "2", "--duration-s", "nan"], "--duration-s", "1..3600"),
    "dt": (["paramotor_v1", "--sample", "2", "--dt-s", "0.3"], "--dt-s", "whole number of steps"),
    "seed": (["paramotor_v1", "--sample", "2", "--seed", "-1"], "--seed", "0..4294967295"),
    "points": (["paramotor_v1", "--sample", "10000", "--duration-s", "3600", "--dt-s", "0.5"], "--sample",
               "20,000,000 points"),
    "model": (["no_such_model", "--sample", "2"], "no_such_model", "not a bundled model"),
    "out_without_sample": (["paramotor_v1"], "--out", "only with --sample"),
    "zero_bin": (["paramotor_v1", "--sample", "2", "--zero-bin", "half"], "encounter-model", "invalid choice"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line_and_creates_nothing(case, capsys, tmp_path):
    args, key, problem = BAD[case]
    out = tmp_path / "out"
    rc, stdout, err = run(capsys, *args, "--out", out)
    assert rc == 2 and stdout == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and problem in lines[0], err
    assert not out.exists()


def test_malformed_model_file_and_foreign_folder_are_refused(capsys, tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text(TINY.replace("# r_initial\n2 2 3", "# r_initial\n2 0 3"))
    out = tmp_path / "out"
    rc, _, err = run(capsys, bad, "--sample", 2, "--out", out)
    assert rc == 2 and err.strip() == f"fwca: error: {bad}: r_initial: line 10: value 2 (0) must be an integer 1..1000"
    assert not out.exists()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    rc, _, err = run(capsys, "paramotor_v1", "--sample", 2, "--duration-s", 5, "--out", foreign)
    assert rc == 2 and "not empty" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"] and (foreign / "notes.txt").read_text() == "keep"
