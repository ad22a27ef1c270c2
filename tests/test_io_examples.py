"""probskin.datasets.examples: the registry of public recordings, and fetching them checked.

No test downloads from the internet: the real recordings are copied from the shared data
folder (or the fetch cache; skipped without either), and downloads are ``file://`` URLs of
a toy example, or a proxy that refuses every connection.
"""

import hashlib
import json
import re
import sys
from pathlib import Path

import pytest
from _paths import EXAMPLE_OF, real_path

from probskin.datasets import examples as ex
from probskin.datasets.examples import (EXAMPLES, Example, ExampleFile, cache_folder, check_example, fetch_example,
                                        find_example, get_example)

#: The shared data's folder of each example.
FOLDER_OF = {name: folder for folder, name in EXAMPLE_OF.items()}
#: A proxy that refuses every connection: a download fails at once, online or not.
NO_NETWORK = "http://127.0.0.1:9"


def _shared(name: str) -> Path:
    folder = real_path(FOLDER_OF[name])
    if not all((folder / f.name).is_file() for f in EXAMPLES[name].files):
        pytest.skip(f"{name}'s files are neither in the shared data nor in the fetch cache")
    return folder


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """A two-file example ``toy`` whose URLs are ``file://`` URLs in ``tmp_path/remote``."""
    remote = tmp_path / "remote"
    remote.mkdir()
    contents = {"a.trc": b"first file\n" * 100, "b.mot": b"second\n" * 50}
    files = []
    for name, data in contents.items():
        (remote / name).write_bytes(data)
        files.append(ExampleFile(name, (remote / name).as_uri(), _sha(data), len(data)))
    example = Example("toy", "a toy", tuple(files), "nowhere", "CC0-1.0", "nobody")
    monkeypatch.setattr(ex, "EXAMPLES", {"toy": example, **EXAMPLES})
    monkeypatch.setenv("PROBSKIN_DATA", str(tmp_path / "cache"))
    return example


# --- the registry --------------------------------------------------------------------------


def test_the_registry_names_the_examples_files_with_pinned_urls():
    from urllib.parse import quote

    assert set(EXAMPLES) == {"gait2354", "walking2", "pig", "btk-pig", "btk-plates", "qualisys-cgm2", "rajagopal",
                             "hamner", "bone_truth"} == set(FOLDER_OF)
    assert [f.name for f in EXAMPLES["gait2354"].files] == [
        "subject01_static.trc", "subject01_walk1.trc", "subject01_walk1_ik.mot"]
    assert [f.name for f in EXAMPLES["walking2"].files] == ["walking2.c3d"]
    repositories = ("opensim-org/opensim-(models|core)|cadop/pyCGM|Biomechanical-ToolKit/BTKData|"
                    "qualisys/cgm2-web-report-uploader|STAOpenData/Data")
    pinned = re.compile(rf"https://raw\.githubusercontent\.com/({repositories})/[0-9a-f]{{40}}/\S+")
    for example in EXAMPLES.values():
        assert example.licence in ("CC-BY-3.0", "Apache-2.0", "MIT", "BSD-3-Clause", "NOASSERTION") and example.citation
        assert "Seth" in example.citation or "opensim" not in example.source
        assert example.size == sum(f.size for f in example.files)
        for file in example.files:
            renamed = file.name == "README_STAOpenData.md"  # the STA data set's README.md, named apart from ours
            assert pinned.fullmatch(file.url) and file.url.endswith("/" + ("README.md" if renamed else quote(file.name)))
            assert re.fullmatch(r"[0-9a-f]{64}", file.sha256) and file.size > 0
    # the commits the shared data's README gives
    assert all("/20a888b9655e73fb84963d6e03eee3752cf6074b/" in f.url for f in EXAMPLES["gait2354"].files)
    assert "/0435b081dc383498e217f92ca63bb97616145c14/" in EXAMPLES["walking2"].files[0].url


def test_the_bone_truth_example_holds_the_usable_development_samples_and_never_ntu():
    names = [f.name for f in EXAMPLES["bone_truth"].files]
    assert not any("NTU" in name.upper() for name in names)  # the blind test's lab
    labs = {name.split("_")[1] for name in names if name.startswith("dataSample_")}
    assert labs == {"CSUOHIO", "FOROIT", "OTTAWA", "UNIBO"} and len(names) == 9
    assert "FOROIT_hipFunct" not in " ".join(names)  # thigh markers only: no knee
    assert all("/33dd5a4e6c0fe9ff0a0a5c32063f2cb518a3ba84/documents_and_data/" in f.url
               for f in EXAMPLES["bone_truth"].files if f.name.endswith(".xml"))


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_the_registrys_sizes_and_hashes_are_those_of_the_shared_copies(name):
    folder = _shared(name)
    assert check_example(name, folder) == folder
    for file in EXAMPLES[name].files:
        assert (folder / file.name).stat().st_size == file.size


def test_an_unknown_example_gets_a_did_you_mean():
    with pytest.raises(ValueError, match=rf"^Expected an example name \({re.escape(', '.join(EXAMPLES))}\), got 'gait'; "
                                         r"did you mean 'gait2354'\?$"):
        get_example("gait")
    with pytest.raises(ValueError, match="got 'zzz'; 'probskin fetch-example --list' lists them"):
        fetch_example("zzz")


def test_the_cache_folder_is_probskin_data_else_the_platform_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("PROBSKIN_DATA", str(tmp_path / "mine"))
    assert cache_folder() == tmp_path / "mine"
    monkeypatch.delenv("PROBSKIN_DATA")
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_folder() == tmp_path / "xdg" / "probskin" / "examples"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_folder() == Path.home() / ".cache" / "probskin" / "examples"


# --- fetching the real recordings from a local folder -----------------------------------------


def test_fetch_from_the_shared_folder_copies_checks_and_then_keeps(tmp_path, capsys):
    source = _shared("gait2354")
    dest = tmp_path / "data" / "gait2354"
    fetched = fetch_example("gait2354", dest=dest, source=source)
    names = [f.name for f in EXAMPLES["gait2354"].files]
    assert fetched.folder == dest and fetched.written == tuple(dest / n for n in names) and fetched.present == ()
    for name in names:
        assert (dest / name).read_bytes() == (source / name).read_bytes()
    manifest = json.loads((dest / ".probskin-manifest.json").read_text())["files"]
    assert manifest == {f.name: f.sha256 for f in EXAMPLES["gait2354"].files}
    assert sorted(p.name for p in dest.iterdir()) == sorted([*names, ".probskin-manifest.json"])
    again = fetch_example("gait2354", dest=dest, source=tmp_path)  # holds none: not read
    assert again.written == () and again.present == tuple(dest / n for n in names)


def test_a_corrupted_local_copy_is_refused_naming_it_and_both_hashes_and_nothing_is_left(tmp_path):
    source = _shared("gait2354")
    copy = tmp_path / "copy"
    copy.mkdir()
    for file in EXAMPLES["gait2354"].files:
        (copy / file.name).write_bytes((source / file.name).read_bytes())
    walk = copy / "subject01_walk1.trc"
    data = bytearray(walk.read_bytes())
    data[len(data) // 2] ^= 0x01  # one bit of one byte: same size, another hash
    walk.write_bytes(bytes(data))
    expected = EXAMPLES["gait2354"].files[1]
    dest = tmp_path / "cache" / "gait2354"
    with pytest.raises(ValueError) as info:
        fetch_example("gait2354", dest=dest, source=copy)
    message = str(info.value)
    assert message.startswith(f"Expected {walk} to be gait2354's subject01_walk1.trc of 209181 bytes with SHA-256 "
                              f"{expected.sha256}, got 209181 bytes with SHA-256 {_sha(bytes(data))}; ")
    assert message.endswith(f"replace it with the file from {expected.url}, or fetch without `source`.")
    assert not (tmp_path / "cache").exists()  # not even the first file, checked and good


# --- downloads (file:// URLs) and their failures ------------------------------------------------


def test_a_download_goes_into_the_cache_checked(toy, tmp_path):
    fetched = fetch_example("toy")
    folder = tmp_path / "cache" / "toy"
    assert fetched.folder == folder and fetched.written == (folder / "a.trc", folder / "b.mot")
    assert (folder / "a.trc").read_bytes() == (tmp_path / "remote" / "a.trc").read_bytes()
    assert check_example("toy", folder) == folder
    assert fetch_example("toy").written == ()


def test_a_changed_download_is_refused_and_nothing_is_left(toy, tmp_path):
    (tmp_path / "remote" / "b.mot").write_bytes(b"second\n" * 49 + b"Second\n")
    with pytest.raises(ValueError, match=rf"^Expected the download from file://\S+/b\.mot to be toy's b\.mot of 350 "
                                         rf"bytes with SHA-256 {toy.files[1].sha256}, got 350 bytes with SHA-256 "
                                         r"[0-9a-f]{64}; the file at that address has changed"):
        fetch_example("toy")
    (tmp_path / "remote" / "b.mot").write_bytes(b"second\n" * 51)
    with pytest.raises(ValueError, match=r"toy's b\.mot of 350 bytes \(SHA-256 [0-9a-f]{64}\), got more bytes"):
        fetch_example("toy")
    assert not (tmp_path / "cache").exists()


def test_a_failed_download_says_which_url_and_what_to_do_in_one_sentence(toy, tmp_path, monkeypatch):
    (tmp_path / "remote" / "b.mot").unlink()
    with pytest.raises(ValueError) as info:
        fetch_example("toy")
    message = str(info.value)
    assert message.startswith(f"Expected to download toy's b.mot from {toy.files[1].url}, got an error: ")
    assert message.endswith("; check the network connection, or get the files another way and fetch again with "
                            "`source` set to the folder that holds them (from a shell: probskin fetch-example toy "
                            "--from DIR).")
    assert message.count(". ") == 0 and "\n" not in message
    # a network that refuses: the real URLs, through a proxy that refuses every connection
    monkeypatch.setenv("https_proxy", NO_NETWORK)
    monkeypatch.delenv("no_proxy", raising=False)
    with pytest.raises(ValueError, match=r"^Expected to download walking2's walking2\.c3d from https://raw\.github"
                                         r"usercontent\.com/\S+, got an error: Connection refused; check the network"):
        fetch_example("walking2", timeout_s=5)
    assert not (tmp_path / "cache").exists()


def test_a_local_source_must_hold_the_files(toy, tmp_path):
    with pytest.raises(ValueError, match=r"^Expected toy's a\.trc in \S+empty, got no such file; copy it there "
                                         r"\(from file://\S+\), or fetch without `source`\.$"):
        (tmp_path / "empty").mkdir()
        fetch_example("toy", source=tmp_path / "empty")
    with pytest.raises(ValueError, match=r"^Expected a folder holding toy's files to copy, got \S+nothing, which is "
                                         r"not a folder; give the folder that holds a\.trc, b\.mot\.$"):
        fetch_example("toy", source=tmp_path / "nothing")
    assert not (tmp_path / "cache").exists()


def test_a_file_in_the_way_is_replaced_only_if_probskin_wrote_it(toy, tmp_path, monkeypatch):
    dest = tmp_path / "mine"
    dest.mkdir()
    (dest / "a.trc").write_bytes(b"my own a.trc")
    with pytest.raises(ValueError, match=r"got \S+mine/a\.trc, which probskin did not write .*; move or rename it"):
        fetch_example("toy", dest=dest)
    assert (dest / "a.trc").read_bytes() == b"my own a.trc" and not (dest / "b.mot").exists()
    # an older version that probskin fetched (a registry pinned to another commit) is replaced
    old = Example("toy", "older", (ExampleFile("a.trc", (tmp_path / "old").as_uri(), _sha(b"old"), 3),), "", "", "")
    (tmp_path / "old").write_bytes(b"old")
    (dest / "a.trc").unlink()
    monkeypatch.setitem(ex.EXAMPLES, "toy", old)
    fetch_example("toy", dest=dest)
    monkeypatch.setitem(ex.EXAMPLES, "toy", toy)
    assert fetch_example("toy", dest=dest).written == (dest / "a.trc", dest / "b.mot")
    assert check_example("toy", dest) == dest


# --- finding an example's folder --------------------------------------------------------------


def test_find_example_takes_the_first_folder_that_holds_it_else_fetches(toy, tmp_path):
    partial, complete = tmp_path / "partial", tmp_path / "complete"
    partial.mkdir()
    (partial / "a.trc").write_bytes((tmp_path / "remote" / "a.trc").read_bytes())
    fetch_example("toy", dest=complete, source=tmp_path / "remote")
    assert find_example("toy", (tmp_path / "absent", partial, complete)) == complete
    assert not (tmp_path / "cache").exists()
    # none holds it: fetched into the cache
    assert find_example("toy", (partial,)) == tmp_path / "cache" / "toy"
    # a folder the user named is checked, and nothing else is tried
    with pytest.raises(ValueError, match=r"^Expected toy's b\.mot in \S+partial, got no such file; run 'probskin "
                                         r"fetch-example toy', or name the folder that holds it\.$"):
        find_example("toy", (complete,), folder=partial)
    (partial / "b.mot").write_bytes(b"other")
    with pytest.raises(ValueError, match=r"^Expected \S+partial/b\.mot to be toy's b\.mot \(SHA-256 [0-9a-f]{64}\), "
                                         r"got a file with SHA-256 [0-9a-f]{64}; replace it with the file from "):
        check_example("toy", partial)
