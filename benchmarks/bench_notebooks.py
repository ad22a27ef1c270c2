"""Wall time of each example notebook, executed top to bottom in a fresh Jupyter kernel.

tests/test_notebooks.py checks what the notebooks show; how long they take depends on the
machine, so it is measured here. Each notebook runs in a temporary copy of ``examples/`` on a
kernel of this Python (``sys.executable``), as the test runs it.

    python benchmarks/bench_notebooks.py [NAME ...]

Prints the seconds of each notebook (all of them without names); it asserts nothing about them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: Each notebook (examples/NAME.ipynb or examples/FOLDER/NAME.ipynb) by name -> its path.
PATHS = {p.stem: p for p in sorted([*EXAMPLES.glob("*.ipynb"), *EXAMPLES.glob("*/*.ipynb")])}
#: Seconds a cell may run before it counts as hung (the tests' limit).
CELL_TIMEOUT_S = 600


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help=f"notebooks to run, of {', '.join(PATHS)} (default: all)")
    args = p.parse_args(argv)
    unknown = sorted(set(args.names) - set(PATHS))
    if unknown:
        p.error(f"expected notebook names of {', '.join(PATHS)}, got {', '.join(unknown)}")

    import nbclient
    import nbformat

    with tempfile.TemporaryDirectory(prefix="bench_notebooks_") as tmp:
        root = Path(tmp)
        spec = root / "jupyter" / "kernels" / "python3"
        spec.mkdir(parents=True)
        (spec / "kernel.json").write_text(json.dumps({
            "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
            "display_name": "probskin benchmark kernel", "language": "python"}))
        os.environ["JUPYTER_PATH"] = str(root / "jupyter")
        os.environ["JUPYTER_PLATFORM_DIRS"] = "1"
        os.environ.pop("MPLBACKEND", None)
        # the real recordings where the tests look for them (the copy has no checkout beside it)
        os.environ.setdefault("PROBSKIN_SHARED_DATA", str(ROOT.parent / "shared" / "data"))
        (root / "clone" / "probskin").mkdir(parents=True)  # what the notebooks' repository_root looks for
        shutil.copy2(ROOT / "pyproject.toml", root / "clone" / "pyproject.toml")
        copy = Path(shutil.copytree(EXAMPLES, root / "clone" / "examples"))
        print(f"Seconds per notebook, one fresh kernel each, {os.cpu_count()} cores")
        total = 0.0
        for name in args.names or list(PATHS):
            path = copy / PATHS[name].relative_to(EXAMPLES)
            book = nbformat.read(path, as_version=4)
            start = time.perf_counter()
            nbclient.NotebookClient(book, kernel_name="python3", timeout=CELL_TIMEOUT_S,
                                    resources={"metadata": {"path": str(path.parent)}}).execute()
            seconds = time.perf_counter() - start
            total += seconds
            print(f"  {name:<24}{seconds:>8.1f}")
        print(f"  {'total':<24}{total:>8.1f}")


if __name__ == "__main__":
    main()
