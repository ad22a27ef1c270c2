"""The ``compare`` result: PSIS-LOO of candidate shape models on one trial, and its folder.

:class:`CompareResult` is what :func:`probskin.compare` returns. Its folder (layout 2):
``compare.csv`` (the table, best first), ``compare_angles.csv`` (each candidate's median
angles and their difference to the best, deg), ``compare_pointwise.csv`` (each scored
observation's leave-one-out density per candidate, nats), ``compare.json`` (``"layout": 2``,
the table, the observations and frames scored, provenance) and one sample folder per
candidate (:class:`~probskin.results.sample.PosteriorResult`); ``probskin compare`` adds
``compare.png``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Mapping

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import freeze_mappings
from probskin.results.layout import (FILES, LAYOUT, MAX_FRAMES, check_columns, folder_kind, read_record, read_table,
                                     refuse)
from probskin.storage.names import MAX_NAME, is_safe_name
from probskin.storage.schema import PROVENANCE, List, Num, Str, Table

_CSV, _ANGLES, _POINTWISE, _JSON = FILES["compare"][:4]
#: Most candidates of a comparison.
MAX_CANDIDATES = 100
#: Keys of each row of ``compare.json``'s table.
TABLE_KEYS = ("candidate", "elpd", "se", "elpd_diff", "dse", "p_loo", "warning")
_NAMES = List(Str(MAX_NAME), max_len=100)
#: A row of ``compare.json``'s table.
COMPARE_ROW = Table({
    "candidate": Str(MAX_NAME), "elpd": Num(), "se": Num(0), "elpd_diff": Num(), "dse": Num(0), "p_loo": Num(),
    "warning": Str(10_000), "n_high_khat": Num(0, 2**53, integer=True, null=True),
    "n_refit": Num(0, 2**53, integer=True, null=True), "dse_blocks": Num(0, null=True), "postures": _NAMES,
}, required=TABLE_KEYS)
#: ``compare.json`` of a compare folder.
COMPARE = Table({
    "layout": Num(0, 2**31, integer=True),
    "table": List(COMPARE_ROW, min_len=1, max_len=MAX_CANDIDATES), "n_observations": Num(0, 2**53, integer=True),
    "frames": List(Num(-2**31, 2**31, integer=True), max_len=MAX_FRAMES), "best": Str(MAX_NAME),
    "provenance": PROVENANCE,
}, required=("table", "n_observations"))


#: Contiguous blocks of frames for the serial-correlation-aware standard error.
N_BLOCKS = 10


def block_dse(pointwise: Mapping, a: str, b: str, n_blocks: int = N_BLOCKS) -> float:
    """Standard error of ELPD(a) − ELPD(b) from contiguous blocks of frames (batch means).

    The pointwise differences are summed per frame, the frames cut into ``n_blocks``
    contiguous blocks, and the SE taken from the spread of the block sums. Unlike ``dse``
    (which treats every observation as independent), this allows for the serial correlation
    of the differences: an artefact a model misses is smooth in time. It does not see errors
    that every frame shares (the calibrations'). NaN with fewer frames than blocks.

    Parameters
    ----------
    pointwise : Mapping
        ``CompareResult.pointwise``: ``"frame"`` per observation and each candidate's
        pointwise ELPD, nats.
    a, b : str
        Candidate names.
    n_blocks : int
    """
    diff = np.asarray(pointwise[a], float) - np.asarray(pointwise[b], float)
    _, index = np.unique(np.asarray(pointwise["frame"]), return_inverse=True)
    per_frame = np.bincount(index, weights=diff)
    if per_frame.size < n_blocks or n_blocks < 2:
        return float("nan")
    sums = np.array([blk.sum() for blk in np.array_split(per_frame, n_blocks)])
    return float(np.sqrt(n_blocks * np.var(sums, ddof=1)))


@dataclass(frozen=True)
class CompareResult:
    """PSIS-LOO comparison of candidate shape models on one trial.

    Attributes
    ----------
    table : list of dict
        One row per candidate, best first: candidate, elpd, se, elpd_diff, dse, p_loo,
        warning (plain words), n_high_khat (observations left with Pareto k > 0.7), n_refit
        (observations refitted exactly), postures.
    posteriors : Mapping[str, PosteriorResult]
    n_observations : int
        Marker observations scored (frames × visible markers).
    frames : ndarray of int
        Frames scored (sampled by every candidate).
    pointwise : Mapping[str, ndarray]
        ``"frame"`` and ``"marker"`` (frame number and marker label of each scored
        observation, shape (n_observations,)) and, per candidate, its leave-one-out log
        predictive density of each observation (refits included), nats.
    path : Path or None
        The folder the result was read from (:meth:`load`).
    saved_angles : Mapping
        ``compare_angles.csv``'s columns when read from a folder (what :meth:`angle_columns`
        then returns), else empty.
    """

    table: list
    posteriors: Mapping
    n_observations: int
    frames: np.ndarray
    provenance: Mapping = field(default_factory=dict)
    pointwise: Mapping = field(default_factory=dict)
    path: Path | None = field(default=None, compare=False)
    saved_angles: Mapping = field(default_factory=dict, repr=False)

    #: The result kind (:mod:`probskin.results`).
    kind: ClassVar[str] = "compare"

    def __post_init__(self):
        freeze_mappings(self, "posteriors", "pointwise", "provenance", "saved_angles")

    @property
    def label(self) -> str:
        """The candidates, best first, as reports name the comparison."""
        return " vs ".join(row["candidate"] for row in self.table)

    def block_dse(self, other: str, n_blocks: int = N_BLOCKS) -> float:
        """:func:`block_dse` of the best candidate against ``other``."""
        return block_dse(self.pointwise, self.best, other, n_blocks)

    @property
    def best(self) -> str:
        return self.table[0]["candidate"]

    def angle_columns(self) -> dict[str, np.ndarray]:
        """Per frame: every candidate's posterior median angles and their difference to the best (deg)."""
        if self.saved_angles:
            return dict(self.saved_angles)
        any_post = next(iter(self.posteriors.values()))
        cols = {"frame": any_post.frame_numbers, "time": any_post.time_s}
        best = np.rad2deg(self.posteriors[self.best].median)
        for name, post in self.posteriors.items():
            med = np.rad2deg(post.median)
            for i, angle in enumerate(cv.ANGLE_NAMES):
                cols[f"{name}_{angle}"] = med[:, i]
        for name, post in self.posteriors.items():
            if name != self.best:
                diff = np.rad2deg(post.median) - best
                for i, angle in enumerate(cv.ANGLE_NAMES):
                    cols[f"{name}_minus_{self.best}_{angle}"] = diff[:, i]
        return cols

    def save(self, folder) -> dict[str, str]:
        """Write ``compare.csv``, ``compare_angles.csv``, ``compare.json`` and each candidate's
        posterior in ``folder/<candidate>/``; a folder holding another command's results is
        refused (ValueError)."""
        from probskin.storage.atomic import check_not_another_commands
        from probskin.storage.tables import write_csv, write_json

        folder = Path(folder)
        check_not_another_commands(folder, "compare")
        folder.mkdir(parents=True, exist_ok=True)
        paths = {"compare": folder / _CSV, "angles": folder / _ANGLES, "pointwise": folder / _POINTWISE,
                 "json": folder / _JSON}
        keys = ("candidate", "elpd", "se", "elpd_diff", "dse", "p_loo", "warning", "n_refit", "dse_blocks")
        write_csv(paths["compare"], {k: np.array([row[k] for row in self.table], dtype=object) for k in keys})
        write_csv(paths["angles"], self.angle_columns())
        if self.pointwise:
            write_csv(paths["pointwise"], {k: np.asarray(v) for k, v in self.pointwise.items()})
        else:
            del paths["pointwise"]  # the paths returned are the files written
        for name, post in self.posteriors.items():
            post.save(folder / name)
        write_json(paths["json"], {"layout": LAYOUT, "table": self.table, "n_observations": self.n_observations,
                                   "frames": self.frames, "best": self.best, "provenance": dict(self.provenance)})
        return {k: str(v) for k, v in paths.items()}

    @classmethod
    def load(cls, folder, draws: bool = True) -> "CompareResult":
        """Read back a folder :meth:`save` wrote: ``compare.json``, ``compare.csv``,
        ``compare_angles.csv``, ``compare_pointwise.csv`` (if written) and each candidate's
        sample folder (:meth:`PosteriorResult.load <probskin.results.sample.PosteriorResult.load>`,
        given ``draws``: False leaves the candidates' ``posterior.nc`` unopened).

        Raises
        ------
        InputError
            If the folder is of an earlier layout (run ``probskin compare`` again), a
            candidate is not a plain folder name inside it, or a file is missing, truncated or
            inconsistent.
        """
        from probskin.results.sample import PosteriorResult

        folder = Path(folder)
        meta = read_record(folder, _JSON, COMPARE, "compare")
        names = [row["candidate"] for row in meta["table"]]
        if len(set(names)) != len(names):
            raise refuse(folder, f"{_JSON} naming a candidate twice")
        read_table(folder, _CSV, len(meta["table"]))
        posteriors = {}
        for name in names:
            path = _candidate_folder(folder, name)
            if folder_kind(path) != "sample":
                raise InputError(f"Expected the sample folder of candidate {name!r} at {path}, got another kind.")
            posteriors[name] = PosteriorResult.load(path, draws=draws)
        columns = ("frame", "time", *(f"{name}_{a}" for name in names for a in cv.ANGLE_NAMES))
        angles = check_columns(folder, _ANGLES, read_table(folder, _ANGLES, numbers=columns), columns, columns)
        pointwise = {}
        if (folder / _POINTWISE).is_file():
            pointwise = {k: np.asarray(v) for k, v in read_table(folder, _POINTWISE, numbers=("frame", *names)).items()}
        return cls(table=[dict(row) for row in meta["table"]], posteriors=posteriors,
                   n_observations=int(meta["n_observations"]), frames=np.asarray(meta.get("frames", []), int),
                   provenance=meta.get("provenance") or {}, pointwise=pointwise, path=folder, saved_angles=angles)


def _candidate_folder(folder: Path, name) -> Path:
    """The sample folder of candidate ``name``: a plain name, whose folder lies inside ``folder``."""
    from probskin.messages import short

    if not is_safe_name(name):
        raise refuse(folder, f"{_JSON} naming the candidate {short(name)}, which is not a plain folder name "
                             "inside the compare folder")
    inside = folder / name
    try:
        resolved, root = inside.resolve(strict=True), folder.resolve(strict=True)
    except (OSError, RuntimeError):
        raise InputError(f"Expected the sample folder of candidate {name!r} at {inside}, but there is no such "
                         "folder.") from None
    if not resolved.is_relative_to(root) or resolved == root:
        raise refuse(folder, f"a candidate folder {inside} that leads outside the compare folder (to {resolved})")
    return inside


__all__ = ["COMPARE", "CompareResult", "N_BLOCKS", "block_dse"]
