"""The ``sample`` result: a trial's posterior, its knee-angle bands and per-frame diagnostics.

:class:`PosteriorResult` is what :func:`probskin.inference.sample` returns; its
:meth:`~PosteriorResult.save` writes the folder and :meth:`~PosteriorResult.load` reads it
back (:func:`probskin.inference.result.load_posterior` is the same).

The folder (layout 2, :mod:`.layout`):

- ``angles.csv``: frame, time, medians, bands, MAP and status (degrees);
- ``posterior.nc``: the ArviZ DataTree below (netCDF-4), root attributes
  ``probskin_layout`` (2), ``probskin_provenance`` (JSON), ``probskin_shape``,
  ``probskin_calibrations``;
- ``diagnostics.json``: the run's summary for people (``"layout": 2``, counts, settings, what
  the band carries, Monte Carlo error, …, and a copy of the per-frame diagnostics); written
  from this type, and read back for its whole-trial entries only: the per-frame diagnostics
  are read from ``posterior.nc``'s ``diagnostics`` group;
- ``quantities.csv``, ``cycles_long.csv``, ``angles.mot``, ``angles_long.csv``: written by
  :func:`probskin.quantities.export.write_exports`; the first two are read back here.

DataTree groups (ArviZ 1.x; sample dims ``chain`` = emcee walker, ``draw`` = kept step):

- ``posterior``: ``flexion``, ``adduction``, ``internal_rotation`` (deg, dims chain, draw,
  frame, band) with ``band`` one of :data:`~.layout.BAND_KINDS`: ``absolute`` (the full band: marker
  model, shape discrepancy and landmark error, what the bands are computed from),
  ``markers`` (the marker model alone: the MCMC chains, on which R-hat and ESS are computed)
  and ``session`` (the within-session band: what trials calibrated on the same statics do not
  share); ``lambda`` (…, lambda_dim); with ``keep="full"`` ``thigh_rotation`` and
  ``shank_rotation`` (rad, Cayley chart coordinates about each frame's MAP, …, axis) and
  ``thigh_translation`` (m, …, axis);
- ``log_likelihood`` (``keep="full"``): ``markers`` (chain, draw, frame, marker), pointwise
  per marker (zero at gaps);
- ``sample_stats``: ``lp`` (chain, draw, frame), the log posterior;
- ``observed_data``: ``markers`` (frame, marker, axis), m, NaN at gaps;
- ``constant_data``: the chart references, MAP angles, σ_k, time, and each frame's
  ``knee_centre_sensitivity`` (rad/m, frame × angle × axis; NaN without a discrepancy prior);
- ``diagnostics``: per sampled frame, ``rhat``, ``ess_bulk``, ``ess_tail`` (frame, angle;
  on the marker model's chains), ``tau_steps`` and ``acceptance`` (frame), and ``band_sd``
  (frame, part, angle; deg, NaN where the frame failed) with ``part`` ``markers``,
  ``landmarks``, ``shape`` (the parts the band carries).

Frames the deterministic fit could not estimate (too few markers) are not in the tree.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import ClassVar, Mapping

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import freeze_arrays, freeze_mappings
from probskin.results.layout import (BAND_KINDS, FILES, LAYOUT, FolderError, check_columns, check_layout, read_table,
                                     refuse)
from probskin.storage.names import MAX_NAME

#: The parts of the band whose SD per frame the ``diagnostics`` group holds.
BAND_PARTS = ("markers", "landmarks", "shape")
_ANGLES, _POSTERIOR, _DIAGNOSTICS, _QUANTITIES, _CYCLES = FILES["sample"][:5]
#: PosteriorResult field -> suffix of its columns in ``angles.csv`` (:meth:`PosteriorResult.columns`).
_SAVED_BANDS = {"median": "", "lower": "_lower", "upper": "_upper", "hdi_lower": "_hdi_lower",
                "hdi_upper": "_hdi_upper", "curve_lower": "_curve_lower", "curve_upper": "_curve_upper",
                "map_angles": "_map"}
#: Columns of ``angles.csv`` read back, and those that must hold numbers.
SAMPLE_ANGLES_COLUMNS = ("frame", "time", *cv.ANGLE_NAMES,
                         *(f"{a}{s}" for a in cv.ANGLE_NAMES for s in ("_lower", "_upper", "_map")),
                         *(f"{a}{s}" for s in ("_hdi_lower", "_hdi_upper", "_curve_lower", "_curve_upper")
                           for a in cv.ANGLE_NAMES), "status")
_ANGLE_VALUES = tuple(c for c in SAMPLE_ANGLES_COLUMNS if c not in ("frame", "status"))
#: Columns of ``quantities.csv`` and ``cycles_long.csv`` that the report reads.
QUANTITIES_COLUMNS = ("quantity", "cycle", "median", "lower", "upper", "unit", "between_cycle_sd")
CYCLES_COLUMNS = ("cycle", "percent", "angle", "band", "statistic", "value", "foot_off_percent")
#: Bytes beside a file that the files written with it (angles.csv, diagnostics.json) and
#: HDF5's own growth when an attribute or the diagnostics group is added need, at most.
SAVE_MARGIN_BYTES = 256_000


@dataclass(frozen=True)
class PosteriorResult:
    """Posterior knee angles of one trial.

    Attributes
    ----------
    datatree : xarray.DataTree or None
        See the module docstring (None when no frame was sampled).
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
        Simultaneous band at ``ci`` over the frames with bands
        (:func:`probskin.inference.result.simultaneous_band`).
    ci : float
    frame_ok : ndarray of bool, shape (n_frames,)
    diagnostics : Mapping
        The run's summary (``diagnostics.json``) with ``per_frame``: R-hat, ESS, τ,
        acceptance and band SDs per sampled frame, as lists (read from the DataTree's
        ``diagnostics`` group when loaded).
    provenance : Mapping
    posterior_file : str or None
        The ``posterior.nc`` the draws were streamed into or read from (``datatree`` is read
        from it lazily), or None when they are held in memory.
    path : Path or None
        The folder the result was read from (:meth:`load`).
    quantities : Mapping
        ``quantities.csv``'s columns when loaded from a folder that has it, else empty.
    cycle_columns : Mapping
        ``cycles_long.csv``'s columns likewise.
    cycles : tuple of Cycle
        The cycles ``quantities.csv`` was computed on (empty without it).
    events : str
        How those cycles were found.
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
    path: Path | None = field(default=None, compare=False)
    quantities: Mapping = field(default_factory=dict, repr=False)
    cycle_columns: Mapping = field(default_factory=dict, repr=False)
    cycles: tuple = ()
    events: str = ""

    #: The result kind (:mod:`probskin.results`).
    kind: ClassVar[str] = "sample"

    def __post_init__(self):
        freeze_arrays(self, "frame_numbers", "time_s", "map_angles", "median", "lower", "upper", "hdi_lower",
                      "hdi_upper", "curve_lower", "curve_upper", "frame_ok")
        freeze_mappings(self, "diagnostics", "provenance", "quantities", "cycle_columns")
        object.__setattr__(self, "cycles", tuple(self.cycles))

    @property
    def shape(self) -> str:
        """The shape model sampled (``rigid``, ``linear``, ``bilinear``; "" when not recorded)."""
        return "" if self.datatree is None else _attribute(self.datatree.attrs.get("probskin_shape", ""))

    @property
    def calibrations(self) -> tuple[str, ...]:
        """The postures of the shape model (empty when not recorded)."""
        if self.datatree is None:
            return ()
        return tuple(_attribute(c) for c in np.atleast_1d(self.datatree.attrs.get("probskin_calibrations", ()))[:4])

    @property
    def label(self) -> str:
        """``shape (postures)``, how reports name the result."""
        return f"{self.shape} ({', '.join(self.calibrations)})" if self.shape else "shape not recorded"

    @property
    def has_cycles(self) -> bool:
        """Whether the result has its key values and cycle curves (read from a folder with
        ``quantities.csv`` and ``cycles_long.csv``)."""
        return bool(self.quantities) and bool(self.cycle_columns)

    @cached_property
    def cycle_curves(self):
        """``cycles_long.csv`` as a :class:`~probskin.quantities.curves.CycleCurves` (None without it)."""
        from probskin.quantities.curves import CycleCurves

        if not self.cycle_columns:
            return None
        try:
            return CycleCurves.from_columns(self.cycle_columns, self.ci)
        except ValueError as err:
            raise refuse(self.path, f"a cycles_long.csv that is not probskin's ({err})") from None

    def columns(self) -> dict[str, np.ndarray]:
        """``angles.csv``: frame, time, posterior medians, bands and the MAP (degrees)."""
        cols = {"frame": self.frame_numbers, "time": self.time_s}
        deg = {k: np.rad2deg(getattr(self, k)) for k in _SAVED_BANDS}
        for suffix_field in ("median", "lower", "hdi_lower", "curve_lower", "map_angles"):
            pair = {"lower": "upper", "hdi_lower": "hdi_upper", "curve_lower": "curve_upper"}.get(suffix_field)
            for i, name in enumerate(cv.ANGLE_NAMES):
                cols[f"{name}{_SAVED_BANDS[suffix_field]}"] = deg[suffix_field][:, i]
                if pair:
                    cols[f"{name}{_SAVED_BANDS[pair]}"] = deg[pair][:, i]
        reasons = {int(f["frame"]): f["reasons"] for f in self.diagnostics.get("failed_frames", [])}
        cols["status"] = np.array(["ok" if ok else "; ".join(reasons.get(int(fr), ["not sampled"]))
                                   for fr, ok in zip(self.frame_numbers, self.frame_ok)])
        return cols

    def save(self, folder, keep: str = "compact") -> dict[str, str]:
        """Write ``angles.csv``, ``posterior.nc`` (netCDF-4, with its ``diagnostics`` group) and
        ``diagnostics.json`` atomically.

        Parameters
        ----------
        folder : path-like
        keep : {"compact", "full"}
            What ``posterior.nc`` holds (:mod:`probskin.inference.store`) when the draws are
            in memory; a streamed posterior keeps what it was streamed with.

        Returns
        -------
        dict
            ``angles``, ``posterior`` (absent when no frame was sampled), ``diagnostics``.

        Raises
        ------
        InputError
            If ``keep`` is unknown, or ``folder`` holds another command's results.
        """
        from probskin.inference.store import KEEPS, check_netcdf
        from probskin.storage.atomic import check_free_space, check_not_another_commands, write_bytes, write_error
        from probskin.storage.tables import write_csv, write_json

        if keep not in KEEPS:
            raise InputError(f"Expected the stored posterior to be one of {', '.join(KEEPS)}, got {keep!r}.")
        folder = Path(folder)
        check_not_another_commands(folder, "sample")
        folder.mkdir(parents=True, exist_ok=True)
        paths = {"angles": folder / _ANGLES, "posterior": folder / _POSTERIOR, "diagnostics": folder / _DIAGNOSTICS}
        # posterior.nc carries the same provenance record as diagnostics.json (set at saving, so
        # it is the record this result holds now)
        attrs = {"probskin_provenance": json.dumps(dict(self.provenance), default=str), "probskin_layout": LAYOUT}
        data = None
        if self.datatree is not None and self.posterior_file is None:
            tree = _kept(self.datatree, keep)
            tree.attrs.update(attrs)
            # made in memory, then written by Python: HDF5 never meets a full disk (on which it
            # may crash the process rather than raise), and the space is checked before any file
            try:
                data = _netcdf_bytes(tree)
            except OSError as err:
                raise write_error(paths["posterior"], err) from None
            check_free_space(paths["posterior"], len(data) + SAVE_MARGIN_BYTES)
        write_csv(paths["angles"], self.columns())
        if self.datatree is None:
            paths.pop("posterior")
        elif self.posterior_file is not None:
            _save_streamed(self.datatree, Path(self.posterior_file), paths["posterior"], attrs)
        else:
            write_bytes(paths["posterior"], data, check=check_netcdf)
        write_json(paths["diagnostics"], {"layout": LAYOUT, **self.diagnostics, "provenance": dict(self.provenance)})
        return {k: str(v) for k, v in paths.items()}

    @classmethod
    def load(cls, path, draws: bool = True) -> "PosteriorResult":
        """Read back a saved posterior as the :class:`PosteriorResult` that
        :func:`~probskin.inference.sample` returns.

        Parameters
        ----------
        path : path-like
            The folder ``probskin sample`` (or :meth:`save`) wrote, or the ``posterior.nc``
            inside it.
        draws : bool
            Open ``posterior.nc`` (checked; ``datatree`` and the per-frame diagnostics). False
            reads the bands, summary and key values alone, for a reader that needs no draws
            (a study's summary over many units): ``datatree`` is then None.

        Returns
        -------
        PosteriorResult
            Medians, bands and MAP from ``angles.csv`` (6 decimals of a degree), the run's
            summary and ``provenance`` from ``diagnostics.json``, the per-frame diagnostics
            from ``posterior.nc``'s ``diagnostics`` group, ``datatree`` read lazily from
            ``posterior.nc`` (``posterior_file``; None when no frame was sampled), and
            ``quantities``, ``cycle_columns``, ``cycles`` from ``quantities.csv`` and
            ``cycles_long.csv`` where the folder has them.

        Raises
        ------
        InputError
            If ``path`` is not a path, names nothing, is a folder of an earlier layout (one
            sentence: sample the trial again), or is not a sample folder (or a file in one)
            whose files are complete.
        """
        if not isinstance(path, (str, os.PathLike)):
            raise InputError(f"Expected the path of a sample folder or of its posterior.nc, got an object of type "
                             f"{type(path).__name__}.")
        path = Path(path)
        if not path.exists():
            raise InputError(f"Expected a sample folder or its posterior.nc at {path}, but there is no such file or "
                             "folder.")
        folder, netcdf = (path.parent, path) if path.is_file() else (path, path / _POSTERIOR)
        missing = [name for name in (_ANGLES, _DIAGNOSTICS) if not (folder / name).is_file()]
        if missing:
            raise InputError(f"Expected a folder written by probskin sample at {folder}, got one without "
                             f"{' and '.join(missing)}; give the --out folder of probskin sample.")
        try:
            diagnostics, cols, tree = _read(folder, netcdf, draws)
        except FolderError as err:  # load_posterior's own sentence; the report says it in its own
            raise FolderError(f"Expected a complete sample folder at {folder}, got {err.problem}; sample the trial "
                              "again.", folder, err.problem) from None
        provenance = diagnostics.pop("provenance", None) or {}
        bands = {name: np.deg2rad(np.column_stack([np.asarray(cols[f"{a}{suffix}"], float) for a in cv.ANGLE_NAMES]))
                 for name, suffix in _SAVED_BANDS.items()}
        quantities, cycle_columns, cycles, events = _cycles_of(folder, int(diagnostics["n_frames"]))
        return cls(
            datatree=tree, frame_numbers=np.asarray(cols["frame"]).astype(int), time_s=np.asarray(cols["time"], float),
            ci=float(diagnostics["ci"]), frame_ok=np.asarray(cols["status"]) == "ok", diagnostics=diagnostics,
            provenance=provenance, posterior_file=str(netcdf) if netcdf.is_file() else None, path=folder,
            quantities=quantities, cycle_columns=cycle_columns, cycles=cycles, events=events, **bands,
        )


def _read(folder: Path, netcdf: Path, draws: bool = True):
    """``diagnostics.json`` (its per-frame copy dropped, the tree's group read instead),
    ``angles.csv`` and the DataTree (or None) of a sample folder, checked."""
    from probskin.inference.store import open_datatree
    from probskin.inference.validate import Problem, check_diagnostics, check_posterior_file
    from probskin.storage.schema import read_json

    diagnostics = read_json(folder / _DIAGNOSTICS, f"sample the trial again (in {folder})")
    check_layout(folder, diagnostics, "sample")
    try:
        check_diagnostics(diagnostics)
    except Problem as err:
        raise refuse(folder, err.phrase) from None
    diagnostics = {k: v for k, v in diagnostics.items() if k not in ("layout", "per_frame")}
    n_frames = int(diagnostics["n_frames"])
    cols = check_columns(folder, _ANGLES, read_table(folder, _ANGLES, n_frames, ("frame", *_ANGLE_VALUES)),
                         SAMPLE_ANGLES_COLUMNS, ("frame", *_ANGLE_VALUES))
    tree = None
    if draws and netcdf.is_file():
        try:
            check_posterior_file(netcdf, diagnostics.get("n_sampled", 0))
        except Problem as err:
            raise refuse(folder, err.phrase) from None
        try:
            tree = open_datatree(netcdf)
            layout = tree.attrs.get("probskin_layout")
            if "diagnostics" in tree.children:
                diagnostics["per_frame"] = per_frame_of(tree["diagnostics"].to_dataset())
        except Exception as err:  # noqa: BLE001 - h5py and xarray raise many kinds on a damaged file
            raise refuse(folder, f"a posterior.nc that cannot be read ({type(err).__name__})") from None
        if layout != LAYOUT:
            tree.close()
            check_layout(folder, {"layout": layout}, "sample")
    return diagnostics, cols, tree


def diagnostics_group(per_frame: Mapping):
    """The DataTree's ``diagnostics`` group of a run's per-frame diagnostics.

    Parameters
    ----------
    per_frame : Mapping
        ``frame``, ``rhat_<angle>``, ``ess_bulk_<angle>``, ``ess_tail_<angle>``,
        ``tau_steps``, ``acceptance`` and ``band_sd_<part>_<angle>`` (deg), each a sequence
        of length n_sampled (:func:`probskin.inference.result.assemble`).

    Returns
    -------
    xarray.Dataset
        ``rhat``, ``ess_bulk``, ``ess_tail`` (frame, angle), ``tau_steps``, ``acceptance``
        (frame), ``band_sd`` (frame, part, angle).
    """
    import xarray as xr

    frames = np.asarray(per_frame["frame"], np.int64)
    by_angle = lambda key: np.column_stack([np.asarray(per_frame[f"{key}_{a}"], float)  # noqa: E731
                                            for a in cv.ANGLE_NAMES]).reshape(frames.size, 3)
    parts = [p for p in BAND_PARTS if f"band_sd_{p}_{cv.ANGLE_NAMES[0]}" in per_frame]
    data = {key: (("frame", "angle"), by_angle(key)) for key in ("rhat", "ess_bulk", "ess_tail")}
    data["tau_steps"] = (("frame",), np.asarray(per_frame["tau_steps"], float))
    data["acceptance"] = (("frame",), np.asarray(per_frame["acceptance"], float))
    data["band_sd"] = (("frame", "part", "angle"),
                       np.stack([by_angle(f"band_sd_{p}") for p in parts], axis=1).reshape(frames.size, len(parts), 3),
                       {"units": "deg"})
    return xr.Dataset(data, coords={"frame": frames, "angle": np.array(cv.ANGLE_NAMES, dtype=object),
                                    "part": np.array(parts, dtype=object)})


def per_frame_of(ds) -> dict[str, list]:
    """The ``per_frame`` mapping of ``diagnostics.json`` from a ``diagnostics`` group
    (:func:`diagnostics_group`'s inverse), NaN where a value is missing."""
    out = {"frame": [int(f) for f in np.asarray(ds["frame"])]}
    for key in ("rhat", "ess_bulk", "ess_tail"):
        values = np.asarray(ds[key], float)
        out.update({f"{key}_{a}": values[:, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)})
    out["tau_steps"] = np.asarray(ds["tau_steps"], float).tolist()
    out["acceptance"] = np.asarray(ds["acceptance"], float).tolist()
    sd = np.asarray(ds["band_sd"], float)
    for k, part in enumerate(np.asarray(ds["part"]).astype(str)):
        out.update({f"band_sd_{part}_{a}": sd[:, k, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)})
    return out


def _cycles_of(folder: Path, n_frames: int) -> tuple[Mapping, Mapping, tuple, str]:
    """``quantities.csv`` (columns, its cycles and events) and ``cycles_long.csv`` (columns),
    where the folder has them; empty where it does not."""
    from probskin.quantities.values import QUANTITIES_NUMBERS, read_quantities
    from probskin.readers.csvfile import TableError

    quantities, cycle_columns, cycles, events = {}, {}, (), ""
    if (folder / _QUANTITIES).is_file():
        try:
            table, cycles, events = read_quantities(folder / _QUANTITIES, n_frames, "sample the trial again")
        except TableError as err:  # its own sentence (what contrast says), its phrase for the report
            raise FolderError(str(err), folder, err.problem) from None
        quantities = check_columns(folder, _QUANTITIES, table.columns, QUANTITIES_COLUMNS,
                                   [c for c in QUANTITIES_NUMBERS if c in table.columns])
    if (folder / _CYCLES).is_file():
        numbers = ("percent", "value")
        cycle_columns = check_columns(folder, _CYCLES, read_table(folder, _CYCLES, numbers=numbers), CYCLES_COLUMNS,
                                      numbers)
    return quantities, cycle_columns, cycles, events


def _attribute(value) -> str:
    """A text attribute of ``posterior.nc`` as a label shows it (cut at :data:`MAX_NAME` characters)."""
    text = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
    return text if len(text) <= MAX_NAME else text[:MAX_NAME] + "…"


def _kept(tree, keep: str):
    """The tree with only the variables ``keep`` stores (:class:`~probskin.inference.store.StoreLayout`)."""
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
    """The store's encodings of every float variable (:func:`~probskin.inference.store.encoding`
    of :func:`~probskin.inference.store.kind_of`): packed angles, float32 draws, compressed
    double constants."""
    from probskin.inference.store import encoding, kind_of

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


def _add_to_file(path: Path, tree, attrs: Mapping) -> None:
    """Add the root ``attrs`` and ``tree``'s ``diagnostics`` group (if it has one and the file
    does not) to the netCDF file at ``path``."""
    import h5netcdf

    with h5netcdf.File(path, "a") as f:
        f.attrs.update(dict(attrs))
        if "diagnostics" in tree.children and "diagnostics" not in f.groups:
            ds = tree["diagnostics"].to_dataset()
            g = f.create_group("diagnostics")
            g.dimensions = dict(ds.sizes)
            for name, coord in ds.coords.items():
                values = np.asarray(coord)
                if values.dtype == object:
                    import h5py

                    g.create_variable(name, coord.dims, data=values.astype(str).astype(object),
                                      dtype=h5py.string_dtype())
                else:
                    g.create_variable(name, coord.dims, data=values)
            for name, var in ds.data_vars.items():
                v = g.create_variable(name, var.dims, data=np.asarray(var, float), compression="gzip",
                                      compression_opts=4, shuffle=True)
                v.attrs.update(dict(var.attrs))


def _save_streamed(tree, source: Path, target: Path, attrs: Mapping) -> None:
    """Put a streamed ``posterior.nc`` at ``target`` (moved if it is in the same folder, else
    copied) with the root ``attrs`` and the tree's ``diagnostics`` group.

    HDF5 adds them only once the space they need (and the copy's) is checked: on a full disk
    it may crash the process rather than raise.
    """
    import shutil

    from probskin.inference.store import check_netcdf
    from probskin.storage.atomic import atomic_path, check_free_space, write_error

    tree.close()  # xarray reopens the file on demand
    margin = 2 * len(str(attrs["probskin_provenance"]).encode()) + SAVE_MARGIN_BYTES
    if source.resolve() != target.resolve():
        check_free_space(target, source.stat().st_size + margin)
        with atomic_path(target, errors=(RuntimeError,), check=check_netcdf) as tmp:
            shutil.copyfile(source, tmp)
            _add_to_file(tmp, tree, attrs)
        return
    check_free_space(target, margin)
    try:
        _add_to_file(target, tree, attrs)
    except (OSError, RuntimeError) as err:
        raise write_error(target, err) from None


__all__ = ["BAND_KINDS", "BAND_PARTS", "PosteriorResult", "diagnostics_group", "per_frame_of"]
