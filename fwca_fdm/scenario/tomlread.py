"""Reading TOML input with a bound on nesting (scenario and campaign files).

``tomllib`` recurses once per level of nesting: a file of a few kilobytes nested
thousands deep ends in ``RecursionError``. No fwca input is nested deeper than a
few levels, so a file is refused before it is parsed when its brackets nest
deeper than :data:`MAX_TOML_DEPTH`, and after when its tables do.
"""
from __future__ import annotations

import tomllib

from fwca_fdm.errors import InputError

#: deepest nesting of arrays and inline tables (and of tables after parsing) in an input file
MAX_TOML_DEPTH = 32


def _bracket_depth(text: str) -> int:
    """Upper bound of the nesting of ``[``/``{`` outside strings and comments (a cheap pre-check)."""
    depth = deepest = 0
    quote = None
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if quote is not None:
            if c == "\\" and quote in ('"', '"""'):
                i += 2
                continue
            if text.startswith(quote, i):
                i += len(quote)
                quote = None
                continue
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "\"'":
            quote = c * 3 if text.startswith(c * 3, i) else c
            i += len(quote)
            continue
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return deepest


def _table_depth(obj) -> int:
    deepest, stack = 0, [(obj, 0)]
    while stack:
        o, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(o, dict):
            stack.extend((v, d + 1) for v in o.values())
        elif isinstance(o, list):
            stack.extend((v, d + 1) for v in o)
    return deepest


def loads(text: str, shown: str) -> dict:
    """Parse TOML ``text`` of file ``shown``; one-line :class:`InputError` when malformed or too deep."""
    if _bracket_depth(text) > MAX_TOML_DEPTH:
        raise InputError(f"nested deeper than {MAX_TOML_DEPTH} levels", file=shown)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", file=shown) from None
    except RecursionError:  # the pre-check is an upper bound of the brackets only; never expected
        raise InputError(f"nested deeper than {MAX_TOML_DEPTH} levels", file=shown) from None
    if _table_depth(data) > MAX_TOML_DEPTH:
        raise InputError(f"nested deeper than {MAX_TOML_DEPTH} levels", file=shown)
    return data
