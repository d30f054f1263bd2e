"""Scenario files (TOML): finding a file or bundled name, reading it safely, loading it."""
from __future__ import annotations

import os
import stat
from pathlib import Path

from fwca_fdm.errors import InputError
from fwca_fdm.resources import scenarios_dir
from fwca_fdm.scenario import bounds as B
from fwca_fdm.scenario import tomlread
from fwca_fdm.scenario.parse import parse_scenario
from fwca_fdm.scenario.spec import Scenario

def resolve_scenario_path(spec: str | Path) -> Path:
    """A path, or the name of a bundled scenario (``head_on`` -> ``scenarios/head_on.toml``)."""
    path = Path(spec)
    if path.exists():
        return path
    bundled = scenarios_dir() / f"{path.stem}.toml"
    if path.parent == Path(".") and bundled.exists():
        return bundled
    raise InputError("no such scenario file or bundled scenario", file=str(spec))


def _read_small_regular_file(path: Path, shown: str) -> str:
    """Text of a regular file of at most :data:`bounds.MAX_SCENARIO_BYTES` (never blocks on a FIFO)."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        raise InputError("is not a regular file", file=shown)
    if st.st_size > B.MAX_SCENARIO_BYTES:
        raise InputError(f"is {st.st_size} bytes, larger than the {B.MAX_SCENARIO_BYTES} byte limit", file=shown)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # swapped since the stat
            raise InputError("is not a regular file", file=shown)
        raw = fh.read(B.MAX_SCENARIO_BYTES + 1)
    if len(raw) > B.MAX_SCENARIO_BYTES:
        raise InputError(f"larger than the {B.MAX_SCENARIO_BYTES} byte limit", file=shown)
    return raw.decode("utf-8")


def load_scenario(spec: str | Path, *, dense: bool | None = None) -> Scenario:
    """Read and validate a scenario file (``dense``: see :func:`parse_scenario`).

    Raises
    ------
    InputError
        One line: file, key, problem.
    """
    path = resolve_scenario_path(spec)
    try:
        data = tomlread.loads(_read_small_regular_file(path, str(spec)), str(spec))
    except UnicodeDecodeError as exc:
        raise InputError(f"not UTF-8 text: {exc}", file=str(spec)) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=str(spec)) from None
    try:
        return parse_scenario(data, name=path.stem, source=str(path), dense=dense)
    except InputError as exc:
        raise exc.at(file=str(spec)) from None


def bundled_scenarios() -> list:
    """Paths of the bundled scenarios, sorted by name."""
    return sorted(scenarios_dir().glob("*.toml"))
