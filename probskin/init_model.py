"""A model file from a static: recognise the marker set, map landmarks and clusters, say why.

:func:`propose_model` reads a static (C3D or TRC), reads each label's side and role
(:mod:`probskin.readers.markersets`) and builds a :class:`~probskin.config.model.KneeModel`:

- the proximal landmark: a hip centre regressed from the pelvis (Harrington et al. 2007)
  where both ASIS and both PSIS (or the sacrum) are seen, else a hip centre marker the lab
  computed, else the greater trochanter;
- the epicondyles and malleoli: the lateral and medial markers where the static has both;
  where it has no medial marker (Plug-in Gait / CGM 1.0), the lateral marker mirrored through
  the chord function's joint centre, from the wand and the knee or ankle width of the C3D's
  PROCESSING group (or given); with a knee alignment device, its apex and axis marker;
- the clusters: the set's cluster markers and wands, and where that leaves fewer than three,
  the lateral landmark, the trochanter and the joint centre (Plug-in Gait's thigh is the hip
  centre, THI and KNE; its shank the knee centre, TIB and ANK); markers usually removed
  before the motion trials (medial markers, a KAD) never;
- the gait events' heel, toe and pelvis markers;
- the calibration: the whole static, or its stillest second where it moves.

Labels whose role is unknown are guessed from their names (``knee``, ``lat``, ``med``, …, and
the thigh's and shank's numbered markers) and the geometry: of two knee (or ankle) markers the
one farther from the body's midline, along the pelvis's medio-lateral axis or away from the
other leg, in most frames, is lateral. Every guess is marked ``CHECK``
in the file. Where the geometry contradicts a lateral or medial label, the two are swapped
and the swap is marked. The model is calibrated before it is offered, so a mapping that does
not calibrate is refused in one sentence; warnings (a side that looks wrong, a moving static)
are kept as notes. :func:`write_proposal` writes the commented file (:mod:`probskin.init_text`),
refusing to replace a file that ``probskin init`` did not write.

References
----------
Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007). J Biomech 40:595-602.
Davis RB, Õunpuu S, Tyburski D, Gage JR (1991). Hum Mov Sci 10:575-587.
"""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.config.model import CalibrationSource, EventMarkers, KneeModel, VirtualPoint
from probskin.errors import InputError
from probskin.kinematics.virtual import MARKER_DIAMETER_MM
from probskin.readers.markers import read_markers
from probskin.readers.markersets import ROLE, recognise, split_side

#: Keywords of the name-based guess for labels no role matches, by role (lower case).
_GUESS = (
    ("medial_epicondyle", r"(knee|kne|epi|condyl).*(med|in)|(med|in).*(knee|kne|epi|condyl)"),
    ("lateral_epicondyle", r"(knee|kne|epi|condyl).*(lat|out|ext)|(lat|out|ext).*(knee|kne|epi|condyl)|^(knee|kne)"),
    ("medial_malleolus", r"(ank|mal).*(med|in)|(med|in).*(ank|mal)"),
    ("lateral_malleolus", r"(ank|mal).*(lat|out|ext)|(lat|out|ext).*(ank|mal)|^(ank|mall?)"),
    ("thigh_cluster", r"(thigh|thi|th|fem|femur)\w*\d"),
    ("shank_cluster", r"(shank|sha|sh|tib|tibia|leg|crus)\w*\d"),
)
_SET_NAMES = (
    ("Plug-in Gait with a knee alignment device", {"kad_axis"}),
    ("CGM 2.x with medial markers", {"medial_epicondyle", "thigh_wand"}),
    ("Plug-in Gait / CGM 1.0", {"thigh_wand", "shank_wand", "lateral_epicondyle"}),
    ("a cluster set with medial markers", {"thigh_cluster", "medial_epicondyle"}),
    ("a cluster set", {"thigh_cluster"}),
)


@dataclass(frozen=True)
class Decision:
    """One line of the model file and why it was written.

    Attributes
    ----------
    key : str
        The model-file key (``landmarks.lateral_epicondyle``, ``segments.thigh``, …).
    value : str
        What it was given (a label, or labels joined by commas).
    why : str
        The label it came from and the reason, for the comment.
    check : bool
        A guess the user should confirm.
    """

    key: str
    value: str
    why: str
    check: bool = False


@dataclass(frozen=True)
class ModelProposal:
    """What :func:`propose_model` found in a static.

    Attributes
    ----------
    model : KneeModel
        Calibrated once without an error.
    static : Path
        The static read.
    marker_set : str
        What the labels were recognised as.
    decisions : tuple of Decision
    undecided : tuple of str
        Sentences: what could not be decided and what was written instead.
    unmapped : tuple of str
        Labels seen in the static that the model does not use.
    computed : tuple of str
        Labels of points the lab's software computed (joint centres, angles), left alone.
    notes : tuple of str
        Warnings of the calibration check.
    sources : Mapping[str, str]
        For a chord's width and marker diameter, where the number came from.
    """

    model: KneeModel
    static: Path
    marker_set: str
    decisions: tuple[Decision, ...]
    undecided: tuple[str, ...]
    unmapped: tuple[str, ...]
    computed: tuple[str, ...]
    notes: tuple[str, ...]
    sources: dict = field(default_factory=dict)


def _visible(trial) -> list[str]:
    """Labels seen in at least one frame, and not only at an exporter's (0, 0, 0)."""
    positions = np.asarray(trial.positions_m)
    seen = np.isfinite(positions).all(axis=-1) & ~np.all(positions == 0.0, axis=-1)
    return [label for k, label in enumerate(trial.labels) if seen[:, k].any()]


class _Builder:
    """The mapping under construction: roles, virtual points, decisions and what was left undecided."""

    def __init__(self, trial, side, knee_width_mm, ankle_width_mm, measurements):
        self.trial = trial
        self.visible = _visible(trial)
        self.found = recognise(self.visible)
        self.side = side
        self.prefix = "R" if side == "right" else "L"
        self.virtual: dict[str, VirtualPoint] = {}
        self.decisions: list[Decision] = []
        self.undecided: list[str] = []
        self.sources: dict[str, str] = {}
        self.guessed: dict[str, list[str]] = {}
        self.widths = {"knee": knee_width_mm, "ankle": ankle_width_mm}
        self.measurements = measurements
        self._guess_unknown()

    # --- roles -------------------------------------------------------------------------
    def labels(self, role: str) -> list[str]:
        return self.found.labels(role, self.side) + self.guessed.get(role, [])

    def first(self, role: str) -> str | None:
        labels = self.labels(role)
        return labels[0] if labels else None

    def is_guess(self, label: str) -> bool:
        return any(label in labels for labels in self.guessed.values())

    def _guess_unknown(self) -> None:
        """Roles of this side's unknown labels, from their names (marked as guesses)."""
        for label in self.found.unknown:
            side, stem = split_side(label)
            if side not in (self.side, None):
                continue
            for role, pattern in _GUESS:
                if re.search(pattern, stem.lower()) and not self.found.labels(role, self.side):
                    self.guessed.setdefault(role, []).append(label)
                    break

    def name(self, what: str) -> str:
        """A virtual point's name that no label of the static has."""
        name = f"{self.prefix}_{what}"
        while name in self.trial.labels or name in self.virtual:
            name += "_"
        return name

    def add(self, point: VirtualPoint) -> str:
        self.virtual[point.name] = point
        return point.name

    def decide(self, key: str, value, why: str, check: bool = False) -> None:
        text = value if isinstance(value, str) else ", ".join(value)
        self.decisions.append(Decision(key, text, why, check))

    # --- geometry ----------------------------------------------------------------------
    def frames(self, labels) -> np.ndarray:
        """Positions of ``labels`` (n_frames, k, 3), m, an exporter's (0, 0, 0) as a gap."""
        positions = np.asarray(self.trial.select(list(labels)), dtype=float)
        return np.where(np.all(positions == 0.0, axis=-1, keepdims=True), np.nan, positions)

    def lateral_direction(self) -> np.ndarray | None:
        """Per frame, the unit vector pointing away from the body's midline on the modelled side
        (n_frames, 3): the pelvis's medio-lateral axis (RASIS − LASIS, turned for a left leg), else
        from the other leg's markers to this leg's; None for one leg alone."""
        rasis, lasis = self.found.labels("asis", "right"), self.found.labels("asis", "left")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            if rasis and lasis:
                pair = self.frames([rasis[0], lasis[0]])
                v = (pair[:, 0] - pair[:, 1]) * (1.0 if self.side == "right" else -1.0)
            else:
                mine = [x for x, (side, role) in self.found.roles.items()
                        if side == self.side and ROLE[role].segment in ("thigh", "shank")]
                other = [x for x, (side, role) in self.found.roles.items()
                         if side and side != self.side and ROLE[role].segment in ("thigh", "shank")]
                if not (mine and other):
                    return None
                v = np.nanmean(self.frames(mine), axis=1) - np.nanmean(self.frames(other), axis=1)
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def lateral_first(self, a: str, b: str) -> bool:
        """Whether ``a`` lies farther from the body's midline than ``b`` (:meth:`lateral_direction`)
        in most frames that show both; True where nothing tells (one leg alone: the labels stand)."""
        direction = self.lateral_direction()
        if direction is None:
            return True
        pair = self.frames([a, b])
        along = np.sum((pair[:, 0] - pair[:, 1]) * direction, axis=1)
        along = along[np.isfinite(along)]
        return bool(along.size == 0 or np.median(along) >= 0)

    def width(self, joint: str) -> tuple[float | None, str]:
        given = self.widths[joint]
        if given is not None:
            return float(given), f"given ({given:g} mm)"
        value = getattr(self.measurements, f"{joint}_width_mm") if self.measurements else None
        if value is not None:
            return value, f"{self.measurements.names[f'{joint}_width_mm']} from the PROCESSING group"
        return None, ""

    def diameter(self) -> tuple[float, str]:
        value = self.measurements.marker_diameter_mm if self.measurements else None
        if value is not None:
            return value, f"{self.measurements.names['marker_diameter_mm']} from the PROCESSING group"
        return MARKER_DIAMETER_MM, "Plug-in Gait's default (the static gives none)"


def _marker_set(builder: _Builder) -> str:
    """What the labels were recognised as, for the file's first lines."""
    roles = {role for _, role in builder.found.roles.values()}
    stems = {split_side(label)[1] for label in builder.visible}
    if any(role in builder.guessed for role in ("lateral_epicondyle", "medial_epicondyle", "lateral_malleolus",
                                                 "medial_malleolus")):
        return "an unknown marker set (labels guessed from their names and the geometry)"
    if any(label.startswith("thigh_M") for label in builder.visible):
        return "the ISB STA open data's labels"
    if "Knee.Lat" in stems:
        return "OpenSim's Gait2354 / Hamner labels"
    if "MKnee" in stems:
        return "OpenSim's Rajagopal labels"
    for name, needs in _SET_NAMES:
        if needs <= roles:
            plates = " with cluster plates" if "thigh_cluster" in roles and "Plug-in" in name else ""
            return name + plates
    return "an unknown marker set (labels guessed from their names and the geometry)"


def _proximal(b: _Builder, landmarks: dict) -> str:
    """The proximal landmark: a regression, the lab's hip centre, or the trochanter; its label."""
    rasis, lasis = b.found.labels("asis", "right"), b.found.labels("asis", "left")
    rpsis, lpsis = b.found.labels("psis", "right"), b.found.labels("psis", "left")
    sacrum = b.found.labels("sacrum")
    if rasis and lasis and ((rpsis and lpsis) or sacrum):
        rear = (rpsis[0], lpsis[0]) if rpsis and lpsis else (sacrum[0],)
        name = b.add(VirtualPoint(b.name("hip_centre"), "regression", (rasis[0], lasis[0], *rear), "harrington2007",
                                  b.side))
        landmarks["hip_centre"] = name
        b.decide("landmarks.hip_centre", name,
                 f"virtual: regressed from {', '.join((rasis[0], lasis[0], *rear))} (Harrington et al. 2007)")
        return name
    computed = [label for label in b.found.labels("output", b.side) if re.fullmatch(
        r"HJC|Hip[ _.]?Cent(er|re)", split_side(label)[1], re.I)]
    hjc = b.found.labels("hip_centre", None) or computed
    if hjc:
        landmarks["hip_centre"] = hjc[0]
        b.decide("landmarks.hip_centre", hjc[0], f"{hjc[0]}: a hip centre in the static (the pelvis markers to "
                 "regress one are not all there)", check=bool(computed))
        return hjc[0]
    gt = b.first("greater_trochanter")
    if gt:
        landmarks["greater_trochanter"] = gt
        b.decide("landmarks.greater_trochanter", gt, f"{gt}: the greater trochanter (no pelvis to regress a hip "
                 "centre from)", check=b.is_guess(gt))
        return gt
    raise InputError(
        f"Expected a hip centre in {b.trial.source} (both ASIS with both PSIS or the sacrum, a hip centre marker) or "
        f"a {b.side} greater trochanter marker, got none of them; add the pelvis markers or write the model file "
        "by hand (docs/model-file.md)."
    )


def _pair(b: _Builder, joint: str, lateral_role: str, medial_role: str, wand_role: str, proximal: str,
          landmarks: dict) -> tuple[str | None, str | None]:
    """The lateral and medial landmarks of one joint (into ``landmarks``).

    Returns the joint's centre where a chord made one, and the centre a motion trial can compute
    (the same point, except with a KAD: the device's chord holds only in the static, the wand's in
    every trial); both None where the medial marker is there.
    """
    lateral, medial = b.first(lateral_role), b.first(medial_role)
    key_lat, key_med = lateral_role, medial_role
    where = b.trial.source
    kad = [b.first(role) for role in ("kad_axis", "kad_first", "kad_second")] if joint == "knee" else [None]
    wand = b.first(wand_role)
    kad_used = joint == "knee" and all(kad) and medial is None
    if kad_used and lateral is None:
        # the device sits where KNE goes for the walks: its apex takes KNE's name in the static (in a trial
        # that has the KNE marker, the marker is used and the apex, whose inputs are gone, is not computed)
        toward = [proximal] + ([b.first("lateral_malleolus")] if b.first("lateral_malleolus") else [])
        name = f"{b.prefix}KNE" if f"{b.prefix}KNE" not in b.trial.labels else b.name("kad_apex")
        lateral = b.add(VirtualPoint(name, "kad", (*kad, *toward)))
        b.decide(f"landmarks.{key_lat}", lateral, f"virtual: the apex of the knee alignment device {', '.join(kad)}, "
                 "named as the KNE marker of the motion trials", check=True)
    if lateral is None:
        raise InputError(f"Expected a {b.side} lateral {joint} marker ({'KNE' if joint == 'knee' else 'ANK'}, "
                         f"{'LE' if joint == 'knee' else 'LM'}, …) in {where}, got none; write the model file "
                         "by hand (docs/model-file.md).")
    if medial is not None:
        swapped = not b.lateral_first(lateral, medial)
        if swapped:
            lateral, medial = medial, lateral
            b.undecided.append(f"The labels call {medial} lateral and {lateral} medial, but {lateral} lies farther "
                               f"from the body's midline: mapped {lateral} as lateral; check the labels.")
        for key, label in ((key_lat, lateral), (key_med, medial)):
            why = f"{label}: the {key.replace('_', ' ')} marker" + (" (by the geometry, against its label)"
                                                                     if swapped else "")
            b.decide(f"landmarks.{key}", label, why, check=swapped or b.is_guess(label))
        landmarks[key_lat], landmarks[key_med] = lateral, medial
        return None, None
    landmarks[key_lat] = lateral
    if lateral not in b.virtual:
        b.decide(f"landmarks.{key_lat}", lateral, f"{lateral}: the lateral {joint} marker", check=b.is_guess(lateral))
    width, width_from = b.width(joint)
    axis_wand = kad[0] if kad_used else wand
    if axis_wand is None or width is None:
        missing = " and ".join(x for x, ok in ((f"a {joint} wand", axis_wand), (f"the {joint} width", width)) if not ok)
        option = "`knee_width_mm`" if joint == "knee" else "`ankle_width_mm`"
        raise InputError(
            f"Expected a medial {joint} marker in {where}, or {missing} for Plug-in Gait's chord function, got "
            f"neither; add the medial marker, or give the width ({option} MM, or {b.prefix.upper()}"
            f"{joint.title()}Width in the C3D's PROCESSING group)."
        )
    diameter, diameter_from = b.diameter()

    def chord(what, through):
        centre = b.add(VirtualPoint(b.name(what), "chord", (proximal, lateral, through), width_mm=width,
                                    marker_diameter_mm=diameter))
        b.sources[centre] = f"width_mm: {width_from}; marker_diameter_mm: {diameter_from}"
        return centre

    centre = chord(f"{joint}_{'kad_' if kad_used else ''}centre", axis_wand)
    mirrored = b.add(VirtualPoint(b.name(key_med), "mirror", (lateral, centre)))
    landmarks[key_med] = mirrored
    device = f"the knee alignment device's axis marker {axis_wand}" if kad_used else f"the wand {axis_wand}"
    b.decide(f"landmarks.{key_med}", mirrored,
             f"virtual: {lateral} mirrored through {centre}, Plug-in Gait's chord from {proximal}, {lateral} and "
             f"{device} with the {joint} width (no medial marker in the static)")
    tracked = chord(f"{joint}_centre", wand) if kad_used and wand else (None if kad_used else centre)
    return centre, tracked


def _cluster(b: _Builder, segment: str, extra: list[str], taken: set[str]) -> list[str]:
    role, wand = f"{segment}_cluster", f"{segment}_wand"
    labels = [x for x in b.labels(role) if x not in taken]
    labels += [x for x in b.labels(wand) + (b.labels("fibula_head") + b.labels("tibial_tuberosity")
                                             if segment == "shank" else []) if x not in labels and x not in taken]
    for label in extra:
        if len(labels) >= 3:
            break
        role = ROLE.get((b.found.roles.get(label) or (None, ""))[1])
        if label and label not in labels and label not in taken and not (role and role.static_only):
            labels.append(label)
    if len(labels) < 3:
        raise InputError(
            f"Expected three or more {b.side} {segment} markers that are tracked in motion in {b.trial.source}, got "
            f"{len(labels)} ({', '.join(labels) or 'none'}); add cluster markers or write the model file by hand "
            "(docs/model-file.md)."
        )
    return labels


def propose_model(static, side: str | None = None, *, knee_width_mm: float | None = None,
                  ankle_width_mm: float | None = None) -> ModelProposal:
    """Recognise a static's marker set and build a model of one leg (see the module docstring).

    Parameters
    ----------
    static : path-like
        A C3D or TRC static trial.
    side : {"right", "left"}, optional
        The leg; default the one whose labels the static holds (the right if both or neither).
    knee_width_mm, ankle_width_mm : float, optional
        The widths for Plug-in Gait's chord function, instead of the C3D's PROCESSING group.

    Returns
    -------
    ModelProposal

    Raises
    ------
    InputError
        If the static cannot be read, the side is neither right nor left, a landmark or three
        cluster markers cannot be found, or the mapping does not calibrate.
    """
    from probskin.calibration import Calibration, QuasiStaticWarning, stillest_window

    static = Path(static)
    trial = read_markers(static)
    if side is not None and side not in cv.SIDES:
        raise InputError(f"Expected side 'right' or 'left', got {side!r}.")
    found = recognise(_visible(trial))
    undecided = []
    if side is None:
        knees = {s for label, (s, role) in found.roles.items() if s and role == "lateral_epicondyle"}
        knees |= {split_side(label)[0] for label in found.unknown if split_side(label)[0]
                  and re.search(dict(_GUESS)["lateral_epicondyle"], split_side(label)[1].lower())}
        legs = sorted(knees)
        side = legs[0] if len(legs) == 1 else "right"
        if len(legs) != 1:
            undecided.append("Both legs are marked: wrote the right leg's model; run again with --side left for the "
                             "left one." if legs else "The labels name no side: wrote a right leg's model; give "
                             "--side if it is the left.")
    measurements = None
    if static.suffix.lower() == ".c3d":
        from probskin.readers.c3d import read_c3d_measurements

        measurements = read_c3d_measurements(static, side)
    b = _Builder(trial, side, knee_width_mm, ankle_width_mm, measurements)
    b.undecided += undecided
    landmarks: dict[str, str] = {}
    proximal = _proximal(b, landmarks)
    knee_centre, tracked_knee = _pair(b, "knee", "lateral_epicondyle", "medial_epicondyle", "thigh_wand", proximal,
                                      landmarks)
    if knee_centre is None:
        ankle_from = b.add(VirtualPoint(b.name("knee_centre"), "midpoint",
                                        (landmarks["lateral_epicondyle"], landmarks["medial_epicondyle"])))
    else:
        ankle_from = knee_centre
    ankle_centre, _ = _pair(b, "ankle", "lateral_malleolus", "medial_malleolus", "shank_wand", ankle_from, landmarks)
    if knee_centre is None and (ankle_centre is None or ankle_from not in b.virtual[ankle_centre].inputs):
        del b.virtual[ankle_from]  # the mid-epicondyle point serves only an ankle chord
    thigh = _cluster(b, "thigh", [landmarks["lateral_epicondyle"], b.first("greater_trochanter"), proximal], set())
    shank = _cluster(b, "shank", [landmarks["lateral_malleolus"], tracked_knee], set(thigh))
    for segment, labels in (("thigh", thigh), ("shank", shank)):
        guesses = [x for x in labels if b.is_guess(x)]
        b.decide(f"segments.{segment}", labels, f"the {segment}'s cluster markers"
                 + (f" ({', '.join(guesses)} guessed from the name)" if guesses else ""), check=bool(guesses))
    heel, toe = b.first("heel"), b.first("toe")
    pelvis = b.found.labels("sacrum")[:1] or (b.found.labels("psis", "right")[:1] + b.found.labels("psis", "left")[:1])
    events = EventMarkers(heel, toe, tuple(pelvis)) if heel and toe and (len(pelvis) == 1 or len(pelvis) == 2) else None
    if events is not None:
        b.decide("events", [heel, toe, *pelvis], "the heel, toe and pelvis markers that find foot strikes and offs")
    model = KneeModel(side=side, landmarks=landmarks, segments={"thigh": thigh, "shank": shank},
                      calibrations={"standing": CalibrationSource("standing", static.resolve())},
                      virtual=dict(b.virtual), events=events)
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            Calibration.from_static(trial, model, "standing", whole=trial)
        except ValueError as err:
            if "keep its shape" not in str(err):
                raise
            caught.append(warnings.WarningMessage(QuasiStaticWarning(str(err)), QuasiStaticWarning, "", 0))
    if any(issubclass(w.category, QuasiStaticWarning) for w in caught):
        window = stillest_window(trial, model)
        if window is not None and (window[0], window[1]) == (int(trial.frame_numbers[0]), int(trial.frame_numbers[-1])):
            b.undecided.append(f"{static.name} moves ({window[2]:.0f} mm/s) and is no longer than a second: calibrated "
                               "on all of it; a held static is better.")
        elif window is not None:
            first, last, speed = window
            model = replace(model, calibrations={"still": CalibrationSource("still", static.resolve(), (first, last))})
            b.undecided.append(f"{static.name} moves: calibrated on its stillest second, frames {first}-{last} "
                               f"({speed:.0f} mm/s); a held static is better.")
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                Calibration.from_static(trial.window(first, last), model, "still", whole=trial)
    notes += [str(w.message) for w in caught if not issubclass(w.category, QuasiStaticWarning)]
    used = set(model.cluster_labels) | set(model.landmarks.values()) | {x for p in b.virtual.values() for x in p.inputs}
    used |= set(events.pelvis) | {events.heel, events.toe} if events else set()
    computed = tuple(x for x in b.visible if (b.found.roles.get(x) or ("", ""))[1] == "output")
    unmapped = tuple(x for x in b.visible if x not in used and x not in computed)
    return ModelProposal(model, static, _marker_set(b), tuple(b.decisions), tuple(b.undecided), unmapped, computed,
                         tuple(notes), dict(b.sources))


def relative_to(path: Path, folder: Path) -> str:
    """``path`` relative to ``folder`` where possible, with forward slashes."""
    try:
        return Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:
        return path.as_posix()


__all__ = ["Decision", "ModelProposal", "propose_model"]
