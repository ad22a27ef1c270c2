"""Suite-wide set-up.

A shell without job control starts a background command with SIGINT ignored, and an ignored
signal stays ignored across exec: the interrupt tests' children (``probskin sample``,
``probskin batch``) would then not even get Python's KeyboardInterrupt handler, and Ctrl-C
tests would see them finish normally (a CI run started in the background did). A handled
signal is reset to its default on exec, so installing Python's handler here gives every
child the disposition a terminal would.

The run leaves no temporary folder of probskin's behind: the session gets a system temp
folder of its own (``TMPDIR`` and :data:`tempfile.tempdir`, so the processes the tests start —
notebook kernels, the command line in a subprocess — use it too), and fails at its end if it
holds anything named :data:`PROBSKIN_TEMP_PREFIXES`: the notebooks' work folders
(``probskin-quickstart-…``), a staging folder (``.probskin-stage-…``) or a probe
(``.probskin-probe-…``) of :mod:`probskin.storage.atomic`. pytest's own ``tmp_path`` folders stay
where pytest puts them, and those of passing tests are removed at the end
(``tmp_path_retention_policy`` in pyproject.toml).
"""

import os
import shutil
import signal
import tempfile
from pathlib import Path

import pytest

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

#: What probskin (and its example notebooks) name the folders and files they put in a temp folder.
PROBSKIN_TEMP_PREFIXES = ("probskin", ".probskin")


@pytest.fixture(scope="session", autouse=True)
def no_probskin_temporaries_left(tmp_path_factory):
    """The session's own temp folder, checked for probskin's leftovers at the end."""
    import multiprocessing.util

    tmp_path_factory.getbasetemp()  # pytest's folders are placed before the temp folder moves
    multiprocessing.util.get_temp_dir()  # so is multiprocessing's (the fork server's socket): it removes it at exit
    private = Path(tempfile.mkdtemp(prefix="pytest-session-temp-"))
    saved = os.environ.get("TMPDIR"), tempfile.tempdir
    os.environ["TMPDIR"], tempfile.tempdir = str(private), str(private)
    try:
        yield private
        left = sorted(p.name for p in private.iterdir() if p.name.startswith(PROBSKIN_TEMP_PREFIXES))
    finally:
        if saved[0] is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = saved[0]
        tempfile.tempdir = saved[1]
        shutil.rmtree(private, ignore_errors=True)
    assert not left, f"the test run left probskin's temporary folders in the system temp folder: {', '.join(left)}"


@pytest.fixture(scope="session")
def simulated_subject(tmp_path_factory):
    """A factory: ``simulated_subject(seed, options=SimOptions())`` writes one simulated subject
    (what ``probskin simulate OUT --subjects 1 --seed SEED`` writes, with the command line's
    defaults for the default options) into a fresh temporary folder and returns its
    ``subject_01`` folder: model.toml, the statics, the trials and their truth. Each call gets
    its own folder, so a module may add files to it."""
    from probskin.simulate import SimOptions, simulate_study

    def make(seed: int, options: SimOptions = SimOptions()) -> Path:
        return simulate_study(tmp_path_factory.mktemp(f"subject-seed{seed}"), 1, seed, options)[0]

    return make
