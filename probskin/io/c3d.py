"""C3D marker files, read through ezc3d into a :class:`~probskin.io.markers.MarkerTrial`.

Only the 3D points are read (analogs, force plates and events are ignored). Positions are
converted from ``POINT:UNITS`` to metres; a point is a gap in a frame where ezc3d reports a
negative residual or a NaN coordinate. Frame numbers are 1-based as in the C3D header.
"""

from __future__ import annotations

import os
import struct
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


#: Processor type (byte 4 of the parameter section) -> byte order of the header's words.
_BYTE_ORDER = {84: "<", 85: "<", 86: ">"}  # Intel, DEC, MIPS
_BLOCK = 512
#: A header frame number of 65535 means "see POINT:FRAMES" (long files), where no check is made.
_FRAME_OVERFLOW = 0xFFFF


def _announced_frames(path: Path, float_data: bool) -> tuple[int, int] | None:
    """Frames the raw header announces and frames the file holds, or None if not checkable.

    ezc3d reads a truncated file without complaint and rewrites its header to the frames it
    found, so the check reads the header words itself: first and last frame, points and
    analog samples per frame, and the first data block give the size the data must have.
    """
    with open(path, "rb") as f:
        head = f.read(_BLOCK)
        if len(head) < 20:
            return None
        f.seek((head[0] - 1) * _BLOCK + 3)
        order = _BYTE_ORDER.get(int.from_bytes(f.read(1) or b"\0", "little"))
    if order is None:
        return None
    n_points, analogs, first, last = struct.unpack(order + "4H", head[2:10])
    (data_block,) = struct.unpack(order + "H", head[16:18])
    if last == _FRAME_OVERFLOW or last < first or data_block < 1:
        return None
    frame_bytes = (4 * n_points + analogs) * (4 if float_data else 2)
    if frame_bytes == 0:
        return None
    held = (path.stat().st_size - (data_block - 1) * _BLOCK) // frame_bytes
    return last - first + 1, max(int(held), 0)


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
        If the file is missing, not a C3D file or truncated (shorter than its header's frame
        range needs), has no points, unsupported units, a label count that disagrees with the
        points, or duplicate labels.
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
    scale = point["SCALE"]["value"] if "SCALE" in point else [-1.0]
    counts = _announced_frames(path, float_data=float(scale[0]) < 0)
    if counts is not None and counts[1] < counts[0]:
        raise ValueError(
            f"Expected {counts[0]} frames in {path} (its header's frame range), got a file that ends after "
            f"{counts[1]}; the file is truncated, copy or export it again."
        )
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
