"""The posterior of a trial: an ArviZ DataTree, knee-angle bands and per-frame diagnostics.

DataTree groups (ArviZ 1.x; sample dims ``chain`` = emcee walker, ``draw`` = kept step):

- ``posterior``: ``flexion``, ``adduction``, ``internal_rotation`` (deg, dims chain, draw,
  frame; with the shape discrepancy and landmark error of :mod:`.discrepancy` added, what the
  bands are computed from), ``flexion_markers`` … (the marker model alone: the MCMC chains,
  on which R-hat and ESS are computed), ``lambda`` (…, lambda_dim), ``thigh_rotation`` and ``shank_rotation`` (rad, Cayley
  chart coordinates about each frame's MAP, …, axis), ``thigh_translation`` (m, …, axis);
- ``log_likelihood``: ``markers`` (chain, draw, frame, marker), pointwise per marker (zero at
  gaps, which carry no information);
- ``sample_stats``: ``lp`` (chain, draw, frame), the log posterior;
- ``observed_data``: ``markers`` (frame, marker, axis), m, NaN at gaps;
- ``constant_data``: the chart references, MAP angles, σ_k, time, and each frame's
  ``knee_centre_sensitivity`` (rad/m, frame × angle × axis; NaN without a discrepancy prior).

The root's ``probskin_provenance`` attribute holds the provenance record (versions, input
hashes, seed, options) as JSON, as ``diagnostics.json`` does.

Frames the deterministic fit could not estimate (too few markers) are not in the tree.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.estimation.problem import Layout, reference_rotations
from probskin.frozen import FrozenDict

#: Suffix of the posterior variables holding the marker model's angles alone (conditional on
#: the shape model and the landmarks); the plain names carry the full band.
MARKERS_SUFFIX = "_markers"
#: A frame's bands are reported only if every knee angle passes these.
MAX_RHAT = 1.05
MIN_ESS_BULK = 200.0
MIN_ESS_TAIL = 100.0
MIN_ACCEPTANCE = 0.05


@dataclass(frozen=True)
class PosteriorResult:
    """Posterior knee angles of one trial.

    Attributes
    ----------
    datatree : xarray.DataTree
        See the module docstring.
    frame_numbers, time_s : ndarray, shape (n_frames,)
        Every frame of the trial (sampled or not).
    map_angles : ndarray, shape (n_frames, 3), rad
        The deterministic estimate (seed method, or Lu's for one posture).
    median, lower, upper : ndarray, shape (n_frames, 3), rad
        Posterior median and equal-tailed ``ci`` band; NaN where the frame was not sampled or
        failed its diagnostics.
    hdi_lower, hdi_upper : ndarray, shape (n_frames, 3), rad
        Highest-density interval at ``ci`` (NaN likewise).
    curve_lower, curve_upper : ndarray, shape (n_frames, 3), rad
        Simultaneous band at ``ci`` over the frames with bands (:func:`simultaneous_band`):
        it holds a whole curve drawn from the posterior with probability ``ci``.
    ci : float
    frame_ok : ndarray of bool, shape (n_frames,)
    diagnostics : Mapping
        Per-frame R-hat, ESS, τ, acceptance, and the failing frames with reasons.
    provenance : Mapping
    """

    datatree: object
    frame_numbers: np.ndarray
    time_s: np.ndarray
    map_angles: np.ndarray
    median: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    hdi_lower: np.ndarray
    hdi_upper: np.ndarray
    curve_lower: np.ndarray
    curve_upper: np.ndarray
    ci: float
    frame_ok: np.ndarray
    diagnostics: Mapping = field(default_factory=dict)
    provenance: Mapping = field(default_factory=dict)

    def __post_init__(self):
        for name in ("frame_numbers", "time_s", "map_angles", "median", "lower", "upper", "hdi_lower", "hdi_upper",
                     "curve_lower", "curve_upper", "frame_ok"):
            arr = np.array(getattr(self, name))
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "diagnostics", FrozenDict(dict(self.diagnostics)))
        object.__setattr__(self, "provenance", FrozenDict(dict(self.provenance)))

    def columns(self) -> dict[str, np.ndarray]:
        """``angles.csv``: frame, time, posterior medians, bands and the MAP (degrees)."""
        cols = {"frame": self.frame_numbers, "time": self.time_s}
        deg = {k: np.rad2deg(getattr(self, k)) for k in ("median", "lower", "upper", "hdi_lower", "hdi_upper",
                                                         "curve_lower", "curve_upper", "map_angles")}
        for i, name in enumerate(cv.ANGLE_NAMES):
            cols[name] = deg["median"][:, i]
        for i, name in enumerate(cv.ANGLE_NAMES):
            cols[f"{name}_lower"] = deg["lower"][:, i]
            cols[f"{name}_upper"] = deg["upper"][:, i]
        for i, name in enumerate(cv.ANGLE_NAMES):
            cols[f"{name}_hdi_lower"] = deg["hdi_lower"][:, i]
            cols[f"{name}_hdi_upper"] = deg["hdi_upper"][:, i]
        for i, name in enumerate(cv.ANGLE_NAMES):
            cols[f"{name}_curve_lower"] = deg["curve_lower"][:, i]
            cols[f"{name}_curve_upper"] = deg["curve_upper"][:, i]
        for i, name in enumerate(cv.ANGLE_NAMES):
            cols[f"{name}_map"] = deg["map_angles"][:, i]
        reasons = {int(f["frame"]): f["reasons"] for f in self.diagnostics.get("failed_frames", [])}
        cols["status"] = np.array(["ok" if ok else "; ".join(reasons.get(int(fr), ["not sampled"]))
                                   for fr, ok in zip(self.frame_numbers, self.frame_ok)])
        return cols

    def save(self, folder) -> dict[str, str]:
        """Write ``angles.csv``, ``posterior.nc`` (h5netcdf) and ``diagnostics.json`` atomically."""
        from probskin.io.atomic import atomic_path
        from probskin.io.tables import write_csv, write_json

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = {k: folder / v for k, v in
                 (("angles", "angles.csv"), ("posterior", "posterior.nc"), ("diagnostics", "diagnostics.json"))}
        write_csv(paths["angles"], self.columns())
        # posterior.nc carries the same provenance record as diagnostics.json (set at saving, so
        # it is the record this result holds now)
        tree = self.datatree.copy()
        tree.attrs["probskin_provenance"] = json.dumps(dict(self.provenance), default=str)
        with atomic_path(paths["posterior"]) as tmp:
            tree.to_netcdf(tmp, engine="h5netcdf", encoding=_encoding(tree))
        write_json(paths["diagnostics"], {**self.diagnostics, "provenance": dict(self.provenance)})
        return {k: str(v) for k, v in paths.items()}


def _encoding(dt) -> dict:
    """Compressed single-precision storage for the sampled groups (draws are far noisier than
    float32's 1e-7 relative precision); observed and constant data stay double."""
    enc = {}
    for group in ("posterior", "log_likelihood", "sample_stats"):
        if group in dt.children:
            enc[f"/{group}"] = {
                name: {"dtype": "float32", "zlib": True, "complevel": 4}
                for name, var in dt[group].data_vars.items() if var.dtype.kind == "f"
            }
    return enc


def _frame_diagnostics(dt, parts, frames):
    """Convergence checks on the sampled chains: the marker model's angles (the added
    discrepancy and landmark draws are independent and would flatter R-hat and ESS)."""
    import arviz as az

    names = [f"{name}{MARKERS_SUFFIX}" for name in cv.ANGLE_NAMES]
    rhat = az.rhat(dt, var_names=names)
    bulk = az.ess(dt, var_names=names, method="bulk")
    tail = az.ess(dt, var_names=names, method="tail")
    tau = np.concatenate([p["tau"] for p in parts])
    acc = np.concatenate([p["acceptance"] for p in parts])
    reached = np.concatenate([p["reached"] for p in parts])
    arr = lambda ds: np.stack([np.asarray(ds[n]) for n in names], axis=1)  # noqa: E731
    R, B, T = arr(rhat), arr(bulk), arr(tail)
    failed = []
    ok = np.ones(len(frames), bool)
    for i, frame in enumerate(frames):
        reasons = []
        if np.any(~np.isfinite(R[i])) or np.max(R[i]) > MAX_RHAT:
            reasons.append(f"R-hat {np.nanmax(R[i]):.3f} > {MAX_RHAT}")
        if np.min(B[i]) < MIN_ESS_BULK:
            reasons.append(f"bulk ESS {np.min(B[i]):.0f} < {MIN_ESS_BULK:.0f}")
        if np.min(T[i]) < MIN_ESS_TAIL:
            reasons.append(f"tail ESS {np.min(T[i]):.0f} < {MIN_ESS_TAIL:.0f}")
        if acc[i] < MIN_ACCEPTANCE:
            reasons.append(f"acceptance {acc[i]:.2f} < {MIN_ACCEPTANCE}")
        if not reached[i]:
            reasons.append("chain shorter than the required autocorrelation times")
        if reasons:
            ok[i] = False
            failed.append({"frame": int(frame), "reasons": reasons})
    per_frame = {
        "frame": [int(f) for f in frames],
        **{f"rhat_{n}": R[:, j].tolist() for j, n in enumerate(cv.ANGLE_NAMES)},
        **{f"ess_bulk_{n}": B[:, j].tolist() for j, n in enumerate(cv.ANGLE_NAMES)},
        **{f"ess_tail_{n}": T[:, j].tolist() for j, n in enumerate(cv.ANGLE_NAMES)},
        "tau_steps": tau.tolist(),
        "acceptance": acc.tolist(),
    }
    return ok, failed, per_frame


def assemble(trial, map_result, shape, sigma, settings, ci, blocks, parts, observed, calibrations) -> PosteriorResult:
    """Collect the sampled blocks into a :class:`PosteriorResult`."""
    from probskin.inference.discrepancy import band_statement, has_landmarks

    import arviz as az
    import xarray as xr

    from probskin.provenance import provenance

    n = trial.n_frames
    nan3 = np.full((n, 3), np.nan)
    idx = np.concatenate(blocks) if blocks else np.zeros(0, int)
    frames = trial.frame_numbers[idx]
    labels = [*shape.labels["thigh"], *shape.labels["shank"]]
    map_angles = np.array(map_result.angles)
    result_kw = dict(median=nan3.copy(), lower=nan3.copy(), upper=nan3.copy(), hdi_lower=nan3.copy(),
                     hdi_upper=nan3.copy(), curve_lower=nan3.copy(), curve_upper=nan3.copy())
    diagnostics = {"n_frames": int(n), "n_sampled": int(idx.size), "sigma_mm": (sigma * 1000).tolist(),
                   "settings": settings.to_dict(), "ci": ci,
                   "band_includes": band_statement(settings.discrepancy, has_landmarks(calibrations)),
                   "thresholds": {"max_rhat": MAX_RHAT, "min_ess_bulk": MIN_ESS_BULK,
                                  "min_ess_tail": MIN_ESS_TAIL, "min_acceptance": MIN_ACCEPTANCE}}
    frame_ok = np.zeros(n, bool)
    dt = None
    if idx.size:
        cat = lambda key, axis=2: np.concatenate([p[key] for p in parts], axis=axis)  # noqa: E731
        samples = cat("samples")
        angles_deg = np.rad2deg(cat("angles"))
        d = samples.shape[-1]
        markers_deg = np.rad2deg(cat("angles_markers"))
        post = {name: angles_deg[..., i] for i, name in enumerate(cv.ANGLE_NAMES)}
        post.update({f"{name}{MARKERS_SUFFIX}": markers_deg[..., i] for i, name in enumerate(cv.ANGLE_NAMES)})
        post["thigh_rotation"] = samples[..., 0:3]
        post["thigh_translation"] = samples[..., 3:6]
        post["shank_rotation"] = samples[..., 6:9]
        dims = {name: ["frame"] for name in cv.ANGLE_NAMES}
        dims.update({f"{name}{MARKERS_SUFFIX}": ["frame"] for name in cv.ANGLE_NAMES})
        dims.update({k: ["frame", "axis"] for k in ("thigh_rotation", "thigh_translation", "shank_rotation")})
        if d > 9:
            post["lambda"] = cat("lam")
            dims["lambda"] = ["frame", "lambda_dim"]
        dims.update({"markers": ["frame", "marker"], "lp": ["frame"]})
        layout = Layout(shape.kind, len(shape.labels["thigh"]), len(shape.labels["shank"]))
        R_map = [np.concatenate(r) for r in zip(*(reference_rotations(p["pf"], layout) for p in parts))]
        obs = observed[idx]
        dt = az.from_dict(
            {
                "posterior": post,
                "log_likelihood": {"markers": cat("loglik")},
                "sample_stats": {"lp": cat("lp")},
                "constant_data": {
                    "R_map_thigh": R_map[0],
                    "R_map_shank": R_map[1],
                    "map_angles": np.rad2deg(map_angles[idx]),
                    "time": trial.time_s[idx],
                    "sigma": sigma,
                    "knee_centre_sensitivity": np.concatenate([p["sensitivity"] for p in parts]),
                },
            },
            dims={**dims, "R_map_thigh": ["frame", "row", "col"], "R_map_shank": ["frame", "row", "col"],
                  "map_angles": ["frame", "angle"], "time": ["frame"], "sigma": ["segment"],
                  "knee_centre_sensitivity": ["frame", "angle", "axis"]},
            coords={"frame": frames, "marker": labels, "axis": ["x", "y", "z"], "angle": list(cv.ANGLE_NAMES),
                    "segment": list(cv.SEGMENTS), "lambda_dim": list(shape.delta)},
            attrs={"/": {"probskin_shape": shape.kind, "probskin_calibrations": list(shape.calibration_names),
                         "probskin_units": "angles deg, rotations rad (chart about the MAP), translations m"}},
        )
        # the observed markers carry an axis dimension that the pointwise log-likelihood of the
        # same name does not, so this group is built on its own
        dt["observed_data"] = xr.DataTree(xr.Dataset(
            {"markers": (("frame", "marker", "axis"), obs)},
            coords={"frame": frames, "marker": labels, "axis": ["x", "y", "z"]},
            attrs={"units": "m", "gaps": "NaN"},
        ))
        ok, failed, per_frame = _frame_diagnostics(dt, parts, frames)
        eti = az.eti(dt, prob=ci, var_names=list(cv.ANGLE_NAMES))
        hdi = az.hdi(dt, prob=ci, var_names=list(cv.ANGLE_NAMES))
        med = np.stack([np.median(angles_deg[..., i], axis=(0, 1)) for i in range(3)], axis=1)
        band = lambda ds, b: np.stack([np.asarray(ds[name].sel(ci_bound=b)) for name in cv.ANGLE_NAMES], 1)  # noqa: E731
        okc = ok[:, None]
        result_kw["median"][idx] = np.where(okc, np.deg2rad(med), np.nan)
        result_kw["lower"][idx] = np.where(okc, np.deg2rad(band(eti, "lower")), np.nan)
        result_kw["upper"][idx] = np.where(okc, np.deg2rad(band(eti, "upper")), np.nan)
        result_kw["hdi_lower"][idx] = np.where(okc, np.deg2rad(band(hdi, "lower")), np.nan)
        result_kw["hdi_upper"][idx] = np.where(okc, np.deg2rad(band(hdi, "upper")), np.nan)
        curve = simultaneous_band(np.deg2rad(angles_deg[:, :, ok]), ci)
        for key, value in zip(("curve_lower", "curve_upper"), curve):
            result_kw[key][idx[ok]] = value
        frame_ok[idx] = ok
        diagnostics.update({
            "n_ok": int(ok.sum()),
            "failed_frames": failed,
            "n_steps_per_block": [int(p["n_steps"]) for p in parts],
            "per_frame": per_frame,
        })
    unsampled = [{"frame": int(f), "reasons": [f"not sampled: {s}"]}
                 for f, s in zip(trial.frame_numbers[~map_result.ok], map_result.status[~map_result.ok])]
    diagnostics["failed_frames"] = diagnostics.get("failed_frames", []) + unsampled
    diagnostics["n_failed"] = len(diagnostics["failed_frames"])
    diagnostics["notes"] = list(getattr(map_result, "notes", ()))
    record = _merged_provenance(map_result.provenance, provenance(
        seed=settings.seed,
        options={"tau": settings.tau, "likelihood": settings.likelihood, "nu": settings.nu, "ci": ci}))
    return PosteriorResult(
        datatree=dt, frame_numbers=trial.frame_numbers, time_s=trial.time_s, map_angles=map_angles, ci=ci,
        frame_ok=frame_ok, diagnostics=diagnostics, provenance=record, **result_kw,
    )


def simultaneous_band(draws: np.ndarray, ci: float) -> tuple[np.ndarray, np.ndarray]:
    """A band that holds a whole curve with probability ``ci``: median ± q · SD per frame.

    q is the ``ci`` quantile, over draws, of each draw's largest standardised distance from
    the median across frames (Ruppert, Wand & Carroll 2003, sec. 6.5). The marker model's
    draws of different frames come from independent chains, so that part of a draw does not
    move as one curve and q is somewhat larger than a truly joint draw would give
    (conservative); the shape discrepancy and landmark error are shared by every frame of a
    draw.

    Parameters
    ----------
    draws : ndarray, shape (chain, draw, n_frames, 3), rad
    ci : float

    Returns
    -------
    lower, upper : ndarray, shape (n_frames, 3), rad
    """
    if draws.shape[2] == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    flat = draws.reshape(-1, *draws.shape[2:])
    median = np.median(flat, axis=0)
    sd = np.maximum(flat.std(axis=0), 1e-12)
    q = np.quantile(np.max(np.abs(flat - median) / sd, axis=1), ci, axis=0)  # (3,)
    return median - q * sd, median + q * sd


def _merged_provenance(estimate_provenance, sampling_provenance) -> dict:
    """The MAP's provenance (inputs and their hashes, estimator options) with the sampler's seed
    and options added: the sampler's own record has no inputs and must not replace them."""
    merged = dict(estimate_provenance)
    merged["versions"] = sampling_provenance["versions"]
    merged["seed"] = sampling_provenance["seed"]
    merged["options"] = {**dict(merged.get("options", {})), **sampling_provenance["options"]}
    return merged


def load_posterior(path):
    """Reload a saved ``posterior.nc`` as an ArviZ DataTree."""
    import xarray as xr

    return xr.open_datatree(path, engine="h5netcdf")


__all__ = ["PosteriorResult", "assemble", "load_posterior", "simultaneous_band"]
