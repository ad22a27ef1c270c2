"""Seconds the readers take on hostile inputs: the bounds the corpus tests used to assert.

``tests/test_corpus.py`` checks what each input gets (exit 2, one sentence, no signal, nothing
allocated beyond a 1 GB address space); how fast that happens depends on the machine, so it is
measured here:

- ``parse_model`` of a model with 200,000 labels, a label shared between segments and one given
  twice (the checks were quadratic once: over 2 minutes);
- 20,000 chained virtual points added to a static (linear, where it was quadratic);
- ``report`` of a folder whose ``result.json`` is nested 1,000,000 deep (refused by the depth
  scan, before any parser recurses);
- ``info`` of the two TOML bombs (a 50,000-part dotted key, arrays 100,000 deep) in a process
  with 1 GB of address space.

    python benchmarks/bench_inputs.py

Prints the seconds of each; it asserts nothing about them.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import crafted  # noqa: E402  (the corpus's inputs: the same ones timed here)


def _seconds(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def labels_200000(subject: Path) -> float:
    from probskin.config.model import parse_model
    from probskin.errors import InputError

    data = crafted.many_labels_model()
    labels = data["segments"]["thigh"] + data["segments"]["shank"]

    def run():
        parse_model(data, base_dir=subject, source="model.toml")
        for shank in (labels[100_000:] + [labels[99_999]], labels[100_000:] + [labels[100_000]]):
            with contextlib.suppress(InputError):
                parse_model({**data, "segments": {"thigh": labels[:100_000], "shank": shank}}, base_dir=subject,
                            source="model.toml")

    return _seconds(run)


def virtual_20000(subject: Path) -> float:
    from probskin.calibration import with_virtual_points
    from probskin.config.model import load_model
    from probskin.readers.trc import read_trc

    path = subject / "model_virtual.toml"
    path.write_text((subject / "model.toml").read_text() + crafted.virtual_chain_toml(20_000))
    model = load_model(path)
    trial = read_trc(subject / "static_extended.trc")
    return _seconds(lambda: with_virtual_points(trial, model))


def nested_json(subject: Path) -> float:
    from probskin.calibration import calibrate, read_trial
    from probskin.cli import main
    from probskin.config.model import load_model
    from probskin.estimation import estimate

    model = load_model(subject / "model.toml")
    result = estimate(read_trial(subject / "flexion_2s.trc", model), list(calibrate(model, ["extended"]).values()),
                      method="lu")
    folder = subject / "lu"
    result.save(folder)
    (folder / "result.json").write_text(crafted.nested_json(1_000_000))
    with contextlib.redirect_stderr(io.StringIO()):
        return _seconds(lambda: main(["report", str(folder), "--out", str(subject / "r.html")]))


def toml_bombs(subject: Path) -> dict[str, float]:
    bombs = crafted.TOML_BOMBS
    script = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
              "from probskin.cli import main; sys.exit(main(['info', sys.argv[1]]))")
    out = {}
    for name, text in bombs.items():
        (subject / name).write_text(text)
        out[name] = _seconds(lambda: subprocess.run([sys.executable, "-c", script, str(subject / name)],
                                                    capture_output=True, timeout=300,
                                                    env={**os.environ, "PYTHONPATH": str(ROOT)}))
    return out


def main() -> int:
    from probskin.simulate import simulate_study

    with tempfile.TemporaryDirectory() as tmp:
        (subject,) = simulate_study(tmp, 1, 0)
        print(f"parse_model, 200,000 labels (three times):      {labels_200000(subject):6.2f} s")
        print(f"20,000 chained virtual points added to a static: {virtual_20000(subject):6.2f} s")
        print(f"report refusing result.json nested 1,000,000:    {nested_json(subject):6.2f} s")
        for name, seconds in toml_bombs(subject).items():
            print(f"info refusing {name:<12} (1 GB address space): {seconds:6.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
