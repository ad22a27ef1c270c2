"""Same inputs and seed, same outputs: byte-identical ``angles.csv``, equal ``posterior.nc``; and
every output says what made it (probskin and dependency versions, seed, input hashes)."""

import hashlib
import json
from importlib import metadata

import numpy as np
import pytest

from probskin.cli import main
from probskin.inference.result import load_posterior
from probskin.provenance import DEPENDENCIES
from probskin.readers.trc import read_trc, write_trc
from probskin.readers.trial import MarkerTrial

CALIBRATIONS = "extended,flexed"


@pytest.fixture(scope="module")
def subject(simulated_subject):
    folder = simulated_subject(9)
    trial = read_trc(folder / "flexion_2s.trc")
    write_trc(folder / "short.trc", MarkerTrial.from_arrays(trial.labels, trial.positions_m[::8], trial.rate_hz))
    return folder


def _sha256(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _estimate(subject, out, method):
    extra = ["--calibrations", CALIBRATIONS] if method == "proposed" else []
    argv = ["estimate", str(subject / "model.toml"), str(subject / "flexion_2s.trc"), "--method", method, *extra,
            "--format", "mot", "--out", str(out)]
    assert main(argv) == 0


def _sample(subject, out, seed):
    argv = ["sample", str(subject / "model.toml"), str(subject / "short.trc"), "--calibrations", CALIBRATIONS,
            "--seed", str(seed), "--posterior", "full", "--out", str(out)]
    assert main(argv) == 0


@pytest.fixture(scope="module")
def sampled(subject, tmp_path_factory):
    root = tmp_path_factory.mktemp("sampled")
    for name, seed in (("a", 11), ("b", 11), ("c", 12)):
        _sample(subject, root / name, seed)
    return root


def _check_provenance(record, subject, inputs, seed):
    versions = record["versions"]
    assert versions["probskin"] == metadata.version("probskin")
    for name in ("python", *DEPENDENCIES):
        assert versions[name], name
    assert versions["numpy"] == np.__version__
    assert record["seed"] == seed
    assert set(record["inputs"]) == set(inputs)
    for role, file in inputs.items():
        assert record["inputs"][role] == {"path": str(subject / file), "sha256": _sha256(subject / file)}, role


@pytest.mark.parametrize("method", ["local", "lu", "proposed"])
def test_estimate_outputs_are_byte_identical(subject, tmp_path, method):
    for name in ("a", "b"):
        _estimate(subject, tmp_path / name, method)
    for file in ("angles.csv", "residuals.csv", "result.json", "angles.mot"):
        assert (tmp_path / "a" / file).read_bytes() == (tmp_path / "b" / file).read_bytes(), file


def test_estimate_result_json_records_versions_options_and_input_hashes(subject, tmp_path):
    _estimate(subject, tmp_path, "proposed")
    record = json.loads((tmp_path / "result.json").read_text())["provenance"]
    inputs = {"trial": "flexion_2s.trc", "model": "model.toml", "calibration:extended": "static_extended.trc",
              "calibration:flexed": "static_flexed.trc"}
    _check_provenance(record, subject, inputs, seed=None)  # estimation draws no random numbers
    assert record["options"] == {"method": "proposed", "shape": "linear", "delta": ["flexion"], "solver": "lm",
                                 "frames": None, "lowpass_hz": None}  # the command line's trial options, none here


def test_sample_angles_are_byte_identical_for_the_same_seed(sampled):
    a, b, c = ((sampled / name / "angles.csv").read_bytes() for name in "abc")
    assert a == b
    assert a != c  # the seed is used: another seed draws other chains


def test_sample_diagnostics_are_identical_for_the_same_seed(sampled):
    a, b = ((sampled / name / "diagnostics.json").read_bytes() for name in "ab")
    assert a == b


def test_posterior_netcdf_values_are_equal_for_the_same_seed(sampled):
    a, b, c = (load_posterior(sampled / name).datatree for name in "abc")
    groups = ("posterior", "log_likelihood", "sample_stats", "observed_data", "constant_data")
    for group in groups:
        assert group in a.children
        assert set(a[group].data_vars) == set(b[group].data_vars)
        for var in a[group].data_vars:
            np.testing.assert_array_equal(a[group][var].values, b[group][var].values, err_msg=f"{group}/{var}")
            assert a[group][var].dims == b[group][var].dims
        for coord in a[group].coords:
            np.testing.assert_array_equal(a[group][coord].values, b[group][coord].values)
    assert a.attrs == b.attrs
    assert not np.array_equal(a["posterior"]["flexion"].values, c["posterior"]["flexion"].values)


def test_sample_outputs_record_versions_seed_and_input_hashes(subject, sampled):
    inputs = {"trial": "short.trc", "model": "model.toml", "calibration:extended": "static_extended.trc",
              "calibration:flexed": "static_flexed.trc"}
    diagnostics = json.loads((sampled / "a" / "diagnostics.json").read_text())
    record = diagnostics["provenance"]
    _check_provenance(record, subject, inputs, seed=11)
    assert {"method", "shape", "delta", "solver", "tau", "likelihood", "nu", "ci"} <= set(record["options"])
    assert diagnostics["settings"]["seed"] == 11
    netcdf = json.loads(load_posterior(sampled / "a").datatree.attrs["probskin_provenance"])
    assert netcdf == record


# --------------------------------------------------------------------------- atomic writes
def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_a_failing_writer_leaves_no_file_and_keeps_the_old_one(tmp_path):
    from probskin.storage.atomic import atomic_path, write_text

    with pytest.raises(RuntimeError, match="disk full"):
        with atomic_path(tmp_path / "new.txt") as tmp:
            tmp.write_text("half of it")
            raise RuntimeError("disk full")
    assert not (tmp_path / "new.txt").exists() and _leftovers(tmp_path) == []
    write_text(tmp_path / "old.txt", "complete\n")
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "old.txt") as tmp:
            tmp.write_text("half")
            raise RuntimeError("disk full")
    assert (tmp_path / "old.txt").read_text() == "complete\n" and _leftovers(tmp_path) == []


def test_a_trc_writer_failing_midway_keeps_the_previous_file(subject, tmp_path, monkeypatch):
    import pathlib

    path = tmp_path / "trial.trc"
    trial = read_trc(subject / "short.trc")
    write_trc(path, trial)
    before = path.read_bytes()
    real = pathlib.Path.write_text

    def full_disk(self, text, *args, **kwargs):
        real(self, text[: len(text) // 2], *args, **kwargs)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pathlib.Path, "write_text", full_disk)
    moved = MarkerTrial.from_arrays(trial.labels, trial.positions_m + 1.0, trial.rate_hz)
    with pytest.raises(ValueError, match=f"Expected to write {path}, got an error: No space left"):
        write_trc(path, moved)
    monkeypatch.undo()
    assert path.read_bytes() == before and _leftovers(tmp_path) == []


def test_a_posterior_whose_netcdf_fails_leaves_no_posterior_file(subject, tmp_path):
    from dataclasses import replace

    from probskin.calibration import calibrate, read_trial
    from probskin.config.model import load_model
    from probskin.inference import SamplerSettings, sample

    model = load_model(subject / "model.toml")
    trial = read_trial(subject / "short.trc", model)
    trial = MarkerTrial.from_arrays(trial.labels, trial.positions_m[:3], trial.rate_hz, source="three.trc")
    result = sample(trial, list(calibrate(model, ["extended"]).values()), SamplerSettings(seed=0))

    class HalfWritten:
        """A datatree whose netCDF writer dies after writing part of the file."""

        children = {}
        attrs = {}

        def copy(self):
            return self

        def to_netcdf(self, path=None, **kwargs):
            if path is not None:
                with open(path, "wb") as fh:
                    fh.write(b"\x89HDF\r\n\x1a\n partial")
            raise OSError(5, "Input/output error")

    with pytest.raises(ValueError, match=f"Expected to write {tmp_path / 'posterior.nc'}, got an error: Input/output"):
        replace(result, datatree=HalfWritten()).save(tmp_path)
    # the netCDF file is made in memory before any file is written: nothing is left at all
    assert not (tmp_path / "posterior.nc").exists() and not (tmp_path / "angles.csv").exists()
    assert _leftovers(tmp_path) == []


def test_csv_text_with_commas_and_quotes_reads_back(tmp_path):
    import csv

    import numpy as np

    from probskin.storage.tables import write_csv

    path = tmp_path / "t.csv"
    write_csv(path, {"name": np.array(["a, b", 'say "hi"', "plain"]), "value": np.array([1.5, np.nan, 2.0])})
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows == [["name", "value"], ["a, b", "1.500000"], ['say "hi"', ""], ["plain", "2.000000"]]
