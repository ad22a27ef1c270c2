"""Streaming the draws into posterior.nc: the same bands and tree as in memory, compact files,
and nothing left behind by a failure."""

from pathlib import Path

import numpy as np
import pytest
from _helpers import simulated_case

from probskin.inference import SamplerSettings, sample
from probskin.inference import store as store_module
from probskin.inference.result import load_posterior
from probskin.readers.trial import MarkerTrial

BANDS = ("median", "lower", "upper", "hdi_lower", "hdi_upper", "curve_lower", "curve_upper")


@pytest.fixture(scope="module")
def case():
    _, cals, motion, _, _ = simulated_case(21)
    trial = MarkerTrial.from_arrays(motion.labels, motion.positions_m[:50], motion.rate_hz, source="f.trc")
    # blocks of 20 frames: three blocks, the last one short
    settings = SamplerSettings(seed=5, frames_per_block=20)
    return cals, trial, settings, sample(trial, cals, settings)


@pytest.mark.parametrize("keep", ["compact", "full"])
def test_streamed_posterior_gives_the_in_memory_bands_and_tree(case, tmp_path, keep):
    cals, trial, settings, memory = case
    path = tmp_path / "posterior.nc"
    streamed = sample(trial, cals, settings, store=path, keep=keep)
    for band in BANDS:
        np.testing.assert_array_equal(getattr(streamed, band), getattr(memory, band), err_msg=band)
    assert streamed.diagnostics["per_frame"] == memory.diagnostics["per_frame"]
    a, b = streamed.datatree, memory.datatree
    for group in b.children:
        if keep == "compact" and group == "log_likelihood":
            assert group not in a.children
            continue
        for name, var in b[group].data_vars.items():
            if keep == "compact" and name in ("thigh_rotation", "thigh_translation", "shank_rotation"):
                assert name not in a[group].data_vars
                continue
            assert a[group][name].dims == var.dims, name
            # angles in steps of 0.01° (decoded in single precision), other draws in float32
            tol = 0.0051 if group == "posterior" and name != "lambda" else 1e-6 * (1 + np.abs(var.values))
            np.testing.assert_array_less(np.abs(a[group][name].values - var.values), tol + 1e-12)
        for coord in a[group].coords:
            np.testing.assert_array_equal(a[group][coord].values, b[group][coord].values)
    # saving into the folder it was streamed into moves nothing and records the provenance
    paths = streamed.save(tmp_path)
    assert Path(paths["posterior"]) == path and not list(tmp_path.glob("*.partial"))
    assert "probskin_provenance" in load_posterior(path).datatree.attrs


def test_compact_file_is_small_and_full_keeps_what_leave_one_out_needs(case, tmp_path):
    _, trial, _, memory = case
    compact = tmp_path / "c"
    full = tmp_path / "f"
    memory.save(compact)
    memory.save(full, keep="full")
    per_frame = {k: (p / "posterior.nc").stat().st_size / trial.n_frames for k, p in (("c", compact), ("f", full))}
    assert per_frame["c"] < 20_000 < per_frame["f"]
    tree = store_module.open_datatree(full / "posterior.nc")
    assert {"log_likelihood", "posterior"} <= set(tree.children)
    assert "thigh_rotation" in tree["posterior"].data_vars
    with pytest.raises(ValueError, match="one of compact, full"):
        memory.save(tmp_path / "x", keep="everything")


def test_load_posterior_reads_a_sample_folder_back_as_the_result_sample_returned(case, tmp_path):
    # load_posterior(folder) was a 30-line h5py traceback; given posterior.nc it returned a
    # DataTree, not the PosteriorResult that sample() returns
    _, _, _, memory = case
    memory.save(tmp_path / "bands")
    for path in (tmp_path / "bands", tmp_path / "bands" / "posterior.nc", str(tmp_path / "bands")):
        loaded = load_posterior(path)
        assert type(loaded) is type(memory) and loaded.ci == memory.ci
        for band in (*BANDS, "map_angles"):  # angles.csv keeps 6 decimals of a degree
            np.testing.assert_allclose(getattr(loaded, band), getattr(memory, band), atol=1e-8, equal_nan=True)
        np.testing.assert_array_equal(loaded.frame_ok, memory.frame_ok)
        np.testing.assert_array_equal(loaded.frame_numbers, memory.frame_numbers)
        assert loaded.diagnostics["n_ok"] == memory.diagnostics["n_ok"] and "provenance" not in loaded.diagnostics
        assert loaded.provenance["seed"] == memory.provenance["seed"] == 5
        assert loaded.posterior_file == str(tmp_path / "bands" / "posterior.nc")
        np.testing.assert_allclose(loaded.datatree["posterior"]["flexion"].values,
                                   memory.datatree["posterior"]["flexion"].values, atol=0.0051)
        assert list(loaded.columns()) == list(memory.columns()) and list(loaded.columns()["status"]) == list(
            memory.columns()["status"])
        loaded.datatree.close()


def test_load_posterior_refuses_what_is_no_sample_folder_in_one_sentence(case, tmp_path):
    _, _, _, memory = case
    memory.save(tmp_path / "bands")
    (tmp_path / "bands" / "diagnostics.json").unlink()
    with pytest.raises(ValueError, match=r"^Expected a folder written by probskin sample at .*bands, got one without "
                                         r"diagnostics\.json; give the --out folder of probskin sample\.$"):
        load_posterior(tmp_path / "bands" / "posterior.nc")
    with pytest.raises(ValueError, match=r"^Expected a sample folder or its posterior\.nc at .*gone, but there is no "):
        load_posterior(tmp_path / "gone")
    with pytest.raises(ValueError, match=r"^Expected the path of a sample folder or of its posterior\.nc, got an "
                                         r"object of type PosteriorResult\.$"):
        load_posterior(memory)


def test_saved_and_streamed_files_store_every_variable_alike(case, tmp_path):
    """One rule (store.kind_of) says how each variable is stored, whether the draws were held in
    memory and saved or streamed: knee angles as 16-bit integers, other draws float32,
    constants float64."""
    import h5py

    cals, trial, settings, memory = case
    memory.save(tmp_path / "saved", keep="full")
    sample(trial, cals, settings, store=tmp_path / "streamed.nc", keep="full").save(tmp_path / "streamed")

    def dtypes(path):
        out = {}
        with h5py.File(path, "r") as f:
            for group in f.values():
                for name, var in group.items():
                    if isinstance(var, h5py.Dataset) and var.dtype.kind in "fi" and "frame" not in name:
                        out[f"{group.name}/{name}"] = var.dtype
        return out

    saved, streamed = dtypes(tmp_path / "saved" / "posterior.nc"), dtypes(tmp_path / "streamed" / "posterior.nc")
    assert saved == streamed
    assert saved["/posterior/flexion"] == np.int16  # every band kind of it, along its band dimension
    assert saved["/diagnostics/rhat"] == np.float64
    assert saved["/posterior/lambda"] == np.float32 and saved["/log_likelihood/markers"] == np.float32
    assert saved["/constant_data/R_map_thigh"] == np.float64
    assert store_module.kind_of("sample_stats", "lp") == "draw"
    assert store_module.kind_of("observed_data", "markers") == "const"


def test_a_failure_while_streaming_leaves_no_file(case, tmp_path, monkeypatch):
    cals, trial, settings, _ = case
    calls = []
    original = store_module.FileStore.write

    def failing(self, start, block):
        calls.append(start)
        if len(calls) == 2:
            raise KeyboardInterrupt
        original(self, start, block)

    monkeypatch.setattr(store_module.FileStore, "write", failing)
    with pytest.raises(KeyboardInterrupt):
        sample(trial, cals, settings, store=tmp_path / "posterior.nc")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_while_streaming_names_the_file(case, tmp_path, monkeypatch):
    import errno

    cals, trial, settings, _ = case

    def full(self, start, block):
        raise self._error(OSError(errno.ENOSPC, "No space left on device"))

    monkeypatch.setattr(store_module.FileStore, "write", full)
    target = tmp_path / "posterior.nc"
    with pytest.raises(ValueError, match=f"Expected to write {target}.*No space left on device"):
        sample(trial, cals, settings, store=target)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_ctrl_c_during_a_parallel_sample_stops_the_workers_at_once(tmp_path):
    """A real process: SIGINT while two workers sample gives exit 130, one sentence, no
    traceback from the workers, and no posterior file."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "run.py"
    script.write_text(
        "import numpy as np\n"
        "from pathlib import Path\n"
        "from probskin.calibration import Calibration\n"
        "from probskin.inference import SamplerSettings, sample\n"
        "from probskin.simulate import SimOptions, Subject\n"
        "rng = np.random.default_rng(3)\n"
        "s = Subject.random(rng, SimOptions())\n"
        "m = s.model(Path('x'))\n"
        "cals = [Calibration.from_static(s.static(p, rng), m, p) for p in ('extended', 'flexed')]\n"
        "from probskin.readers.trial import MarkerTrial\n"
        "motion, _ = s.motion('flexion_6s', rng)\n"
        "# long enough that the workers are still sampling when the signal comes, however fast\n"
        "motion = MarkerTrial.from_arrays(motion.labels, np.concatenate([motion.positions_m] * 10), motion.rate_hz,\n"
        "                                 source='long.trc')\n"
        "print('ready', flush=True)\n"
        "try:\n"
        f"    sample(motion, cals, SamplerSettings(jobs=2, frames_per_block=20), store=Path({str(tmp_path)!r}) / 'p.nc')\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
        "    raise SystemExit(130)\n"
    )
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.stdout.readline().strip() == "ready"
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob("p.nc.partial")) and time.monotonic() < deadline:
        time.sleep(0.05)  # the store is created just before the blocks go to the workers
    time.sleep(1.5)  # the workers are sampling
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=60)  # only ends a hung run; benchmarks/bench_interrupt.py times the stop
    finally:
        if proc.poll() is None:  # hung: end it rather than leave it behind the test run
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130 and "interrupted" in out
    assert "Traceback" not in err, err
    assert not list(tmp_path.glob("p.nc*"))


def test_too_little_disk_is_refused_before_sampling(case, tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    cals, trial, settings, _ = case
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 200_000, 200_000))
    target = tmp_path / "posterior.nc"
    with pytest.raises(ValueError, match=rf"Expected to write {target}.*No space left on device \(\d+ MB needed, 0 MB free"):
        sample(trial, cals, settings, store=target)
    assert list(tmp_path.iterdir()) == []
