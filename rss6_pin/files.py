"""Atomic file output: a crash never leaves a half-written file, nor a half-written set of files."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

from .errors import OutputError


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary sibling and an atomic rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, obj: object) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    return write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


#: The file that marks a folder as a complete output set written by :func:`write_file_set`.
SET_MARKER = ".rss6-output.json"


def check_output_folder(path: str | os.PathLike) -> Path:
    """Prove, before any long work starts, that :func:`write_file_set` can later write ``path``.

    The folder may be absent, empty, or an earlier output set (it holds :data:`SET_MARKER`): a set replaces
    the whole folder, so a folder holding anything else is refused rather than emptied.

    Raises
    ------
    OutputError
        Naming the folder and the reason (not creatable or writable, or holding other files).
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError("out", str(folder), "is a file, not a folder")
    if folder.is_dir() and any(folder.iterdir()) and not (folder / SET_MARKER).is_file():
        raise OutputError("out", str(folder), "holds files that rss6 did not write; choose a new or empty "
                                "folder (an output set replaces its whole folder)")
    parent = folder.resolve().parent
    blocker = next((p for p in (parent, *parent.parents) if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        raise OutputError("out", str(folder), f"cannot be written: {blocker} is a file, not a folder")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise OutputError("out", str(folder), f"cannot be written: {exc.strerror or exc}") from exc
    return folder


def write_file_set(path: str | os.PathLike, files: Mapping[str, bytes | str]) -> Path:
    """Write ``files`` (name → content; names may hold sub-folders) as one set that replaces the folder ``path``.

    The set is written into a temporary folder beside ``path`` and then renamed into place, so that an
    interrupted or failed write never leaves a mix of two runs' files nor temporary litter: ``path`` holds
    either the whole earlier set or the whole new one.  The folder is checked by :func:`check_output_folder`.
    """
    folder = check_output_folder(path)
    parent = folder.resolve().parent
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.partial-", dir=parent))
    retired = parent / f".{folder.name}.retired-{os.getpid()}"
    try:
        for name, content in files.items():
            target = staging / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
        (staging / SET_MARKER).write_text(json.dumps({"files": sorted(files)}, indent=2) + "\n", encoding="utf-8")
        if folder.exists():
            os.replace(folder, retired)
        os.replace(staging, folder)
    except BaseException:
        if retired.exists() and not folder.exists():
            os.replace(retired, folder)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        shutil.rmtree(retired, ignore_errors=True)
    return folder
