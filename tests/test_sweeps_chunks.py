"""The sweeps' chunks on the executor: Dask gives the local pool's bytes, interrupted sweeps resume, bad input is
refused."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from rss6_pin import Design
from rss6_pin.analysis import executor as ex
from rss6_pin.analysis.sweeps import chunks as sx
from rss6_pin.analysis.sweeps import workspace as ws
from rss6_pin.analysis.sweeps.grid import Grid
from rss6_pin.errors import InvalidInputError, OutputError

DESIGN = Design.paper()
GRID = Grid.over("test grid", [[-0.06, 0.05], [-0.05, 0.05], [-0.03, 0.15]], 0.01)  # 2508 offsets
TASK = functools.partial(ws.position_chunk, DESIGN, np.eye(3)[None], GRID)
CHUNKS = sx.chunk_bounds(GRID.size, 250)  # 11 chunks
FINGERPRINT = {"grid": GRID.to_dict(), "what": "test"}


def _chunk_bytes(directory) -> list[bytes]:
    return [p.read_bytes() for p in sorted((directory / "chunks").glob("*.npz"))]


def test_grid_points_and_chunks() -> None:
    assert GRID.counts == (12, 11, 19) and GRID.size == 12 * 11 * 19
    points = GRID.points()
    np.testing.assert_allclose(points[0], [-0.06, -0.05, -0.03])
    np.testing.assert_allclose(points[-1], [0.05, 0.05, 0.15], atol=1e-15)
    np.testing.assert_array_equal(GRID.points(5, 9), points[5:9])
    bounds = sx.chunk_bounds(10, 4)
    assert bounds == [(0, 4), (4, 8), (8, 10)]


def test_dask_gives_the_same_bytes_as_the_local_pool(tmp_path) -> None:
    distributed = pytest.importorskip("distributed")  # a test dependency ([test] extra): never skipped in CI
    local = sx.run_sweep(TASK, CHUNKS, tmp_path / "local", FINGERPRINT, ex.Executor(workers=2, progress=False))
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=False,
                                  protocol="tcp://", dashboard_address=None) as cluster:
        dask = sx.run_sweep(TASK, CHUNKS, tmp_path / "dask", FINGERPRINT,
                            ex.Executor(scheduler=cluster.scheduler_address, progress=False))
    assert local.computed == dask.computed == len(CHUNKS)
    assert _chunk_bytes(tmp_path / "local") == _chunk_bytes(tmp_path / "dask")
    assert len(_chunk_bytes(tmp_path / "local")) == len(CHUNKS)


def test_an_interrupted_sweep_resumes_with_only_the_missing_chunks(tmp_path, monkeypatch) -> None:
    reference = sx.run_sweep(TASK, CHUNKS, tmp_path / "whole", FINGERPRINT, ex.Executor(workers=1, progress=False))
    written = []
    original = sx._write_chunk

    def crash_after_three(path, arrays, index, digest):
        if len(written) == 3:
            raise KeyboardInterrupt("killed after 3 chunks")
        written.append(path)
        original(path, arrays, index, digest)

    monkeypatch.setattr(sx, "_write_chunk", crash_after_three)
    with pytest.raises(KeyboardInterrupt):
        sx.run_sweep(TASK, CHUNKS, tmp_path / "cut", FINGERPRINT, ex.Executor(workers=1, progress=False))
    monkeypatch.setattr(sx, "_write_chunk", original)
    assert len(_chunk_bytes(tmp_path / "cut")) == 3
    assert not list((tmp_path / "cut" / "chunks").glob(".*"))  # no half-written file left behind
    resumed = sx.run_sweep(TASK, CHUNKS, tmp_path / "cut", FINGERPRINT, ex.Executor(workers=2, progress=False))
    assert (resumed.reused, resumed.computed) == (3, len(CHUNKS) - 3)
    assert _chunk_bytes(tmp_path / "cut") == _chunk_bytes(tmp_path / "whole")
    for key, value in reference.concatenated().items():
        np.testing.assert_array_equal(resumed.concatenated()[key], value)
    again = sx.run_sweep(TASK, CHUNKS, tmp_path / "cut", FINGERPRINT, ex.Executor(workers=1, progress=False))
    assert (again.reused, again.computed) == (len(CHUNKS), 0)


def _flip_a_byte(path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x40  # inside the arrays
    path.write_bytes(bytes(data))


def _swap(first, second) -> None:
    a, b = first.read_bytes(), second.read_bytes()
    first.write_bytes(b)
    second.write_bytes(a)


@pytest.mark.parametrize("damage", [
    lambda c: c[2].write_bytes(c[2].read_bytes()[:100]),  # truncated
    lambda c: c[4].write_bytes(b""),  # empty: what a power cut leaves
    lambda c: _flip_a_byte(c[1]),  # one bit flipped
    lambda c: _swap(c[0], c[3]),  # two chunks swapped
], ids=["truncated", "empty", "bit-flipped", "swapped"])
def test_a_damaged_chunk_is_named_and_computed_again(tmp_path, caplog, damage) -> None:
    """Each damage is found by the chunk's own checks (it cannot be read, fails its checksum, or is another chunk):
    named in a warning, computed again, and the rerun equals a clean run byte for byte."""
    clean = sx.run_sweep(TASK, CHUNKS, tmp_path / "clean", FINGERPRINT, ex.Executor(workers=1, progress=False))
    sx.run_sweep(TASK, CHUNKS, tmp_path / "run", FINGERPRINT, ex.Executor(workers=1, progress=False))
    damage(sorted((tmp_path / "run" / "chunks").glob("*.npz")))
    with caplog.at_level("WARNING", logger=sx.__name__):
        again = sx.run_sweep(TASK, CHUNKS, tmp_path / "run", FINGERPRINT, ex.Executor(workers=1, progress=False))
    assert 1 <= again.computed <= 2 and "computing it again" in caplog.text and ".npz" in caplog.text
    assert _chunk_bytes(tmp_path / "run") == _chunk_bytes(tmp_path / "clean")
    for key, value in clean.concatenated().items():
        np.testing.assert_array_equal(again.concatenated()[key], value)


def test_a_chunk_of_another_sweep_is_never_mixed_in(tmp_path, caplog) -> None:
    """fingerprint.json deleted and the sweep rerun with other arguments: the old chunks carry their sweep's
    fingerprint, so none is reused (the deletion cannot mix two runs)."""
    sx.run_sweep(TASK, CHUNKS, tmp_path, FINGERPRINT, ex.Executor(workers=1, progress=False))
    (tmp_path / "fingerprint.json").unlink()
    other = {**FINGERPRINT, "what": "another sweep"}
    with caplog.at_level("WARNING", logger=sx.__name__):
        again = sx.run_sweep(TASK, CHUNKS, tmp_path, other, ex.Executor(workers=1, progress=False))
    assert (again.reused, again.computed) == (0, len(CHUNKS)) and "other arguments" in caplog.text


def test_a_sweep_that_keeps_only_its_masks_reads_the_rest_back_from_its_chunks(tmp_path) -> None:
    """kept=("reachable",): the parent holds that mask alone; every other array, whole or over rows that cross
    chunk boundaries, reads back equal to a sweep that kept everything; a chunk file replaced after the sweep is
    named, not read."""
    serial = ex.Executor(workers=1, progress=False)
    full = sx.Columns(sx.run_sweep(TASK, CHUNKS, tmp_path / "full", FINGERPRINT, serial), CHUNKS)
    run = sx.run_sweep(TASK, CHUNKS, tmp_path / "lean", FINGERPRINT, serial, kept=("reachable",))
    assert all(set(chunk) == {"reachable"} for chunk in run.chunks)
    lean = sx.Columns(run, CHUNKS)
    assert set(lean) == set(full) == {"reachable", "min_gamma_m2", "condition"} and "condition" in lean
    for name in full:
        np.testing.assert_array_equal(lean[name], full[name])
    for start, stop in ((0, 1), (240, 260), (499, 1001), (2500, GRID.size)):
        rows = lean.rows(start, stop)
        assert rows.keys() == full.rows(start, stop).keys()
        for name, values in rows.items():
            np.testing.assert_array_equal(values, full[name][start:stop])
    lean["workspace"] = lean["reachable"] & (lean["min_gamma_m2"] > 1e-4)
    assert lean.rows(0, 5)["workspace"].shape == (5,)
    chunks = tmp_path / "lean" / "chunks"
    (chunks / "00003.npz").write_bytes((chunks / "00004.npz").read_bytes())
    with pytest.raises(OutputError, match=r"00003\.npz.*changed while the sweep ran"):
        lean["condition"]


def test_changed_arguments_never_mix_with_old_chunks(tmp_path) -> None:
    sx.run_sweep(TASK, CHUNKS[:2], tmp_path, FINGERPRINT, ex.Executor(workers=1, progress=False))
    with pytest.raises(InvalidInputError, match=rf"other arguments \(chunks: 2 then, {len(CHUNKS)} now"):
        sx.run_sweep(TASK, CHUNKS, tmp_path, FINGERPRINT, ex.Executor(workers=1, progress=False))
    with pytest.raises(InvalidInputError, match="what: 'test' then, 'other' now"):
        sx.run_sweep(TASK, CHUNKS[:2], tmp_path, {**FINGERPRINT, "what": "other"}, ex.Executor(workers=1))


def test_memory_estimate_refuses_an_absurd_grid() -> None:
    assert sx.check_memory("grid", 1000, 100) == 1e5
    with pytest.raises(InvalidInputError, match=r"grid = '1e\+12 points'.*GB"):
        sx.check_memory("grid", 10**12, 96)
    with pytest.raises(InvalidInputError, match=r"about 1e-06 GB .* more than the 9.99e-07 GB allowed: use"):
        sx.check_memory("grid", 100, 10, limit_bytes=999)


@pytest.mark.parametrize(("ranges", "match"), [
    ([[0.1, 0.1], [0, 1]], r"box\[0\] = \[0.1, 0.1\]: is empty or inverted"),
    ([[0, 1], [1, 0]], r"box\[1\] = \[1.0, 0.0\]: is empty or inverted"),
    ([[0, math.nan]], r"box\[0\]"),
    ([0, 1], "pairs"),
])
def test_empty_or_inverted_ranges_are_refused(ranges, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Grid.over("box", ranges, 0.1)


def test_a_sweep_needs_a_chunk() -> None:
    with pytest.raises(InvalidInputError, match="count"):
        sx.chunk_bounds(0)


@pytest.mark.parametrize("value_mm", ["1e-300", "0.01", "1000"])
def test_a_grid_step_outside_its_range_is_refused_in_mm_before_work(capsys, value_mm) -> None:
    """rss6 workspace --resolution: refused by the parser in the user's mm, with the range and the reason (no
    overflowed count, no traceback, no output)."""
    from rss6_pin.cli.app import main

    assert main(["workspace", "--resolution", value_mm, "--out", "never-written"]) == 2
    message = capsys.readouterr().err
    assert f"{value_mm} mm is outside [0.05, 100] mm" in message and "Traceback" not in message


def test_library_steps_are_refused_with_their_range_and_an_absurd_grid_by_its_count() -> None:
    with pytest.raises(InvalidInputError, match=r"resolution_m.*\[0.05, 100\] mm"):
        ws.WorkspaceSettings(resolution_m=1e-6)
    with pytest.raises(InvalidInputError, match=r"gives 1e\+300 points on axis 0"):
        Grid.over("g", [[0.0, 1.0]], 1e-300)
