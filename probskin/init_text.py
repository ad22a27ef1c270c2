"""The commented model file ``probskin init`` writes, and writing it without replacing a user's file.

:func:`model_text` turns a :class:`~probskin.init_model.ModelProposal` into TOML whose every
mapping carries, as a comment, the label it came from and why; guesses are marked ``CHECK``;
what could not be decided, the labels left unmapped and the points the lab's software
computed close the file. The text parses back to the proposal's model (:func:`write_proposal`
checks it). The first line is :data:`INIT_SIGNATURE`: a file without it is the user's, and is
never replaced.
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

from probskin.config.model_virtual import virtual_lines
from probskin.config.tomlfile import toml_key, toml_string
from probskin.init_model import ModelProposal, relative_to

#: The start of the first line of every model file ``probskin init`` writes.
INIT_SIGNATURE = "# probskin init:"
#: Where the comments of a table's lines start.
_COMMENT_COLUMN = 44


def _commented(line: str, comment: str, check: bool = False) -> list[str]:
    """``line`` with ``comment`` after it (wrapped onto comment lines when long)."""
    text = ("CHECK: " if check else "") + comment
    pad = max(_COMMENT_COLUMN - len(line), 2)
    width = max(100 - len(line) - pad - 2, 40)
    parts = textwrap.wrap(text, width) or [""]
    out = [f"{line}{' ' * pad}# {parts[0]}"]
    out += [f"{' ' * (len(line) + pad)}# {part}" for part in parts[1:]]
    return out


def _block(title: str, items, width: int = 98) -> list[str]:
    if not items:
        return []
    wrapped = textwrap.wrap(f"{title} {items}" if isinstance(items, str) else f"{title} {', '.join(items)}.",
                            width - 2)
    return ["", *(f"# {line}" for line in wrapped)]


def model_text(proposal: ModelProposal, out) -> str:
    """The commented model file of ``proposal``, for writing at ``out``.

    Parameters
    ----------
    proposal : ModelProposal
    out : path-like
        The destination: the static is named relative to its folder.

    Returns
    -------
    str
    """
    from probskin import __version__

    model, folder = proposal.model, Path(os.path.abspath(out)).parent
    why = {d.key: d for d in proposal.decisions}
    lines = [f"{INIT_SIGNATURE} a {model.side} knee model from {proposal.static.name}, written by probskin "
             f"{__version__}.",
             f"# Marker set: {proposal.marker_set}. Each line says the label it came from and why; lines marked",
             "# CHECK are guesses to confirm. See the mapping before running anything:",
             f"#   probskin info {Path(out).name} --figure static.png",
             "# Running 'probskin init' again replaces this file (keep your edits under another name).",
             ""]
    lines += _commented(f"side = {toml_string(model.side)}", f"the {model.side} leg's labels"
                        + ("" if not proposal.undecided or "side" not in proposal.undecided[0] else
                           "; the static has no single side: " + proposal.undecided[0]))
    lines += ["", "[landmarks]"]
    for key, label in model.landmarks.items():
        d = why[f"landmarks.{key}"]
        lines += _commented(f"{key} = {toml_string(label)}", d.why, d.check)
    lines += ["", "[segments]"]
    for segment, labels in model.segments.items():
        d = why[f"segments.{segment}"]
        lines += _commented(f"{segment} = [{', '.join(toml_string(x) for x in labels)}]", d.why, d.check)
    lines += ["", "[calibrations]"]
    for name, source in model.calibrations.items():
        file = toml_string(relative_to(source.file, folder))
        value = file if source.frames is None else f"{{ file = {file}, frames = [{source.frames[0]}, {source.frames[1]}] }}"
        lines += _commented(f"{toml_key(name)} = {value}", "the static" if source.frames is None else
                            f"the static's stillest second, frames {source.frames[0]}-{source.frames[1]} (it moves)",
                            source.frames is not None)
    for point in model.virtual.values():
        lines += ["", f"[virtual.{toml_key(point.name)}]"]
        for line in virtual_lines(point):
            comment = ""
            if point.kind == "regression" and line.startswith("side"):
                continue  # the regression follows the model's side
            if point.kind == "chord" and line.startswith(("width_mm", "marker_diameter_mm")):
                sources = dict(part.split(": ", 1) for part in proposal.sources.get(point.name, "").split("; ") if part)
                comment = sources.get(line.split(" ")[0], "")
            lines += _commented(line, comment) if comment else [line]
    if model.events is not None:
        lines += ["", "[events]", f"heel = {toml_string(model.events.heel)}", f"toe = {toml_string(model.events.toe)}",
                  f"pelvis = [{', '.join(toml_string(x) for x in model.events.pelvis)}]"]
    lines += _block("Could not decide:", " ".join(proposal.undecided) if proposal.undecided else "")
    lines += _block("Calibrating the static said:", " ".join(proposal.notes) if proposal.notes else "")
    lines += _block(f"Not mapped ({len(proposal.unmapped)} labels):", proposal.unmapped)
    lines += _block(f"Left alone, points the lab's software computed ({len(proposal.computed)}; probskin computes "
                    "its own):", proposal.computed)
    return "\n".join(lines) + "\n"


def write_proposal(proposal: ModelProposal, out) -> Path:
    """Write the model file of ``proposal`` at ``out``, atomically.

    A file already at ``out`` is replaced only if ``probskin init`` wrote it (its first line
    starts with :data:`INIT_SIGNATURE`). The text is parsed back before it is written and
    must give the proposal's model.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    InputError
        If ``out`` is a folder, or a file that ``probskin init`` did not write.
    """
    import tomllib

    from probskin.config.model import parse_model
    from probskin.storage.atomic import write_text
    from probskin.storage.outputs import check_own_file

    out = Path(out)
    check_own_file(out, INIT_SIGNATURE.encode(), what="`out`")
    text = model_text(proposal, out)
    parsed = parse_model(tomllib.loads(text), base_dir=Path(os.path.abspath(out)).parent, source=str(out))
    if parsed != proposal.model:  # a defect of the writer, never of the user's input
        raise RuntimeError(f"The model file written for {out} does not read back as the model proposed.")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text(out, text)
    return out


__all__ = ["INIT_SIGNATURE", "model_text", "write_proposal"]
