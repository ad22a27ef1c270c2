"""The ``contrast`` result: each key value's difference between two trials, and its folder.

:class:`ContrastResult` is the summary that ``probskin contrast`` writes
(:meth:`probskin.quantities.contrast.Contrast.result` of the paired draws). Its folder
(layout 2): ``contrast.csv``, a row per quantity with the columns of :data:`CSV_COLUMNS`
(a flat table for pandas), and ``contrast.json`` (``"layout": 2``, the credible mass ``ci``,
the band and the complete cycles behind each trial's mean).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Mapping

import numpy as np

from probskin.frozen import FrozenDict
from probskin.results.layout import FILES, LAYOUT, check_columns, read_record, read_table
from probskin.storage.schema import List, Num, Str, Table

_CSV, _JSON = FILES["contrast"]
#: Columns of ``contrast.csv``.
CSV_COLUMNS = ("quantity", "unit", "a_median", "b_median", "difference", "lower", "upper", "p_positive",
               "cycles_a", "cycles_b", "band")
#: What a contrast's draws carry: ``session`` (two trials of one session, the calibration's shared
#: error left out) or ``absolute`` (two sessions, each trial's whole band, independent).
CONTRAST_BANDS = ("session", "absolute")
_NUMBERS = ("a_median", "b_median", "difference", "lower", "upper", "p_positive", "cycles_a", "cycles_b")
#: ``contrast.json``.
RECORD = Table({"layout": Num(0, 2**31, integer=True), "ci": Num(0, 1, exclusive=True),
                "band": Str(choices=CONTRAST_BANDS), "cycles": List(Num(0, 2**31, integer=True), min_len=2, max_len=2)},
               required=("ci", "band"))


@dataclass(frozen=True)
class ContrastResult:
    """Each key value's difference ``b − a`` between two trials, summarised.

    Attributes
    ----------
    table : Mapping[str, ndarray]
        ``contrast.csv``'s columns (:data:`CSV_COLUMNS`), a row per quantity: both trials'
        medians, the difference's median and equal-tailed ``ci`` interval, P(b − a > 0).
    ci : float
    band : {"session", "absolute"}
    cycles : tuple of int
        Complete cycles behind each trial's mean.
    path : Path or None
        The folder the result was read from (:meth:`load`).
    """

    table: Mapping
    ci: float
    band: str
    cycles: tuple[int, int]
    path: Path | None = field(default=None, compare=False)

    #: The result kind (:mod:`probskin.results`).
    kind: ClassVar[str] = "contrast"

    def __post_init__(self):
        object.__setattr__(self, "table", FrozenDict({k: self.table[k] for k in CSV_COLUMNS}))
        object.__setattr__(self, "cycles", tuple(int(c) for c in self.cycles))

    @property
    def label(self) -> str:
        return f"{len(self.table['quantity'])} key values, {self.band} band"

    def save(self, folder) -> dict[str, str]:
        """Write ``contrast.csv`` and ``contrast.json`` into ``folder`` (created), atomically.

        Returns
        -------
        dict
            ``contrast``, ``record`` -> written path.
        """
        from probskin.storage.atomic import check_not_another_commands
        from probskin.storage.tables import write_csv, write_json

        folder = Path(folder)
        check_not_another_commands(folder, "contrast")
        folder.mkdir(parents=True, exist_ok=True)
        paths = {"contrast": folder / _CSV, "record": folder / _JSON}
        write_csv(paths["contrast"], dict(self.table))
        write_json(paths["record"], {"layout": LAYOUT, "ci": self.ci, "band": self.band, "cycles": list(self.cycles)})
        return {k: str(v) for k, v in paths.items()}

    @classmethod
    def load(cls, folder, draws: bool = True) -> "ContrastResult":
        """Read back a folder :meth:`save` wrote.

        ``draws`` is every result type's keyword (:func:`~probskin.results.read.load_result` passes it
        to any kind); a contrast folder holds no draws, so it changes nothing here.

        Raises
        ------
        InputError
            If the folder is of an earlier layout (run ``probskin contrast`` again), or a file
            is missing, truncated or inconsistent.
        """
        folder = Path(folder)
        meta = read_record(folder, _JSON, RECORD, "contrast")
        table = check_columns(folder, _CSV, read_table(folder, _CSV, numbers=_NUMBERS), CSV_COLUMNS, _NUMBERS)
        table = {k: (np.asarray(v, float) if k in _NUMBERS else np.asarray(v, dtype=object)) for k, v in table.items()}
        return cls(table=table, ci=float(meta["ci"]), band=str(meta["band"]),
                   cycles=tuple(meta.get("cycles") or (0, 0)), path=folder)


__all__ = ["CONTRAST_BANDS", "CSV_COLUMNS", "ContrastResult"]
