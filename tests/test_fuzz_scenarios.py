"""Fuzz: mutated scenarios through ``fwca run`` in-process end in exit 0 or 2, never 1.

Each case starts from a valid two-UAV scenario and applies one to three
mutations: a leaf replaced by a value of another type or magnitude (TOML
``inf``/``nan`` included), a key deleted, an unknown key added, a name or id
replaced by arbitrary text, a value nested (arrays or inline tables) a few to
thousands of levels deep. The duration is capped at 3 s so a case is fast
(about 50 ms); the work bound itself is tested in ``test_reliability.py``.
Half the cases print the human summary instead of ``--json``. Derandomized
(fixed examples) so CI is reproducible.
"""
import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fwca_fdm.cli.main import main

#: examples per run (about 15 s on the 2-core CI machine)
MAX_EXAMPLES = 1500
CASES: list = []

BASE = {
    "name": "fuzz",
    "description": "fuzz base",
    "duration_s": 3.0,
    "seed": 1,
    "params": {"speed_mps": 19.0, "omega_max_rps": 0.6, "r_safe_m": 15.0, "r_detect_m": 200.0,
               "r_conflict_in_m": 55.0, "r_conflict_out_m": 60.0, "control_period_s": 0.1},
    "guidance": {"l1_m": 80.0},
    "comms": {"latency_s": 0.1, "drop_probability": 0.1, "position_noise_m": 1.0, "velocity_noise_mps": 0.5,
              "extrapolate": True},
    "fdm": {"aircraft": "fwca_uav", "rate_hz": 120.0, "wind_ned_mps": [0.0, 0.0, 0.0],
            "altitude_loss_limit_m": 30.0, "origin_lat_deg": 47.0, "origin_lon_deg": 8.0},
    "uav": [
        {"id": "A", "position_m": [0.0, 0.0], "heading_deg": 0.0, "altitude_m": 100.0, "speed_mps": 19.0,
         "path_m": [[0.0, 0.0], [1000.0, 0.0]]},
        {"id": "B", "position_m": [120.0, 0.0], "heading_deg": 180.0,
         "path_m": [[120.0, 0.0], [-1000.0, 0.0]]},
    ],
    "expect": {"kinematic": {"min_separation_m": {"min": 0.0}}},
}


def _leaves(node, prefix=()):
    """Every (path, value) of the nested dict/list, tables included."""
    out = [(prefix, node)] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _leaves(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _leaves(v, prefix + (i,))
    return out


PATHS = [p for p, _ in _leaves(BASE)]
DELETE = object()


class Deep:
    """A value nested ``depth`` levels deep, written as TOML text (building it would recurse)."""

    def __init__(self, depth: int, bracket: str):
        self.depth, self.bracket = depth, bracket

    def toml(self) -> str:
        if self.bracket == "[":
            return "[" * self.depth + "]" * self.depth
        return "{ a = " * self.depth + "1" + " }" * self.depth

floats = st.floats(allow_nan=True, allow_infinity=True)
magnitudes = st.sampled_from([0.0, -0.0, -1.0, 1e-9, 5e-324, 1e9, 1e200, 1e308, -1e308, math.inf, -math.inf,
                              math.nan, 2.0**63, 59.999, 60.001, 100_000.0, 100_001.0, 86_400.0])
values = st.one_of(
    floats, magnitudes,
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.text(max_size=70),
    st.sampled_from(["../../victim", "A-B", "a\x00b", "x" * 300, "", ".", "..", "/etc/passwd", "ok"]),
    st.booleans(),
    st.lists(st.one_of(floats, magnitudes), max_size=4),
    st.lists(st.lists(st.one_of(floats, magnitudes), min_size=2, max_size=2), max_size=5),
    st.dictionaries(st.sampled_from(["min", "max", "x"]), floats, max_size=2),
    st.just(DELETE),
    st.builds(Deep, st.sampled_from([2, 31, 33, 1000, 5000]), st.sampled_from(["[", "{"])),
)
NUMERIC = [p for p, v in _leaves(BASE) if isinstance(v, (int, float)) and not isinstance(v, bool)]
mutation = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(PATHS), values),
    st.tuples(st.just("scale"), st.sampled_from(NUMERIC),
              st.sampled_from([0.0, -1.0, 0.01, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e6])),
    st.tuples(st.just("set"), st.sampled_from(NUMERIC), st.floats(-2000.0, 2000.0)),
    st.tuples(st.just("extra"), st.sampled_from([(), ("params",), ("comms",), ("fdm",), ("uav", 0), ("uav", 1),
                                                 ("guidance",)]),
              st.tuples(st.from_regex(r"[a-z_]{1,12}", fullmatch=True), values)),
)


def _apply(data, mut):
    kind, path, value = mut
    node = data
    try:
        for k in path[:-1] if kind == "set" else path:
            node = node[k]
    except (KeyError, IndexError, TypeError):
        return
    if kind == "scale":
        try:
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = node[path[-1]] * value
        except (KeyError, IndexError, TypeError):
            pass
        return
    if kind == "extra":
        if isinstance(node, dict) and value[1] is not DELETE:
            node[value[0]] = value[1]
        return
    last = path[-1]
    try:
        if value is DELETE:
            del node[last]
        else:
            node[last] = value
    except (KeyError, IndexError, TypeError):
        pass


def _toml_value(v) -> str:
    if isinstance(v, Deep):
        return v.toml()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else ("-inf" if v == -math.inf else repr(v)))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """TOML of the (possibly mutated) scenario; exact floats, inf and nan included."""
    scalars, tables, arrays = [], [], []
    for k, v in data.items():
        key = json.dumps(k)
        if isinstance(v, dict):
            tables.append(f"[{key}]\n" + "".join(f"{json.dumps(kk)} = {_toml_value(vv)}\n" for kk, vv in v.items()))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays += [f"[[{key}]]\n" + "".join(f"{json.dumps(kk)} = {_toml_value(vv)}\n" for kk, vv in x.items())
                       for x in v]
        else:
            scalars.append(f"{key} = {_toml_value(v)}\n")
    return "".join(scalars) + "\n".join(tables + arrays)


def _strict(token):
    raise AssertionError(f"non-strict JSON token {token}")


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@settings(max_examples=MAX_EXAMPLES, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@pytest.mark.slow
@given(st.lists(mutation, min_size=1, max_size=3), st.booleans())
def test_mutated_scenarios_exit_0_or_2_with_strict_json(muts, as_json):
    data = json.loads(json.dumps(BASE))
    for m in muts:
        _apply(data, m)
    d = data.get("duration_s")
    if isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d) and 3.0 < d <= 86_400.0:
        data["duration_s"] = 3.0  # keep each case fast
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "case.toml"
        f.write_text(to_toml(data), encoding="utf-8", errors="surrogatepass")
        out = Path(tmp) / "out"
        rc, stdout, stderr = run_cli(["run", str(f), "--out", str(out)] + (["--json"] if as_json else []))
        CASES.append(rc)
        assert rc in (0, 2), (rc, stderr, to_toml(data))
        assert "Traceback" not in stderr
        if rc == 2:
            assert len(stderr.strip().splitlines()) == 1 and stderr.startswith("fwca: error: "), stderr
            assert stdout == ""
            assert not (out / "metrics.json").exists()
        else:
            metrics = json.loads((out / "metrics.json").read_text(), parse_constant=_strict)
            if as_json:
                assert json.loads(stdout, parse_constant=_strict) == metrics
                assert "NaN" not in stdout and "Infinity" not in stdout
            else:  # the human summary
                assert stdout.startswith(f"{metrics['scenario']}  model=kinematic") and "written: " in stdout


def test_fuzz_case_count_is_reported():
    """Runs after the fuzz test (file order): every example ran."""
    if not CASES:  # run alone with -k: nothing to check
        return
    n_ok, n_bad = CASES.count(0), CASES.count(2)
    print(f"\nfuzz: {len(CASES)} cases, {n_ok} exit 0, {n_bad} exit 2")
    assert len(CASES) >= MAX_EXAMPLES and n_ok + n_bad == len(CASES)
    assert n_ok > 0 and n_bad > 0  # both paths exercised
