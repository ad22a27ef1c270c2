"""C3D marker files, read through ezc3d into a :class:`~probskin.io.markers.MarkerTrial`.

Only the 3D points are read (analogs, force plates and events are ignored). Positions are
converted from ``POINT:UNITS`` to metres; a point is a gap in a frame where ezc3d reports a
negative residual or a NaN coordinate. Frame numbers are 1-based as in the C3D header.
"""

from __future__ import annotations

import os
from pathlib import Path

import ezc3d
import numpy as np

from probskin.conventions import units_per_metre
from probskin.io.markers import MarkerTrial


def _point_labels(point: dict) -> list[str]:
    """``POINT:LABELS`` continued by ``LABELS2``, ``LABELS3``… (files with more than 255 points)."""
    labels = list(point["LABELS"]["value"]) if "LABELS" in point else []
    k = 2
    while f"LABELS{k}" in point:
        labels.extend(point[f"LABELS{k}"]["value"])
        k += 1
    return [label.strip() for label in labels]


def read_c3d(path: str | os.PathLike) -> MarkerTrial:
    """Read the marker trajectories of a C3D file.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    MarkerTrial
        Positions in metres, shape (n_frames, n_points, 3), NaN where a point is not
        reconstructed; frame numbers from the header's first frame (1-based); time from
        ``POINT:RATE``, zero at frame 1.

    Raises
    ------
    ValueError
        If the file is missing or not a C3D file, has no points, unsupported units, a
        label count that disagrees with the points, or duplicate labels.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"Expected a C3D file at {path}, got no such file; check the path.")
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises OSError or RuntimeError for unreadable files
        raise ValueError(
            f"Expected a C3D file at {path}, got a file ezc3d cannot read ({exc}); "
            "check that it is a C3D file and not truncated."
        ) from None
    point = c3d["parameters"]["POINT"]
    points = c3d["data"]["points"]  # (4, n_points, n_frames), homogeneous
    residuals = c3d["data"]["meta_points"]["residuals"]  # (1, n_points, n_frames)
    if points.shape[1] == 0:
        raise ValueError(f"Expected 3D marker points in {path}, got none; export the markers.")
    labels = _point_labels(point)
    if len(labels) != points.shape[1]:
        raise ValueError(
            f"Expected {points.shape[1]} labels in POINT:LABELS of {path}, got {len(labels)}; "
            "the file's parameters are inconsistent, re-export it."
        )
    units = point["UNITS"]["value"] if "UNITS" in point else []
    if len(units) == 0:
        raise ValueError(
            f"Expected a length unit in POINT:UNITS of {path}, got none; re-export the file with units."
        )
    per_m = units_per_metre(units[0], f"POINT:UNITS of {path}")
    rate_hz = float(point["RATE"]["value"][0])

    positions = np.transpose(points[:3], (2, 1, 0)) / per_m
    gap = np.isnan(positions).any(axis=-1) | (residuals[0].T < 0)
    positions[gap] = np.nan
    first_frame = int(c3d["header"]["points"]["first_frame"]) + 1
    return MarkerTrial.from_arrays(labels, positions, rate_hz, first_frame=first_frame, source=str(path))
