"""Atomic file output and output folders owned by their job.

A file is written through a temporary sibling and renamed, so a crash never leaves it half-written.  A job's
output folder holds a manifest, :data:`SET_MARKER` (``{"job", "version", "files"}``), that names the job that
owns the folder and the files of its last set.  A job writes only into an empty folder or one its own kind
owns (:func:`check_output_folder`, before any work); it replaces only the files of its own previous set, so
that a user's notes and any other file beside them stay (:func:`write_file_set`, :func:`output_set`);
and a folder another job owns is refused, naming that job.  A single file (a URDF, an MJCF model, a page) is
never written over a file of a job's set (:func:`check_output_file`).  A replace killed half-way (SIGKILL, a
power cut) is finished by the next job that checks the folder (:func:`recover_output_folder`), so that the folder
holds either the whole earlier set or the whole new one.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from .errors import OutputError
from .records import to_json

#: The manifest of an output folder: the job that owns it, the version that wrote it, the files of its set.
SET_MARKER = ".rss6-output.json"
#: The version recorded in every manifest.
VERSION = "0.1.0"


def write_bytes_atomic(path: str | os.PathLike, data: bytes, durable: bool = False) -> Path:
    """Write ``data`` to ``path`` through a temporary sibling and an atomic rename.

    With ``durable`` the data reach the disk before the rename (``fsync``), so that a power cut leaves either
    the old file or the whole new one, never a name pointing at empty blocks.

    Raises
    ------
    OutputError
        Naming ``path`` (never the temporary file) when it cannot be written.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as stream:
            stream.write(data)
            if durable:
                stream.flush()
                os.fsync(stream.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError("out", str(path), f"cannot be written: {exc.strerror or exc}") from exc
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, obj: object) -> Path:
    """Write ``obj`` as indented strict JSON (:func:`rss6_pin.records.to_json`) to ``path`` atomically."""
    return write_text_atomic(path, to_json(obj) + "\n")


def output_owner(folder: str | os.PathLike) -> tuple[str | None, tuple[str, ...]]:
    """(the job that owns ``folder``, the files of its last set) from its manifest; (None, ()) without one.

    A manifest without a job (written before jobs were recorded) or unreadable gives the owner
    ``"an unknown rss6 job"``.
    """
    marker = Path(folder) / SET_MARKER
    if not marker.is_file():
        return None, ()
    try:
        manifest = json.loads(marker.read_text(encoding="utf-8"))
        return str(manifest.get("job") or "an unknown rss6 job"), tuple(str(f) for f in manifest.get("files", ()))
    except (OSError, ValueError, AttributeError):
        return "an unknown rss6 job", ()


def check_output_folder(path: str | os.PathLike, job: str) -> Path:
    """Prove, before any long work starts, that job ``job`` may later write the folder ``path``.

    The folder may be absent, empty, or owned by ``job`` (its manifest names ``job``).  A replace of it that was
    killed half-way is finished first (:func:`recover_output_folder`).

    Raises
    ------
    OutputError
        Naming the folder and the reason: not creatable or writable, owned by another job (named), or
        holding files that no rss6 job wrote.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError("out", str(folder), "is a file, not a folder")
    recover_output_folder(folder)
    owner, _ = output_owner(folder)
    if owner is not None and owner != job:
        raise OutputError("out", str(folder), f"belongs to rss6 {owner} (see its {SET_MARKER}); rss6 {job} "
                                "writes only into an empty folder or one it wrote: choose another folder")
    if owner is None and folder.is_dir() and any(folder.iterdir()):
        raise OutputError("out", str(folder), f"holds files that rss6 did not write (no {SET_MARKER}); "
                                "choose a new or empty folder")
    parent = folder.resolve().parent
    blocker = next((p for p in (parent, *parent.parents) if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        raise OutputError("out", str(folder), f"cannot be written: {blocker} is a file, not a folder")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder if folder.is_dir() else parent):
            pass
    except OSError as exc:
        raise OutputError("out", str(folder), f"cannot be written: {exc.strerror or exc}") from exc
    return folder


def check_output_file(path: str | os.PathLike) -> Path:
    """Refuse a single output file that is a file of a job's set (its folder's manifest lists it).

    Raises
    ------
    OutputError
        Naming the file and the job that owns it.
    """
    path = Path(path)
    owner, files = output_owner(path.parent)
    if path.name == SET_MARKER or (owner is not None and path.name in files):
        raise OutputError("out", str(path), f"is a file of rss6 {owner or 'a job'}'s output in {path.parent}; "
                                "choose another file name")
    return path


def claim_output_folder(path: str | os.PathLike, job: str) -> Path:
    """Check the folder (:func:`check_output_folder`), create it, and record ``job`` as its owner.

    For the jobs that keep work in their folder while they run (the sweeps' chunks): the manifest is written first,
    with the files of the job's previous set if there is one, so that an interrupted run still owns its folder; the
    job then writes its files through :func:`output_set`.
    """
    folder = check_output_folder(path, job)
    folder.mkdir(parents=True, exist_ok=True)
    owner, files = output_owner(folder)
    if owner is None:
        _write_manifest(folder, job, files)
    return folder


def _write_manifest(folder: Path, job: str, files: Iterable[str]) -> None:
    write_text_atomic(folder / SET_MARKER, _manifest_text(job, files))


def _manifest_text(job: str, files: Iterable[str]) -> str:
    return json.dumps({"job": job, "version": VERSION, "files": sorted(files)}, indent=2) + "\n"


def _remove(folder: Path, name: str) -> None:
    """Remove the file or folder ``name`` of ``folder``, then its parent folders inside ``folder`` left empty."""
    target = folder / name
    if target.is_dir() and not target.is_symlink():
        shutil.rmtree(target, ignore_errors=True)
    else:
        target.unlink(missing_ok=True)
    for parent in target.parents:
        if parent == folder or folder not in parent.parents:
            break
        try:
            parent.rmdir()
        except OSError:
            break


def write_file_set(path: str | os.PathLike, files: Mapping[str, bytes | str], job: str) -> Path:
    """Write ``files`` (name → content; names may hold sub-folders) as the set of ``job`` in the folder ``path``.

    The files are written into a staging folder and replace the job's previous set as :func:`output_set` says: ``path``
    holds either the whole earlier set or the whole new one, and no temporary litter; files that are not in the job's
    previous set (a user's notes) are never touched.
    """
    with output_set(path, job) as staging:
        for name, content in files.items():
            target = staging / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
    return Path(path)


@contextlib.contextmanager
def output_set(path: str | os.PathLike, job: str, kept: Iterable[str] = ()) -> Iterator[Path]:
    """A staging folder beside ``path``; the files written into it become the set of ``job`` in ``path`` when the
    ``with`` block ends without an error.

    For jobs whose files are large or written one by one (a sweep's Parquet table, meshes and figures) as well as
    for :func:`write_file_set`.  At the end the files of the job's previous set move aside, the staged ones (the
    manifest last) move in, and the old ones are deleted; a failure at any point before the manifest moves puts the
    previous set back, and a kill is finished or undone by the next job that checks the folder
    (:func:`recover_output_folder`).  ``kept`` names entries already in ``path`` that belong to the new set and stay
    where they are (a sweep's chunks).  An error inside the block removes the staging folder and leaves ``path`` as
    it was.  The folder is checked by :func:`check_output_folder`.
    """
    folder = check_output_folder(path, job)
    kept = tuple(kept)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.partial-{os.getpid()}-", dir=folder.resolve().parent))
    try:
        yield staging
        staged = sorted(p.relative_to(staging).as_posix() for p in staging.rglob("*") if not p.is_dir())
        _replace_set(folder, staging, job, staged, kept)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _replace_set(folder: Path, staging: Path, job: str, staged: list[str], kept: tuple[str, ...]) -> None:
    """Move the ``staged`` files of ``staging`` into ``folder`` as the new set of ``job`` (:func:`output_set`)."""
    _, previous = output_owner(folder)
    retired = Path(tempfile.mkdtemp(prefix=f".{folder.name}.retired-{os.getpid()}-", dir=folder.resolve().parent))
    (staging / SET_MARKER).write_text(_manifest_text(job, (*staged, *kept)), encoding="utf-8")
    moved_in: list[Path] = []
    moved_out: list[str] = []
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for name in (*previous, SET_MARKER):
            if name not in kept and os.path.lexists(folder / name):
                (retired / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(folder / name, retired / name)
                moved_out.append(name)
        for name in (*staged, SET_MARKER):
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / name, folder / name)
            moved_in.append(folder / name)
    except BaseException:
        for target in moved_in:
            _remove(folder, target.relative_to(folder).as_posix())
        for name in moved_out:
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(retired / name, folder / name)
        raise
    finally:
        shutil.rmtree(retired, ignore_errors=True)
    for name in set(previous) - {*staged, *kept}:
        _remove(folder, name)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (one of another user counts as running)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _left_by_dead_writers(parent: Path, prefix: str) -> list[tuple[int, Path]]:
    """(pid, folder) of the siblings ``<prefix><pid>-*`` whose writer is gone."""
    found = []
    for path in parent.iterdir():
        if not path.name.startswith(prefix):
            continue
        pid = path.name[len(prefix):].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            found.append((int(pid), path))
    return found


def recover_output_folder(path: str | os.PathLike) -> None:
    """Finish the replace of :func:`write_file_set` that a killed process left in ``path``'s parent.

    A complete staging folder (its manifest is written last) means the replace had begun or was about to: the
    files of the previous set still in ``path`` move aside, the staged ones move in (the manifest last) and the
    previous set's other files are removed, as the killed run would have.  An incomplete staging folder means
    the replace never began: it is removed, with its empty twin.  Temporary files of :func:`write_bytes_atomic`
    whose writer is gone are removed.  Nothing of a running writer is touched.
    """
    folder = Path(path)
    parent = folder.resolve().parent
    if not parent.is_dir():
        return
    retired_of = dict(_left_by_dead_writers(parent, f".{folder.name}.retired-"))
    for pid, staging in _left_by_dead_writers(parent, f".{folder.name}.partial-"):
        retired = retired_of.pop(pid, None)
        if (staging / SET_MARKER).is_file():
            _finish_replace(folder, staging, retired)
        shutil.rmtree(staging, ignore_errors=True)
        if retired is not None:
            shutil.rmtree(retired, ignore_errors=True)
    for retired in retired_of.values():  # the staging folder was already removed: the new set is in place
        shutil.rmtree(retired, ignore_errors=True)
    if folder.is_dir():
        for name, pid in ((p, p.name.rsplit(".tmp", 1)[-1]) for p in folder.rglob(".*.tmp*")):
            if pid.isdigit() and not _alive(int(pid)):
                name.unlink(missing_ok=True)


def _finish_replace(folder: Path, staging: Path, retired: Path | None) -> None:
    """The rest of an interrupted replace: the staged set moves into ``folder`` (module docstring)."""
    new = json.loads((staging / SET_MARKER).read_text(encoding="utf-8"))["files"]
    sources = [folder / SET_MARKER] + ([retired / SET_MARKER] if retired is not None else [])
    marker = next((m for m in sources if m.is_file()), None)
    previous = output_owner(marker.parent)[1] if marker is not None else ()
    folder.mkdir(parents=True, exist_ok=True)
    for name in (*new, SET_MARKER):
        if os.path.lexists(staging / name):
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / name, folder / name)
    for name in set(previous) - set(new):
        _remove(folder, name)
