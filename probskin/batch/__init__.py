"""Studies at scale: many subjects × trials × candidate models, on local processes or Dask.

A study file (:mod:`probskin.config.study`) becomes a plan of *units*, one per (subject, trial,
model, method) and one per (subject, trial) for ``compare``. The package follows the parts:

- :mod:`.planning`: :func:`plan_study`, the units with their seeds and input keys;
- :mod:`.units`: :class:`Unit` and :func:`run_unit`, which runs one unit and writes its folder;
- :mod:`.local` and :mod:`.dask_cluster`: the executors (this process or worker processes
  that die with it; a Dask cluster over ``tls://``, or ``tcp://`` on a trusted network);
- :mod:`.summary`: :func:`summarise`, the study's tables;
- :mod:`.runner`: :func:`run_study`, which ties them together under the folder's lock.

Guarantees:

- *Reproducible*: a unit's seed comes from the study seed and the unit's identity
  (:func:`unit_seed`), never from scheduling order, so results are byte-identical whatever
  the scheduler or the number of workers.
- *Atomic*: a unit is written into a temporary sibling folder and renamed into place, so a
  unit folder exists only when complete; its ``unit.json`` holds the SHA-256 of every input
  file (model, calibration files, trial) and the settings, hashed together as its ``key``.
- *Resumable*: a re-run skips finished units whose key is unchanged and whose outputs still
  have the SHA-256 recorded in ``unit.json``, and redoes the others; an interrupted run
  (Ctrl-C, a killed process) leaves only temporary folders, removed by the next run.
- *Interruptible*: Ctrl-C stops a run within seconds; the running units are discarded, no
  other unit starts, and the log and summary say what finished. Worker processes exit
  with the main process, however it ends.
- *Failure-tolerant*: a unit that raises is recorded in ``failed/<unit>.json`` (its error in
  one sentence) and does not stop the others; a re-run retries it.

Output folder::

    DIR/study.json                 what ran: study, models, units and their status (kind "probskin-batch")
    DIR/summary.csv                one row per unit (per candidate for compare): residuals, ranges, bands
    DIR/curves.csv                 normalised curves across subjects: mean ± SD per model and method
    DIR/curves_subjects.csv        the same curves per subject
    DIR/key_values.csv             each sample unit's key values (mean over its cycles) with their intervals
    DIR/batch.log                  one line per run: finished or interrupted; units run, reused, failed, not finished; time
    DIR/units/<subject>/<trial>/<method>-<model>/   angles.csv, ... (quantities.csv for sample) and unit.json
    DIR/units/<subject>/<trial>/compare/            compare.csv, ... and unit.json
    DIR/logs/<unit>.log            each unit's inputs, warnings, timing and any traceback
    DIR/failed/<unit>.json         each failed unit's error
"""

from probskin.batch.planning import Plan, plan_study, subject_ids
from probskin.batch.runner import BatchInterrupted, BatchResult, run_study
from probskin.batch.summary import CURVE_COLUMNS, KEY_VALUE_COLUMNS, SUBJECT_CURVE_COLUMNS, SUMMARY_COLUMNS, summarise
from probskin.batch.units import Unit, is_finished, run_unit, unit_seed

__all__ = [
    "Unit", "Plan", "BatchResult", "BatchInterrupted", "plan_study", "run_study", "run_unit", "unit_seed",
    "is_finished", "summarise", "subject_ids", "SUMMARY_COLUMNS", "CURVE_COLUMNS", "SUBJECT_CURVE_COLUMNS",
    "KEY_VALUE_COLUMNS",
]
