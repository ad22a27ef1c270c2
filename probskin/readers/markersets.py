"""Marker sets labs record, recognised from their labels: each label's side and anatomical role.

A label is read as a side and a stem: ``"RKNE"`` is the right ``KNE``, ``"L.Knee.Lat"`` the
left ``Knee.Lat``, ``"R_FLE"`` the right ``FLE``, ``"r knee 1"`` the right ``knee 1``,
``"KNE_R"`` the right ``KNE``; ``"SACR"`` and ``"thigh_M01"`` name no side. The stem is then
matched, case-insensitive, against the patterns of :data:`ROLES`: what it marks (the lateral
epicondyle, the thigh wand, a thigh cluster marker, …). The patterns hold the names of

- Plug-in Gait / CGM 1.0 (Vicon; Davis et al. 1991, Kadaba et al. 1990): ``ASI``, ``PSI``,
  ``SACR``, ``THI``, ``KNE``, ``TIB``, ``ANK``, ``HEE``, ``TOE``, and the knee alignment
  device's ``KAX``, ``KD1``, ``KD2``;
- CGM 2.x (pyCGM2, Leboeuf et al. 2019): the medial ``KNM`` and ``MED`` (``KNEin`` and
  ``ANKin`` in older Vicon sessions) and the thigh and tibia markers ``THAP``, ``THAD``,
  ``TIAP``, ``TIAD``;
- cluster sets: 3–5-marker plates (``TH1``…, ``SH1``…, ``TB1``…, ``F01``… and ``T01``…),
  IOR/CAST names (``FTC``, ``FLE``, ``FME``, ``FAX``, ``TTC``, ``FAL``, ``TAM``; Cappozzo
  et al. 1995, Leardini et al. 2007) with their wands (``WAND1``, ``WAND2``), and OpenSim's
  ``Thigh.Upper`` … ``Shank.Rear``;
- OpenSim's example subjects: Gait2354 and Hamner (``Knee.Lat``, ``Knee.Med``,
  ``Ankle.Lat``, ``Ankle.Med``, ``V.Sacral``) and Rajagopal (``Knee``, ``MKnee``,
  ``Ankle``, ``MAnkle``, ``S2``);
- the ISB soft-tissue-artefact data as :mod:`probskin.readers.sta_data` writes it (``thigh_M01``,
  ``shank_M01``, ``LE``, ``ME``, ``LM``, ``MM``, ``HJC``, ``GT``).

Joint centres that a lab's software computed (``RKJC``, ``RightHipCenter``) are recognised
so that they are left alone: probskin computes its own. :mod:`probskin.init_model` turns the
roles into a model file.

References
----------
Davis RB, Õunpuu S, Tyburski D, Gage JR (1991). Hum Mov Sci 10:575-587.
Kadaba MP, Ramakrishnan HK, Wootten ME (1990). J Orthop Res 8:383-392.
Leboeuf F, Baker R, Barré A, Reay J, Jones R, Sangeux M (2019). The conventional gait model,
an open-source implementation that reproduces the past but prepares for the future. Gait
Posture 69:235-241.
Cappozzo A, Catani F, Della Croce U, Leardini A (1995). Clin Biomech 10:171-178.
Leardini A, Sawacha Z, Paolini G, et al. (2007). A new anatomically based protocol for gait
analysis in children. Gait Posture 26:560-571.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Iterable, Mapping

#: Side prefixes and suffixes: the text, and the side it names. Longer words first.
_PREFIX = re.compile(r"^(?P<side>right|left|r|l)(?P<sep>[_. \-:]?)(?P<stem>.+)$", re.I)
_SUFFIX = re.compile(r"^(?P<stem>.+?)(?P<sep>[_. \-])(?P<side>right|left|r|l)$", re.I)
_SIDE_WORD = {"r": "right", "right": "right", "l": "left", "left": "left"}


@dataclass(frozen=True)
class Role:
    """What a marker marks.

    Attributes
    ----------
    name : str
        E.g. ``"lateral_epicondyle"``, ``"thigh_wand"``, ``"thigh_cluster"``.
    segment : {"pelvis", "thigh", "shank", "foot", "device", "output"}
        Where it sits; ``"output"`` for joint centres a lab's software computed.
    sided : bool
        Whether its label names a side (the sacrum's and the ISB data's do not).
    patterns : tuple of str
        Regular expressions a stem must match whole, case-insensitive.
    static_only : bool
        Usually removed before the motion trials (medial markers, a KAD), so never a cluster marker.
    """

    name: str
    segment: str
    sided: bool
    patterns: tuple[str, ...]
    static_only: bool = False

    def matches(self, stem: str) -> bool:
        return any(re.fullmatch(p, stem, re.I) for p in self.patterns)


#: The roles, most specific first: a stem takes the first role it matches.
ROLES: tuple[Role, ...] = (
    Role("output", "output", True, (r"[HKASEW]JC", r"(hip|knee|ankle)[ _.]?(cent(er|re)|joint)\w*",
                                    r"(FE|TI|FO|TO|HUM?|RA|HN|CL)[OALP]")),
    Role("output_unsided", "output", False, (r"(mid|centre|center)\w*", r"\w*angles?", r"\w*(power|force|moment)s?",
                                             r"\w*GRF", r"CentreOfMass\w*", r"\*\d+", r"#\d*", r"fp\d+\w*",
                                             r"(PEL|TRX|HED)[OALP]")),
    Role("kad_axis", "device", True, (r"KAX",), static_only=True),
    Role("kad_first", "device", True, (r"KD1",), static_only=True),
    Role("kad_second", "device", True, (r"KD2",), static_only=True),
    Role("asis", "pelvis", True, (r"ASI", r"ASIS", r"IAS")),
    Role("psis", "pelvis", True, (r"PSI", r"PSIS", r"IPS")),
    Role("sacrum", "pelvis", False, (r"SACR(UM)?", r"V\.?SACRAL", r"S2", r"VSAC", r"SAC")),
    Role("greater_trochanter", "thigh", True, (r"GT", r"FTC", r"TROC\w*", r"G\.?Troc\w*", r"GTR")),
    Role("medial_epicondyle", "thigh", True, (r"KNM", r"KNEin", r"ME", r"FME", r"MFC", r"Knee\.?Med", r"MKnee",
                                              r"MKNE", r"Med\.?Knee", r"MEPI", r"MFE", r"knee[ _]?med\w*"),
         static_only=True),
    Role("lateral_epicondyle", "thigh", True, (r"KNE", r"LE", r"FLE", r"LFC", r"Knee\.?Lat", r"Knee", r"LFE",
                                               r"Lat\.?Knee", r"LEPI", r"knee[ _]?lat\w*")),
    Role("medial_malleolus", "shank", True, (r"MED", r"ANKin", r"MM", r"TAM", r"MMAL", r"Ankle\.?Med", r"MAnkle",
                                             r"MANK", r"Med\.?Ankle", r"MMALL?", r"ankle[ _]?med\w*"),
         static_only=True),
    Role("lateral_malleolus", "shank", True, (r"ANK", r"LM", r"FAL", r"LMAL", r"Ankle\.?Lat", r"Ankle", r"LMALL?",
                                              r"Lat\.?Ankle", r"mall", r"ankle[ _]?lat\w*")),
    Role("thigh_wand", "thigh", True, (r"THI", r"WAND1", r"ThighWand", r"THW")),
    Role("shank_wand", "shank", True, (r"TIB", r"WAND2", r"ShankWand", r"SHW", r"SHA")),
    Role("fibula_head", "shank", True, (r"FAX", r"FH", r"HFB", r"FIB\w*")),
    Role("tibial_tuberosity", "shank", True, (r"TTC", r"TT", r"TUB\w*")),
    Role("thigh_cluster", "thigh", True, (r"TH\d+", r"THAP", r"THAD", r"HTAD", r"F0?\d", r"THI\d+", r"Thigh\.?\w+",
                                          r"FEM\d+")),
    Role("shank_cluster", "shank", True, (r"SH\d+", r"TB\d+", r"TIAP", r"TIAD", r"T0\d", r"TIB\d+", r"Shank\.?\w+",
                                          r"SHK\d+", r"LEG\d+")),
    Role("thigh_cluster_unsided", "thigh", False, (r"thigh_M\d+",)),
    Role("shank_cluster_unsided", "shank", False, (r"shank_M\d+",)),
    Role("heel", "foot", True, (r"HEE", r"HEEL", r"CAL", r"FCC")),
    Role("toe", "foot", True, (r"TOE", r"Toe\.?Tip", r"FM[125]", r"MT[125]", r"MET", r"MT\d+")),
)
#: The ISB STA data's unsided landmark labels (:data:`probskin.readers.sta_data.LANDMARK_LABELS`) and their roles.
UNSIDED_LANDMARKS = {"LE": "lateral_epicondyle", "ME": "medial_epicondyle", "LM": "lateral_malleolus",
                     "MM": "medial_malleolus", "HJC": "hip_centre", "GT": "greater_trochanter"}


def split_side(label: str) -> tuple[str | None, str]:
    """A label's side and stem: ``"RKNE"`` -> ``("right", "KNE")``, ``"SACR"`` -> ``(None, "SACR")``.

    ``Right``/``Left`` and ``R``/``L`` count as a prefix before a separator (``_ . - : space``)
    or a capital or digit (``"RKNE"``, ``"R.Knee"``, ``"r knee"``, ``"RightKnee"``, ``"RT01"``),
    and as a suffix after a separator (``"KNE_R"``); a one-letter prefix needs a stem of two
    or more characters, so ``"LE"`` and ``"LM"`` keep their L, and ``"Lateral"`` is no left.
    """
    text = label.strip()
    match = _PREFIX.match(text)
    if match:
        stem, sep = match.group("stem"), match.group("sep")
        if (sep or stem[:1].isupper() or stem[:1].isdigit()) and (len(match.group("side")) > 1 or len(stem) > 1):
            return _SIDE_WORD[match.group("side").lower()], stem
    match = _SUFFIX.match(text)
    if match:
        return _SIDE_WORD[match.group("side").lower()], match.group("stem")
    return None, text


@dataclass(frozen=True)
class Recognised:
    """Each label's side and role, as :func:`recognise` read them.

    Attributes
    ----------
    roles : Mapping[str, tuple of (str or None, str)]
        Label -> (side, role name); labels whose stem matches no role are absent.
    unknown : tuple of str
        Labels matching no role, in the trial's order.
    """

    roles: Mapping[str, tuple[str | None, str]]
    unknown: tuple[str, ...]

    def labels(self, role: str, side: str | None = None) -> list[str]:
        """The labels of a role (on ``side``, for a sided role), in the trial's order."""
        return [label for label, (s, r) in self.roles.items() if r == role and (side is None or s in (side, None))]

    def sides(self) -> set[str]:
        """The sides the labels name."""
        return {side for side, _ in self.roles.values() if side}


def role_of(label: str) -> tuple[str | None, str] | None:
    """The side and role of one label, or None if its stem matches no role."""
    if label.strip() in UNSIDED_LANDMARKS:
        return None, UNSIDED_LANDMARKS[label.strip()]
    side, stem = split_side(label)
    for role in ROLES:
        if role.sided and side is not None and role.matches(stem):
            return side, role.name.removesuffix("_unsided")
        if not role.sided and role.matches(label.strip()):
            return None, role.name.removesuffix("_unsided")
    return None


def recognise(labels: Iterable[str]) -> Recognised:
    """Read every label's side and role.

    Parameters
    ----------
    labels : iterable of str

    Returns
    -------
    Recognised
    """
    roles, unknown = {}, []
    for label in labels:
        found = role_of(label)
        if found is None:
            unknown.append(label)
        else:
            roles[label] = found
    return Recognised(roles, tuple(unknown))


ROLE = {role.name.removesuffix("_unsided"): role for role in ROLES}

__all__ = ["ROLE", "ROLES", "Recognised", "Role", "UNSIDED_LANDMARKS", "recognise", "role_of", "split_side"]
