"""Issue 21: filesystem faults on --out, bad addresses, conflicting flags, deep TOML, signals.

Each test fails on the code before issue 21 (an internal error, a traceback, a lost file, or a
folder created before a refusal).
"""
import contextlib
import io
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
