"""A modal subject (:class:`ModalSubject`): its drawn parameters and its recordings.

This family exists only as an out-of-sample test of probskin's uncertainty bands; none of its
parameters was chosen by looking at probskin's estimators or sampler. It shares nothing with
``probskin.simulate.sta`` / ``knee`` / ``geometry`` / ``subject`` / ``parameters`` except the
posture *names* (``POSTURES``), the truth recipe of :mod:`probskin.conventions`, and the size of
its rigid artefact: each plate's rigid modes (quasi-static, lag, wobble) are multiplied by the
subject's amplitude (:class:`~probskin.simulate.amplitude.RigidAmplitude`, about
:data:`RIGID_AMPLITUDE_SCALE`), so that the calibration mismatch is what the discrepancy prior
fitted on bone-level truth predicts; the ranges below stay the literature's.

Formulation (see ``docs/simulator-modal.md``); the knee and bones are in
:mod:`~probskin.simulate.modal.anatomy`, the artefact in :mod:`~probskin.simulate.modal.artefact`,
the ranges and their sources in :mod:`~probskin.simulate.modal.sources`:

- Knee: flexion about a fixed functional axis tilted a few degrees from the epicondylar axis
  and offset from the knee centre, then adduction about the tibial anterior axis, then axial
  rotation about the tibial long axis; tibial rotation coupled to flexion by a piecewise
  smoothstep-plus-linear law, adduction by a quadratic law, anterior tibial translation by a
  polynomial law.
- Thigh pose driven by a hip flexion angle about the hip centre (seated ~90°, gait −10…35°).
- Markers: two rigid four-marker plates (CAST), lateral thigh and antero-lateral shank.
- STA in the modal form of Dumas et al. 2014: per plate 3 rigid rotations and 3 translations
  about the plate centroid in the bone frame plus 3 in-plane homogeneous strain modes; each
  mode amplitude a polynomial (cubic) function of hip flexion, knee flexion and knee axial
  rotation (and a flexion × rotation product), with between-subject random coefficients and
  shapes. The inputs pass through a play (backlash) operator (hysteresis), the quasi-static
  amplitudes through a first-order lag, and a damped 2nd-order oscillator per rigid mode
  driven by the segment's linear / angular acceleration adds wobble.
- Palpated landmarks (statics only): per-subject systematic offset plus per-static offset,
  mostly tangential to the skin.
- White Gaussian noise on every marker.
- Gait events: the gait curves start at the side's foot strike (phase 0) and its foot off is at
  :data:`FOOT_OFF_PHASE`; every gait record carries them (``events``). With
  ``ModalOptions(foot_markers=True)`` the gait trial also has heel, toe and sacrum markers (the
  foot planted in stance, swung forward in swing) for event detection; off by default, so the
  other markers and their noise are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from probskin import conventions as cv
from probskin.config.model import CalibrationSource, EventMarkers, KneeModel
from probskin.errors import InputError
from probskin.kinematics import knee_angles
from probskin.readers.event_files import GaitEvents
from probskin.readers.trial import MarkerTrial
from probskin.simulate.amplitude import RigidAmplitude
from probskin.simulate.modal import anatomy
from probskin.simulate.modal.artefact import (BASIS_NAMES, MODE_NAMES, displacement, draw_plate, held_modes,
                                              mode_amplitudes, motion_modes)
from probskin.simulate.modal.sources import (DEG, FOOT_LENGTH, FOOT_OFF_PHASE, HEEL_CLEARANCE, HEEL_HEIGHT,
                                             LANDMARK_SEGMENT, LANDMARK_STEMS, MM, MODAL_POSTURES, MODAL_TRIALS,
                                             PALPATION_SD, RIGID_AMPLITUDE_SCALE, SACRUM_ABOVE, SACRUM_BEHIND,
                                             SEATED_HIP, SEATED_TRIAL_S, STATIC_DURATION_S, SWING_END_SPEED,
                                             TOE_CLEARANCE, palpation_scale)


@dataclass(frozen=True)
class ModalOptions:
    """Options of a modal subject.

    Attributes
    ----------
    side : {"right", "left"}
    rate_hz : float
    noise_mm : float
        SD of i.i.d. Gaussian noise per coordinate, mm.
    palpation : bool
        False: landmarks exact (tests).
    sta : bool
        False: no soft-tissue artefact (tests).
    knee_translation : bool
        False: flexion axis through the knee centre and no anterior translation, so the recipe
        shank frame is fixed in the tibia (tests).
    foot_markers : bool
        True: the gait trial also has heel, toe and sacrum markers (``R_HEE``, ``R_TOE``,
        ``SACR``) and the model names them in ``[events]``; their noise is drawn after every
        other marker's, so the other markers are the same either way.
    gait_cycles : int or None
        Cycles of the gait trial; None: the subject's (2 or 3).
    gait_start_phase : float
        Gait phase at the trial's first frame, in [0, 1) (0: a foot strike).
    """

    side: str = "right"
    rate_hz: float = 60.0
    noise_mm: float = 0.4
    palpation: bool = True
    sta: bool = True
    knee_translation: bool = True
    foot_markers: bool = False
    gait_cycles: int | None = None
    gait_start_phase: float = 0.0

    def __post_init__(self):
        if self.gait_cycles is not None and (isinstance(self.gait_cycles, bool) or self.gait_cycles < 1):
            raise InputError(f"Expected gait_cycles to be a whole number of at least 1, got {self.gait_cycles!r}.",
                             parameter="gait_cycles")
        if not 0.0 <= self.gait_start_phase < 1.0:
            raise InputError(f"Expected gait_start_phase in [0, 1), got {self.gait_start_phase!r}.",
                             parameter="gait_start_phase")


def _smootherstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (x * (6 * x - 15) + 10)


@dataclass(frozen=True)
class ModalSubject:
    """A random subject of the modal family (parameters in right-leg form, SI units)."""

    options: ModalOptions
    params: dict = field(compare=False, repr=False)

    # ------------------------------------------------------------------ drawing
    @classmethod
    def random(cls, rng: np.random.Generator, options: ModalOptions = ModalOptions()) -> "ModalSubject":
        """Draw a subject. The side does not change the draws (a left subject mirrors a right one)."""
        cv.side_sign(options.side)
        p = {}
        p["thigh_length"] = rng.uniform(0.38, 0.46)
        p["shank_length"] = rng.uniform(0.34, 0.42)
        p["epicondylar_width"] = rng.uniform(0.080, 0.100)
        p["malleolar_width"] = rng.uniform(0.060, 0.075)
        p["malleolar_drop"] = rng.uniform(0.005, 0.015)
        p["tibial_torsion"] = rng.uniform(15, 30) * DEG
        p["hip_medial"] = rng.uniform(0.06, 0.09)
        p["hip_proximal"] = rng.uniform(0.0, 0.02)
        p["axis_tilt"] = rng.uniform(-4, 4, 2) * DEG  # about x (frontal), about y (transverse)
        p["axis_offset"] = np.array([-rng.uniform(0, 0.005), -rng.uniform(0, 0.005), 0.0])
        p["coupled_rotation"] = rng.uniform(5, 12) * DEG
        p["coupled_rotation_knee"] = rng.uniform(20, 40) * DEG
        p["coupled_rotation_slope"] = rng.uniform(0.0, 0.3)
        p["coupled_adduction"] = rng.uniform(-3, 3) * DEG
        p["neutral_varus"] = rng.uniform(-3, 3) * DEG
        p["anterior_translation"] = rng.uniform(0.003, 0.008)
        p["extension"] = rng.uniform(0, 6) * DEG
        p["full_flexion"] = rng.uniform(110, 130) * DEG
        p["internal_range"] = rng.uniform(12, 25) * DEG
        p["external_range"] = rng.uniform(15, 30) * DEG
        p["rotation_lock"] = rng.uniform(0.3, 0.5)
        p["seated_tilt"] = rng.uniform(-3, 3, 3) * DEG
        p["gait"] = {
            "cycle_s": rng.uniform(1.0, 1.2), "n_cycles": int(rng.integers(2, 4)),
            "stance_peak": rng.uniform(15, 22) * DEG, "swing_peak": rng.uniform(58, 66) * DEG,
            "knee_min": rng.uniform(3, 7) * DEG, "hip_flexion": rng.uniform(25, 35) * DEG,
            "hip_extension": -rng.uniform(5, 15) * DEG, "rotation_amp": rng.uniform(1, 4) * DEG,
            "stride_m": rng.uniform(1.2, 1.5), "bounce_m": rng.uniform(0.01, 0.025),
        }
        for seg, length in (("thigh", p["thigh_length"]), ("shank", p["shank_length"])):
            p[f"plate_{seg}"] = draw_plate(rng, seg, length)
        p["play"] = {"flexion": rng.uniform(1.5, 4) * DEG, "rotation": rng.uniform(1, 3) * DEG, "hip": rng.uniform(1, 3) * DEG}
        p["palpation_systematic"] = {}
        for stem, (sd_sys, _) in PALPATION_SD.items():
            p["palpation_systematic"][stem] = rng.normal(0, 1, 3) * palpation_scale(stem, sd_sys)
        p["rigid_amplitude"] = RigidAmplitude.draw(rng, RIGID_AMPLITUDE_SCALE)
        return cls(options, p)

    # ------------------------------------------------------------------ labels and model
    @property
    def prefix(self) -> str:
        return "R_" if self.options.side == "right" else "L_"

    @property
    def landmark_labels(self) -> dict[str, str]:
        return {key: self.prefix + stem for key, stem in LANDMARK_STEMS.items()}

    @property
    def cluster_labels(self) -> dict[str, tuple[str, ...]]:
        return {"thigh": tuple(f"{self.prefix}TPL{k}" for k in range(1, 5)),
                "shank": tuple(f"{self.prefix}SPL{k}" for k in range(1, 5))}

    @property
    def event_markers(self) -> EventMarkers:
        """The gait trial's heel, toe and sacrum labels (present with ``foot_markers``)."""
        return EventMarkers(self.prefix + "HEE", self.prefix + "TOE", ("SACR",))

    def model(self, folder: Path) -> KneeModel:
        """The subject's model: palpated landmarks (statics), plate clusters, the 8 postures, and
        the event markers with ``foot_markers``."""
        folder = Path(folder)
        return KneeModel(
            side=self.options.side,
            landmarks=self.landmark_labels,
            segments=self.cluster_labels,
            calibrations={p: CalibrationSource(p, folder / f"static_{p}.trc") for p in MODAL_POSTURES},
            events=self.event_markers if self.options.foot_markers else None,
            path=folder / "model.toml",
        )

    def gait_events(self, n_frames: int) -> GaitEvents:
        """The true foot strikes and foot offs of the gait trial of ``n_frames`` frames (times, s)."""
        g, opts = self.params["gait"], self.options
        last = (n_frames - 1) / opts.rate_hz
        k = np.arange(0, int(np.ceil(last / g["cycle_s"])) + 2)
        times = {kind: (k + phase - opts.gait_start_phase) * g["cycle_s"]
                 for kind, phase in (("foot_strike", 0.0), ("foot_off", FOOT_OFF_PHASE))}
        inside = {kind: t[(t >= 0) & (t <= last)] for kind, t in times.items()}
        return GaitEvents({opts.side: inside["foot_strike"]}, {opts.side: inside["foot_off"]},
                          "the modal simulator's gait phase (truth)")

    def _foot_points(self, t: np.ndarray, hjc: np.ndarray) -> np.ndarray:
        """Heel, toe and sacrum in the lab (right-leg form), (n, 3, 3): the foot planted in stance
        (heel ahead of the hip by half the stance's travel at contact), swung one stride in swing."""
        g, p = self.params["gait"], self.params
        cycles = self.options.gait_start_phase + t / g["cycle_s"]
        k, phase = np.floor(cycles), cycles % 1.0
        speed = g["stride_m"] / g["cycle_s"]
        contact_x = speed * (k - self.options.gait_start_phase) * g["cycle_s"] + FOOT_OFF_PHASE * g["stride_m"] / 2
        u = np.clip((phase - FOOT_OFF_PHASE) / (1.0 - FOOT_OFF_PHASE), 0.0, 1.0)
        m = SWING_END_SPEED
        travel = -2 * u**3 + 3 * u**2 + m * (2 * u**3 - 3 * u**2 + u)
        lift = np.sin(np.pi * u)
        heel = np.stack([contact_x + g["stride_m"] * travel, HEEL_HEIGHT + HEEL_CLEARANCE * lift, hjc[:, 2]], axis=1)
        toe = heel + np.stack([np.full_like(t, FOOT_LENGTH), (TOE_CLEARANCE - HEEL_CLEARANCE) * lift - HEEL_HEIGHT / 2,
                               np.zeros_like(t)], axis=1)
        sacrum = hjc + np.array([-SACRUM_BEHIND, SACRUM_ABOVE, 0.0]) - np.array([0.0, 0.0, p["hip_medial"]])
        return np.stack([heel, toe, sacrum], axis=1)

    # ------------------------------------------------------------------ the knee (probskin.simulate.modal.anatomy)
    def rotation_scale(self, flexion):
        """Share of the 90° rotation range available at ``flexion`` (screw-home lock)."""
        return anatomy.rotation_scale(self.params, flexion)

    def coupled_rotation(self, flexion):
        """Internal tibial rotation coupled to ``flexion``, rad."""
        return anatomy.coupled_rotation(self.params, flexion)

    def _mode_amplitudes(self, seg, hip, flexion, rotation):
        """Quasi-static mode amplitudes (n, 9) of the ``seg`` plate (:func:`.artefact.mode_amplitudes`)."""
        return mode_amplitudes(self.params[f"plate_{seg}"], hip, flexion, rotation)

    # ------------------------------------------------------------------ drives
    def posture_command(self, posture: str) -> tuple[float, float]:
        """(knee flexion, voluntary internal rotation) of a posture, rad."""
        p = self.params
        level = {"extended": "e", "flexed": "f", "internal": "r", "external": "r", "flexed_internal": "f",
                 "flexed_external": "f", "extended_internal": "e", "extended_external": "e"}[posture]
        f = {"e": p["extension"], "f": p["full_flexion"], "r": 90 * DEG}[level]
        sign = 1.0 if posture.endswith("internal") else -1.0 if posture.endswith("external") else 0.0
        rng_ = p["internal_range"] if sign > 0 else p["external_range"]
        return float(f), float(sign * rng_ * self.rotation_scale(f))

    def _seated_drive(self, trial, n):
        p = self.params
        phase = np.linspace(0.0, 1.0, n)
        fe, ff = p["extension"], p["full_flexion"]
        if trial == "flexion_4s":
            f = fe + (ff - fe) * 0.5 * (1 + np.cos(2 * np.pi * phase))
            return f, np.zeros(n)
        if trial == "rotation_4s":
            top, bottom = p["internal_range"], -p["external_range"]
            f = np.full(n, 90 * DEG)
            return f, 0.5 * (top + bottom) + 0.5 * (top - bottom) * np.cos(2 * np.pi * phase)
        # combined: the rectangle's corners in turn, smootherstep along each side
        corners = [(ff, 1.0), (ff, -1.0), (fe, -1.0), (fe, 1.0), (ff, 1.0)]
        s = phase * 4
        leg = np.minimum(s.astype(int), 3)
        w = _smootherstep(s - leg)
        c0, c1 = np.array(corners)[leg], np.array(corners)[leg + 1]
        f = c0[:, 0] + (c1[:, 0] - c0[:, 0]) * w
        cmd = c0[:, 1] + (c1[:, 1] - c0[:, 1]) * w
        rng_ = np.where(cmd > 0, p["internal_range"], p["external_range"])
        return f, cmd * rng_ * self.rotation_scale(f)

    def _gait_curves(self):
        g = self.params["gait"]
        kp = np.array([0.0, 0.15, 0.40, 0.60, 0.73, 0.88, 1.0])
        kv = np.array([g["knee_min"], g["stance_peak"], g["knee_min"], 0.6 * g["swing_peak"], g["swing_peak"],
                       0.4 * g["swing_peak"], g["knee_min"]])
        hp = np.array([0.0, 0.25, 0.52, 0.65, 0.85, 1.0])
        hv = np.array([g["hip_flexion"] * 0.9, 0.4 * g["hip_flexion"], g["hip_extension"],
                       0.3 * g["hip_flexion"], g["hip_flexion"], g["hip_flexion"] * 0.9])
        return CubicSpline(kp, kv, bc_type="periodic"), CubicSpline(hp, hv, bc_type="periodic")

    def _simulate(self, name, rng, static):
        p, opts = self.params, self.options
        dt = 1.0 / opts.rate_hz
        play = p["play"]
        if static:
            n = int(round(STATIC_DURATION_S * opts.rate_hz))
            t = np.arange(n) * dt
            f0, r0 = self.posture_command(name)
            amp = rng.uniform(0.1, 0.2, 3) * DEG
            freq = rng.uniform(0.5, 1.5, 3)
            ph = rng.uniform(0, 2 * np.pi, 3)
            trem = amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t[None] + ph[:, None])
            hip = 90 * DEG + trem[0]
            flexion, voluntary = f0 + trem[1], r0 + trem[2]
            hjc = np.broadcast_to(SEATED_HIP, (n, 3))
            rest = (90 * DEG, 90 * DEG, 0.0)  # seated rest: hip, knee flexion, rotation
        elif name in ("flexion_4s", "rotation_4s", "combined_4s"):
            n = int(round(SEATED_TRIAL_S * opts.rate_hz))
            t = np.arange(n) * dt
            flexion, voluntary = self._seated_drive(name, n)
            amp, freq, ph = rng.uniform(0, 1) * DEG, rng.uniform(0.05, 0.3), rng.uniform(0, 2 * np.pi)
            hip = 90 * DEG + amp * (np.sin(2 * np.pi * freq * t + ph) - np.sin(ph))
            hjc = np.broadcast_to(SEATED_HIP, (n, 3))
            rest = (90 * DEG, 90 * DEG, 0.0)
        elif name == "gait":
            g = p["gait"]
            n_cycles = g["n_cycles"] if opts.gait_cycles is None else opts.gait_cycles
            n = int(round(n_cycles * g["cycle_s"] * opts.rate_hz))
            t = np.arange(n) * dt
            knee_c, hip_c = self._gait_curves()
            phase = (opts.gait_start_phase + t / g["cycle_s"]) % 1.0
            flexion, hip = knee_c(phase), hip_c(phase)
            voluntary = g["rotation_amp"] * np.sin(2 * np.pi * phase)
            height = p["thigh_length"] + p["hip_proximal"] + p["shank_length"] + 0.07
            hjc = np.stack([g["stride_m"] / g["cycle_s"] * t,
                            height + g["bounce_m"] * np.cos(4 * np.pi * phase),
                            np.full(n, SEATED_HIP[2])], axis=1)
            rest = (0.0, 0.0, 0.0)  # standing rest
        else:
            # unreachable: static() and motion_record() refuse other names first
            raise RuntimeError(f"_simulate was given {name!r}, neither a posture nor a trial of the modal family")
        R_F, o_F, R_T, o_T, rotation = anatomy.bone_poses(p, hip, flexion, voluntary, hjc, opts.knee_translation)

        # ---- soft-tissue artefact (bone frame)
        sta = {}
        for seg, (R, o) in (("thigh", (R_F, o_F)), ("shank", (R_T, o_T))):
            pl = p[f"plate_{seg}"]
            if static:  # the quasi-static value at the commanded posture, play state after the approach
                modes = held_modes(pl, play, (90 * DEG, f0, float(self.coupled_rotation(f0) + r0)), rest, n)
            else:
                modes = motion_modes(pl, play, (hip, flexion, rotation), rest, R, o, dt)
            sta[seg] = displacement(pl, p["rigid_amplitude"][seg], modes) if opts.sta else np.zeros((n, 4, 3))

        # ---- lab points (right-leg form)
        fem, tib = anatomy.femur_points(p), anatomy.tibia_points(p)
        lab = lambda R, o, pt: o + np.einsum("fij,j->fi", R, pt)  # noqa: E731
        true_lm = {"GT": lab(R_F, o_F, fem["GT"]), "LE": lab(R_F, o_F, fem["LE"]), "ME": lab(R_F, o_F, fem["ME"]),
                   "LM": lab(R_T, o_T, tib["LM"]), "MM": lab(R_T, o_T, tib["MM"])}
        clusters = {}
        for seg, (R, o) in (("thigh", (R_F, o_F)), ("shank", (R_T, o_T))):
            local = p[f"plate_{seg}"]["markers"][None] + sta[seg]
            clusters[seg] = o[:, None] + np.einsum("fij,fmj->fmi", R, local)
        palp_static = {}
        if static:
            for stem, (_, sd_st) in PALPATION_SD.items():
                palp_static[stem] = rng.normal(0, 1, 3) * palpation_scale(stem, sd_st)
        labels, pos = [], []
        if static:
            # offsets live in the anatomical frames (right-leg form): z along the epicondylar /
            # malleolar axis, i.e. normal to the skin at these landmarks
            R_anat = {"thigh": cv.thigh_frame(true_lm["GT"], true_lm["LE"], true_lm["ME"], "right")[0]}
            kjc_r = 0.5 * (true_lm["LE"] + true_lm["ME"])
            R_anat["shank"] = cv.shank_frame(kjc_r, true_lm["LM"], true_lm["MM"], "right")[0]
            for key, stem in LANDMARK_STEMS.items():
                R = R_anat[LANDMARK_SEGMENT[stem]]
                off = p["palpation_systematic"][stem] + palp_static[stem]
                if not opts.palpation:
                    off = np.zeros(3)
                labels.append(self.landmark_labels[key])
                pos.append(true_lm[stem] + np.einsum("fij,j->fi", R, off))
        for seg in cv.SEGMENTS:
            labels += list(self.cluster_labels[seg])
            pos += [clusters[seg][:, j] for j in range(4)]
        positions = np.stack(pos, axis=1)
        positions = positions + rng.normal(0, 1, positions.shape) * opts.noise_mm * MM
        if name == "gait" and opts.foot_markers:
            foot = self._foot_points(t, hjc)
            foot = foot + rng.normal(0, 1, foot.shape) * opts.noise_mm * MM
            labels += [self.event_markers.heel, self.event_markers.toe, *self.event_markers.pelvis]
            positions = np.concatenate([positions, foot], axis=1)

        # ---- mirror a left leg, then the truth by the conventions' recipe
        mirror = np.array([1.0, 1.0, cv.side_sign(opts.side)])
        positions = positions * mirror
        true_lm = {k: v * mirror for k, v in true_lm.items()}
        R_th, kjc = cv.thigh_frame(true_lm["GT"], true_lm["LE"], true_lm["ME"], opts.side)
        R_sh, _ = cv.shank_frame(kjc, true_lm["LM"], true_lm["MM"], opts.side)
        truth = knee_angles(R_th, R_sh, opts.side)
        trial = MarkerTrial.from_arrays(labels, positions, opts.rate_hz,
                                        source=f"modal:{'static_' if static else ''}{name}")
        record = {"trial": trial, "truth": truth, "R_lab_thigh": R_th, "R_lab_shank": R_sh, "kjc_lab": kjc,
                  "landmarks_true": true_lm, "sta_m": sta, "palpation_static": palp_static,
                  "inputs": {"hip": hip, "flexion": flexion, "rotation": rotation}}
        if name == "gait":
            record["events"] = self.gait_events(n)
        return record

    # ------------------------------------------------------------------ public recordings
    def static(self, posture: str, rng: np.random.Generator) -> MarkerTrial:
        """A 1 s held posture: palpated landmarks then the plate markers."""
        if posture not in MODAL_POSTURES:
            raise InputError(f"Expected a posture of {MODAL_POSTURES}, got {posture!r}.", parameter="posture")
        return self._simulate(posture, rng, static=True)["trial"]

    def static_record(self, posture: str, rng: np.random.Generator) -> dict:
        """Like :meth:`static`, with the truth and diagnostics (same draws)."""
        if posture not in MODAL_POSTURES:
            raise InputError(f"Expected a posture of {MODAL_POSTURES}, got {posture!r}.", parameter="posture")
        return self._simulate(posture, rng, static=True)

    def motion(self, trial: str, rng: np.random.Generator) -> tuple[MarkerTrial, np.ndarray]:
        """A motion trial (plate markers only) and its true knee angles (n_frames, 3), rad."""
        rec = self.motion_record(trial, rng)
        return rec["trial"], rec["truth"]

    def motion_record(self, trial: str, rng: np.random.Generator) -> dict:
        """Like :meth:`motion`, with true frames, STA per marker (bone frame, m) and mode inputs; a gait
        record also has its true ``events`` (:meth:`gait_events`)."""
        if trial not in MODAL_TRIALS:
            raise InputError(f"Expected a trial of {MODAL_TRIALS}, got {trial!r}.", parameter="trial")
        return self._simulate(trial, rng, static=False)

    def describe(self) -> dict:
        """Every drawn parameter (SI units: m, rad, s, Hz; right-leg form), JSON-ready."""
        def conv(v):
            if isinstance(v, dict):
                return {k: conv(x) for k, x in v.items()}
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, (np.floating, np.integer)):
                return v.item()
            if isinstance(v, RigidAmplitude):
                return v.to_dict()
            return v
        out = {"family": "modal", "options": dict(self.options.__dict__), "units": "SI (m, rad, s, Hz)",
               "mode_names": list(MODE_NAMES), "basis_names": list(BASIS_NAMES),
               "palpation_sd_m": {k: list(v) for k, v in PALPATION_SD.items()},
               "parameters": conv(self.params)}
        return out
