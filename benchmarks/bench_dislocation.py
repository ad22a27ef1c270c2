"""The knee's apparent dislocation as evidence on a trial's artefact size (one posture): a measurement.

With one calibrated posture there is no mismatch between postures, so the artefact's amplitude
keeps its hyperprior (:mod:`probskin.inference.amplitude`) and every trial gets the labs' typical
band. The markers of the motion still show one thing a rigid artefact does: each segment's own
rigid fit (``local``) puts its knee centre where its cluster says, and the two clusters' rigid
motions on their bones pull the thigh's and the shank's knee centres apart
(``EstimateResult.knee_mismatch_mm``). This script measures, on the ISB STA open data's development
samples (never NTU), how well that apparent dislocation per radian of flexion away from the static
predicts Lu's error per radian (the one-posture estimate the band is centred on):

- per trial: the RMS distance of flexion from the static, the RMS dislocation, their ratio D/F
  (mm/rad), Lu's RMSE per angle against the bone and E/F, the error's norm per degree of flexion;
- the correlation of log D/F with log E/F over the trials;
- leave one lab out: log E/F predicted from log D/F by a straight line fitted on the other labs,
  against the other labs' mean alone (what one size for every trial does), as the RMS of the log
  error (a factor: exp of it);
- the dislocation the discrepancy prior predicts (amplitude 1): the estimated knee centre of
  segment k is offset by v_k − ω_k × c_k (its cluster's translation v_k and rotation ω_k about
  the centroid c_k, segment frame, origin at the knee centre: as
  :func:`probskin.inference.discrepancy.perturbed_angles` applies them), so E|d|² = Σ_k
  a_k² S_k + F_k frame by frame (S_k the part the amplitude scales, F_k the rest), against the
  measured dislocation;
- the dislocation as evidence on the amplitudes: D² / (κ_D² mean P(a)) taken as χ²_ν / ν, κ_D and
  ν fitted by marginal likelihood (log a_k on the shipped hyperprior) on the other labs, the
  left-out lab's one-posture linearised bands (:mod:`bonetruth_fit`) with the amplitudes' joint
  posterior against the hyperprior alone. The artefact prior is the shipped one, fitted on all
  labs, so the bands are in-sample in the prior and out-of-sample in κ_D and ν;
- what the dislocation is made of, from the bone poses: each cluster's rigid motion on its bone
  since the static carries the knee centre fixed in that bone (at the static) by an offset o_k;
  the dislocation is o_thigh − o_shank plus the knee's own translation (the two bones' knee centres
  moving apart: roll-back, and the landmarks' choice of centre), each RMS over the scored frames.

    python benchmarks/bench_dislocation.py [--data DIR] [--jobs 2]

It changes no default: it measures a candidate source of evidence for the amplitude.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import bonetruth_fit as bf
import numpy as np
from _common import cluster_motion
from bench_bonetruth import DATA, cases
from scipy.optimize import minimize
from scipy.special import gammaln, logsumexp

from probskin import conventions as cv
from probskin.estimation import estimate
from probskin.inference import discrepancy as dsc
from probskin.inference.amplitude import LOG_GRID

#: Joint draws of the two amplitudes each left-out trial's linearised band mixes over.
N_AMPLITUDE_DRAWS = 64
#: The grid of log a per segment the dislocation's evidence is evaluated on (the sampler's
#: :data:`~probskin.inference.amplitude.LOG_GRID`, every fourth node: the joint grid is its square).
GRID = LOG_GRID[::4]


def measure(case, prior: dsc.DiscrepancyPrior) -> dict:
    """One trial's flexion distance from the static, dislocation and Lu's error (one posture), and
    the mean square dislocation ``prior`` predicts per segment (m², parts "scaled" and "fixed")."""
    cals = case.calibrations(1)
    trial, truth = case.scored_trial(), case.truth()[case.kept]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        local = estimate(trial, cals, method="local")
        lu = estimate(trial, cals, method="lu")
    ok = local.ok & lu.ok
    distance = np.abs(truth[ok, 0] - np.asarray(cals[0].angles)[0])
    error = np.rad2deg(lu.angles[ok] - truth[ok])
    rate2 = np.gradient(local.angles, trial.time_s, axis=0)[ok][:, list(dsc.INPUT_INDEX)] ** 2
    return {"name": case.name, "lab": case.lab, "F": float(np.sqrt(np.mean(distance**2))),
            "D": float(np.sqrt(np.mean(np.asarray(local.knee_mismatch_mm)[ok] ** 2))),
            "rmse": np.sqrt(np.mean(error**2, axis=0)),
            **{part: predicted(prior, cals[0], local.angles[ok], rate2, part) for part in ("scaled", "fixed")}}


def predicted(prior: dsc.DiscrepancyPrior, cal, angles: np.ndarray, rate2: np.ndarray, part: str) -> np.ndarray:
    """The mean over frames of E|v_k − ω_k × c_k|² under ``prior`` (amplitude 1), one posture
    ``cal``, per segment (thigh, shank), m²: the part of the discrepancy ``part`` (see
    :func:`bonetruth_fit.component_variances`).

    ``angles`` (n, 3) rad are where the frames are, ``rate2`` (n, 2) the squared rates of the
    prior's inputs, (rad/s)²."""
    pinned = np.asarray(cal.angles, float)[None]
    rotation, translation = bf.component_variances(prior, angles, pinned, np.ones((len(angles), 1)), rate2, part)
    out = []
    for k, seg in enumerate(cv.SEGMENTS):
        centroid = np.asarray(cal.local[seg], float).mean(axis=0)
        lever2 = np.sum(centroid**2) - centroid**2  # |ω_a e_a × c|² per unit ω_a²
        out.append(float(np.mean(3 * translation[:, k] + rotation[:, k] @ lever2)))
    return np.array(out)


def _log_evidence(r: dict, log_kappa: float, log_nu: float) -> np.ndarray:
    """Log density of the trial's mean square dislocation on the grid (thigh, shank) of log a,
    (G, G): D² / (κ² P(a)) is χ²_ν / ν."""
    a2 = np.exp(2 * GRID)
    P = np.exp(2 * log_kappa) * (a2[:, None] * r["scaled"][0] + a2[None, :] * r["scaled"][1] + r["fixed"].sum())
    nu, d2 = np.exp(log_nu), (r["D"] * 1e-3) ** 2
    x = d2 / P
    return 0.5 * nu * np.log(0.5 * nu) - gammaln(0.5 * nu) + 0.5 * nu * np.log(x) - 0.5 * nu * x - np.log(d2)


def _log_hyperprior(prior: dsc.DiscrepancyPrior) -> np.ndarray:
    """Both amplitudes' hyperprior on the joint grid, (G, G)."""
    lp = bf.log_hyperprior(GRID, prior.amplitude_sd, prior.amplitude_nu)
    return lp[:, None] + lp[None, :]


def fit_evidence(rows: list[dict], prior: dsc.DiscrepancyPrior) -> np.ndarray:
    """(log κ_D, log ν) maximising the marginal likelihood of the trials' dislocations."""
    lp = _log_hyperprior(prior)

    def nll(theta):
        return -sum(float(logsumexp(_log_evidence(r, *theta) + lp)) for r in rows)

    fits = [minimize(nll, start, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6})
            for start in ([0.0, np.log(3.0)], [0.5, np.log(10.0)])]
    x = min(fits, key=lambda f: f.fun).x
    return np.array([x[0], min(x[1], np.log(1e3))])  # ν beyond 1000 is a point mass


def amplitude_draws(r: dict, prior: dsc.DiscrepancyPrior, theta: np.ndarray, n: int) -> np.ndarray:
    """``n`` joint draws of the two amplitudes given the trial's dislocation, (2, n)."""
    logw = _log_evidence(r, *theta) + _log_hyperprior(prior)
    w = np.exp(logw - logw.max()).ravel()
    i, j = np.unravel_index(np.random.default_rng(0).choice(w.size, size=n, p=w / w.sum()), logw.shape)
    return np.exp(np.vstack([GRID[i], GRID[j]]))


def bands(d, prior: dsc.DiscrepancyPrior, amplitudes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coverage (3,) and mean width (3,) deg of a linearised band mixed over joint ``amplitudes``
    (2, n)."""
    v = bf.amplitude_variance(d, prior, amplitudes[0], amplitudes[1])
    return bf.mixture_coverage(v, d.err), np.rad2deg(bf.mixture_width(v)).mean(axis=0)


def bone_parts(case) -> dict:
    """What one trial's dislocation is made of, from its bone poses (one posture, the static of
    least flexion), lab frame, m: each segment's knee-centre offset o_k per frame, and the knee's
    own translation (the thigh's knee centre less the shank's, each fixed in its bone)."""
    s = case.sample
    landmarks = s.landmarks(case.placed)
    f0 = case.postures()["extended"][0]
    thigh, shank = s.segments["thigh"], s.segments["shank"]
    centre = {"thigh": 0.5 * (landmarks["lateral_epicondyle"] + landmarks["medial_epicondyle"])}
    at_static = thigh.to_lab(centre["thigh"])[f0]
    centre["shank"] = shank.R_lab_bone[f0].T @ (at_static - shank.origin_lab_m[f0])
    frames = case.kept
    out = {}
    for seg, bone in (("thigh", thigh), ("shank", shank)):
        markers = np.stack(list(bone.markers_bone_m.values()), axis=1)  # (n_frames, markers, 3), bone frame
        fit = cluster_motion(markers, f0)
        carried = fit.R[frames] @ centre[seg] + fit.t[frames]  # the knee centre the cluster carries; NaN: unseen
        out[seg] = np.einsum("nij,nj->ni", bone.R_lab_bone[frames], carried - centre[seg])
    out["knee"] = thigh.to_lab(centre["thigh"])[frames] - shank.to_lab(centre["shank"])[frames]
    return out


def bone_table(all_cases) -> None:
    """The dislocation's parts per trial (:func:`bone_parts`), RMS over frames, mm."""
    print("\nWhat the dislocation is made of, from the bone poses (RMS over the scored frames, mm): each cluster's "
          "knee-centre offset o_k, their difference, and the knee's own translation:\n")
    print("| trial | o_thigh | o_shank | o_thigh - o_shank | knee's translation | |o_thigh - o_shank|^2 / "
          "(|o_thigh|^2 + |o_shank|^2) |")
    print("|---|---|---|---|---|---|")
    for c in all_cases:
        parts = bone_parts(c)
        diff = parts["thigh"] - parts["shank"]
        ok = np.all(np.isfinite(diff), axis=1)
        sq = {k: np.mean(np.sum(v[ok] ** 2, axis=1)) for k, v in (*parts.items(), ("diff", diff))}
        print(f"| {c.name} | {1e3 * np.sqrt(sq['thigh']):.1f} | {1e3 * np.sqrt(sq['shank']):.1f} | "
              f"{1e3 * np.sqrt(sq['diff']):.1f} | {1e3 * np.sqrt(sq['knee']):.1f} | "
              f"{sq['diff'] / (sq['thigh'] + sq['shank']):.2f} |")


def evidence_table(all_cases, rows: list[dict], prior: dsc.DiscrepancyPrior, jobs: int) -> None:
    """The dislocation as evidence: predicted against measured, and the one-posture bands it gives."""
    print("\nThe dislocation the shipped prior predicts (amplitude 1), RMS over frames, mm, and the measured one "
          "over it:\n")
    print("| trial | D | predicted: thigh / shank / both | D / predicted |")
    print("|---|---|---|---|")
    for r in rows:
        each = 1e3 * np.sqrt(r["scaled"] + r["fixed"])
        both = 1e3 * np.sqrt(np.sum(r["scaled"] + r["fixed"]))
        print(f"| {r['name']} | {r['D']:.1f} | {each[0]:.1f} / {each[1]:.1f} / {both:.1f} | {r['D'] / both:.2f} |")
    theta = fit_evidence(rows, prior)
    print(f"\nAll labs (in-sample): κ_D {np.exp(theta[0]):.2f}, ν {np.exp(theta[1]):.1f}")
    labs = np.array([r["lab"] for r in rows])
    lins = [bf.linearise(c, 1, jobs) for c in all_cases]
    print("\nOne posture, linearised bands, the shipped prior (in-sample); the dislocation's κ_D and ν fitted on the "
          "other labs (out-of-sample). Coverage and mean width (deg), flexion / adduction / internal rotation:\n")
    print("| trial | κ_D, ν | amplitude thigh / shank (median) | hyperprior alone | given the dislocation | "
          "RMSE (deg) |")
    print("|---|---|---|---|---|---|")
    scores = {"hyperprior alone": [], "given the dislocation": []}
    for r, d in zip(rows, lins):
        theta = fit_evidence([q for q, lab in zip(rows, labs) if lab != r["lab"]], prior)
        amplitudes = amplitude_draws(r, prior, theta, N_AMPLITUDE_DRAWS)
        base = bf.coverage(d, prior), np.rad2deg(bf.band_width(d, prior)).mean(axis=0)
        given = bands(d, prior, amplitudes)
        err = np.rad2deg(bf.rms(d.err))
        scores["hyperprior alone"].append((*base, err))
        scores["given the dislocation"].append((*given, err))
        print(f"| {r['name']} | {np.exp(theta[0]):.2f}, {np.exp(theta[1]):.1f} | "
              f"{bf.fmt(np.median(amplitudes, axis=1))} | {bf.fmt(base[0])}; {bf.fmt(base[1], '{:.1f}')} | "
              f"{bf.fmt(given[0])}; {bf.fmt(given[1], '{:.1f}')} | {bf.fmt(err)} |")
    print()
    for name, got in scores.items():
        cov, width, err = (np.array([g[j] for g in got]) for j in range(3))
        print(f"{name}: coverage {bf.fmt(cov.mean(0))} (lowest {bf.fmt(cov.min(0))}); mean width "
              f"{bf.fmt(width.mean(0), '{:.1f}')}; width / RMSE mean {bf.fmt((width / err).mean(0), '{:.1f}')}, "
              f"widest {bf.fmt((width / err).max(0), '{:.1f}')}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=DATA, help="folder of the development samples")
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args()
    prior = dsc.DiscrepancyPrior()
    all_cases = cases(args.data)[0]
    rows = [measure(c, prior) for c in all_cases]
    print("One posture (the frame of least flexion), every usable development sample; D: RMS knee-centre "
          "dislocation of the local fits, F: RMS flexion distance from the static, E: norm of Lu's RMSE.\n")
    print("| trial | F (deg) | D (mm) | D/F (mm/rad) | lu RMSE (deg) | E/F (deg/deg) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        r["DF"], r["EF"] = r["D"] / r["F"], float(np.linalg.norm(r["rmse"]) / np.rad2deg(r["F"]))
        print(f"| {r['name']} | {np.rad2deg(r['F']):.1f} | {r['D']:.1f} | {r['DF']:.1f} | "
              f"{' / '.join(f'{v:.2f}' for v in r['rmse'])} | {r['EF']:.3f} |")
    x, y = np.log([r["DF"] for r in rows]), np.log([r["EF"] for r in rows])
    log_f = np.log([r["F"] for r in rows])
    print(f"\ncorrelation over {len(rows)} trials: log D/F with log E/F {np.corrcoef(x, y)[0, 1]:.2f}; "
          f"log D with log E {np.corrcoef(x + log_f, y + log_f)[0, 1]:.2f}; log F with log E/F "
          f"{np.corrcoef(log_f, y)[0, 1]:.2f} (the share a ratio to F alone would make)")
    labs = np.array([r["lab"] for r in rows])
    errors = {"D/F": [], "F alone (a line in log F)": [], "the other labs' mean alone": []}
    for lab in sorted(set(labs)):
        train, test = labs != lab, labs == lab
        for key, z in (("D/F", x), ("F alone (a line in log F)", log_f)):
            slope, intercept = np.polyfit(z[train], y[train], 1)
            errors[key] += list(y[test] - (intercept + slope * z[test]))
        errors["the other labs' mean alone"] += list(y[test] - y[train].mean())
    print("leave one lab out, log E/F predicted from the other labs (RMS of the log error, and the factor it is):")
    for key, err in errors.items():
        rms = float(np.sqrt(np.mean(np.square(err))))
        print(f"  from {key}: {rms:.2f} (x {np.exp(rms):.2f})")
    bone_table(all_cases)
    evidence_table(all_cases, rows, prior, args.jobs)


if __name__ == "__main__":
    main()
