"""Locate the bundled data folders (``aircraft/``, ``scenarios/``, ``campaigns/``,
``encounter_models/``).

An installed wheel carries them under ``fwca_fdm/_data/``; a checkout or an
editable install has them at the repository top. Nothing here depends on the
current working directory.
"""
from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """Return the bundled folder ``kind`` (``"aircraft"``, ``"scenarios"``, ``"campaigns"`` or
    ``"encounter_models"``).

    Parameters
    ----------
    kind : str
        Folder name.

    Returns
    -------
    path : pathlib.Path
        Existing directory.
    """
    if kind not in ("aircraft", "scenarios", "campaigns", "encounter_models"):
        raise ValueError(f"unknown data folder {kind!r}")
    for candidate in (_PKG / "_data" / kind, _PKG.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"bundled folder {kind!r} not found next to {_PKG}")


def aircraft_dir() -> Path:
    """Folder holding the project's JSBSim aircraft (``aircraft/<name>/<name>.xml``)."""
    return data_dir("aircraft")


def scenarios_dir() -> Path:
    """Folder holding the bundled scenario TOML files."""
    return data_dir("scenarios")


def campaigns_dir() -> Path:
    """Folder holding the bundled campaign TOML files."""
    return data_dir("campaigns")


def encounter_models_dir() -> Path:
    """Folder holding the vendored MIT LL encounter-model files and their licence."""
    return data_dir("encounter_models")
