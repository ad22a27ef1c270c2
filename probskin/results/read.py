"""Read a result folder of any kind: :func:`load_result` recognises it and calls its type's ``load``.

Besides the five result kinds, the report reads folders of errors against a simulated truth
(:func:`probskin.report.truth.save_truth` writes them): :class:`TruthResult` is their reader.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Mapping

from probskin.errors import InputError
from probskin.frozen import freeze_mappings
from probskin.results.layout import FolderError, check_columns, folder_kind, read_record, read_table, refuse
from probskin.storage.schema import PROVENANCE, Num, Str, Table

#: ``truth.json`` of a truth folder.
TRUTH = Table({"kind": Str(100), "trial": Str(4096, null=True), "ci": Num(0, 1, exclusive=True, null=True),
               "provenance": PROVENANCE})
_ANGLES = ("frame", "time", "flexion", "adduction", "internal_rotation")
TRUTH_ERROR_COLUMNS = ("method", "n_frames", *(f"{k}_{a}" for k in ("rmse", "coverage", "band_width")
                                               for a in _ANGLES[2:]))
#: Columns a truth table has when its trial's landmarks were palpated off their bony points.
TRUTH_PALPATED_COLUMNS = tuple(f"rmse_palpated_{a}" for a in _ANGLES[2:])


@dataclass(frozen=True)
class TruthResult:
    """A folder of results scored against a simulated trial's truth.

    ``truth`` is its copy of the truth (``truth_angles.csv``: frame, time and the angles, deg),
    empty for a folder written before the copy was kept.
    """

    path: Path
    meta: Mapping
    provenance: Mapping
    table: Mapping = field(repr=False)
    truth: Mapping = field(default_factory=dict, repr=False)

    kind: ClassVar[str] = "truth"

    def __post_init__(self):
        freeze_mappings(self, "meta", "provenance", "table", "truth")

    @property
    def label(self) -> str:
        return f"{self.meta.get('trial') or 'a simulated trial'} against the simulated bone truth"

    @classmethod
    def load(cls, folder, draws: bool = True) -> "TruthResult":
        """Read back a truth folder (:func:`probskin.report.truth.save_truth`).

        ``draws`` is every result type's keyword (:func:`~probskin.results.read.load_result` passes it
        to any kind); a truth folder holds no draws, so it changes nothing here.
        """
        from probskin.report.truth import ANGLES_FILE, META_FILE, TABLE_FILE

        folder = Path(folder)
        meta = dict(read_record(folder, META_FILE, TRUTH))
        provenance = meta.pop("provenance", None) or {}
        truth = {}
        if (folder / ANGLES_FILE).is_file():
            truth = check_columns(folder, ANGLES_FILE, read_table(folder, ANGLES_FILE, numbers=_ANGLES), _ANGLES,
                                  _ANGLES)
        numbers = TRUTH_ERROR_COLUMNS[1:] + TRUTH_PALPATED_COLUMNS
        table = read_table(folder, TABLE_FILE, numbers=numbers)
        optional = tuple(c for c in TRUTH_PALPATED_COLUMNS if c in table)
        table = check_columns(folder, TABLE_FILE, table, TRUTH_ERROR_COLUMNS, TRUTH_ERROR_COLUMNS[1:] + optional)
        return cls(folder, meta, provenance, table, truth)


def _types() -> dict:
    from probskin.estimation.result import EstimateResult
    from probskin.results.batch import BatchResult
    from probskin.results.compare import CompareResult
    from probskin.results.contrast import ContrastResult
    from probskin.results.sample import PosteriorResult

    return {"estimate": EstimateResult, "sample": PosteriorResult, "compare": CompareResult,
            "contrast": ContrastResult, "batch": BatchResult, "truth": TruthResult}


def load_result(folder, draws: bool = True):
    """Read a finished result folder of any kind through its type's ``load``.

    Parameters
    ----------
    folder : path-like
    draws : bool
        False leaves the ``posterior.nc`` of a sample folder (and of a comparison's candidates)
        unopened (:meth:`~probskin.results.sample.PosteriorResult.load`); other kinds hold no
        draws.

    Returns
    -------
    EstimateResult, PosteriorResult, CompareResult, ContrastResult, BatchResult or TruthResult
        By :func:`~probskin.results.layout.folder_kind`; each has ``kind``, ``label``,
        ``path`` and ``provenance``.

    Raises
    ------
    InputError
        If the folder is not a probskin result folder, is of an earlier layout, or one of its
        files is malformed (one sentence: :class:`~probskin.results.layout.FolderError`, which
        names the damaged folder and what is wrong).
    """
    folder = Path(folder)
    kind = folder_kind(folder)
    try:
        return _types()[kind].load(folder, draws=draws)
    except FolderError as err:  # one sentence for every kind, whichever reader found the problem
        raise refuse(err.folder, err.problem) from None
    except KeyError as err:
        raise InputError(f"Expected the field {err.args[0]!r} in the {kind} files of {folder}, got none.") from None


__all__ = ["TruthResult", "load_result"]
