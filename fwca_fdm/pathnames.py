"""Harmless path components made from user-given names (scenario, campaign, variant names).

Kept apart from :mod:`fwca_fdm.output` (the output contract) because every layer names its
folders with it, including ones that never write through the contract.
"""
from __future__ import annotations

import re

_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")


def safe_component(name: str, *, max_len: int = 64) -> str:
    """A single, harmless path component derived from ``name``.

    Characters outside ``[A-Za-z0-9_.-]`` become ``_``; a leading character
    that is not alphanumeric gets an ``x`` prefix, so the result is never
    ``.``, ``..``, a dotfile or empty; it is at most ``max_len`` long.

    Parameters
    ----------
    name : str
    max_len : int

    Returns
    -------
    component : str
    """
    s = _UNSAFE.sub("_", str(name))
    if not s or not s[0].isalnum():
        s = "x" + s
    return s[:max_len]
