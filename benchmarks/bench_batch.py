"""Wall time of one study on 1 and 2 local worker processes and on a 2-worker Dask LocalCluster.

The study: simulated subjects × the flexion and rotation trials at 2 and 4 s, each sampled
(emcee) with the seed's two postures for its movement, so every unit takes seconds and pool
overhead is small. All three runs write fresh output folders in one temporary folder and
must give byte-identical ``angles.csv`` files; the speed-ups are measured in this one run.

    python benchmarks/bench_batch.py [--subjects 4] [--seed 2026]

Needs ``dask[distributed]`` (``pip install "probskin[dask]"``).
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
import warnings
from pathlib import Path

STUDY = """\
name = "benchmark"
subjects = ["subjects/*/model.toml"]
trials = ["flexion_2s.trc", "flexion_4s.trc", "rotation_2s.trc", "rotation_4s.trc"]
methods = ["sample"]

[models]
flexion = {{ postures = ["extended", "flexed"], delta = "flexion", trials = ["flexion_*"] }}
rotation = {{ postures = ["internal", "external"], delta = "internal_rotation", trials = ["rotation_*"] }}

[sampler]
seed = {seed}
"""


def _angles(out: Path) -> dict[str, bytes]:
    return {p.parent.relative_to(out).as_posix(): p.read_bytes() for p in sorted((out / "units").rglob("angles.csv"))}


def _timed(label, run):
    t = time.perf_counter()
    result = run()
    seconds = time.perf_counter() - t
    if result.n_failed:
        raise SystemExit(f"{label}: {result.n_failed} units failed: {result.failed[0]}")
    return seconds, result


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=4)
    p.add_argument("--seed", type=int, default=2026)
    args = p.parse_args(argv)

    from probskin.batch import run_study
    from probskin.simulate import simulate_study

    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        root = Path(tmp)
        simulate_study(root / "subjects", args.subjects, args.seed)
        study = root / "study.toml"
        study.write_text(STUDY.format(seed=args.seed), encoding="utf-8")

        t1, r1 = _timed("1 worker", lambda: run_study(study, root / "jobs1", jobs=1))
        t2, _ = _timed("2 workers", lambda: run_study(study, root / "jobs2", jobs=2))

        from dask.distributed import Client, LocalCluster

        logging.getLogger("distributed").setLevel(logging.ERROR)
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # dashboard and port notices
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
        client = Client(cluster)
        t_start = time.perf_counter() - t
        try:
            td, _ = _timed("dask", lambda: run_study(study, root / "dask", scheduler=client))
        finally:
            client.close()
            cluster.close()

        same = _angles(root / "jobs1") == _angles(root / "jobs2") == _angles(root / "dask")
        n = r1.n_units
        print(f"Study: {args.subjects} subjects x 4 trials, sample units: {n} units "
              f"({sum(1 for _ in (root / 'subjects').glob('*/model.toml'))} subjects), 2 cores")
        print(f"  {'run':<38}{'wall s':>8}{'speed-up':>10}")
        print(f"  {'1 worker (in process)':<38}{t1:>8.1f}{1.0:>10.2f}")
        print(f"  {'2 local workers (process pool)':<38}{t2:>8.1f}{t1 / t2:>10.2f}")
        print(f"  {'dask LocalCluster, 2 workers x 1 thread':<38}{td:>8.1f}{t1 / td:>10.2f}"
              f"   (+ {t_start:.1f} s to start the cluster; {t1 / (td + t_start):.2f} with it)")
        print(f"  angles.csv identical across the three runs: {'yes' if same else 'NO'}")
        if not same:
            raise SystemExit(1)


if __name__ == "__main__":
    main()
