"""Sampled tracks as CSV files (one per track, plus one row per track in ``tracks.csv``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fwca_fdm.scenario.encounter_model.reader import EncounterModel, Quantity
from fwca_fdm.scenario.encounter_model.sampler import SampledTracks

#: header of every track file
TRACK_COLUMNS = ("t_s", "north_m", "east_m", "altitude_m")
#: column of each initial variable in ``tracks.csv`` (SI, or the bin of a categorical one)
INITIAL_COLUMNS = {
    Quantity.GEOGRAPHIC_DOMAIN: "geographic_domain_bin",
    Quantity.AIRSPACE_CLASS: "airspace_class_bin",
    Quantity.ALTITUDE: "altitude0_m",
    Quantity.AIRSPEED: "speed0_mps",
    Quantity.ACCELERATION: "acceleration0_mps2",
    Quantity.VERTICAL_RATE: "vertical_rate0_mps",
    Quantity.TURN_RATE: "turn_rate0_radps",
}


def track_file_name(i: int) -> str:
    """File name of track ``i``."""
    return f"track_{i:06d}.csv"


def write_tracks_csv(model: EncounterModel, tracks: SampledTracks, folder: Path) -> list:
    """Write ``track_NNNNNN.csv`` (t_s, north_m, east_m, altitude_m) per track and ``tracks.csv``.

    Parameters
    ----------
    model : EncounterModel
        The model the tracks came from (column names of the initial state).
    tracks : SampledTracks
    folder : pathlib.Path
        Existing folder (the caller's output transaction).

    Returns
    -------
    written : list of pathlib.Path
    """
    folder = Path(folder)
    written = []
    for i in range(len(tracks)):
        path = folder / track_file_name(i)
        data = np.column_stack([tracks.t_s, tracks.north_m[i], tracks.east_m[i], tracks.altitude_m[i]])
        np.savetxt(path, data, fmt="%.6f", delimiter=",", header=",".join(TRACK_COLUMNS), comments="")
        written.append(path)
    summary = ["track", "file", "attempts"] + [INITIAL_COLUMNS[q] for q in model.quantities] + \
        ["speed_min_mps", "speed_max_mps", "vertical_rate_min_mps", "vertical_rate_max_mps",
         "turn_rate_min_radps", "turn_rate_max_radps"]
    lines = [",".join(summary)]
    for i in range(len(tracks)):
        initial = [str(int(v)) if q.categorical else f"{v:.6f}"
                   for q, v in zip(model.quantities, tracks.initial_values[i])]
        ranges = [tracks.speed_mps[i].min(), tracks.speed_mps[i].max(), tracks.vertical_rate_mps[i].min(),
                  tracks.vertical_rate_mps[i].max(), tracks.turn_rate_radps[i].min(), tracks.turn_rate_radps[i].max()]
        lines.append(",".join([str(i), track_file_name(i), str(int(tracks.attempts[i]))] + initial +
                              [f"{x:.6f}" for x in ranges]))
    path = folder / "tracks.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    written.append(path)
    return written
