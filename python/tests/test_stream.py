"""`LibraryStream.push`: the windows do not depend on how the samples are chunked, and
they are the windows of the whole-record diagnosis."""

import numpy as np
import pytest

import feeddiag
from conftest import EXAMPLE


def run(library, x, chunks):
    s = library.streaming(10000, speed_rad_s=16, freq_hz=120, force_n=50, quantity="displacement")
    windows, k = [], 0
    for n in chunks:
        windows.extend(s.push(x[k:k + n]))
        k += n
    assert k == len(x)
    return windows, s.finish()


def test_push_is_chunk_invariant(library):
    x = feeddiag.read_record(EXAMPLE).samples
    n = len(x)
    whole, s_whole = run(library, x, [n])
    assert len(whole) == 5  # 3 s, 1 s windows, 0.5 s hop
    rng = np.random.default_rng(20261219)
    sizes = []
    while sum(sizes) < n:
        sizes.append(int(min(rng.integers(0, 5000), n - sum(sizes))))
    for chunks in ([1024] * (n // 1024) + [n % 1024], sizes, [1] * 12001 + [n - 12001]):
        w, s = run(library, x, chunks)
        assert w == whole
        assert s == s_whole


def test_push_windows_are_the_diagnosis_windows(library):
    rec = feeddiag.read_record(EXAMPLE)
    windows, _ = run(library, rec.samples, [4096] * (len(rec.samples) // 4096) + [len(rec.samples) % 4096])
    d = library.diagnose(rec, speed_rad_s=16, freq_hz=120, force_n=50, quantity="displacement")
    # The record starts after the simulation's settling time; the stream at 0 s.
    assert [{**w, "start_time_s": 0} for w in windows] == [{**w, "start_time_s": 0} for w in d["windows"]]
    assert [w["start_time_s"] for w in d["windows"]] == [rec.metadata["start_time_s"] + 0.5 * k for k in range(5)]


def test_push_takes_lists_views_and_float32(library):
    x = feeddiag.read_record(EXAMPLE).samples
    s = library.streaming(10000, speed_rad_s=16, freq_hz=120, force_n=50)
    assert s.push(x[:5000].tolist()) == []          # a list
    w = s.push(x[5000:30000][::1])                   # a view
    assert [v["window"] for v in w] == [0, 1, 2, 3, 4]
    assert s.samples_pushed == 30000
    assert s.window_samples == 10000 and s.hop_samples == 5000
    # f32 input is widened, not refused.
    s2 = library.streaming(10000, speed_rad_s=16, freq_hz=120, force_n=50)
    w32 = s2.push(x.astype(np.float32))
    assert len(w32) == 5


def test_finish(library):
    x = feeddiag.read_record(EXAMPLE).samples
    s = library.streaming(10000, speed_rad_s=16, freq_hz=120, force_n=50)
    assert len(s.push(x)) == 5
    windows, summary = s.finish(windows=True)
    assert windows == []  # every window was complete before the end
    assert summary["type"] == "summary" and summary["windows"] == 5 and summary["complete"] is True
    assert summary["samples"] == len(x) and summary["unanalysed_tail_samples"] == 0
    assert s.finish() == summary == s.summary()  # idempotent


def test_short_stream_is_refused_at_finish(library):
    # The library's entries are 1 s windows: a stream that ends before one is complete
    # cannot be matched (the CLI refuses it the same way).
    s = library.streaming(10000, speed_rad_s=16, freq_hz=120, force_n=50)
    assert s.push(feeddiag.read_record(EXAMPLE).samples[:8000]) == []
    with pytest.raises(feeddiag.Error, match="8000 samples"):
        s.finish()
