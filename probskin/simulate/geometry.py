"""Bone geometry: bony landmarks and skin-marker sites in each bone's frame.

Points are built in a construction frame around each bone's shaft (x anterior, y proximal,
z lateral, right leg), then expressed in the bone's *anatomical* frame, obtained by the
recipes of :mod:`probskin.conventions` applied to the bone's own landmarks. The bone frame
of the simulator is therefore the anatomical frame itself: with no tibio-femoral
translation, the knee angles of the bones equal the recipe angles of the landmarks.

The shank construction origin is the tibial point under the femoral knee centre at zero
translation, so the shank frame's origin is the knee centre (mid-epicondyles).

A left leg is the mirror image of the right one (z → -z); coordinates here are of the
right-leg form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.frozen import FrozenDict, readonly
from probskin.simulate.parameters import RANGES

THIGH_LANDMARKS = ("GT", "LE", "ME")
SHANK_LANDMARKS = ("LM", "MM")
THIGH_TECHNICAL = ("TH1", "TH2", "TH3", "TH4")
SHANK_TECHNICAL = ("FH", "TT", "SH1", "SH2", "SH3", "SH4")
#: Model-file landmark name -> simulator point name.
LANDMARK_POINTS = {
    "greater_trochanter": "GT",
    "lateral_epicondyle": "LE",
    "medial_epicondyle": "ME",
    "lateral_malleolus": "LM",
    "medial_malleolus": "MM",
}


def _cylinder(radius: float, height: float, angle: float) -> np.ndarray:
    """A point at ``radius`` from the shaft axis, ``angle`` from lateral towards anterior."""
    return np.array([radius * np.sin(angle), height, radius * np.cos(angle)])


def _to_anatomical(points: dict[str, np.ndarray], R: np.ndarray, origin: np.ndarray):
    return FrozenDict({name: readonly((p - origin) @ R) for name, p in points.items()})


@dataclass(frozen=True, eq=False)
class Geometry:
    """Point coordinates in the bone (anatomical) frames, right-leg form.

    Attributes
    ----------
    thigh : mapping of str to ndarray, shape (3,), m
        ``GT``, ``LE``, ``ME`` (bony landmarks) and ``TH1``..``TH4`` (technical skin-marker
        sites), in the thigh frame (origin: knee centre).
    shank : mapping of str to ndarray, shape (3,), m
        ``LM``, ``MM`` (bony landmarks), ``FH``, ``TT`` (fibular head, tibial tuberosity) and
        ``SH1``..``SH4``, in the shank frame (origin: knee centre at zero translation).
    """

    thigh: Mapping[str, np.ndarray]
    shank: Mapping[str, np.ndarray]

    @classmethod
    def random(cls, rng: np.random.Generator) -> "Geometry":
        """Draw a subject's bones and marker sites from :data:`~probskin.simulate.parameters.RANGES`."""
        d = {k: float(RANGES[k].draw(rng)) for k in (
            "femur_length", "trochanter_lateral", "trochanter_posterior", "epicondylar_width",
            "tibia_length", "malleolar_width", "lateral_malleolus_posterior",
            "medial_malleolus_proximal", "fibular_head_distal", "fibular_head_lateral",
            "fibular_head_posterior", "tuberosity_distal", "tuberosity_anterior", "tuberosity_lateral")}
        half = 0.5 * d["epicondylar_width"]
        thigh = {
            "GT": np.array([-d["trochanter_posterior"], d["femur_length"], d["trochanter_lateral"]]),
            "LE": np.array([0.0, 0.0, half]),
            "ME": np.array([0.0, 0.0, -half]),
        }
        rows = {"TH1": ("proximal", "lateral"), "TH2": ("proximal", "anterior"),
                "TH3": ("distal", "lateral"), "TH4": ("distal", "anterior")}
        for name, (row, column) in rows.items():
            thigh[name] = _cylinder(RANGES["thigh_marker_radius"].draw(rng),
                                    RANGES[f"thigh_marker_height_{row}"].draw(rng),
                                    RANGES[f"thigh_marker_angle_{column}"].draw(rng))
        half = 0.5 * d["malleolar_width"]
        shank = {
            "LM": np.array([-d["lateral_malleolus_posterior"], -d["tibia_length"], half]),
            "MM": np.array([0.0, -d["tibia_length"] + d["medial_malleolus_proximal"], -half]),
            "FH": np.array([-d["fibular_head_posterior"], -d["fibular_head_distal"], d["fibular_head_lateral"]]),
            "TT": np.array([d["tuberosity_anterior"], -d["tuberosity_distal"], d["tuberosity_lateral"]]),
        }
        rows = {"SH1": ("proximal", "lateral"), "SH2": ("proximal", "anterior"),
                "SH3": ("distal", "lateral"), "SH4": ("distal", "anterior")}
        for name, (row, column) in rows.items():
            shank[name] = _cylinder(RANGES["shank_marker_radius"].draw(rng),
                                    -RANGES[f"shank_marker_depth_{row}"].draw(rng),
                                    RANGES[f"shank_marker_angle_{column}"].draw(rng))
        R_th, kjc = cv.thigh_frame(thigh["GT"], thigh["LE"], thigh["ME"], "right")
        R_sh, origin = cv.shank_frame(np.zeros(3), shank["LM"], shank["MM"], "right")
        return cls(_to_anatomical(thigh, R_th, kjc), _to_anatomical(shank, R_sh, origin))

    def points(self, segment: str) -> Mapping[str, np.ndarray]:
        """The points of ``"thigh"`` or ``"shank"``."""
        return {"thigh": self.thigh, "shank": self.shank}[segment]

    def to_dict(self) -> dict:
        return {seg: {name: p.tolist() for name, p in self.points(seg).items()}
                for seg in cv.SEGMENTS}


def skin_markers(segment: str, landmarks: str) -> tuple[str, ...]:
    """Skin markers of a segment's cluster: technical sites, plus the landmarks if ``landmarks == "skin"``."""
    on_landmarks = landmarks == "skin"
    if segment == "thigh":
        return (THIGH_LANDMARKS if on_landmarks else ()) + THIGH_TECHNICAL
    fibula_tuberosity, technical = SHANK_TECHNICAL[:2], SHANK_TECHNICAL[2:]
    return fibula_tuberosity + (SHANK_LANDMARKS if on_landmarks else ()) + technical
