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
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from probskin import conventions as cv
from probskin.frozen import FrozenDict
from probskin.inference.checks import MAX_RHAT, MIN_ACCEPTANCE
from probskin.inference.store import KEEPS, encoding, kind_of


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
    posterior_file : str or None
        The ``posterior.nc`` the draws were streamed into (``datatree`` is read from it
        lazily), or None when they are held in memory.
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
    posterior_file: str | None = None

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

    def save(self, folder, keep: str = "compact") -> dict[str, str]:
        """Write ``angles.csv``, ``posterior.nc`` (netCDF-4) and ``diagnostics.json`` atomically.

        Parameters
        ----------
        folder : path-like
        keep : {"compact", "full"}
            What ``posterior.nc`` holds (:mod:`.store`) when the draws are in memory; a
            streamed posterior keeps what it was streamed with.

        Returns
        -------
        dict
            ``angles``, ``posterior`` (absent when no frame was sampled), ``diagnostics``.

        Raises
        ------
        ValueError
            If ``keep`` is unknown, or ``folder`` holds another command's results.
        """
        from probskin.inference.store import check_netcdf
        from probskin.storage.atomic import check_not_another_commands, write_bytes, write_error
        from probskin.storage.tables import write_csv, write_json

        if keep not in KEEPS:
            raise ValueError(f"Expected the stored posterior to be one of {', '.join(KEEPS)}, got {keep!r}.")
        folder = Path(folder)
        check_not_another_commands(folder, "sample")
        folder.mkdir(parents=True, exist_ok=True)
        paths = {k: folder / v for k, v in
                 (("angles", "angles.csv"), ("posterior", "posterior.nc"), ("diagnostics", "diagnostics.json"))}
        # posterior.nc carries the same provenance record as diagnostics.json (set at saving, so
        # it is the record this result holds now)
        record = json.dumps(dict(self.provenance), default=str)
        data = None
        if self.datatree is not None and self.posterior_file is None:
            tree = _kept(self.datatree, keep)
            tree.attrs["probskin_provenance"] = record
            # made in memory, then written by Python: HDF5 never meets a full disk (on which it
            # may crash the process rather than raise), and the space is checked before any file
            try:
                data = _netcdf_bytes(tree)
            except OSError as err:
                raise write_error(paths["posterior"], err) from None
            _check_space(folder, paths["posterior"], len(data))
        write_csv(paths["angles"], self.columns())
        if self.datatree is None:
            paths.pop("posterior")
        elif self.posterior_file is not None:
            _save_streamed(self.datatree, Path(self.posterior_file), paths["posterior"], record)
        else:
            write_bytes(paths["posterior"], data, check=check_netcdf)
        write_json(paths["diagnostics"], {**self.diagnostics, "provenance": dict(self.provenance)})
        return {k: str(v) for k, v in paths.items()}


def _kept(tree, keep: str):
    """The tree with only the variables ``keep`` stores (:class:`~.store.StoreLayout`)."""
    tree = tree.copy()
    if keep == "full":
        return tree
    if "posterior" in tree.children:
        ds = tree["posterior"].to_dataset()
        ds = ds.drop_vars([n for n in ("thigh_rotation", "thigh_translation", "shank_rotation") if n in ds.data_vars])
        used = {d for var in ds.data_vars.values() for d in var.dims}
        tree["posterior"] = ds.drop_vars([c for c in ds.coords if c not in used])
    if "log_likelihood" in tree.children:
        del tree["log_likelihood"]
    return tree


def _encoding(tree) -> dict:
    """The store's encodings of every float variable (:func:`~.store.encoding` of
    :func:`~.store.kind_of`): packed angles, float32 draws, compressed double constants."""
    return {f"/{group}": {name: encoding(kind_of(group, name)) for name, var in node.data_vars.items()
                          if var.dtype.kind == "f"}
            for group, node in tree.children.items()}


def _netcdf_bytes(tree) -> bytes:
    """The netCDF-4 file of ``tree`` (with the store's encodings), made in memory."""
    import contextlib

    try:  # on a Dask worker xarray would take a distributed lock named after the in-memory
        import dask  # file, which the scheduler cannot name ("Semaphore or Lock ... not known")

        scheduler = dask.config.set(scheduler="synchronous")
    except ImportError:
        scheduler = contextlib.nullcontext()
    with scheduler:
        view = tree.to_netcdf(engine="h5netcdf", encoding=_encoding(tree))
    try:
        return bytes(view)  # a copy: the view's buffer belongs to a BytesIO that goes with it
    finally:
        view.release()


#: Bytes beside a file that the files written with it (angles.csv, diagnostics.json) and
#: HDF5's own growth when an attribute is added need, at most, for a posterior's save.
SAVE_MARGIN_BYTES = 256_000


def _check_space(folder: Path, posterior: Path, nbytes: int) -> None:
    """Refuse a save whose posterior.nc (``nbytes``) and its companions do not fit in ``folder``'s disk."""
    from probskin.storage.atomic import check_free_space

    check_free_space(posterior, nbytes + SAVE_MARGIN_BYTES)


def _save_streamed(tree, source: Path, target: Path, record: str) -> None:
    """Put a streamed ``posterior.nc`` at ``target`` (moved if it is in the same folder, else
    copied) with the provenance ``record``.

    HDF5 adds the record only once the space it needs (and the copy's) is checked: on a full
    disk it may crash the process rather than raise.
    """
    import shutil

    import h5netcdf

    from probskin.inference.store import check_netcdf
    from probskin.storage.atomic import atomic_path, check_free_space, write_error

    tree.close()  # xarray reopens the file on demand
    margin = 2 * len(record.encode()) + SAVE_MARGIN_BYTES
    if source.resolve() != target.resolve():
        check_free_space(target, source.stat().st_size + margin)
        with atomic_path(target, errors=(RuntimeError,), check=check_netcdf) as tmp:
            shutil.copyfile(source, tmp)
            with h5netcdf.File(tmp, "a") as f:
                f.attrs["probskin_provenance"] = record
        return
    check_free_space(target, margin)
    try:
        with h5netcdf.File(target, "a") as f:
            f.attrs["probskin_provenance"] = record
    except (OSError, RuntimeError) as err:
        raise write_error(target, err) from None


def frame_summary(angles: np.ndarray, ci: float) -> dict[str, np.ndarray]:
    """Median, equal-tailed and highest-density bands of each frame's angle draws.

    Parameters
    ----------
    angles : ndarray, shape (chain, draw, n, 3)
    ci : float

    Returns
    -------
    dict
        ``median``, ``lower``, ``upper`` (equal-tailed, quantiles by linear interpolation),
        ``hdi_lower``, ``hdi_upper`` (the narrowest interval holding ⌊ci·N⌋ + 1 draws), each
        (n, 3) in the units of ``angles``; as ArviZ's ``eti`` and ``hdi``.
    """
    flat = np.sort(angles.reshape(-1, *angles.shape[2:]), axis=0)  # (N, n, 3)
    n_draws = flat.shape[0]
    edge = (1.0 - ci) / 2.0
    lower, median, upper = np.quantile(flat, [edge, 0.5, 1.0 - edge], axis=0)
    inc = min(int(np.floor(ci * n_draws)), n_draws - 1)
    widths = flat[inc:] - flat[: n_draws - inc]
    best = np.argmin(widths, axis=0)[None]
    return {"median": median, "lower": lower, "upper": upper,
            "hdi_lower": np.take_along_axis(flat, best, 0)[0], "hdi_upper": np.take_along_axis(flat, best + inc, 0)[0]}


def curve_parts(draws: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pieces of :func:`simultaneous_band` that blocks of frames can compute alone.

    Parameters
    ----------
    draws : ndarray, shape (chain, draw, n, 3)

    Returns
    -------
    median, sd : ndarray, shape (n, 3)
    largest : ndarray, shape (chain · draw, 3)
        Each draw's largest standardised distance from the median over the n frames
        (-inf with no frames); the trial's is the largest over its blocks.
    """
    flat = draws.reshape(draws.shape[0] * draws.shape[1], *draws.shape[2:])
    if flat.shape[1] == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.full((flat.shape[0], 3), -np.inf)
    median = np.median(flat, axis=0)
    sd = np.maximum(flat.std(axis=0), 1e-12)
    return median, sd, np.max(np.abs(flat - median) / sd, axis=1)


def assemble(trial, map_result, settings, ci, sigma, blocks, summaries, tree, calibrations,
             posterior_file=None, landmark_posterior=None, amplitude=None) -> PosteriorResult:
    """Collect the sampled blocks' summaries and the stored draws into a :class:`PosteriorResult`.

    Parameters
    ----------
    trial : MarkerTrial
    map_result : EstimateResult
    settings : SamplerSettings
    ci : float
    sigma : ndarray, shape (2,), m
    blocks : list of ndarray of int
        Frame indices of each block, in order.
    summaries : list of dict
        Per block, from the sampler: ``median`` … (n, 3) rad, ``ok`` and ``failed``
        (:func:`~.checks.frame_checks`), ``rhat``, ``ess_bulk``, ``ess_tail``, ``tau``, ``acceptance``,
        ``curve_median``, ``curve_sd``, ``curve_largest``
        (:func:`curve_parts` of the ok frames), ``part_sd`` (each part's SD per frame,
        :func:`probskin.inference.discrepancy.part_sds`; only ``markers`` without a
        discrepancy prior), ``n_steps``.
    tree : xarray.DataTree or None
        The stored draws (None when no frame was sampled).
    calibrations : sequence of Calibration
    posterior_file : path-like, optional
        The file ``tree`` was read from.
    landmark_posterior : LandmarkPosterior, optional
        The landmark offsets' posterior the bands used (its summary goes to the diagnostics).
    amplitude : AmplitudePosterior, optional
        The artefact's amplitude per segment the bands used (likewise).
    """
    from probskin.inference.discrepancy import band_statement, has_landmarks
    from probskin.inference.checks import ess_thresholds
    from probskin.inference.settings import dimension, monte_carlo
    from probskin.provenance import provenance

    n = trial.n_frames
    nan3 = np.full((n, 3), np.nan)
    idx = np.concatenate(blocks) if blocks else np.zeros(0, int)
    frames = trial.frame_numbers[idx]
    result_kw = {k: nan3.copy() for k in ("median", "lower", "upper", "hdi_lower", "hdi_upper", "curve_lower",
                                           "curve_upper")}
    diagnostics = {"n_frames": int(n), "n_sampled": int(idx.size), "sigma_mm": (np.asarray(sigma) * 1000).tolist(),
                   "settings": settings.to_dict(), "ci": ci,
                   "band_includes": band_statement(settings.discrepancy, has_landmarks(calibrations)),
                   "thresholds": {"max_rhat": MAX_RHAT, **ess_thresholds(settings, dimension(len(calibrations))),
                                  "min_acceptance": MIN_ACCEPTANCE}}
    if landmark_posterior is not None:
        diagnostics["landmark_posterior"] = landmark_posterior.to_dict()
    if amplitude is not None:
        diagnostics["artefact_amplitude"] = amplitude.to_dict()
    frame_ok = np.zeros(n, bool)
    if idx.size:
        cat = lambda key: np.concatenate([b[key] for b in summaries])  # noqa: E731
        R, B, T, acc, ok = cat("rhat"), cat("ess_bulk"), cat("ess_tail"), cat("acceptance"), cat("ok")
        failed = [f for b in summaries for f in b["failed"]]
        okc = ok[:, None]
        for key in ("median", "lower", "upper", "hdi_lower", "hdi_upper"):
            result_kw[key][idx] = np.where(okc, cat(key), np.nan)
        largest = np.max(np.stack([b["curve_largest"] for b in summaries]), axis=0)  # (draws, 3)
        if ok.any():
            q = np.quantile(largest, ci, axis=0)
            med, sd = cat("curve_median"), cat("curve_sd")
            result_kw["curve_lower"][idx[ok]] = (med - q * sd)[ok]
            result_kw["curve_upper"][idx[ok]] = (med + q * sd)[ok]
        frame_ok[idx] = ok
        width = np.nanmedian(np.rad2deg(result_kw["upper"] - result_kw["lower"]), axis=0) if ok.any() else None
        diagnostics["monte_carlo"] = monte_carlo(settings, dimension(len(calibrations)), T.min(axis=1)[ok], width)
        parts = {part: np.rad2deg(np.concatenate([b["part_sd"][part] for b in summaries]))
                 for part in summaries[0]["part_sd"]}
        if ok.any():
            diagnostics["band_parts_sd_deg"] = {part: np.median(sd[ok], axis=0).tolist() for part, sd in parts.items()}
        diagnostics.update({
            "n_ok": int(ok.sum()),
            "failed_frames": failed,
            "n_steps_per_block": [int(b["n_steps"]) for b in summaries],
            "per_frame": {
                "frame": [int(f) for f in frames],
                **{f"rhat_{a}": R[:, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)},
                **{f"ess_bulk_{a}": B[:, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)},
                **{f"ess_tail_{a}": T[:, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)},
                "tau_steps": cat("tau").tolist(),
                "acceptance": acc.tolist(),
                **{f"band_sd_{part}_{a}": np.where(ok, sd[:, j], np.nan).tolist()
                   for part, sd in parts.items() for j, a in enumerate(cv.ANGLE_NAMES)},
            },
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
        datatree=tree, frame_numbers=trial.frame_numbers, time_s=trial.time_s, map_angles=np.array(map_result.angles),
        ci=ci, frame_ok=frame_ok, diagnostics=diagnostics, provenance=record,
        posterior_file=None if posterior_file is None else str(posterior_file), **result_kw,
    )


def simultaneous_band(draws: np.ndarray, ci: float) -> tuple[np.ndarray, np.ndarray]:
    """A band that holds a whole curve with probability ``ci``: median ± q · SD per frame.

    q is the ``ci`` quantile, over draws, of each draw's largest standardised distance from
    the median across frames (Ruppert, Wand & Carroll 2003, sec. 6.5). The marker model's
    draws of different frames come from independent chains, so that part of a draw does not
    move as one curve and q is somewhat larger than a truly joint draw would give
    (conservative); the shape discrepancy and landmark error are shared by every frame of a
    draw. :func:`sample` computes it block by block (:func:`curve_parts`).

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
    median, sd, largest = curve_parts(draws)
    q = np.quantile(largest, ci, axis=0)  # (3,)
    return median - q * sd, median + q * sd


def _merged_provenance(estimate_provenance, sampling_provenance) -> dict:
    """The MAP's provenance (inputs and their hashes, estimator options) with the sampler's seed
    and options added: the sampler's own record has no inputs and must not replace them."""
    merged = dict(estimate_provenance)
    merged["versions"] = sampling_provenance["versions"]
    merged["seed"] = sampling_provenance["seed"]
    merged["options"] = {**dict(merged.get("options", {})), **sampling_provenance["options"]}
    return merged


#: Most bytes per row of a saved ``angles.csv`` read back.
_MAX_ROW_BYTES = 16 << 10
#: PosteriorResult field -> suffix of its columns in ``angles.csv`` (:meth:`PosteriorResult.columns`).
_SAVED_BANDS = {"median": "", "lower": "_lower", "upper": "_upper", "hdi_lower": "_hdi_lower",
                "hdi_upper": "_hdi_upper", "curve_lower": "_curve_lower", "curve_upper": "_curve_upper",
                "map_angles": "_map"}


def load_posterior(path) -> PosteriorResult:
    """Read back a saved posterior as the :class:`PosteriorResult` that :func:`~probskin.inference.sample` returns.

    Parameters
    ----------
    path : path-like
        The folder ``probskin sample`` (or :meth:`PosteriorResult.save`) wrote, or the
        ``posterior.nc`` inside it.

    Returns
    -------
    PosteriorResult
        Medians, bands and MAP from ``angles.csv`` (6 decimals of a degree), ``diagnostics``
        and ``provenance`` from ``diagnostics.json``, and ``datatree`` read lazily from
        ``posterior.nc`` (``posterior_file``), or None when no frame was sampled. The draws
        alone, without the folder around them, are
        :func:`probskin.inference.store.open_datatree`.

    Raises
    ------
    ValueError
        If ``path`` is not a path, names nothing, or is not a sample folder (or a file in
        one) whose files are complete.
    """
    from probskin.inference.store import open_datatree
    from probskin.inference.validate import Problem, check_diagnostics, check_posterior_file
    from probskin.storage.schema import read_json
    from probskin.storage.tables import read_csv

    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"Expected the path of a sample folder or of its posterior.nc, got an object of type "
                         f"{type(path).__name__}.")
    path = Path(path)
    if not path.exists():
        raise ValueError(f"Expected a sample folder or its posterior.nc at {path}, but there is no such file or folder.")
    folder, netcdf = (path.parent, path) if path.is_file() else (path, path / "posterior.nc")
    missing = [name for name in ("angles.csv", "diagnostics.json") if not (folder / name).is_file()]
    if missing:
        raise ValueError(f"Expected a folder written by probskin sample at {folder}, got one without "
                         f"{' and '.join(missing)}; give the --out folder of probskin sample.")

    def refuse(problem: str) -> ValueError:
        return ValueError(f"Expected a complete sample folder at {folder}, got {problem}; sample the trial again.")

    diagnostics = read_json(folder / "diagnostics.json", f"sample the trial again (in {folder})")
    if not isinstance(diagnostics, Mapping) or "ci" not in diagnostics:
        raise refuse("diagnostics.json without ci")
    try:
        check_diagnostics(diagnostics)
    except Problem as err:
        raise refuse(err.phrase) from None
    size = (folder / "angles.csv").stat().st_size
    if size > (int(diagnostics["n_frames"]) + 1) * _MAX_ROW_BYTES:
        raise refuse(f"angles.csv of {size / 2**20:.3g} MB for {diagnostics['n_frames']} frames")
    try:
        cols = read_csv(folder / "angles.csv")
    except ValueError as err:  # the bounded reader's TableError says what, as a phrase
        raise refuse(getattr(err, "problem", f"an angles.csv that is not a CSV table ({type(err).__name__})")) from None
    names = ["frame", "time", "status", *(f"{a}{s}" for s in _SAVED_BANDS.values() for a in cv.ANGLE_NAMES)]
    absent = [name for name in names if name not in cols]
    if absent:
        raise refuse(f"angles.csv without {', '.join(absent[:3])}")
    wrong = next((name for name in names if name != "status" and np.asarray(cols[name]).dtype.kind != "f"), None)
    if wrong is not None:
        raise refuse(f"angles.csv whose column {wrong} holds text where numbers go")
    frame = np.asarray(cols["frame"], float)
    if len(frame) != diagnostics["n_frames"] or not (np.isfinite(frame).all() and (frame == np.round(frame)).all()
                                                      and (np.abs(frame) < 2**31).all()):
        raise refuse(f"angles.csv with {len(frame)} rows of frame numbers where diagnostics.json says "
                     f"{diagnostics['n_frames']} frames")
    diagnostics = dict(diagnostics)
    provenance = diagnostics.pop("provenance", None) or {}
    bands = {field: np.deg2rad(np.column_stack([cols[f"{a}{suffix}"] for a in cv.ANGLE_NAMES]))
             for field, suffix in _SAVED_BANDS.items()}
    tree = None
    if netcdf.is_file():
        per = diagnostics.get("per_frame") or {}
        try:
            check_posterior_file(netcdf, diagnostics.get("n_sampled", len(per.get("frame", ()))), per.get("frame"))
        except Problem as err:
            raise refuse(err.phrase) from None
        try:
            tree = open_datatree(netcdf)
        except Exception as err:  # noqa: BLE001 - h5py and xarray raise many kinds on a damaged file
            raise ValueError(f"Expected a readable posterior.nc at {netcdf}, got an error "
                             f"({type(err).__name__}); sample the trial again.") from None
    return PosteriorResult(
        datatree=tree, frame_numbers=np.asarray(cols["frame"]).astype(int), time_s=np.asarray(cols["time"], float),
        ci=float(diagnostics["ci"]), frame_ok=np.asarray(cols["status"]) == "ok", diagnostics=diagnostics,
        provenance=provenance, posterior_file=None if tree is None else str(netcdf), **bands,
    )


__all__ = ["PosteriorResult", "assemble", "load_posterior", "simultaneous_band"]
