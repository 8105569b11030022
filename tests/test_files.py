"""Tests of rss6_pin.files: atomic files and whole output sets (an interrupted write never mixes two runs)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rss6_pin.errors import OutputError
from rss6_pin.files import SET_MARKER, check_output_folder, write_file_set


def _contents(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_a_set_is_written_whole_with_its_marker(tmp_path):
    out = write_file_set(tmp_path / "run", {"report.md": "# r\n", "figs/a.png": b"\x89PNG"}, "loads")
    files = _contents(out)
    assert files["report.md"] == b"# r\n" and files["figs/a.png"] == b"\x89PNG"
    assert json.loads(files[SET_MARKER])["files"] == ["figs/a.png", "report.md"]


def test_a_new_set_replaces_the_old_one_whole(tmp_path):
    write_file_set(tmp_path / "run", {"old.md": "old", "shared.json": "1"}, "loads")
    write_file_set(tmp_path / "run", {"shared.json": "2"}, "loads")
    assert set(_contents(tmp_path / "run")) == {"shared.json", SET_MARKER}  # no stale file of the old run
    assert (tmp_path / "run" / "shared.json").read_text() == "2"


def test_an_interrupted_write_leaves_the_earlier_set_untouched_and_no_litter(tmp_path, monkeypatch):
    write_file_set(tmp_path / "run", {"report.md": "first", "bounds.json": "{}"}, "loads")
    before = _contents(tmp_path / "run")
    written = []
    original = Path.write_bytes

    def interrupt_after_one(self, data):
        if written:
            raise KeyboardInterrupt  # Ctrl-C between the first and the second file
        written.append(self)
        return original(self, data)

    monkeypatch.setattr(Path, "write_bytes", interrupt_after_one)
    with pytest.raises(KeyboardInterrupt):
        write_file_set(tmp_path / "run", {"report.md": "second", "bounds.json": "{\"new\": 1}"}, "loads")
    monkeypatch.undo()
    assert len(written) == 1
    assert _contents(tmp_path / "run") == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_failure_while_swapping_restores_the_earlier_set(tmp_path, monkeypatch):
    import os

    write_file_set(tmp_path / "run", {"report.md": "first"}, "loads")
    before = _contents(tmp_path / "run")
    original = os.replace
    calls = []

    def fail_second_rename(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return original(src, dst)

    monkeypatch.setattr(os, "replace", fail_second_rename)
    with pytest.raises(OSError):
        write_file_set(tmp_path / "run", {"report.md": "second"}, "loads")
    monkeypatch.undo()
    assert _contents(tmp_path / "run") == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_folder_of_other_files_is_refused_not_emptied(tmp_path):
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    with pytest.raises(OutputError, match="did not write"):
        write_file_set(mine, {"report.md": "x"}, "loads")
    assert (mine / "thesis.tex").read_text() == "precious"


@pytest.mark.parametrize("make, rule", [
    (lambda p: p.write_text("x"), "is a file"),
    (lambda p: None, None),
    (lambda p: p.mkdir(), None),
])
def test_check_output_folder(tmp_path, make, rule):
    target = tmp_path / "out"
    make(target)
    if rule is None:
        assert check_output_folder(target, "loads") == target
    else:
        with pytest.raises(OutputError, match=rule):
            check_output_folder(target, "loads")


def test_an_unwritable_place_is_named():
    with pytest.raises(OutputError, match="cannot be written") as info:
        check_output_folder("/proc/rss6-cannot-write-here/out", "loads")
    assert info.value.field == "out"


_KILLED_WRITE = """
import os, pathlib, signal, sys
from rss6_pin import files
calls = {"n": 0}
def killing(real):
    def call(*args):
        calls["n"] += 1
        if calls["n"] == int(sys.argv[2]):
            os.kill(os.getpid(), signal.SIGKILL)  # no handler runs: what a kill -9 or a power cut leaves
        return real(*args)
    return call
if sys.argv[3] == "rename":
    files.os.replace = killing(os.replace)
else:  # while the new set is being staged
    pathlib.Path.write_bytes = killing(pathlib.Path.write_bytes)
files.write_file_set(sys.argv[1], {"report.md": "new", "runs/b.npz": b"new b", "c.txt": "new c"}, "loads")
"""


def _tree(folder) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_replace_killed_between_any_two_steps_is_finished_by_the_next_job(tmp_path):
    """A set replaced by a process SIGKILLed at each of its renames in turn, or while it stages the new files: the
    next check of the folder finishes the replace (the whole new set) or, killed while staging, leaves the whole
    old one; the user's file stays and nothing is left beside the folder."""
    import subprocess
    import sys

    from rss6_pin.files import SET_MARKER, check_output_folder, write_file_set

    old = {"report.md": "old", "runs/a.npz": b"old a", "gone.txt": "only in the old set"}
    script = tmp_path / "killed_write.py"
    script.write_text(_KILLED_WRITE)
    outcomes = {}
    for run, (step, moment) in enumerate([*((k, "rename") for k in range(1, 10)), (1, "stage"), (2, "stage")]):
        folder = tmp_path / f"run{run}"
        write_file_set(folder, old, "loads")
        (folder / "notes.txt").write_text("mine")
        before = _tree(folder)
        subprocess.run([sys.executable, str(script), str(folder), str(step), moment], check=False)
        check_output_folder(folder, "loads")
        after = _tree(folder)
        new = {"report.md": b"new", "runs/b.npz": b"new b", "c.txt": b"new c", "notes.txt": b"mine"}
        whole_new = {k: v for k, v in after.items() if k != SET_MARKER} == new
        assert whole_new or after == before, (step, sorted(after))
        outcomes[(step, moment)] = "new" if whole_new else "old"
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(f".run{run}.")) == []
    assert {o for (_, moment), o in outcomes.items() if moment == "rename"} == {"new"}
    assert {o for (_, moment), o in outcomes.items() if moment == "stage"} == {"old"}
