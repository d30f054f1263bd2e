"""Reader of MIT Lincoln Laboratory's Bayesian-network encounter-model files.

The file layout (plain text, ten sections headed by ``# name``, in this order) is
described in ``docs/encounter_models.md``. :func:`read_model` parses and validates
a file into an :class:`EncounterModel`; every defect is an :class:`InputError`
naming the file, the section and the problem. Bin edges are converted to SI here,
once (ft -> m, kt -> m/s, kt/s -> m/s^2, ft/min -> m/s, deg/s -> rad/s); nothing
downstream sees a file unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from fwca_fdm.errors import InputError
from fwca_fdm.resources import encounter_models_dir

#: the sections of a model file, in the order they must appear
SECTIONS = ("labels_initial", "G_initial", "r_initial", "N_initial", "labels_transition",
            "G_transition", "r_transition", "N_transition", "boundaries", "resample_rates")
#: bounds of a file's shape (far above the published models: 7 variables, <= 8 bins)
MAX_VARIABLES = 64
MAX_BINS = 1000

_FT_M = 0.3048
_KT_MPS = 1852.0 / 3600.0


class Quantity(Enum):
    """What a variable of an initial network measures (value: its label in the files)."""

    GEOGRAPHIC_DOMAIN = "G"
    AIRSPACE_CLASS = "A"
    ALTITUDE = "L"
    AIRSPEED = "v"
    ACCELERATION = "\\dot v"
    VERTICAL_RATE = "\\dot h"
    TURN_RATE = "\\dot \\psi"

    @property
    def categorical(self) -> bool:
        """True for a variable whose value is its bin index (boundaries ``*``)."""
        return self in (Quantity.GEOGRAPHIC_DOMAIN, Quantity.AIRSPACE_CLASS)

    @property
    def dynamic(self) -> bool:
        """True for a rate redrawn every second from the transition network."""
        return self in (Quantity.ACCELERATION, Quantity.VERTICAL_RATE, Quantity.TURN_RATE)

    @property
    def file_unit(self) -> str:
        """Unit of the file's bin edges."""
        return _UNITS[self][0]

    @property
    def si_unit(self) -> str:
        """Unit of :attr:`EncounterModel.edges_si` and of sampled values."""
        return _UNITS[self][1]

    @property
    def si_per_file_unit(self) -> float:
        """Factor from the file's unit to SI."""
        return _UNITS[self][2]


_UNITS = {
    Quantity.GEOGRAPHIC_DOMAIN: ("bin", "bin", 1.0),
    Quantity.AIRSPACE_CLASS: ("bin", "bin", 1.0),
    Quantity.ALTITUDE: ("ft AGL", "m AGL", _FT_M),
    Quantity.AIRSPEED: ("kt", "m/s", _KT_MPS),
    Quantity.ACCELERATION: ("kt/s", "m/s^2", _KT_MPS),
    Quantity.VERTICAL_RATE: ("ft/min", "m/s", _FT_M / 60.0),
    Quantity.TURN_RATE: ("deg/s", "rad/s", math.pi / 180.0),
}
_BY_LABEL = {q.value: q for q in Quantity}


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Network:
    """One discrete Bayesian network of a model file (initial or transition).

    Attributes
    ----------
    labels : tuple of str, shape (n,)
        Variable names as in the file, without quotes.
    parents : tuple of tuple of int, shape (n,)
        Parents of each variable in index order (``G[p][i] = 1``).
    bins : tuple of int, shape (n,)
        Number of bins ``r_i`` of each variable.
    counts : tuple of (ndarray of int64, shape (q_i, r_i)) or None, shape (n,)
        Counts ``N``: row ``j`` holds the counts of the variable's bins under parent
        configuration ``j`` (first parent varying fastest); None for a variable without
        a block (the given time-t variables of the transition network). Read-only.
    order : tuple of int, shape (n,)
        A topological order (parents first; ties by index).
    """

    labels: tuple
    parents: tuple
    bins: tuple
    counts: tuple
    order: tuple

    def strides(self, i: int) -> tuple:
        """Multipliers of the parents' bins in variable ``i``'s configuration index."""
        out, s = [], 1
        for p in self.parents[i]:
            out.append(s)
            s *= self.bins[p]
        return tuple(out)

    def n_configs(self, i: int) -> int:
        """Number of parent configurations ``q_i`` of variable ``i``."""
        return math.prod(self.bins[p] for p in self.parents[i])


@dataclass(frozen=True)
class EncounterModel:
    """A validated encounter-model file.

    Attributes
    ----------
    name : str
        File stem (``glider_v1``).
    path : str
        File the model was read from.
    initial, transition : Network
        The initial network and the transition network. The transition network's
        first ``n`` variables are the initial ones at time t (given, no counts), the
        others the dynamic rates at t+1.
    quantities : tuple of Quantity, shape (n,)
        What each initial variable measures.
    edges_si : tuple of (ndarray, shape (r_i + 1,)) or None, shape (n,)
        Bin edges of each initial variable in SI (m AGL, m/s, m/s^2, m/s, rad/s;
        :attr:`Quantity.si_unit`), strictly increasing; None for a categorical
        variable. Read-only.
    edges_file : tuple of (ndarray) or None, shape (n,)
        The same in the file's units (for display).
    resample_rate_per_s : tuple of float, 1/s, shape (n,)
        Probability per second that a variable's value is redrawn within its bin.
    temporal_map : tuple of (int, int)
        ``(initial index, transition index of its t+1 variable)`` per dynamic variable.
    """

    name: str
    path: str
    initial: Network
    transition: Network
    quantities: tuple
    edges_si: tuple
    edges_file: tuple
    resample_rate_per_s: tuple
    temporal_map: tuple

    def index_of(self, quantity: Quantity) -> int:
        """Index of the initial variable measuring ``quantity``."""
        return self.quantities.index(quantity)

    @property
    def altitude_edges_m(self) -> np.ndarray:
        """Altitude-layer edges, m AGL."""
        return self.edges_si[self.index_of(Quantity.ALTITUDE)]

    @property
    def airspeed_edges_mps(self) -> np.ndarray:
        """Airspeed edges, m/s."""
        return self.edges_si[self.index_of(Quantity.AIRSPEED)]

    @property
    def acceleration_edges_mps2(self) -> np.ndarray:
        """Acceleration edges, m/s^2."""
        return self.edges_si[self.index_of(Quantity.ACCELERATION)]

    @property
    def vertical_rate_edges_mps(self) -> np.ndarray:
        """Vertical-rate edges, m/s."""
        return self.edges_si[self.index_of(Quantity.VERTICAL_RATE)]

    @property
    def turn_rate_edges_radps(self) -> np.ndarray:
        """Turn-rate edges, rad/s."""
        return self.edges_si[self.index_of(Quantity.TURN_RATE)]


# --------------------------------------------------------------------------- parsing

class _Reader:
    """Sections of one file, with the context for precise errors."""

    def __init__(self, path: str, text: str):
        self.path = path
        self.sections: dict = {}
        current = None
        expected = iter(SECTIONS)
        for lineno, raw in enumerate(text.splitlines(), start=1):
            line = raw.strip()
            if line.startswith("#"):
                name = line[1:].strip()
                if name not in SECTIONS:
                    self.fail(name or "#", f"line {lineno}: unknown section {line!r} "
                              f"(expected one of: {', '.join(SECTIONS)})")
                if name in self.sections:
                    self.fail(name, f"line {lineno}: section appears twice")
                want = next(expected)
                if name != want:
                    self.fail(want, f"line {lineno}: missing (section {name!r} found in its place)")
                current = name
                self.sections[name] = []
            elif line:
                if current is None:
                    self.fail(SECTIONS[0], f"line {lineno}: text before the first section header")
                self.sections[current].append((lineno, line))
        for name in SECTIONS:
            if name not in self.sections:
                self.fail(name, "missing section")

    def fail(self, section: str, problem: str):
        raise InputError(problem, key=section, file=self.path)

    def lines(self, section: str, count: int) -> list:
        got = self.sections[section]
        if len(got) != count:
            self.fail(section, f"expected {count} line{'s' if count != 1 else ''}, got {len(got)}")
        return got

    def numbers(self, section: str, lineno: int, line: str) -> np.ndarray:
        tokens = line.replace(",", " ").split()
        try:
            values = np.array([float(t) for t in tokens], dtype=float)
        except ValueError:
            bad = next(t for t in tokens if not _is_float(t))
            self.fail(section, f"line {lineno}: {bad!r} is not a number")
        if not np.all(np.isfinite(values)):
            self.fail(section, f"line {lineno}: a value is not finite")
        return values

    def integers(self, section: str, lineno: int, line: str, *, lo: int, hi: int | None = None) -> np.ndarray:
        values = self.numbers(section, lineno, line)
        bad = (values != np.floor(values)) | (values < lo)
        if hi is not None:
            bad |= values > hi
        if np.any(bad):
            k = int(np.argmax(bad))
            rng = f"{lo}..{hi}" if hi is not None else f">= {lo}"
            self.fail(section, f"line {lineno}: value {k + 1} ({values[k]:g}) must be an integer {rng}")
        return values.astype(np.int64)

    def labels(self, section: str) -> tuple:
        ((lineno, line),) = self.lines(section, 1)
        out = []
        for k, tok in enumerate(line.split(","), start=1):
            tok = tok.strip()
            if len(tok) < 3 or tok[0] != '"' or tok[-1] != '"':
                self.fail(section, f"line {lineno}: label {k} ({tok!r}) must be a non-empty quoted name")
            out.append(tok[1:-1])
        if len(set(out)) != len(out):
            dup = next(x for x in out if out.count(x) > 1)
            self.fail(section, f"line {lineno}: label '{dup}' appears twice")
        if len(out) > MAX_VARIABLES:
            self.fail(section, f"line {lineno}: {len(out)} variables, at most {MAX_VARIABLES}")
        return tuple(out)

    def graph(self, section: str, n: int) -> tuple:
        rows = []
        for lineno, line in self.lines(section, n):
            row = self.integers(section, lineno, line, lo=0, hi=1)
            if len(row) != n:
                self.fail(section, f"line {lineno}: expected {n} entries, got {len(row)}")
            rows.append(row)
        g = np.array(rows, dtype=bool)
        parents = tuple(tuple(int(p) for p in np.flatnonzero(g[:, i])) for i in range(n))
        return parents, self.topological_order(section, parents)

    def topological_order(self, section: str, parents: tuple) -> tuple:
        n = len(parents)
        done: list = []
        remaining = set(range(n))
        while remaining:
            ready = sorted(i for i in remaining if all(p in done for p in parents[i]))
            if not ready:
                self.fail(section, f"the graph has a cycle through variable {min(remaining) + 1}")
            done.extend(ready)
            remaining.difference_update(ready)
        return tuple(done)

    def bins(self, section: str, n: int) -> tuple:
        ((lineno, line),) = self.lines(section, 1)
        r = self.integers(section, lineno, line, lo=1, hi=MAX_BINS)
        if len(r) != n:
            self.fail(section, f"line {lineno}: expected {n} bin counts, got {len(r)}")
        return tuple(int(x) for x in r)

    def counts(self, section: str, labels: tuple, parents: tuple, bins: tuple, blocks: range) -> tuple:
        ((lineno, line),) = self.lines(section, 1)
        flat = self.integers(section, lineno, line, lo=0)
        sizes = {i: bins[i] * math.prod(bins[p] for p in parents[i]) for i in blocks}
        want = sum(sizes.values())
        if len(flat) != want:
            self.fail(section, f"line {lineno}: expected {want} counts (sum of r_i * q_i over the "
                      f"blocks of {', '.join(labels[i] for i in blocks)}), got {len(flat)}")
        out, k = [None] * len(labels), 0
        for i in blocks:
            q = sizes[i] // bins[i]
            # stored column by column: the r_i counts of configuration 0, then of 1, ...
            block = flat[k:k + sizes[i]].reshape(q, bins[i]).copy()
            k += sizes[i]
            if block.sum() == 0:
                self.fail(section, f"variable '{labels[i]}' has no counts at all")
            out[i] = _read_only(block)
        return tuple(out)


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _quantities(rd: _Reader, labels: tuple) -> tuple:
    out = []
    for label in labels:
        if label not in _BY_LABEL:
            rd.fail("labels_initial", f"unknown variable '{label}' (known: "
                    f"{', '.join(q.value for q in Quantity)})")
        out.append(_BY_LABEL[label])
    for q in Quantity:
        if not q.categorical and q not in out:
            rd.fail("labels_initial", f"no variable '{q.value}' ({q.name.lower().replace('_', ' ')}), "
                    "which a track needs")
    return tuple(out)


def _temporal_map(rd: _Reader, init_labels: tuple, quantities: tuple, labels: tuple) -> tuple:
    n = len(init_labels)
    sec = "labels_transition"
    if len(labels) <= n:
        rd.fail(sec, f"expected the {n} initial variables followed by their t+1 rates, got {len(labels)} labels")
    mapping = []
    for i, (label, q) in enumerate(zip(init_labels, quantities)):
        want = f"{label}(t)" if q.dynamic else label
        if labels[i] != want:
            rd.fail(sec, f"label {i + 1} is '{labels[i]}', expected '{want}' (the initial variables first, "
                    "dynamic ones marked (t))")
        if q.dynamic:
            nxt = f"{label}(t+1)"
            if nxt not in labels[n:]:
                rd.fail(sec, f"no '{nxt}' for '{want}'")
            mapping.append((i, labels.index(nxt)))
    extra = set(labels[n:]) - {labels[j] for _, j in mapping}
    if extra:
        rd.fail(sec, f"unexpected label '{sorted(extra)[0]}' (after the initial variables only the "
                "t+1 rates may follow)")
    return tuple(mapping)


def _boundaries(rd: _Reader, quantities: tuple, bins: tuple, labels: tuple) -> tuple:
    sec = "boundaries"
    si, raw = [], []
    for (lineno, line), q, r, label in zip(rd.lines(sec, len(quantities)), quantities, bins, labels):
        if line == "*":
            if not q.categorical:
                rd.fail(sec, f"line {lineno}: '{label}' is not categorical; it needs {r + 1} bin edges, not '*'")
            si.append(None)
            raw.append(None)
            continue
        if q.categorical:
            rd.fail(sec, f"line {lineno}: '{label}' is categorical; expected '*'")
        edges = rd.numbers(sec, lineno, line)
        if len(edges) != r + 1:
            rd.fail(sec, f"line {lineno}: '{label}' has {r} bins, so {r + 1} edges are needed, got {len(edges)}")
        if np.any(np.diff(edges) <= 0):
            rd.fail(sec, f"line {lineno}: edges of '{label}' must be strictly increasing")
        raw.append(_read_only(edges))
        si.append(_read_only(edges * q.si_per_file_unit))
    return tuple(si), tuple(raw)


def parse_model(text: str, *, path: str = "<model>") -> EncounterModel:
    """Parse and validate the text of a model file.

    Parameters
    ----------
    text : str
        File contents.
    path : str
        Name used in error messages and kept in the model.

    Returns
    -------
    model : EncounterModel

    Raises
    ------
    InputError
        ``file: section: problem`` for any malformed or inconsistent part.
    """
    rd = _Reader(path, text)
    labels0 = rd.labels("labels_initial")
    n = len(labels0)
    quantities = _quantities(rd, labels0)
    parents0, order0 = rd.graph("G_initial", n)
    bins0 = rd.bins("r_initial", n)
    counts0 = rd.counts("N_initial", labels0, parents0, bins0, range(n))
    initial = Network(labels0, parents0, bins0, counts0, order0)

    labels1 = rd.labels("labels_transition")
    tmap = _temporal_map(rd, labels0, quantities, labels1)
    m = len(labels1)
    parents1, order1 = rd.graph("G_transition", m)
    for i in range(n):
        if parents1[i]:
            rd.fail("G_transition", f"'{labels1[i]}' is given at time t and cannot have parents "
                    f"(column {i + 1} must be all 0)")
    bins1 = rd.bins("r_transition", m)
    for i in range(n):
        if bins1[i] != bins0[i]:
            rd.fail("r_transition", f"'{labels1[i]}' has {bins1[i]} bins, but {bins0[i]} in r_initial")
    for i, j in tmap:
        if bins1[j] != bins0[i]:
            rd.fail("r_transition", f"'{labels1[j]}' has {bins1[j]} bins, but '{labels0[i]}' has {bins0[i]}")
    counts1 = rd.counts("N_transition", labels1, parents1, bins1, range(n, m))
    transition = Network(labels1, parents1, bins1, counts1, order1)

    edges_si, edges_file = _boundaries(rd, quantities, bins0, labels0)
    ((lineno, line),) = rd.lines("resample_rates", 1)
    rates = rd.numbers("resample_rates", lineno, line)
    if len(rates) != n:
        rd.fail("resample_rates", f"line {lineno}: expected {n} rates (one per initial variable), got {len(rates)}")
    if np.any((rates < 0) | (rates > 1)):
        rd.fail("resample_rates", f"line {lineno}: rates are probabilities per second, in [0, 1]")
    return EncounterModel(name=Path(path).stem, path=str(path), initial=initial, transition=transition,
                          quantities=quantities, edges_si=edges_si, edges_file=edges_file,
                          resample_rate_per_s=tuple(float(x) for x in rates), temporal_map=tmap)


def bundled_models() -> list:
    """Paths of the vendored model files (``encounter_models/*.txt``), sorted."""
    return sorted(encounter_models_dir().glob("*.txt"))


def resolve_model_path(spec: str | Path) -> Path:
    """A model file path: ``spec`` itself, or a bundled model named by its stem.

    Raises
    ------
    InputError
        Neither an existing file nor a bundled model name.
    """
    p = Path(spec)
    if p.is_file():
        return p
    bundled = encounter_models_dir() / f"{p.stem}.txt"
    if p.name == str(spec) and p.suffix in ("", ".txt") and bundled.is_file():
        return bundled
    names = ", ".join(b.stem for b in bundled_models())
    raise InputError(f"no such file, and not a bundled model (bundled: {names})", file=str(spec))


def read_model(spec: str | Path) -> EncounterModel:
    """Read and validate a model file (a path, or the stem of a bundled model).

    Parameters
    ----------
    spec : str or pathlib.Path

    Returns
    -------
    model : EncounterModel

    Raises
    ------
    InputError
        Missing, unreadable or malformed file (``file: section: problem``).
    """
    path = resolve_model_path(spec)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {getattr(exc, 'strerror', None) or exc}", file=str(spec)) from None
    return parse_model(text, path=str(path))
