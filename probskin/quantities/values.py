"""Key values of knee-angle curves per posterior draw and per cycle, and their summaries.

:func:`key_values` is a pure function from per-draw trajectories (n_draws, n_frames, 3) deg and
the trial's cycles to a :class:`KeyValues` table (n_draws, n_cycles, n_quantities): each draw
is one whole trajectory (:mod:`.trajectory`: the marker model's part smoothed in time, one
landmark offset and one discrepancy function shared by its frames), so a range of motion or a
peak is computed draw by draw and its interval carries the posterior's correlations between
frames. Contrasts of trials (:mod:`.contrast`) and exports are built on the same table.

Quantities of a gait cycle (angles in deg, timings in % of the cycle; stance is foot strike to
the same side's foot off, swing the rest):

- ``flexion_initial_contact``: flexion at 0 %;
- ``peak_flexion_stance`` and its timing: the loading-response peak, the largest flexion in
  the first half of stance;
- ``min_flexion_stance``: the mid-stance extension, the smallest flexion in the second half of
  stance;
- ``peak_flexion_swing`` and its timing: the largest flexion in swing;
- ``rom_<angle>``: largest minus smallest over the cycle, for each angle;
- ``max_`` and ``min_adduction``, ``max_`` and ``min_internal_rotation``.

The whole trial taken as one cycle (a seated trial) has the ranges of motion and the extremes
of all three angles. :meth:`KeyValues.summary` splits the spread in two: between-cycle
variability (the subject's: SD over cycles of each cycle's median) and estimation uncertainty
(probskin's: the credible interval over draws).

Two bands. The within-session band's key values are computed on its own trajectories. The
absolute band's add what the trials of a session share (the landmark offset and the shape
discrepancy: a smooth error, one function per draw) to first order, at the points where each
value is taken on the within-session trajectory (:func:`key_values`' ``shared_deg``): the
largest of a curve plus a random smooth error is larger on average than the curve's largest, so
computing a range on the absolute draws themselves biases it upwards by an error the estimate
already carries once. Taken to first order the shared error widens a range's interval and leaves
its centre where the within-session interval's is. NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import freeze_arrays
from probskin.quantities.cycles import CYCLE_POINTS, Cycle, cycle_gap, normalise

DEG, PERCENT = "deg", "% cycle"
#: Label of the rows summarising all cycles of a trial.
MEAN = "mean"
_EXTREMES = tuple((f"{end}_{angle}", DEG) for angle in cv.ANGLE_NAMES[1:] for end in ("max", "min"))
_ROM = tuple((f"rom_{angle}", DEG) for angle in cv.ANGLE_NAMES)
GAIT_QUANTITIES = (
    ("flexion_initial_contact", DEG),
    ("peak_flexion_stance", DEG), ("peak_flexion_stance_timing", PERCENT),
    ("min_flexion_stance", DEG),
    ("peak_flexion_swing", DEG), ("peak_flexion_swing_timing", PERCENT),
    *_ROM, *_EXTREMES,
)
TRIAL_QUANTITIES = (*_ROM, ("max_flexion", DEG), ("min_flexion", DEG), *_EXTREMES)
CSV_COLUMNS = ("quantity", "cycle", "median", "lower", "upper", "session_lower", "session_upper", "unit",
               "between_cycle_sd", "start_s", "end_s", "foot_off_s", "events", "reason")


@dataclass(frozen=True)
class KeyValues:
    """Key values of one trial, per draw and per cycle.

    Attributes
    ----------
    names, units : tuple of str, length n_quantities
    cycles : tuple of Cycle, length n_cycles
    values : ndarray, shape (n_draws, n_cycles, n_quantities), read-only
        In ``units``; NaN for a cycle with frames without draws.
    events : str
        How the cycles were found (``"Zeni et al. 2008 … from RHEE, RTOE, SACR"``, or that the
        whole trial is one cycle).
    reasons : tuple of str, length n_cycles
        Why each cycle has no values (:func:`~probskin.quantities.cycles.cycle_gap`: its frames
        without bands, and what to do), ``""`` for a complete one; all ``""`` when the frames'
        numbers were not given.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    cycles: tuple[Cycle, ...]
    values: np.ndarray
    events: str = ""
    reasons: tuple[str, ...] = ()

    def __post_init__(self):
        freeze_arrays(self, "values", dtype=float)
        reasons = tuple(str(r) for r in self.reasons) or ("",) * len(self.cycles)
        if len(reasons) != len(self.cycles):
            raise InputError(f"Expected one reason per cycle ({len(self.cycles)}), got {len(reasons)}.")
        object.__setattr__(self, "reasons", reasons)

    def mean_reason(self) -> str:
        """Why the ``mean`` rows are empty or leave cycles out, ``""`` when every cycle counts."""
        ok = self.complete()
        if ok.all():
            return ""
        left = [c.label for c, good in zip(self.cycles, ok) if not good]
        if not ok.any():
            return ("no cycle has bands at every frame, so there is no mean"
                    + (f": {self.reasons[0]}" if len(self.cycles) == 1 and self.reasons[0] else
                       " (each cycle's row says why)."))
        return f"the mean of {int(ok.sum())} of {len(self.cycles)} cycles: cycle(s) {', '.join(left)} left out " \
               "(their rows say why)."

    @classmethod
    def from_posterior(cls, result, cycles, events: str = "", band: str = "absolute") -> "KeyValues":
        """The key values of a :class:`~probskin.inference.result.PosteriorResult`'s trajectory
        draws (:func:`~probskin.quantities.trajectory.band_draws`) in ``cycles``, of ``band``
        (see :func:`from_draws`), with each empty cycle's reason."""
        from probskin.quantities.trajectory import BANDS, band_draws

        if band not in BANDS:
            raise InputError(f"Expected a band of {' or '.join(BANDS)}, got {band!r}.")
        return cls.from_draws(band_draws(result, ("session", "absolute") if band == "absolute" else (band,))[0],
                              result.time_s, cycles, events, frame_numbers=result.frame_numbers,
                              status=result.columns()["status"])[band]

    @classmethod
    def from_draws(cls, draws: dict, time_s: np.ndarray, cycles, events: str = "", frame_numbers=None,
                   status=None) -> dict:
        """Key values of each band of :func:`~probskin.quantities.trajectory.band_draws`'s draws.

        The within-session band's are its trajectories' own. The absolute band's are the
        within-session draws' with the shared part (absolute minus within-session draw) taken
        to first order (``shared_deg`` of :func:`key_values`): every absolute interval is then
        centred where the within-session one is, and a range is not inflated by the error the
        trials of a session share. ``frame_numbers`` and ``status`` give each empty cycle its
        reason (:func:`key_values`).

        Returns
        -------
        dict of str to KeyValues
            By band, for the bands in ``draws`` (``absolute`` needs ``session`` beside it).
        """
        out = {}
        if "session" in draws:
            out["session"] = key_values(draws["session"], time_s, cycles, events, frame_numbers=frame_numbers,
                                        status=status)
        if "absolute" in draws:
            if "session" not in draws:
                raise InputError("Expected the within-session draws beside the absolute ones, got none.")
            out["absolute"] = key_values(draws["session"], time_s, cycles, events,
                                         shared_deg=draws["absolute"] - draws["session"],
                                         frame_numbers=frame_numbers, status=status)
        return out

    def complete(self) -> np.ndarray:
        """Which cycles have every value in every draw, shape (n_cycles,)."""
        return np.isfinite(self.values).all(axis=(0, 2))

    def mean_over_cycles(self) -> np.ndarray:
        """Each draw's mean over the complete cycles, shape (n_draws, n_quantities) (NaN if none)."""
        ok = self.complete()
        if not ok.any():
            return np.full((self.values.shape[0], len(self.names)), np.nan)
        return self.values[:, ok].mean(axis=1)

    def quantiles(self, ci: float) -> tuple[np.ndarray, np.ndarray]:
        """Median and equal-tailed ``ci`` interval over draws: per cycle, shape (3, n_cycles,
        n_quantities), and of the mean over complete cycles, shape (3, n_quantities)."""
        edge = (1.0 - ci) / 2.0
        with np.errstate(invalid="ignore"):
            q = np.quantile(self.values, [0.5, edge, 1.0 - edge], axis=0)
            q_mean = np.quantile(self.mean_over_cycles(), [0.5, edge, 1.0 - edge], axis=0)
        return q, q_mean

    def summary(self, ci: float, session: "KeyValues | None" = None) -> dict[str, np.ndarray]:
        """The ``quantities.csv`` columns: a row per quantity × cycle, then the quantity's ``mean`` row.

        ``median``, ``lower``, ``upper``: the posterior median and equal-tailed ``ci`` interval over
        draws (of the cycle's value, or of the mean over complete cycles); ``session_lower``,
        ``session_upper``: the same interval of ``session``'s draws (the within-session band of
        the same trial; NaN without it); ``between_cycle_sd`` (mean rows only): the SD (ddof 1)
        over complete cycles of each cycle's median, NaN with fewer than two; ``reason``: why a
        cycle's row is empty (:attr:`reasons`), and on the ``mean`` rows :meth:`mean_reason`.
        """
        q, q_mean = self.quantiles(ci)
        if session is not None:
            if session.names != self.names or len(session.cycles) != len(self.cycles):
                raise InputError("Expected the within-session key values of the same quantities and cycles, got "
                                 "another table.")
            s, s_mean = session.quantiles(ci)
        else:
            s, s_mean = np.full_like(q, np.nan), np.full_like(q_mean, np.nan)
        ok = self.complete()
        spread = q[0, ok].std(axis=0, ddof=1) if ok.sum() > 1 else np.full(len(self.names), np.nan)
        rows = {c: [] for c in CSV_COLUMNS}
        mean_reason = self.mean_reason()
        for j, (name, unit) in enumerate(zip(self.names, self.units)):
            for k, cycle in enumerate(self.cycles):
                foot_off = np.nan if cycle.foot_off_s is None else cycle.foot_off_s
                for col, value in zip(CSV_COLUMNS, (name, cycle.label, *q[:, k, j], *s[1:, k, j], unit, np.nan,
                                                    cycle.start_s, cycle.end_s, foot_off, self.events,
                                                    self.reasons[k])):
                    rows[col].append(value)
            first, last = (self.cycles[0].start_s, self.cycles[-1].end_s) if self.cycles else (np.nan, np.nan)
            for col, value in zip(CSV_COLUMNS, (name, MEAN, *q_mean[:, j], *s_mean[1:, j], unit, spread[j], first,
                                                last, np.nan, self.events, mean_reason)):
                rows[col].append(value)
        return {c: np.array(v, dtype=object) for c, v in rows.items()}

    def save(self, path, ci: float, session: "KeyValues | None" = None) -> None:
        """Write :meth:`summary` as ``quantities.csv``, atomically."""
        from probskin.storage.tables import write_csv

        write_csv(path, self.summary(ci, session))


#: The columns of ``quantities.csv`` that hold numbers (NaN: an empty field), and those the
#: readers need: :func:`read_quantities` checks both for ``report`` and ``contrast`` alike.
QUANTITIES_NUMBERS = ("median", "lower", "upper", "session_lower", "session_upper", "between_cycle_sd", "start_s",
                      "end_s", "foot_off_s")
QUANTITIES_REQUIRED = ("quantity", "cycle", "median", "lower", "upper", "unit", "between_cycle_sd", "start_s", "end_s",
                       "foot_off_s", "events")


def read_quantities(path, n_frames: int, advice: str = "sample the trial again"):
    """A ``quantities.csv`` read back, bounded by its trial, with the cycles it was computed on.

    ``report`` and ``contrast`` both read the file here, so a file one refuses the other refuses
    too. The table is read by :func:`probskin.readers.csvfile.read_table` with at most a row per
    quantity for each cycle the trial can have (:func:`~probskin.quantities.cycles.max_cycles`)
    and its ``mean`` row; every cycle must be a span of finite times with its foot off inside
    it, or the whole trial without one.

    Parameters
    ----------
    path : path-like
        A ``quantities.csv`` written by ``probskin sample``.
    n_frames : int
        The frames of the trial sampled (``diagnostics.json``).
    advice : str
        What to do, ending a refusal.

    Returns
    -------
    table : probskin.readers.csvfile.Table
    cycles : tuple of Cycle
    events : str

    Raises
    ------
    probskin.readers.csvfile.TableError
        A ``ValueError`` naming the file, the line and the column, whose ``problem`` is the
        same as a phrase.
    """
    from probskin.messages import short_number
    from probskin.quantities.cycles import max_cycles
    from probskin.readers.csvfile import TableError, read_table

    most = max_cycles(n_frames)
    table = read_table(path, "the key values of a sample folder (quantities.csv)", advice, complete=True,
                       max_rows=(most + 1) * len(GAIT_QUANTITIES), rows_why=f" (a row per quantity of at most {most} "
                       f"cycles of its {n_frames} frames and their mean)", required=QUANTITIES_REQUIRED,
                       numbers=QUANTITIES_NUMBERS, text=("quantity", "cycle", "unit", "events"))
    cols, path = table.columns, table.path

    def refuse(line: int, what: str) -> TableError:
        return TableError(f"Expected cycles of finite times, each with its foot off inside it or none for the whole "
                          f"trial, in {path}, got {what} at line {line}; {advice}.",
                          f"{path.name} with {what} (line {line})")

    cycles = {}
    for i, (label, start, end, off) in enumerate(zip(cols["cycle"], cols["start_s"], cols["end_s"],
                                                     cols["foot_off_s"])):
        if label == MEAN or label in cycles:
            continue
        line = int(table.lines[i])
        if not (np.isfinite(start) and np.isfinite(end) and start < end):
            raise refuse(line, f"a cycle from {short_number(start)} s to {short_number(end)} s")
        if np.isfinite(off) and not start < off < end:
            raise refuse(line, f"a foot off at {short_number(off)} s outside its cycle")
        if len(cycles) == most:
            raise TableError(f"Expected at most {most} cycles in {path} (a trial of {n_frames} frames holds no more), "
                             f"got more at line {line}; {advice}.",
                             f"{path.name} with more than the {most} cycles {n_frames} frames hold (line {line})")
        cycles[str(label)] = Cycle(str(label), float(start), float(end), None if np.isnan(off) else float(off))
    if len({c.foot_off_s is None for c in cycles.values()}) > 1:
        raise TableError(f"Expected gait cycles or the whole trial in {path}, got both; {advice}.",
                         f"{path.name} with both gait cycles and the whole trial")
    events = str(cols["events"][0]) if len(cols["events"]) else ""
    return table, tuple(cycles.values()), events


def _cycle_values(curves: np.ndarray, cycle: Cycle, shared: np.ndarray | None = None) -> np.ndarray:
    """Key values (n_draws, n_quantities) of one cycle's normalised curves (n_draws, n_points, 3).

    ``shared`` (same shape as ``curves``): a perturbation each value takes to first order, at the
    points where the value is taken on ``curves`` (its value there; a range the difference of its
    values at the maximum and the minimum, and never below zero; timings none). Without it, the
    values of ``curves``.
    """
    percent = np.linspace(0.0, 100.0, curves.shape[1])
    n_draws = curves.shape[0]
    zero = np.zeros(n_draws, int)

    def at(index: np.ndarray, angle: int) -> np.ndarray:
        """Each draw's value at point ``index`` (n_draws,) of ``angle``, with its shared part."""
        value = np.take_along_axis(curves[..., angle], index[:, None], axis=1)[:, 0]
        if shared is not None:
            value = value + np.take_along_axis(shared[..., angle], index[:, None], axis=1)[:, 0]
        return value

    def extreme(angle: int, largest: bool, mask: np.ndarray | None = None) -> np.ndarray:
        """Each draw's point of the largest (smallest) value of ``angle``, within ``mask``."""
        x = curves[..., angle]
        if mask is not None:
            x = np.where(mask, x, -np.inf if largest else np.inf)
        return np.argmax(x, axis=1) if largest else np.argmin(x, axis=1)

    # a range stays a range: to first order a large shared error could make it negative
    rom = np.column_stack([np.maximum(at(extreme(j, True), j) - at(extreme(j, False), j), 0.0) for j in range(3)])
    extremes = [at(extreme(j, largest), j) for j in (1, 2) for largest in (True, False)]
    if cycle.foot_off_s is None:
        return np.column_stack([rom, at(extreme(0, True), 0), at(extreme(0, False), 0), *extremes])
    off = cycle.foot_off_percent
    loading, midstance, swing = percent <= off / 2, (percent >= off / 2) & (percent <= off), percent >= off
    stance_at, swing_at = extreme(0, True, loading), extreme(0, True, swing)
    return np.column_stack([at(zero, 0), at(stance_at, 0), percent[stance_at], at(extreme(0, False, midstance), 0),
                            at(swing_at, 0), percent[swing_at], rom, *extremes])


def key_values(draws_deg: np.ndarray, time_s: np.ndarray, cycles, events: str = "",
               n_points: int = CYCLE_POINTS, shared_deg: np.ndarray | None = None, frame_numbers=None,
               status=None) -> KeyValues:
    """Key values of every draw in every cycle.

    Parameters
    ----------
    draws_deg : ndarray, shape (n_draws, n_frames, 3), deg
        Whole trajectories of flexion, adduction and internal rotation (one draw: the truth);
        NaN at frames without draws.
    time_s : ndarray, shape (n_frames,), s
    cycles : sequence of Cycle
        Gait cycles (each with a foot off), or the whole trial alone.
    events : str
        How the cycles were found, kept with the table.
    n_points : int
        Points of a normalised gait cycle (101: 0, 1, …, 100 %); the whole trial has at least
        one per frame.
    shared_deg : ndarray, shape (n_draws, n_frames, 3), deg, optional
        A smooth error each draw shares with the whole trial (the landmark offset and the shape
        discrepancy of the absolute band: its draws minus the within-session band's), taken to
        first order: a value picks it up where the value is taken on ``draws_deg`` (a peak at
        the peak's frame, a range at its maximum and minimum; a timing not at all). A
        zero-mean smooth error then widens a range's interval without moving its centre, where
        the range of ``draws_deg + shared_deg`` would be biased upwards by it (the largest of
        a curve plus a random error is larger, on average, than the curve's largest).
    frame_numbers : ndarray, shape (n_frames,), optional
        The frames' numbers: with them each incomplete cycle gets its reason
        (:attr:`KeyValues.reasons`).
    status : sequence of str, optional
        Each frame's status (``angles.csv``), for the reasons.

    Returns
    -------
    KeyValues

    Raises
    ------
    InputError
        If the draws are not (n_draws, n_frames, 3) over ``time_s``, or gait cycles and the whole
        trial are mixed.
    """
    draws = np.asarray(draws_deg, float)
    t = np.asarray(time_s, float)
    if draws.ndim != 3 or draws.shape[1:] != (t.size, 3) or t.size < 2:
        raise InputError(f"Expected draws of shape (n_draws, {t.size}, 3) over at least two frames, got "
                         f"{draws.shape}; pass every frame of the trial, NaN where a frame has no draws.")
    shared = None if shared_deg is None else np.asarray(shared_deg, float)
    if shared is not None and shared.shape != draws.shape:
        raise InputError(f"Expected the shared error of shape {draws.shape} (as the draws), got {shared.shape}.")
    cycles = tuple(cycles)
    gait = {c.foot_off_s is not None for c in cycles}
    if len(gait) > 1:
        raise InputError("Expected gait cycles or the whole trial, got both; key values of one table share "
                         "their quantities.")
    names = GAIT_QUANTITIES if gait != {False} else TRIAL_QUANTITIES
    values = np.full((draws.shape[0], len(cycles), len(names)), np.nan)
    for k, cycle in enumerate(cycles):
        # the whole trial keeps (at least) every frame, so its extremes are the frames' own
        points = n_points if cycle.foot_off_s is not None else max(n_points, t.size)
        curves = normalise(draws, t, cycle, points)
        extra = None if shared is None else normalise(shared, t, cycle, points)
        if np.isfinite(curves).all() and (extra is None or np.isfinite(extra).all()):
            values[:, k] = _cycle_values(curves, cycle, extra)
    reasons = ()
    if frame_numbers is not None:
        has_draws = np.isfinite(draws).all(axis=(0, 2))
        reasons = tuple(cycle_gap(c, t, frame_numbers, has_draws, status) if not np.isfinite(values[:, k]).all()
                        else "" for k, c in enumerate(cycles))
    return KeyValues(tuple(n for n, _ in names), tuple(u for _, u in names), cycles, values, events, reasons)


__all__ = ["GAIT_QUANTITIES", "KeyValues", "MEAN", "QUANTITIES_NUMBERS", "QUANTITIES_REQUIRED", "TRIAL_QUANTITIES",
           "key_values", "read_quantities"]
