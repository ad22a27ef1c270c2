"""The picture of a static: markers, mapped landmarks (virtual ones marked) and both frames, in 3D.

:func:`plot_static` draws a :class:`~probskin.static_picture.StaticPicture` from two views, the
subject's front and the model leg's lateral side, in the thigh's anatomical frame at the
static (so the views do not depend on how the lab's axes point): every marker of the static
as a small grey dot, the thigh's cluster markers blue and the shank's green, the landmarks
red and named (a virtual landmark, computed rather than placed, as a hollow diamond named
``(virtual)``), and each segment's axes (x anterior red, y proximal green, z right blue,
80 mm) at the knee centre for the thigh and at the ankle centre for the shank (whose frame's
origin is the knee centre too). A lab sees there, before anything runs, whether the lateral
marker is lateral, the hip centre at the hip and each cluster on its segment.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.ticker import MaxNLocator

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.readers.markersets import role_of
from probskin.report.figures.style import Figure, Panels, _panels, _text

#: Length of the drawn axes, m.
AXIS_M = 0.08
#: Markers farther than this from the knee centre (m) are left out (the arms, the head); points a
#: lab's software computed (joint centres, angles stored as points) are left out too.
REACH_M = 0.65
_AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")
_SEGMENT_COLOURS = {"thigh": "tab:blue", "shank": "tab:green"}


def _views(side: str) -> Mapping[str, tuple[float, float]]:
    """(elevation, azimuth) of the two views of the thigh frame drawn as (z, x, y): the viewer
    in front of the subject (+x), and beside the model leg (+z for a right leg, −z for a left)."""
    return {"front": (10.0, 90.0), f"lateral side ({side} leg)": (10.0, 0.0 if side == "right" else 180.0)}


def plot_static(picture, title: str | None = None, ax=None) -> Panels:
    """Draw a static's markers, landmarks and frames from the front and the lateral side.

    Parameters
    ----------
    picture : StaticPicture
        From :func:`probskin.static_picture.static_picture` or a result folder's ``static.json``.
    title : str, optional
    ax : sequence of 2 matplotlib 3D Axes, optional
        Where to draw the front and the lateral view (Axes made with ``projection="3d"``); the
        legend and title go on the figure that holds them. Default: a new
        :class:`~probskin.report.figures.Figure`, the views side by side.

    Returns
    -------
    Panels
        The two Axes drawn on; ``.figure`` is the figure that holds them.

    Raises
    ------
    InputError
        If ``ax`` are not two 3D Axes.
    """
    if ax is None:
        fig = Figure(figsize=(9, 7.5), layout="constrained")
        ax = [fig.add_subplot(1, 2, i + 1, projection="3d") for i in range(2)]
    axes = _panels(ax, 2, "plot_static", "the front and the lateral view")
    if any(ax.name != "3d" for ax in axes):
        raise InputError(f"Expected `ax` to be two 3D Axes for plot_static (projection='3d'), got "
                         f"{', '.join(ax.name for ax in axes)} Axes.", parameter="ax")
    R, origin = picture.frames["thigh"][:, :3], picture.frames["thigh"][:, 3]

    def local(p):  # thigh-frame coordinates, drawn as (z, x, y): right, anterior, up
        q = (np.asarray(p, float) - origin) @ R
        return np.array([q[..., 2], q[..., 0], q[..., 1]]) * cv.MM_PER_M

    cluster = {label: seg for seg, members in picture.segments.items() for label in members}
    named = {label: key for key, label in picture.landmarks.items()}
    computed = {label for label in picture.markers if (role_of(label) or (None, ""))[1] == "output"}
    labels = [k for k, v in picture.markers.items() if np.linalg.norm(np.asarray(v) - origin) < REACH_M
              and (k not in computed or k in picture.virtual or k in cluster or k in named)]
    key_points = np.array([local(picture.markers[x]) for x in (*cluster, *named) if x in picture.markers])
    low, high = key_points.min(axis=0) - 60.0, key_points.max(axis=0) + 60.0
    centre, half = (low + high) / 2, (high - low) / 2
    for i, (ax, (view, (elev, azim))) in enumerate(zip(axes, _views(picture.side).items())):
        other = [x for x in labels if x not in cluster and x not in named]
        in_view = lambda p: np.all(np.abs(p - centre[:, None]) <= half[:, None], axis=0)  # noqa: E731
        if other:
            pts = local(np.stack([picture.markers[x] for x in other]))
            ax.scatter(*pts[:, in_view(pts)], s=6, color="0.6", depthshade=False, label="other markers")
        for seg, colour in _SEGMENT_COLOURS.items():
            members = [x for x in picture.segments[seg] if x in picture.markers and x not in named]
            if members:
                pts = local(np.stack([picture.markers[x] for x in members]))
                ax.scatter(*pts, s=22, color=colour, depthshade=False, label=f"{seg} cluster")
                for x, p in zip(members, pts.T):
                    ax.text(*p, f" {_text(x)}", fontsize=6, color=colour)
        for label, key in named.items():
            if label not in picture.markers:
                continue
            p = local(picture.markers[label])
            virtual = label in picture.virtual
            ax.scatter(*p, s=46, marker="D" if virtual else "o", facecolors="none" if virtual else "tab:red",
                       edgecolors="tab:red", depthshade=False,
                       label="virtual landmark (computed)" if virtual else "landmark (marker)")
            if i == 1 and key.startswith("medial_"):
                continue  # from the lateral side it lies behind its lateral partner: one label, not two overlapping
            short = key.replace("_", " ").replace("lateral", "lat.").replace("medial", "med.")
            ax.text(*p, f" {_text(label)}\n {short}{' (virtual)' if virtual else ''}", fontsize=6.5, color="tab:red")
        pairs = (("lateral_epicondyle", "medial_epicondyle"), ("lateral_malleolus", "medial_malleolus"))
        for a, b in pairs:  # the epicondylar and malleolar axes, and the thigh's long axis
            if picture.landmarks.get(a) in picture.markers and picture.landmarks.get(b) in picture.markers:
                ends = np.stack([local(picture.markers[picture.landmarks[k]]) for k in (a, b)], axis=1)
                ax.plot(*ends, color="tab:red", lw=0.8, alpha=0.6)
        proximal = next((picture.landmarks[k] for k in cv.PROXIMAL_THIGH_LANDMARKS if k in picture.landmarks), None)
        if proximal in picture.markers:
            ax.plot(*np.stack([local(origin), local(picture.markers[proximal])], axis=1), color="0.3", lw=0.8,
                    ls=":")
        for seg, at in (("thigh", origin), ("shank", picture.ankle_centre)):
            seg_axes = picture.frames[seg][:, :3]
            start = local(at)
            for k, colour in enumerate(_AXIS_COLOURS):
                end = local(at + AXIS_M * seg_axes[:, k])
                ax.plot(*np.stack([start, end], axis=1), color=colour, lw=2.2,
                        label=f"{'xyz'[k]} axis ({('anterior', 'proximal', 'right')[k]})")
            ax.text(*local(at + 1.1 * AXIS_M * seg_axes[:, 1]), f"{seg} frame", fontsize=7)
        ax.view_init(elev=elev, azim=azim)
        depth = ax.yaxis if i == 0 else ax.xaxis  # the axis the view looks along: no ticks
        ax.set_xlabel("" if i else "to the subject's right (mm)", fontsize=7)
        ax.set_ylabel("anterior (mm)" if i else "", fontsize=7)
        ax.set_zlabel("proximal (mm)", fontsize=7)
        depth.set_ticklabels([])
        for shown in {ax.xaxis, ax.yaxis, ax.zaxis} - {depth}:
            shown.set_major_locator(MaxNLocator(4))  # a narrow view's ticks would run into each other
        ax.tick_params(labelsize=6)
        ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
        ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
        ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
        ax.set_box_aspect(tuple(half / half.max()), zoom=1.15)  # one scale on every axis: the anatomy undistorted
        ax.set_title(view, fontsize=9)
    handles = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    axes.figure.legend(list(handles.values()), list(handles), loc="outside lower center", ncols=4, fontsize=7, frameon=False)
    axes.figure.suptitle(_text(title or f"{picture.side} leg, posture {picture.posture!r}: {picture.source}"),
                         fontsize=10)
    return axes


__all__ = ["plot_static"]
