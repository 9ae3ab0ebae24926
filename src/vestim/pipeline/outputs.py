"""What a job may write: no output replaces one of its inputs, and the outputs of several logs stay inside their folder.

:func:`refuse_overwriting_inputs` is the one check every job that reads files and writes
others makes before it writes anything (an estimate given the log's own name, a metrics file
named as the vehicle file); :func:`place_inside` is where the output of a log found by a
folder or a glob goes under the output folder, whatever ``..`` the pattern held.
"""

from __future__ import annotations

import os
from pathlib import Path

from vestim.errors import InputError, shown


def _same_file(first: Path, second: Path) -> bool:
    """Whether two paths name the same file: the same resolved path, or (both existing) the same file through a link."""
    if first.resolve() == second.resolve():
        return True
    try:
        return first.exists() and second.exists() and os.path.samefile(first, second)
    except OSError:
        return False


def _inside(path: Path, folder: Path) -> bool:
    return folder.is_dir() and folder.resolve() in path.resolve().parents


def refuse_overwriting_inputs(outputs, inputs) -> None:
    """A one-line :class:`~vestim.errors.InputError` if an output would replace an input, or another output.

    Parameters
    ----------
    outputs : iterable of path or None
        The files the job is about to write (None entries are skipped).
    inputs : iterable of path or None
        The files (and folders: a log of signal files) it reads: a log, the vehicle file, a
        column map ... (None entries are skipped).  An output may not be one of them, nor lie
        inside an input folder.
    """
    inputs = [Path(path) for path in inputs if path is not None]
    written = []
    for output in (Path(path) for path in outputs if path is not None):
        for source in inputs:
            if _same_file(output, source) or _inside(output, source):
                where = "would replace the input" if _same_file(output, source) else "is inside the input"
                raise InputError(f"{shown(output)}: this output {where} {shown(source)}: choose another output path")
        for earlier in written:
            if _same_file(output, earlier):
                raise InputError(f"{shown(output)}: given for two outputs ({shown(earlier)} too): choose different paths")
        written.append(output)


def place_inside(relative: Path) -> Path:
    """``relative`` (a log's path relative to the folder or glob it was found by) as a path that stays inside an output folder.

    ``.`` and ``..`` are resolved lexically (``a/../b`` is ``b``); what would still climb out
    of the folder (``a/../../elsewhere/x.csv``) loses its climbing parts (``elsewhere/x.csv``),
    and an absolute path its root.
    """
    parts = []
    for part in Path(relative).parts:
        if part in ("", ".") or Path(part).anchor == part:
            continue
        if part == "..":
            if parts:
                parts.pop()
            continue
        parts.append(part)
    if not parts:
        raise InputError(f"{shown(relative)}: no file name to place an output at")
    return Path(*parts)


__all__ = ["place_inside", "refuse_overwriting_inputs"]
