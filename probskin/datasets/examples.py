"""The public recordings the examples use: where each file comes from, and fetching it.

probskin's repository does not hold these recordings (they are other projects' data, under
their own licences). Each example names its files with a source URL pinned to one commit of
the repository that publishes them, their size and their SHA-256; :func:`fetch_example`
downloads them (or copies them from a local folder, for a machine without internet) into a
cache folder, checks both, and writes atomically. ``probskin fetch-example NAME`` is the
command line's way to the same.

The standard library does the work (``urllib.request``, ``hashlib``): pooch, the field's
usual tool for this, would be a new dependency for four files.
"""

from __future__ import annotations

import difflib
import hashlib
import http.client
import os
import urllib.error
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Iterator, Mapping

from probskin import cache
from probskin.errors import InputError
from probskin.provenance import file_sha256
from probskin.storage.atomic import atomic_folder, check_links
from probskin.storage.outputs import prepare_out

#: Environment variable naming the folder that fetched examples go into (one subfolder each).
DATA_ENV = "PROBSKIN_DATA"
#: Bytes read at a time.
_CHUNK = 1 << 16
#: Seconds a download may wait for the server before it fails.
TIMEOUT_S = 60.0

_MODELS = "https://raw.githubusercontent.com/opensim-org/opensim-models/20a888b9655e73fb84963d6e03eee3752cf6074b"
_CORE = "https://raw.githubusercontent.com/opensim-org/opensim-core/0435b081dc383498e217f92ca63bb97616145c14"
_PYCGM = "https://raw.githubusercontent.com/cadop/pyCGM/1750a62ccda8c60171ebe3d45f929c96e00a8300"
_BTK = "https://raw.githubusercontent.com/Biomechanical-ToolKit/BTKData/6aee093370ded0b6d649b36f75664c0e7a78d0a2"
_QTM = "https://raw.githubusercontent.com/qualisys/cgm2-web-report-uploader/69482a66db5dbfe0cdce92fd07de5f72a4ff0c62"
#: The ISB STA open data at its last commit (2017-03-07); only the development samples of labs
#: whose bone poses give a knee (the NTU samples are kept for a blind test and never listed here).
_STA_COMMIT = "33dd5a4e6c0fe9ff0a0a5c32063f2cb518a3ba84"
_STA = f"https://raw.githubusercontent.com/STAOpenData/Data/{_STA_COMMIT}"
_STA_XML = f"{_STA}/documents_and_data/dataSample/XMLdata"


@dataclass(frozen=True)
class ExampleFile:
    """One file of an example.

    Attributes
    ----------
    name : str
        Its file name in the example's folder.
    url : str
        Where it is downloaded from, pinned to a commit (``file://`` URLs work too).
    sha256 : str
        SHA-256 of its bytes, hex.
    size : int
        Its size, bytes.
    """

    name: str
    url: str
    sha256: str
    size: int


@dataclass(frozen=True)
class Example:
    """A public recording that probskin's examples use.

    Attributes
    ----------
    name : str
        What ``probskin fetch-example NAME`` calls it.
    description : str
        One line: what the recording is.
    files : tuple of ExampleFile
    source : str
        The repository, folder and commit the files come from.
    licence : str
        Their licence, an SPDX identifier (``NOASSERTION`` where the data set states none).
    citation : str
        What to cite when using them.
    """

    name: str
    description: str
    files: tuple[ExampleFile, ...]
    source: str
    licence: str
    citation: str

    @property
    def size(self) -> int:
        """All its files' bytes."""
        return sum(f.size for f in self.files)


_OPENSIM = ("Delp SL, Anderson FC, Arnold AS, et al. (2007) OpenSim: open-source software to create and analyze "
            "dynamic simulations of movement. IEEE Trans Biomed Eng 54:1940-1950. Seth A, Hicks JL, Uchida TK, "
            "et al. (2018) OpenSim: simulating musculoskeletal dynamics and neuromuscular control to study human "
            "and animal movement. PLoS Comput Biol 14:e1006223.")

_CEREATTI = ("Cereatti A, Bonci T, Akbarshahi M, Aminian K, Barré A, Begon M, Benoit DL, Charbonnier C, "
             "Dal Maso F, Fantozzi S, Lin C-C, Lu T-W, Pandy MG, Stagni R, van den Bogert AJ, Camomilla V (2017). "
             "Standardization proposal of soft tissue artefact description for data sharing in human motion "
             "measurements. J Biomech 62:5-13. doi:10.1016/j.jbiomech.2017.02.004")


def _sta_sample(name: str, sha256: str, size: int) -> ExampleFile:
    """One development sample of the ISB STA open data (XML)."""
    return ExampleFile(f"dataSample_{name}.xml", f"{_STA_XML}/dataSample_{name}.xml", sha256, size)


#: The examples, by name.
EXAMPLES: Mapping[str, Example] = MappingProxyType({e.name: e for e in (
    Example(
        name="gait2354",
        description="OpenSim's Gait2354 subject01: a standing static and a walk (TRC, 60 Hz), and OpenSim's "
                    "inverse kinematics of the walk",
        files=(
            ExampleFile("subject01_static.trc", f"{_MODELS}/Pipelines/Gait2354_Simbody/subject01_static.trc",
                        "8e55e20f0f468df98429c895a094135316adba3e9b475a75096a91da18c5bdf7", 495_520),
            ExampleFile("subject01_walk1.trc", f"{_MODELS}/Pipelines/Gait2354_Simbody/subject01_walk1.trc",
                        "b7ff1d0fee39a6b035f898b38c55d4f58ac3c941be5f83c3b4849e9bc5f9aad4", 209_181),
            # the reference output OpenSim ships (OutputReference/), not the pipeline's own input copy
            ExampleFile("subject01_walk1_ik.mot",
                        f"{_MODELS}/Pipelines/Gait2354_Simbody/OutputReference/subject01_walk1_ik.mot",
                        "00eeb2e669b9a05410cd242cdd96341d0f3032ded55943e0f73235e269c4cddc", 30_253),
        ),
        source="opensim-org/opensim-models, Pipelines/Gait2354_Simbody/ at commit "
               "20a888b9655e73fb84963d6e03eee3752cf6074b",
        licence="CC-BY-3.0",
        citation="The Gait2354 model: Delp et al. (1990), Anderson & Pandy (1999, 2001). " + _OPENSIM,
    ),
    Example(
        name="walking2",
        description="Treadmill walking in C3D (250 Hz, 1249 frames, 44 points, with gaps), from OpenSim's tests",
        files=(
            ExampleFile("walking2.c3d", f"{_CORE}/OpenSim/Tests/shared/walking2.c3d",
                        "8a901aef848b2a119983c30a14990b410048a1f1d62f274b468f096183029c7b", 1_365_568),
        ),
        source="opensim-org/opensim-core, OpenSim/Tests/shared/ at commit 0435b081dc383498e217f92ca63bb97616145c14",
        licence="Apache-2.0",
        citation=_OPENSIM,
    ),
    # the statics of the lab guide (docs/lab-guide.md): one per marker set, with a trial of the same session
    Example(
        name="pig",
        description="A Vicon Plug-in Gait static and walk (C3D, 120 Hz) with knee and ankle widths and Vicon's "
                    "own knee angles, from pyCGM's test files",
        files=(
            ExampleFile("Static_trial.c3d", f"{_PYCGM}/SampleData/Test_Files/Static_trial.c3d",
                        "37ee1f4f6ab25042c8465a518a037e691648f30bf7f6b67c3f44358738a8aca9", 2_703_752),
            ExampleFile("Movement_trial.c3d", f"{_PYCGM}/SampleData/Test_Files/Movement_trial.c3d",
                        "c041153004ad4f92dfd86d92d5ce505194f5121e690af7b03267aa83fbb1bd0e", 2_087_660),
        ),
        source="cadop/pyCGM, SampleData/Test_Files/ at commit 1750a62ccda8c60171ebe3d45f929c96e00a8300",
        licence="MIT",
        citation="pyCGM: Schwartz M, Dixon PC (2018) The effect of subject measurement error on joint kinematics in "
                 "the conventional gait model: insights from the open-source pyCGM tool using high performance "
                 "computing methods. PLoS One 13:e0189984.",
    ),
    Example(
        name="btk-pig",
        description="A Vicon Plug-in Gait calibration and walk (C3D, 100 Hz) with widths and Vicon's knee angles, "
                    "from BTK's test data",
        files=(
            ExampleFile("PiG_Calibration-FlatFoot-Full.c3d", f"{_BTK}/Input/C3DSamples/PiG/PiG_Calibration-FlatFoot-Full.c3d",
                        "2cd4907b9b70eb4151f786acdec599821f86338d67fe404c53504026e01579ae", 367_872),
            ExampleFile("PiG_Motion-FlatFoot-Full.c3d", f"{_BTK}/Input/C3DSamples/PiG/PiG_Motion-FlatFoot-Full.c3d",
                        "e0987bf422b3c2d31bfba88670d7ee885f8c21fe97809110ecaadf47e61f5722", 1_468_928),
        ),
        source="Biomechanical-ToolKit/BTKData, Input/C3DSamples/PiG/ at commit 6aee093370ded0b6d649b36f75664c0e7a78d0a2",
        licence="BSD-3-Clause",
        citation="Barre A, Armand S (2014) Biomechanical ToolKit: open-source framework to visualize and process "
                 "biomechanical data. Comput Methods Programs Biomed 114:80-87.",
    ),
    Example(
        name="btk-plates",
        description="Plug-in Gait with 5-marker thigh and shank plates: a static and a walk (C3D, 120 Hz), from "
                    "BTK's test data",
        files=(
            ExampleFile("FunctionalStatic.c3d", f"{_BTK}/Input/C3DSamples/others/FunctionalStatic.c3d",
                        "e7cd488929f0192ac0003f93adce29e4a53febf8e0603d7a11517a832bb840b4", 2_082_992),
            ExampleFile("FunctionalWalk.c3d", f"{_BTK}/Input/C3DSamples/others/FunctionalWalk.c3d",
                        "f8172645543788df936a8b5396a9fc81cd39522731fa9adbb660414b7f94fa94", 1_608_224),
        ),
        source="Biomechanical-ToolKit/BTKData, Input/C3DSamples/others/ at commit "
               "6aee093370ded0b6d649b36f75664c0e7a78d0a2",
        licence="BSD-3-Clause",
        citation="Barre A, Armand S (2014) Biomechanical ToolKit: open-source framework to visualize and process "
                 "biomechanical data. Comput Methods Programs Biomed 114:80-87.",
    ),
    Example(
        name="qualisys-cgm2",
        description="A Qualisys (QTM) CGM 2.3 static with medial markers and a walk (C3D, 100 Hz), from "
                    "Qualisys's report uploader test files",
        files=(
            ExampleFile("Static - CGM2 1.c3d", f"{_QTM}/TestFiles/ClinicalGaitExample/processed/Static%20-%20CGM2%201.c3d",
                        "55c0db73df320fd8dad9f8b46cca8728b25e7fb8afa4282ac4afbe256bd48074", 416_256),
            ExampleFile("Gait - CGM2 1.c3d", f"{_QTM}/TestFiles/ClinicalGaitExample/processed/Gait%20-%20CGM2%201.c3d",
                        "bd0d9a7007f05d52ab2d56d5f7c32626acbb1dac8fc5382bef4782ac5b3d0f9e", 918_144),
        ),
        source="qualisys/cgm2-web-report-uploader, TestFiles/ClinicalGaitExample/processed/ at commit "
               "69482a66db5dbfe0cdce92fd07de5f72a4ff0c62",
        licence="MIT",
        citation="Leboeuf F, Baker R, Barré A, et al. (2019) The conventional gait model, an open-source "
                 "implementation that reproduces the past but prepares for the future. Gait Posture 69:235-241.",
    ),
    Example(
        name="rajagopal",
        description="OpenSim's Rajagopal walking subject: a standing static and a walk (TRC, 100 Hz)",
        files=(
            ExampleFile("static_walk_1.trc", f"{_MODELS}/Pipelines/Rajagopal/ExpData/static_walk_1.trc",
                        "8ff9c30d14e6d9da82bcf0d4a23f1dd283603ae1093d4aad1badf521df1b9ffe", 463_877),
            ExampleFile("motion_capture_walk.trc", f"{_MODELS}/Pipelines/Rajagopal/ExpData/motion_capture_walk.trc",
                        "fb2757ff812c6cc18d942aba7e9f9acfb3d921fd2d4ccafd5fdf47bb90aaa50e", 251_940),
        ),
        source="opensim-org/opensim-models, Pipelines/Rajagopal/ExpData/ at commit "
               "20a888b9655e73fb84963d6e03eee3752cf6074b",
        licence="CC-BY-3.0",
        citation="Rajagopal A, Dembia CL, DeMers MS, et al. (2016) Full-body musculoskeletal model for muscle-driven "
                 "simulation of human gait. IEEE Trans Biomed Eng 63:2068-2079. " + _OPENSIM,
    ),
    Example(
        name="hamner",
        description="OpenSim's Hamner running subject: a standing static and a run (TRC, 60 Hz)",
        files=(
            ExampleFile("subject02_static.trc", f"{_MODELS}/Pipelines/Hamner/subject02_static.trc",
                        "b9af12af270805cd8bd2714f1d98053b1773279caf428ff994b29f3b4d59ef45", 494_781),
            ExampleFile("subject02_running.trc", f"{_MODELS}/Pipelines/Hamner/subject02_running.trc",
                        "672ec3f37f2e95a0a66ccf9364e34ab1ff65b0c2b01328bb5d43f131d3f606e1", 841_418),
        ),
        source="opensim-org/opensim-models, Pipelines/Hamner/ at commit 20a888b9655e73fb84963d6e03eee3752cf6074b",
        licence="CC-BY-3.0",
        citation="Hamner SR, Seth A, Delp SL (2010) Muscle contributions to propulsion and support during running. "
                 "J Biomech 43:2709-2716. " + _OPENSIM,
    ),
    Example(
        name="bone_truth",
        description="Skin markers with the bone's true pose (pins, fluoroscopy): the ISB STA open data's "
                    "development samples of four labs, eight knee trials (XML)",
        files=(
            _sta_sample("CSUOHIO_running", "fed54d17780019f546b65e3af20bb49f51b8c45a693ebf84088ee3f715713643",
                        117_923),
            _sta_sample("FOROIT_hipKneeFlex", "aa0c06fec0dfa5e7461a1eb31a88e4ba306d24e2f64c2c24a16040ec550ec99e",
                        1_969_693),
            _sta_sample("OTTAWA_cutting", "49051784c8571662bba3a2dadb4f60ebedbe048c91236675f33cf10fabf1c7e9", 58_468),
            _sta_sample("OTTAWA_hopping", "4431dbd5a53ef39be35bda09daea62b7da480004c3d890c4b2fc4f14314c7897", 321_080),
            _sta_sample("OTTAWA_walking", "d1e90516b6c5085d5d22f80cc285f3d1ccfe5881949c44ad24dee629401fcb82", 104_424),
            _sta_sample("UNIBO_kneeAgainstGravity", "56ea304abc900643de27c75abc4ae41ad28159186ac7de3ffefadd4ab76ce19b",
                        33_652),
            _sta_sample("UNIBO_sit2stand", "06d02b2e3cc0c9004cb365c8a3c73bbcda2b73c7c50567ae5accda02ad8a83ab", 39_306),
            _sta_sample("UNIBO_stepUp", "b26416e8255535e03874358d5830014711ed0fabf35482925c8a5a1f021b8cfb", 29_837),
            # the data set's README, which asks that the reference study be acknowledged
            ExampleFile("README_STAOpenData.md", f"{_STA}/README.md",
                        "730939c777cfbc907ee1b83ee44b7cac218d4f038a187568e80835e90352b86c", 992),
        ),
        source=f"STAOpenData/Data, documents_and_data/dataSample/XMLdata/ at commit {_STA_COMMIT}",
        licence="NOASSERTION",  # the data set gives none; its README asks that the reference study be cited
        citation=_CEREATTI,
    ),
)})


@dataclass(frozen=True)
class FetchResult:
    """What :func:`fetch_example` did.

    Attributes
    ----------
    example : Example
        The example fetched, with its pinned files and its source.
    folder : Path
        The folder holding every file of the example, each checked.
    written : tuple of Path
        The files it wrote (downloaded or copied).
    present : tuple of Path
        The files that were there already, with the right hash (left as they were).
    """

    example: Example
    folder: Path
    written: tuple[Path, ...]
    present: tuple[Path, ...]


def get_example(name: str) -> Example:
    """The example called ``name`` (:data:`EXAMPLES`).

    Raises
    ------
    InputError
        If there is none; the message lists the examples and the closest name.
    """
    try:
        return EXAMPLES[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), list(EXAMPLES), n=1)
        hint = f"did you mean {close[0]!r}?" if close else "'probskin fetch-example --list' lists them."
        raise InputError(f"Expected an example name ({', '.join(EXAMPLES)}), got {name!r}; {hint}") from None


def cache_folder() -> Path:
    """The folder fetched examples go into, one subfolder per example.

    ``$PROBSKIN_DATA`` if it is set, else ``probskin/examples`` in the platform's cache folder
    (:func:`probskin.cache.folder`): ``$XDG_CACHE_HOME`` or ``~/.cache`` on Linux,
    ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows.
    """
    return cache.folder("examples", DATA_ENV)


def check_example(name: str, folder: str | os.PathLike) -> Path:
    """Check that ``folder`` holds every file of the example, each with its pinned SHA-256.

    Parameters
    ----------
    name : str
        The example (:data:`EXAMPLES`).
    folder : path-like
        Where its files should be, by their names.

    Returns
    -------
    Path
        ``folder``.

    Raises
    ------
    InputError
        Naming the first file that is missing or differs (with both hashes).
    """
    example, folder = get_example(name), Path(folder)
    for file in example.files:
        path = folder / file.name
        if not path.is_file():
            raise InputError(f"Expected {example.name}'s {file.name} in {folder}, got no such file; "
                             f"run 'probskin fetch-example {example.name}', or name the folder that holds it.")
        digest = file_sha256(path)
        if digest != file.sha256:
            raise InputError(f"Expected {path} to be {example.name}'s {file.name} (SHA-256 {file.sha256}), "
                             f"got a file with SHA-256 {digest}; replace it with the file from {file.url}.")
    return folder


def find_example(name: str, folders=(), *, folder: str | os.PathLike | None = None) -> Path:
    """The folder holding the example's files: ``folder`` if given, else the first of ``folders``
    that holds each of them with its pinned hash (:func:`check_example`), else the cache folder,
    fetched into if need be (:func:`fetch_example`).

    Parameters
    ----------
    name : str
    folders : iterable of path-like
        Where to look before the cache, e.g. a lab's copy; one that lacks a file, or holds
        one that differs, is passed over.
    folder : path-like, optional
        The folder a user named: it must hold them (checked; nothing else is tried).

    Returns
    -------
    Path
        The folder that holds every file of the example, each with its pinned SHA-256.

    Raises
    ------
    InputError
        As :func:`check_example` for ``folder``; else as :func:`fetch_example`, if none of
        ``folders`` holds them and they cannot be fetched.
    """
    if folder is not None:
        return check_example(name, folder)
    get_example(name)
    for candidate in folders:
        try:
            return check_example(name, candidate)
        except ValueError:
            continue
    return fetch_example(name).folder


def _local_chunks(path: Path) -> Iterator[bytes]:
    try:
        with open(path, "rb") as fh:
            while chunk := fh.read(_CHUNK):
                yield chunk
    except OSError as err:
        raise InputError(f"Expected to read {path}, got an error: {err.strerror or err}; check the file "
                         "and its permissions.") from None


def _url_chunks(example: Example, file: ExampleFile, timeout_s: float) -> Iterator[bytes]:
    # a new opener each time: it reads the proxy settings of the environment as they are now
    try:
        with urllib.request.build_opener().open(file.url, timeout=timeout_s) as response:
            while chunk := response.read(_CHUNK):
                yield chunk
    except (OSError, http.client.HTTPException, ValueError) as err:
        if isinstance(err, urllib.error.HTTPError):  # the server answered: "HTTP Error 404: Not Found"
            reason = str(err)
        else:
            reason = getattr(err, "reason", None) or err  # URLError wraps the socket's error
            reason = getattr(reason, "strerror", None) or str(reason) or type(reason).__name__
        raise InputError(
            f"Expected to download {example.name}'s {file.name} from {file.url}, got an error: "
            f"{str(reason).rstrip('.')}; check the network connection, or get the files another way and fetch "
            f"again with `source` set to the folder that holds them (from a shell: probskin fetch-example "
            f"{example.name} --from DIR)."
        ) from None


def _transfer(example: Example, file: ExampleFile, chunks: Iterator[bytes], target: Path, origin: str,
              advice: str) -> None:
    """Write ``chunks`` to ``target``, then check their size and SHA-256 against ``file``'s."""
    h, n_bytes = hashlib.sha256(), 0
    with open(target, "wb") as out:
        for chunk in chunks:
            n_bytes += len(chunk)
            if n_bytes > file.size:
                chunks.close()
                raise InputError(f"Expected {origin} to be {example.name}'s {file.name} of {file.size} bytes "
                                 f"(SHA-256 {file.sha256}), got more bytes than that; {advice}")
            h.update(chunk)
            out.write(chunk)
    digest = h.hexdigest()
    if n_bytes != file.size or digest != file.sha256:
        raise InputError(f"Expected {origin} to be {example.name}'s {file.name} of {file.size} bytes with SHA-256 "
                         f"{file.sha256}, got {n_bytes} bytes with SHA-256 {digest}; {advice}")


def fetch_example(name: str, dest: str | os.PathLike | None = None, source: str | os.PathLike | None = None,
                  *, timeout_s: float = TIMEOUT_S) -> FetchResult:
    """Download an example's recordings (or copy them from a local folder), checked against
    their pinned sizes and SHA-256s.

    Files already in ``dest`` with the right hash are kept as they are; the others are
    written all at once or not at all: each goes into a staging folder, is checked there, and
    only when every one has passed are they moved into ``dest`` (so a wrong hash or a failed
    download leaves nothing behind, not even ``dest`` if this call made it). A file of the
    example's name that differs is replaced only if probskin wrote it there (an older
    version); otherwise the call refuses, naming it. ``dest`` records what probskin wrote in
    its manifest (``.probskin-manifest.json``, as every output folder).

    Parameters
    ----------
    name : str
        The example (:data:`EXAMPLES`; ``probskin fetch-example --list`` lists them).
    dest : path-like, optional
        The folder to put the files in (default: ``<cache_folder()>/<name>``).
    source : path-like, optional
        A local folder holding the files, copied instead of downloaded: a lab's copy, or a
        machine without internet.
    timeout_s : float
        Seconds a download may wait for the server.

    Returns
    -------
    FetchResult

    Raises
    ------
    InputError
        An unknown name (with a did-you-mean); a file missing from ``source``; a file of the
        wrong size or SHA-256 (naming it and both hashes); a download that fails (one sentence
        naming the URL and what to do); a file in ``dest`` that differs and that probskin did
        not write. :class:`probskin.storage.atomic.WriteError` (a ``ValueError``) if ``dest``
        cannot be written.

    Examples
    --------
    >>> fetched = fetch_example("gait2354")  # doctest: +SKIP
    >>> fetched.folder                       # doctest: +SKIP
    PosixPath('/home/me/.cache/probskin/examples/gait2354')
    """
    example = get_example(name)
    folder = Path(dest) if dest is not None else cache_folder() / example.name
    check_links(folder, "`dest`")  # a dangling or looping link, named before anything is read or fetched
    source = None if source is None else Path(source)
    if source is not None and not source.is_dir():
        raise InputError(f"Expected a folder holding {example.name}'s files to copy, got {source}, which is not "
                         f"a folder; give the folder that holds {', '.join(f.name for f in example.files)}.")
    present, missing = [], []
    for file in example.files:
        path = folder / file.name
        if path.is_file() and path.stat().st_size == file.size and file_sha256(path) == file.sha256:
            present.append(path)
        else:
            missing.append(file)
    if source is not None:
        for file in missing:
            if not (source / file.name).is_file():
                raise InputError(f"Expected {example.name}'s {file.name} in {source}, got no such file; copy it "
                                 f"there (from {file.url}), or fetch without `source`.")
    if not missing:
        return FetchResult(example, folder, (), tuple(present))
    prepare_out(folder, tuple(f.name for f in missing), what="`dest`")
    with atomic_folder(folder) as stage:
        for file in missing:
            if source is None:
                chunks, origin = _url_chunks(example, file, timeout_s), f"the download from {file.url}"
                advice = ("the file at that address has changed or the download was corrupted; try again, or get "
                          "the files another way and fetch again with `source` set to their folder.")
            else:
                chunks, origin = _local_chunks(source / file.name), str(source / file.name)
                advice = f"replace it with the file from {file.url}, or fetch without `source`."
            _transfer(example, file, chunks, stage / file.name, origin, advice)
    written = tuple(folder / f.name for f in missing)
    return FetchResult(example, folder, written, tuple(present))
