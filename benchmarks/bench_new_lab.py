"""A new lab's first session on public recordings: probskin init, estimate, and how close Plug-in Gait comes.

For each fetch-example session (``probskin fetch-example NAME`` first; the missing ones are
said and left out) and each leg: ``probskin init`` on the static, ``probskin estimate --method
lu`` (and ``local``) on the session's trial, the frames estimated and the time taken; where the
trial holds Vicon's knee angles (``pig``, ``btk-pig``), flexion's correlation and centred RMSE
against them; and the side check: the model with its ``side`` flipped must be refused.

    python benchmarks/bench_new_lab.py [--data DIR]

``--data`` is the folder holding one subfolder per example (default probskin's fetch cache,
``$PROBSKIN_DATA``). Prints a table; writes nothing outside a temporary folder.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from probskin.calibration import calibrate
from probskin.cli import main
from probskin.config.model import parse_model
from probskin.datasets.examples import cache_folder
from probskin.readers.markers import read_markers

SESSIONS = {
    "pig": ("Static_trial.c3d", "Movement_trial.c3d", True),
    "btk-pig": ("PiG_Calibration-FlatFoot-Full.c3d", "PiG_Motion-FlatFoot-Full.c3d", True),
    "btk-plates": ("FunctionalStatic.c3d", "FunctionalWalk.c3d", False),
    "qualisys-cgm2": ("Static - CGM2 1.c3d", "Gait - CGM2 1.c3d", False),
    "gait2354": ("subject01_static.trc", "subject01_walk1.trc", False),
    "rajagopal": ("static_walk_1.trc", "motion_capture_walk.trc", False),
    "hamner": ("subject02_static.trc", "subject02_running.trc", False),
    "walking2": ("walking2.c3d", "walking2.c3d", False),
}


def _quiet(argv) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue() + err.getvalue()


def _flexion(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(folder / "angles.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return (np.array([int(r["frame"]) for r in rows]),
            np.array([float(r["flexion"]) if r["flexion"] else np.nan for r in rows]))


def _agreement(trial: Path, folder: Path, side: str) -> tuple[float, float]:
    """Flexion's r and centred RMSE (deg) against the lab's knee angles stored in the trial."""
    frames, ours = _flexion(folder)
    lab = read_markers(trial)
    theirs = lab.marker(f"{side[0].upper()}KneeAngles")[:, 0] * 1000.0  # angles stored as points (mm -> deg)
    theirs = theirs[np.searchsorted(lab.frame_numbers, frames)]
    ok = np.isfinite(ours) & np.isfinite(theirs)
    a, b = ours[ok] - ours[ok].mean(), theirs[ok] - theirs[ok].mean()
    return float(np.corrcoef(a, b)[0, 1]), float(np.sqrt(np.mean((a - b) ** 2)))


def _side_refused(model_file: Path, side: str) -> bool:
    text = model_file.read_text(encoding="utf-8")
    other = "left" if side == "right" else "right"
    model = parse_model(tomllib.loads(text.replace(f'side = "{side}"', f'side = "{other}"', 1)),
                        base_dir=model_file.parent, source=str(model_file))
    try:
        calibrate(model)
    except ValueError as err:
        return "look like a" in str(err)
    return False


def main_(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=None, help="folder with one subfolder per example")
    args = parser.parse_args(argv)
    data = args.data or cache_folder()
    print(f"{'session':<14} {'leg':<5} {'marker set':<44} {'lu frames':>11} {'init+lu s':>9} "
          f"{'flexion r / cRMSE: local':>25} {'lu':>16} {'flipped':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, (static_name, trial_name, vicon) in SESSIONS.items():
            static, trial = data / name / static_name, data / name / trial_name
            if not (static.is_file() and trial.is_file()):
                print(f"{name:<14} not in {data}: probskin fetch-example {name}")
                continue
            for side in ("right", "left"):
                work = Path(tmp) / f"{name}_{side}"
                work.mkdir()
                start = time.perf_counter()
                code, said = _quiet(["init", str(static), "--side", side, "--out", str(work / "model.toml")])
                if code:
                    print(f"{name:<14} {side:<5} init refused: {said.strip()}")
                    continue
                marker_set = said.split(": ", 1)[1].split("; wrote", 1)[0]
                code, said = _quiet(["estimate", str(work / "model.toml"), str(trial), "--method", "lu", "--out",
                                     str(work / "lu")])
                seconds = time.perf_counter() - start
                counted = said.split(" frames estimated")[0].rsplit(" ", 1)[1] if code == 0 else "failed"
                local = lu = ""
                if vicon:
                    _quiet(["estimate", str(work / "model.toml"), str(trial), "--method", "local", "--out",
                            str(work / "local")])
                    local = "{:.4f} / {:.2f}".format(*_agreement(trial, work / "local", side))
                    lu = "{:.4f} / {:.2f}".format(*_agreement(trial, work / "lu", side))
                refused = "refused" if _side_refused(work / "model.toml", side) else "ACCEPTED"
                print(f"{name:<14} {side:<5} {marker_set[:44]:<44} {counted:>11} {seconds:>9.1f} {local:>25} "
                      f"{lu:>16} {refused:>8}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main_())
