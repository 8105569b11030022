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
from rss6_pin.errors import InvalidInputError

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

    def crash_after_three(path, arrays):
        if len(written) == 3:
            raise KeyboardInterrupt("killed after 3 chunks")
        written.append(path)
        original(path, arrays)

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
