"""Seconds from a stop signal to the end of the process: a parallel ``sample`` and a ``batch``.

The tests check what a stop does (exit 130 or 143, one sentence, nothing half written, the units
kept and the ones not run); how fast it does it depends on the machine, so it is measured here:

- ``sample``: SIGINT to a process whose two workers sample a long trial (the store is open and
  the workers have sampled for 1.5 s);
- ``batch`` with Ctrl-C (SIGINT to the process group, as a terminal sends it) and with SIGTERM
  (to the main process only, as ``kill`` or a job scheduler sends it), on two local workers
  once two units of an estimation-only study are written.

    python benchmarks/bench_interrupt.py [--repeats 3]

Prints the seconds of each run and their median; it asserts nothing about them.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

SAMPLE_SCRIPT = """\
import numpy as np
from pathlib import Path
from probskin.calibration import Calibration
from probskin.inference import SamplerSettings, sample
from probskin.readers.trial import MarkerTrial
from probskin.simulate import SimOptions, Subject
rng = np.random.default_rng(3)
s = Subject.random(rng, SimOptions())
m = s.model(Path('x'))
cals = [Calibration.from_static(s.static(p, rng), m, p) for p in ('extended', 'flexed')]
motion, _ = s.motion('flexion_6s', rng)
motion = MarkerTrial.from_arrays(motion.labels, np.concatenate([motion.positions_m] * 10), motion.rate_hz,
                                 source='long.trc')
print('ready', flush=True)
try:
    sample(motion, cals, SamplerSettings(jobs=2, frames_per_block=20), store=Path({store!r}))
except KeyboardInterrupt:
    raise SystemExit(130)
"""

#: Estimation only, as tests/test_batch.py's QUICK study: many quick units to stop among.
QUICK = """\
subjects = ["subjects/*/model.toml"]
trials = ["flexion_*.trc", "rotation_*.trc", "combined_6s.trc"]
methods = ["local", "lu", "proposed"]

[models]
extended = ["extended"]
flexion = ["extended", "flexed"]
rotation = ["internal", "external"]
"""

#: Gives up on a run that does not start or does not stop (a hung run, not a slow one).
HANG_S = 300
ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}


def _wait(condition, what: str) -> None:
    deadline = time.monotonic() + HANG_S
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit(f"gave up waiting for {what}")
        time.sleep(0.01)


def _stopped(proc, send) -> tuple[float, int]:
    start = time.perf_counter()
    send()
    proc.communicate(timeout=HANG_S)
    return time.perf_counter() - start, proc.returncode


def sample_stop(root: Path) -> tuple[float, int]:
    """Seconds from SIGINT to the exit of a parallel sample, and its exit code (130)."""
    store = root / "p.nc"
    script = root / "run.py"
    script.write_text(SAMPLE_SCRIPT.format(store=str(store)), encoding="utf-8")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ENV)
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit(f"the sampling script failed: {proc.communicate()[1][-2000:]}")
    _wait(lambda: list(root.glob("p.nc.partial")), "the posterior store")
    time.sleep(1.5)  # the workers are sampling
    return _stopped(proc, lambda: proc.send_signal(signal.SIGINT))


def _units(out: Path) -> int:
    return len(list((out / "units").glob("*/*/*/unit.json")))


def batch_stop(root: Path, study: Path, how: str) -> tuple[float, int]:
    """Seconds from Ctrl-C (``how="ctrl-c"``) or SIGTERM to the exit of a 2-worker batch, and its exit code."""
    out = root / f"batch-{how}-{time.monotonic_ns()}"
    proc = subprocess.Popen([sys.executable, "-m", "probskin.cli", "batch", str(study), "--out", str(out),
                             "--jobs", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=ENV)
    _wait(lambda: _units(out) >= 2 or proc.poll() is not None, "two units")
    if proc.poll() is not None:
        raise SystemExit(f"the batch ended before it was stopped: {proc.communicate()[1][-2000:]}")
    if how == "ctrl-c":
        return _stopped(proc, lambda: os.killpg(proc.pid, signal.SIGINT))
    return _stopped(proc, lambda: proc.send_signal(signal.SIGTERM))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)

    from probskin.simulate import simulate_study

    with tempfile.TemporaryDirectory(prefix="bench_interrupt_") as tmp:
        root = Path(tmp)
        simulate_study(root / "subjects", 2, 5)
        study = root / "quick.toml"
        study.write_text(textwrap.dedent(QUICK), encoding="utf-8")
        runs = {
            "sample, 2 workers, SIGINT": lambda k: sample_stop(Path(tempfile.mkdtemp(dir=root))),
            "batch, 2 workers, Ctrl-C (process group)": lambda k: batch_stop(root, study, "ctrl-c"),
            "batch, 2 workers, SIGTERM (main process)": lambda k: batch_stop(root, study, "sigterm"),
        }
        print(f"Seconds from the signal to the process's exit, {args.repeats} runs each, {os.cpu_count()} cores")
        print(f"  {'run':<44}{'median s':>10}  runs (exit code)")
        for label, run in runs.items():
            results = [run(k) for k in range(args.repeats)]
            seconds = [s for s, _ in results]
            each = ", ".join(f"{s:.2f} ({code})" for s, code in results)
            print(f"  {label:<44}{statistics.median(seconds):>10.2f}  {each}")


if __name__ == "__main__":
    main()
