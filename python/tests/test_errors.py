"""Bad input raises feeddiag.Error (a ValueError) with the engine's message; never a crash."""

import numpy as np
import pytest

import feeddiag
from conftest import EXAMPLE, LIBRARY


def test_error_is_a_value_error():
    assert issubclass(feeddiag.Error, ValueError)
    assert issubclass(feeddiag.InternalError, feeddiag.Error)


def test_missing_and_bad_files(tmp_path):
    with pytest.raises(feeddiag.Error, match="nope.mcap"):
        feeddiag.read_record(tmp_path / "nope.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(open(EXAMPLE, "rb").read()[:5000])
    with pytest.raises(feeddiag.Error, match="truncated|corrupt|MCAP"):
        feeddiag.read_record(bad)
    with pytest.raises(feeddiag.Error, match="unsupported"):
        p = tmp_path / "x.xyz"
        p.write_text("1,2,3")
        feeddiag.read_record(p)
    lib = tmp_path / "lib.jsonl"
    lib.write_bytes(open(LIBRARY, "rb").read()[:200000])
    with pytest.raises(feeddiag.Error, match="lib.jsonl"):
        feeddiag.SignatureLibrary.load(lib)
    with pytest.raises(feeddiag.Error, match="machine"):
        m = tmp_path / "m.toml"
        m.write_text('name = "x"\nbogus_field = 3\n')
        feeddiag.Machine.load(m)


def test_bad_arguments(library):
    rec = feeddiag.read_record(EXAMPLE)
    with pytest.raises(feeddiag.Error, match="speed_rad_s=40"):
        library.diagnose(rec, speed_rad_s=40)  # outside the grid (12-20 rad/s)
    with pytest.raises(feeddiag.Error, match="freq_hz=-1"):
        library.diagnose(rec, freq_hz=-1)
    with pytest.raises(feeddiag.Error, match="quantity"):
        library.diagnose(rec, quantity="torque")
    with pytest.raises(feeddiag.Error, match="sample_rate_hz"):
        library.diagnose(rec.samples)
    with pytest.raises(feeddiag.Error, match="incomplete"):
        library.diagnose(rec.samples, sample_rate_hz=10000)
    with pytest.raises(feeddiag.Error, match="bearing='nope'"):
        feeddiag.diagnose_bearing(rec, "nope")
    with pytest.raises(feeddiag.Error, match="harmonics"):
        feeddiag.features(rec, harmonics=4)
    with pytest.raises(feeddiag.Error, match="depth_mm"):
        feeddiag.simulate(depth_mm=0.1)
    with pytest.raises(feeddiag.Error, match="shape"):
        feeddiag.simulate(shape="hexagon")
    with pytest.raises(feeddiag.Error, match="seed"):
        feeddiag.simulate(seed=3)
    with pytest.raises(feeddiag.Error, match="speed_rad_s"):
        feeddiag.Machine(speed_rad_s=-5)
    with pytest.raises(feeddiag.Error, match="threads"):
        feeddiag.build_library("signatures/liu2023/grid.toml", "/tmp/x.jsonl", threads=0)
    with pytest.raises(feeddiag.Error, match="expected a feeddiag.Record"):
        feeddiag.features({"a": 1})


def test_bad_samples(library):
    x = feeddiag.read_record(EXAMPLE).samples.copy()
    x[123] = np.nan
    with pytest.raises(feeddiag.Error, match="sample 123"):
        feeddiag.Record(x, 10000)
    with pytest.raises(feeddiag.Error, match="123"):
        feeddiag.features(x, sample_rate_hz=10000)
    s = library.streaming(10000, speed_rad_s=16, freq_hz=120, force_n=50)
    with pytest.raises(feeddiag.Error, match="sample 123"):
        s.push(x)
    s2 = library.streaming(10000, speed_rad_s=16, freq_hz=120, force_n=50)
    with pytest.raises(feeddiag.Error, match="no samples"):
        s2.finish()
    with pytest.raises(feeddiag.Error, match="finished"):
        s2.push(x[:10])
    with pytest.raises(feeddiag.Error):
        feeddiag.Record([], 10000)
    with pytest.raises(feeddiag.Error, match="sample rate"):
        feeddiag.Record([1.0, 2.0], 0.0)
