"""Issue 21: filesystem faults on --out, bad addresses, conflicting flags, deep TOML, signals.

Each test fails on the code before issue 21 (an internal error, a traceback, a lost file, or a
folder created before a refusal).
"""
import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fwca_fdm.cli.main import main

REPO = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(REPO))


def cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def one_line_error(rc, err, *needles):
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fwca: error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def _unwritable(tmp_path: Path) -> Path:
    """An existing folder this process cannot write (root ignores modes: a /proc folder)."""
    if os.geteuid() == 0:
        return Path("/proc/self")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return d


# --------------------------------------------------------------------------- campaign --out and --scheduler

@pytest.mark.parametrize("address", ["tcp://127.0.0.1:notaport", "tcp://:", "tcp://[::1", "tcp://h:0",
                                     "tcp://h:70000", "tcp://h:8786/path"])
def test_bad_scheduler_address_exits_2_before_anything_is_created(address, tmp_path):
    out = tmp_path / "o"
    rc, _, err = cli("campaign", "pairwise", "--encounters", "10", "--scheduler", address, "--out", out)
    one_line_error(rc, err, "scheduler", "tcp://HOST:PORT")
    assert not out.exists()


def test_unreachable_scheduler_is_refused_before_out_is_created(tmp_path):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "o"
    t0 = time.monotonic()
    rc, _, err = cli("campaign", "pairwise", "--encounters", "10", "--scheduler", f"tcp://127.0.0.1:{port}",
                     "--out", out)
    one_line_error(rc, err, "scheduler", "cannot reach")
    assert not out.exists()
    assert time.monotonic() - t0 < 8.0


def _campaign(out, *extra):
    return cli("campaign", "pairwise", "--encounters", "10", "--chunk", "10", "--variant", "paper", "--workers", "1",
               "--out", out, *extra)


def test_campaign_out_dangling_link_under_a_file_or_unwritable_exits_2(tmp_path):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    f = tmp_path / "file"
    f.write_text("precious")
    ro = _unwritable(tmp_path)
    for out, problem in ((link, "dangling"), (f / "below", "is not a folder"), (f, "not a folder"),
                         (ro / "new", "cannot create"), (ro, "not writable")):
        rc, _, err = _campaign(out)
        one_line_error(rc, err, ": out: ", problem)
    assert f.read_text() == "precious" and link.is_symlink() and not (tmp_path / "nowhere").exists()


# --------------------------------------------------------------------------- Ctrl-C in the first second

_ENTRY = ("import sys; sys.stderr.write('started\\n'); sys.stderr.flush(); "
          "from fwca_fdm.cli import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.parametrize("delay_s", [0.05, 0.1, 0.25, 0.5])
def test_ctrl_c_while_the_command_line_loads_prints_one_line(delay_s, tmp_path):
    # what the `fwca` entry script does, with a mark once the interpreter itself is up
    p = subprocess.Popen([sys.executable, "-c", _ENTRY, "run", "head_on", "--out", str(tmp_path / "o")],
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stderr.readline() == b"started\n"
    time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    err = err.decode()
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    if p.returncode != 0:  # (a run that finished first is fine too)
        assert p.returncode == 130 and err.strip().splitlines() == ["fwca: interrupted"], (p.returncode, err)


# --------------------------------------------------------------------------- output contract: links, changed files

GOOD = '''name = "good"
duration_s = 5.0
[[uav]]
id = "A"
position_m = [0.0, 0.0]
heading_deg = 0.0
path_m = [[0.0, 0.0], [1000.0, 0.0]]
[[uav]]
id = "B"
position_m = [300.0, 0.0]
heading_deg = 180.0
path_m = [[300.0, 0.0], [-1000.0, 0.0]]
'''


@pytest.fixture
def good(tmp_path):
    f = tmp_path / "good.toml"
    f.write_text(GOOD)
    return f


def _report(out, scenario, *extra):
    return cli("report", "--scenarios", scenario, "--models", "kinematic", "--variants", "paper", "--claims", "off",
               "--jobs", "1", "--out", out, *extra)


def test_report_clean_up_never_follows_a_link_to_the_users_folder(tmp_path):
    out = tmp_path / "R"
    assert _report(out, "head_on")[0] == 0
    mine = tmp_path / "mine"
    mine.mkdir()
    for name in ("report.md", "metrics.json"):
        (mine / name).write_text(f"the user's {name}")
    import shutil

    shutil.rmtree(out / "head_on")
    (out / "head_on").symlink_to(mine)
    rc, _, err = _report(out, "crossing_90")  # head_on's files are stale now
    assert rc == 0, err
    assert sorted(p.name for p in mine.iterdir()) == ["metrics.json", "report.md"]
    assert (mine / "report.md").read_text() == "the user's report.md"
    assert "kept" in err and "link" in err
    assert (out / "crossing_90" / "report.md").is_file()


def test_a_file_the_user_rewrote_in_fwcas_output_is_kept_and_the_run_says_so(good, tmp_path):
    out = tmp_path / "o"
    assert cli("run", good, "--out", out, "--acmi")[0] == 0
    (out / "replay.acmi").write_text("my edited replay")
    rc, _, err = cli("run", good, "--out", out)  # writes no replay.acmi
    assert rc == 0
    assert (out / "replay.acmi").read_text() == "my edited replay"
    assert [ln for ln in err.splitlines() if "kept" in ln] == [f"fwca: kept {out / 'replay.acmi'}: changed since "
                                                                "fwca wrote it (no longer fwca's)"]
    assert "replay.acmi" not in json.loads((out / ".fwca-output.json").read_text())["files"]
    # an unchanged stale file of ours is still removed
    assert cli("run", good, "--out", out, "--format", "npz")[0] == 0
    assert not (out / "trajectory.csv").exists()


def test_a_rewritten_file_the_new_output_would_replace_is_refused_unless_forced(good, tmp_path):
    out = tmp_path / "o"
    assert cli("run", good, "--out", out)[0] == 0
    (out / "metrics.json").write_text("my notes")
    rc, _, err = cli("run", good, "--out", out)
    one_line_error(rc, err, "metrics.json", "changed since fwca wrote it")
    assert (out / "metrics.json").read_text() == "my notes"
    assert cli("run", good, "--out", out, "--force")[0] == 0
    assert (out / "metrics.json").read_text() != "my notes"


def test_manifest_records_a_hash_of_every_file(good, tmp_path):
    import hashlib

    out = tmp_path / "o"
    assert cli("run", good, "--out", out)[0] == 0
    m = json.loads((out / ".fwca-output.json").read_text())
    assert sorted(m["sha256"]) == m["files"]
    for rel, h in m["sha256"].items():
        assert hashlib.sha256((out / rel).read_bytes()).hexdigest() == h


def test_a_full_disk_is_one_line_exit_2_before_any_work(good, tmp_path, monkeypatch):
    import errno

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    out = tmp_path / "o"
    out.mkdir()
    monkeypatch.setattr(os, "fsync", full)
    monkeypatch.setattr("fwca_fdm.sim.run_scenario", lambda *a, **k: pytest.fail("work started"))
    rc, _, err = cli("run", good, "--out", out)
    one_line_error(rc, err, ": out: ", "No space left")
    assert list(out.iterdir()) == []


def test_a_full_disk_while_writing_is_one_line_exit_2_and_leaves_nothing(tmp_path):
    import errno

    from fwca_fdm.errors import InputError
    from fwca_fdm.output import output_transaction

    out = tmp_path / "o"
    with pytest.raises(InputError, match="No space left"):
        with output_transaction(out, "run") as tmp:
            (tmp / "a.csv").write_text("x")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert not out.exists()
