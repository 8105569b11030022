"""Output folders owned by their job: the manifest, a rerun that keeps a user's files, and every pair of jobs.

A folder written by one job is refused by every other job, before any work and naming its owner; a single
output file (urdf, export-mjcf, view) is never written over a file of a job's set; a rerun of the same job
replaces only the files of its own previous set.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from quick_jobs import QUICK_JOBS

from rss6_pin.analysis.executor import SERIAL
from rss6_pin.cli.app import main
from rss6_pin.errors import OutputError
from rss6_pin.files import (
    SET_MARKER,
    VERSION,
    check_output_file,
    check_output_folder,
    claim_output_folder,
    output_owner,
    output_set,
    write_file_set,
)

#: The commands that write one file, and the option naming it.
FILE_COMMANDS = {
    "urdf": ["urdf", "--out"],
    "export-mjcf": ["export-mjcf", "--out"],
    "view": ["view", "--html"],
}


def _contents(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


# ----------------------------------------------------------------------------- the manifest
def test_the_manifest_names_the_job_its_version_and_files(tmp_path):
    write_file_set(tmp_path / "run", {"report.md": "# r\n", "figs/a.png": b"\x89PNG"}, "loads")
    manifest = json.loads((tmp_path / "run" / SET_MARKER).read_text())
    assert manifest == {"job": "loads", "version": VERSION, "files": ["figs/a.png", "report.md"]}
    assert output_owner(tmp_path / "run") == ("loads", ("figs/a.png", "report.md"))


def test_a_rerun_replaces_only_its_own_files_and_keeps_a_users(tmp_path):
    out = tmp_path / "run"
    write_file_set(out, {"report.md": "first", "old/figure.png": b"1", "bounds.json": "{}"}, "model-error")
    (out / "notes.txt").write_text("mine")
    (out / "old" / "sketch.svg").write_text("mine too")
    write_file_set(out, {"report.md": "second", "bounds.json": "{\"new\": 1}"}, "model-error")
    assert _contents(out) == {"report.md": b"second", "bounds.json": b"{\"new\": 1}", "notes.txt": b"mine",
                              "old/sketch.svg": b"mine too", SET_MARKER: (out / SET_MARKER).read_bytes()}


def test_another_jobs_folder_is_refused_naming_it_and_left_whole(tmp_path):
    out = write_file_set(tmp_path / "run", {"report.md": "a reproduction"}, "reproduce")
    before = _contents(out)
    with pytest.raises(OutputError, match="belongs to rss6 reproduce") as info:
        write_file_set(out, {"peaks.json": "{}"}, "loads")
    assert "rss6 loads" in str(info.value)
    assert _contents(out) == before


def test_a_manifest_without_a_job_is_an_unknown_owner(tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / SET_MARKER).write_text(json.dumps({"files": ["report.md"]}))
    with pytest.raises(OutputError, match="an unknown rss6 job"):
        check_output_folder(tmp_path / "old", "loads")


def test_a_sweep_claims_its_folder_first_and_replaces_its_set_as_one_keeping_its_chunks(tmp_path):
    """claim_output_folder, then output_set: the chunks stay where they are and belong to the set, the figure the
    rerun no longer draws goes, the user's notes stay; an error inside the block leaves the earlier set whole."""
    out = claim_output_folder(tmp_path / "sweep", "workspace")
    assert output_owner(out) == ("workspace", ())
    (out / "chunks").mkdir()
    (out / "chunks" / "00000.npz").write_bytes(b"chunk")
    with output_set(out, "workspace", kept=("chunks",)) as staging:
        for name in ("summary.json", "old.png"):
            (staging / name).write_text(name)
    assert output_owner(out) == ("workspace", ("chunks", "old.png", "summary.json"))
    (out / "notes.txt").write_text("mine")
    earlier = _contents(out)
    with pytest.raises(RuntimeError, match="killed"), output_set(out, "workspace", kept=("chunks",)) as staging:
        (staging / "summary.json").write_text("new")
        raise RuntimeError("killed while writing")
    assert _contents(out) == earlier and not list(tmp_path.glob(".sweep.*"))
    with output_set(out, "workspace", kept=("chunks",)) as staging:  # a rerun that draws one figure fewer
        (staging / "summary.json").write_text("new")
    assert sorted(_contents(out)) == sorted([SET_MARKER, "chunks/00000.npz", "notes.txt", "summary.json"])
    assert (out / "summary.json").read_text() == "new" and (out / "chunks" / "00000.npz").read_bytes() == b"chunk"
    with pytest.raises(OutputError, match="belongs to rss6 workspace"):
        claim_output_folder(out, "singularity")


def test_a_single_file_is_never_written_over_a_jobs_file(tmp_path):
    out = write_file_set(tmp_path / "run", {"index.html": "<p>report</p>"}, "loads")
    with pytest.raises(OutputError, match="loads"):
        check_output_file(out / "index.html")
    with pytest.raises(OutputError):
        check_output_file(out / SET_MARKER)
    assert check_output_file(out / "my-view.html") == out / "my-view.html"


# ----------------------------------------------------------------------------- every pair of jobs
@pytest.fixture
def config(tmp_path) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text('method = "lhs"\nsamples = 1\n[fields.r_p]\nrange = [0.14, 0.15]\n')
    return path


def _command(job: str, out: Path, config: Path) -> list[str]:
    return [a.format(config=config) for a in QUICK_JOBS[job]] + ["--out", str(out)]


@pytest.mark.parametrize("owner", sorted(QUICK_JOBS))
def test_every_job_refuses_the_folder_of_every_other_job_before_any_work(tmp_path, capsys, config, owner):
    out = write_file_set(tmp_path / owner, {"index.html": "<p>theirs</p>", "summary.json": "{}"}, owner)
    (out / "notes.txt").write_text("mine")
    before = _contents(out)
    for job in sorted(set(QUICK_JOBS) - {owner}):
        assert main(_command(job, out, config)) == 1, job
        err = capsys.readouterr().err
        assert f"belongs to rss6 {owner}" in err and f"rss6 {job} writes only" in err, (job, err)
        assert _contents(out) == before, job
    for command, option in FILE_COMMANDS.items():
        assert main([*option, str(out / "index.html")]) == 2, command
        assert f"rss6 {owner}'s output" in capsys.readouterr().err, command
    assert _contents(out) == before


@pytest.mark.parametrize("job", sorted(QUICK_JOBS))
def test_every_job_refuses_a_folder_of_a_users_files(tmp_path, capsys, config, job):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "index.html").write_text("my page")
    assert main(_command(job, mine, config)) == 1
    assert "holds files that rss6 did not write" in capsys.readouterr().err
    assert _contents(mine) == {"index.html": b"my page"}


def test_a_sweep_rerun_keeps_a_users_file_and_resumes(tmp_path):
    from rss6_pin.analysis.sweeps import singularity as ss

    tiny = ss.SingularitySettings(map_resolution_m=0.02, map_step_rad=math.radians(8.0), starts=2, seed=0)
    out = tmp_path / "s"
    first = ss.run_singularity(out, None, tiny, SERIAL)
    (out / "notes.txt").write_text("mine")
    again = ss.run_singularity(out, None, tiny, SERIAL)
    assert (out / "notes.txt").read_text() == "mine"
    assert output_owner(out) == ("singularity", tuple(sorted((*first.files, "chunks"))))
    assert again.record["maps"] == first.record["maps"]


def test_each_job_names_itself_as_its_command():
    from rss6_pin.analysis.loads import job as loads
    from rss6_pin.analysis.model_error import job as model_error
    from rss6_pin.analysis.reproduction import job as reproduction
    from rss6_pin.analysis.sweeps import design, singularity, workspace

    names = {m.JOB for m in (loads, model_error, reproduction, design, singularity, workspace)}
    assert names == set(QUICK_JOBS)
