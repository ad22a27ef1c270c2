"""The longest silent stretch of each command: issue 15's "no phase longer than 5 s without progress".

Runs the README's command sequence on one simulated subject (and a two-subject study for
``batch``) as a user would, reading the command's stdout and stderr as they arrive, and
prints, per command, its wall time, the longest interval with no output at all and where in
the run it fell (the last line printed before it). A progress bar that redraws counts as
output; a phase that prints nothing until it is done does not.

    python benchmarks/bench_silence.py [--keep DIR] [--limit 5]

Timings depend on the machine's load, printed at the start; the compile cache
(``~/.cache/probskin``) is used as it is, so a first run on a fresh machine also shows the
one-off compilation.
"""

from __future__ import annotations

import argparse
import os
import selectors
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CORNERS = "flexed_internal,flexed_external,extended_internal,extended_external"


def watch(argv: list[str], cwd: Path) -> dict:
    """Run ``argv``; return its wall time, exit code and longest silence with its context."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    sel = selectors.DefaultSelector()
    for stream in (proc.stdout, proc.stderr):
        sel.register(stream, selectors.EVENT_READ)
    last, longest, before, tail = start, 0.0, "(start)", b""
    open_streams = 2
    while open_streams:
        for key, _ in sel.select():
            chunk = os.read(key.fileobj.fileno(), 65536)
            now = time.perf_counter()
            if not chunk:
                sel.unregister(key.fileobj)
                open_streams -= 1
                continue
            if now - last > longest:
                longest, before = now - last, _last_line(tail)
            last = now
            tail = (tail + chunk)[-400:]
    proc.wait()
    end = time.perf_counter()
    if end - last > longest:
        longest, before = end - last, _last_line(tail) + " (until exit)"
    return {"wall_s": end - start, "rc": proc.returncode, "silent_s": longest, "after": before}


def _last_line(tail: bytes) -> str:
    text = tail.decode("utf-8", "replace").replace("\r", "\n")
    lines = [line.strip() for line in text.split("\n") if line.strip()]
    return (lines[-1] if lines else "(start)")[:90]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--keep", type=Path, help="work in this folder and keep it")
    p.add_argument("--limit", type=float, default=5.0, help="silence that counts as a failure, s")
    args = p.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="probskin-silence-"))
    work.mkdir(parents=True, exist_ok=True)
    exe = [sys.executable, "-m", "probskin.cli"]
    s = "subjects/subject_01"
    study = work / "study.toml"
    study.write_text(
        'name = "silence"\nsubjects = ["subjects/subject_*/model.toml"]\n'
        'trials = ["rotation_2s.trc", "combined_6s.trc"]\nmethods = ["proposed", "sample", "compare"]\n'
        '[models]\nrotation = { postures = ["internal", "external"], delta = "internal_rotation", '
        'trials = ["rotation_*"] }\nflexion = { postures = ["extended", "flexed"], delta = "flexion", '
        'trials = ["combined_*"] }\nfour = { postures = ["flexed_internal", "flexed_external", '
        '"extended_internal", "extended_external"], trials = ["combined_*"] }\n',
        encoding="utf-8",
    )
    steps = [
        ("simulate", ["simulate", "subjects", "--subjects", "2", "--seed", "1"]),
        ("info", ["info", f"{s}/model.toml"]),
        ("estimate", ["estimate", f"{s}/model.toml", f"{s}/rotation_4s.trc", "--method", "proposed",
                      "--calibrations", "internal,external", "--out", "out/rotation"]),
        ("sample", ["sample", f"{s}/model.toml", f"{s}/rotation_6s.trc", "--calibrations", "internal,external",
                    "--out", "out/rotation_bands"]),
        ("compare", ["compare", f"{s}/model.toml", f"{s}/combined_6s.trc", "--candidate", "two=extended,flexed",
                     "--candidate", f"four={CORNERS}", "--out", "out/cmp"]),
        ("report", ["report", "out/rotation", "out/rotation_bands", "out/cmp", "--out", "report.html"]),
        ("batch", ["batch", "study.toml", "--out", "out/study"]),
        ("demo", ["demo", "--out", "out/demo"]),
    ]
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start; work folder {work}", flush=True)
    print(f"  {'command':<10}{'wall s':>8}{'longest silence s':>19}  after", flush=True)
    worst = 0.0
    for name, argv in steps:
        r = watch(exe + argv, work)
        worst = max(worst, r["silent_s"])
        flag = "" if r["rc"] == 0 else f"  EXIT {r['rc']}"
        over = "  > limit" if r["silent_s"] > args.limit else ""
        print(f"  {name:<10}{r['wall_s']:>8.1f}{r['silent_s']:>19.1f}  {r['after']}{over}{flag}", flush=True)
    print(f"Longest silence: {worst:.1f} s (limit {args.limit:.0f} s); load average {os.getloadavg()[0]:.1f} at end")


if __name__ == "__main__":
    main()
