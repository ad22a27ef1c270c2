"""Per-frame CasADi functions compiled to machine code, once per machine.

CasADi evaluates an SX function in its virtual machine; the same function generated as C and
compiled runs 3-6 times faster (measured on the knee posterior, docs/cli.md "Speed"), and the
sampler spends most of its time there. :func:`compiled` generates the C source of a
function, compiles it with the system's C compiler into a cache folder the first time that
source is seen, and loads it. The cached library is named by a hash of the source, CasADi's
version and the compiler, so a changed model never loads a stale library.

Nothing depends on a compiler being present: without one (or with ``PROBSKIN_NO_COMPILE=1``,
or an unwritable cache) the function is evaluated by CasADi as before. Compilation uses
``-O2`` without machine-specific flags, and a loaded library is accepted only if it agrees
with the interpreted function at a test point, so results do not depend on whether it was
used.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from probskin import cache

__all__ = ["compiled", "CACHE_ENV", "DISABLE_ENV"]

#: Folder of the compiled libraries (default ``probskin/compiled`` in the platform's cache folder,
#: ``~/.cache/probskin/compiled`` on Linux).
CACHE_ENV = "PROBSKIN_CACHE"
#: Set to 1 to evaluate every function in CasADi's virtual machine.
DISABLE_ENV = "PROBSKIN_NO_COMPILE"
COMPILE_FLAGS = ("-O2", "-fPIC", "-shared")
COMPILE_TIMEOUT_S = 120


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def _agrees(F: ca.Function, G: ca.Function) -> bool:
    rng = np.random.default_rng(0)
    args = [rng.uniform(0.1, 1.0, F.size_in(i)) for i in range(F.n_in())]
    for a, b in zip(F.call(args), G.call(args)):
        a, b = np.asarray(a), np.asarray(b)
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-12, atol=1e-12, equal_nan=True):
            return False
    return True


def _build(F: ca.Function, folder: Path) -> Path:
    cg = ca.CodeGenerator(f"{F.name()}.c", {"with_header": False})
    cg.add(F)
    source = cg.dump()
    cc = _compiler()
    if cc is None:
        raise OSError("no C compiler")
    key = hashlib.sha256("\n".join([source, ca.__version__, cc, *COMPILE_FLAGS]).encode()).hexdigest()[:20]
    target = folder / f"{F.name()}-{key}.so"
    if target.exists():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder, prefix=".build-") as tmp:
        src = Path(tmp) / f"{F.name()}.c"
        src.write_text(source)
        out = Path(tmp) / target.name
        subprocess.run([cc, *COMPILE_FLAGS, str(src), "-o", str(out)], check=True, capture_output=True,
                       timeout=COMPILE_TIMEOUT_S)
        os.replace(out, target)  # atomic: concurrent builders of the same source all succeed
    return target


@lru_cache(maxsize=128)
def compiled(F: ca.Function) -> ca.Function:
    """``F`` compiled to machine code if a C compiler is available, else ``F`` itself.

    Parameters
    ----------
    F : casadi.Function
        An SX or MX function with dense inputs and outputs.

    Returns
    -------
    casadi.Function
        The same inputs, outputs and values.
    """
    if os.environ.get(DISABLE_ENV, "") not in ("", "0"):
        return F
    try:
        G = ca.external(F.name(), str(_build(F, cache.folder("compiled", CACHE_ENV))))
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return F
    return G if _agrees(F, G) else F
