"""`build_library` releases the GIL (a Python thread keeps running while it works),
reports progress through a Python callback, and writes the CLI's bytes."""

import shutil
import threading
import time

import pytest

import feeddiag
from conftest import ROOT

GRID = """machine = "machine.toml"

[simulation]
settle_s = 0.3
duration_s = 1.0
sample_rate_hz = 10000
quantity = "displacement"
rtol = 1e-6

[defects]
shapes = ["none", "rectangle", "triangle"]
depths_mm = [0.01, 0.1]
lengths_mm = [3.0, 5.0]
widths_mm = [3.0]

[operating]
speeds_rad_s = [16.0]
excitations_hz = [110.0, 130.0]
forces_n = [50.0]

[noise]
snr_db = 30.0
seed = 7

[features]
harmonics = 3
orders = 8
keep = ["*"]
"""


@pytest.fixture
def grid(tmp_path):
    shutil.copy(ROOT / "signatures/liu2023/machine.toml", tmp_path / "machine.toml")
    g = tmp_path / "grid.toml"
    g.write_text(GRID)
    return g


def test_build_releases_the_gil_and_reports_progress(grid, tmp_path, cli):
    count = 0
    stop = threading.Event()

    def counter():
        nonlocal count
        while not stop.is_set():
            count += 1

    t = threading.Thread(target=counter)
    t.start()
    time.sleep(0.05)
    before = count
    start = time.perf_counter()
    report = feeddiag.build_library(grid, tmp_path / "py.jsonl", threads=1)
    elapsed = time.perf_counter() - start
    during = count - before
    stop.set()
    t.join()
    assert report["entries"] == 18
    # Holding the GIL for the whole call would have frozen the counter (a few increments
    # at most, before the call took the GIL): it ran on, 10^5-10^7 times per second.
    assert during > 10000, (during, elapsed)

    calls = []
    report = feeddiag.build_library(grid, tmp_path / "py2.jsonl", progress=lambda d, n: calls.append((d, n)))
    assert calls[0] == (0, 18) and calls[-1] == (18, 18)
    assert all(n == 18 for _, n in calls) and len(calls) == 1 + 9  # the start, then every cell

    # The CLI builds the same bytes.
    cli("library", "build", grid, "-o", tmp_path / "cli.jsonl", "--quiet", "--json")
    assert (tmp_path / "py.jsonl").read_bytes() == (tmp_path / "cli.jsonl").read_bytes()
    assert (tmp_path / "py2.jsonl").read_bytes() == (tmp_path / "cli.jsonl").read_bytes()
    lib = feeddiag.SignatureLibrary.load(tmp_path / "py.jsonl")
    assert len(lib) == 18 and lib.info()["complete"] is True


def test_progress_exception_is_raised_after_the_build(grid, tmp_path):
    def bad(done, total):
        raise RuntimeError(f"stop at {done}")

    with pytest.raises(RuntimeError, match="stop at 0"):
        feeddiag.build_library(grid, tmp_path / "x.jsonl", progress=bad)


def test_build_refusals(grid, tmp_path):
    with pytest.raises(feeddiag.Error, match="shard"):
        feeddiag.build_library(grid, tmp_path / "x.jsonl", shard="3/2")
    with pytest.raises(feeddiag.Error, match="is the grid"):
        feeddiag.build_library(grid, grid)
    (tmp_path / "y.jsonl.journal").write_text("junk")
    with pytest.raises(feeddiag.Error, match="resume"):
        feeddiag.build_library(grid, tmp_path / "y.jsonl")
    r = feeddiag.build_library(grid, tmp_path / "s.jsonl", shard=(1, 3))
    assert r["entries"] == 6
