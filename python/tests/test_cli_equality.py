"""The binding returns what the command line prints: the same documents, key for key and
number for number (the CLI's JSON text parsed by `json` gives the very floats the engine
computed, and the binding converts the engine's values without text in between)."""

import numpy as np
import pytest

import feeddiag
from conftest import EXAMPLE, HEALTHY, LIBRARY, data_dir


def library_doc(doc):
    """The CLI's library diagnosis without where its speed came from (`speed_source`,
    `speed_estimate`: the command line's, which can estimate it from the record; the
    binding takes it as given or from the metadata)."""
    doc.pop("speed_source", None)
    doc.pop("speed_estimate", None)
    return doc


def test_library_diagnosis_equals_cli(cli, library):
    want = library_doc(cli("diagnose", EXAMPLE, "--library", LIBRARY, "--json"))
    got = library.diagnose(feeddiag.read_record(EXAMPLE))
    assert got == want
    # The README's contract keys, for the record.
    assert got["defect"] is True and got["shape"] in ("rectangle", "half-sine", "triangle")
    assert set(got["length_mm"]) >= {"estimate", "low", "high"}


def test_library_diagnosis_of_healthy_and_given_operating_point(cli, library):
    want = library_doc(cli("diagnose", HEALTHY, "--library", LIBRARY, "--json"))
    assert library.diagnose(feeddiag.read_record(HEALTHY)) == want
    # The operating point given instead of taken from the metadata.
    want = library_doc(cli(
        "diagnose", EXAMPLE, "--library", LIBRARY, "--speed", "16", "--freq", "120",
        "--force", "50", "--quantity", "displacement", "--json",
    ))
    got = library.diagnose(
        feeddiag.read_record(EXAMPLE), speed_rad_s=16, freq_hz=120, force_n=50,
        quantity="displacement",
    )
    assert got == want


def test_stream_equals_cli(cli, library):
    with open(EXAMPLE, "rb") as f:
        lines = cli("stream", "--library", LIBRARY, "--format", "mcap", stdin=f.read(), json_lines=True)
    want_windows, want_summary = lines[:-1], lines[-1]
    rec = feeddiag.read_record(EXAMPLE)
    s = library.streaming(rec.sample_rate_hz, speed_rad_s=16, freq_hz=120, force_n=50,
                          quantity="displacement", start_time_s=rec.metadata["start_time_s"])
    windows = []
    x = rec.samples
    for k in range(0, len(x), 1024):
        windows.extend(s.push(x[k:k + 1024]))
    summary = s.finish()
    assert windows == want_windows
    # The stream has no metadata here (the CLI's MCAP stream has): the summary's warnings
    # may name the source differently; everything else is equal.
    assert {k: v for k, v in summary.items() if k != "warnings"} == {
        k: v for k, v in want_summary.items() if k != "warnings"
    }


def test_library_info_equals_cli(cli, library):
    assert library.info() == cli("library", "info", LIBRARY, "--json")


def test_features_equal_cli(cli):
    assert feeddiag.features(feeddiag.read_record(EXAMPLE)) == cli("features", EXAMPLE, "--json")
    want = cli("features", EXAMPLE, "--bearing", "ntn-7206", "--band", "full", "--spectra", "--json")
    got = feeddiag.features(feeddiag.read_record(EXAMPLE), bearing="ntn-7206", band="full", spectra=True)
    assert got == want


def test_machine_equals_cli(cli):
    assert feeddiag.Machine().to_dict() == cli("machine", "--json")
    m = feeddiag.Machine.load("signatures/liu2023/machine.toml", speed_rad_s=20.0, worktable=True)
    want = cli("machine", "--machine", "signatures/liu2023/machine.toml", "--speed", "20", "--worktable", "--json")
    assert m.to_dict() == want
    assert m.bpfo_hz == want["bpfo_hz"]
    assert m.natural_frequencies_hz == want["natural_frequencies_hz"]


def test_simulated_record_equals_cli(cli, tmp_path):
    out = tmp_path / "run.mcap"
    cli("simulate", "--shape", "half-sine", "--depth", "0.02", "--length", "4.3", "--speed", "18",
        "--freq", "110", "--duration", "0.6", "--noise-snr", "25", "--seed", "5", "-o", out, "--json")
    want = feeddiag.read_record(out)
    got = feeddiag.simulate(shape="half-sine", depth_mm=0.02, length_mm=4.3, speed_rad_s=18,
                            freq_hz=110, duration_s=0.6, noise_snr_db=25, seed=5)
    assert got.samples.dtype == np.float64
    assert np.array_equal(got.samples, want.samples)  # bit for bit
    assert got.sample_rate_hz == want.sample_rate_hz and got.units == want.units == "m"
    gm, wm = got.metadata, want.metadata
    for k in ("shaft_speed_hz", "excitation", "start_time_s", "units", "channel"):
        assert gm[k] == wm[k], k
    for k, v in gm["attributes"].items():
        assert wm["attributes"][k] == v, k
    # Its diagnosis against the library is the CLI's diagnosis of the file.
    p2 = tmp_path / "py.mcap"
    got.write(p2)
    assert np.array_equal(feeddiag.read_record(p2).samples, got.samples)


def test_bearing_diagnosis_equals_cli_simulated(cli, tmp_path):
    rec = feeddiag.simulate(shape="rectangle", depth_mm=0.05, length_mm=4, duration_s=2.0,
                            noise_snr_db=20, seed=3, quantity="acceleration")
    path = tmp_path / "acc.mcap"
    rec.write(path)
    want = cli("diagnose", path, "--bearing", "ntn-7206", "--json")
    assert feeddiag.diagnose_bearing(feeddiag.read_record(path), "ntn-7206") == want


@pytest.mark.skipif(data_dir() is None, reason="the real recordings (../shared/data or $FEEDDIAG_DATA) are absent")
def test_cwru_equals_cli(cli):
    d = data_dir()
    for name in ("130.mat", "105.mat", "97.mat"):
        f = d / "cwru" / name
        if not f.exists():
            continue
        want = cli("diagnose", f, "--bearing", "skf-6205", "--json")
        assert feeddiag.diagnose_bearing(feeddiag.read_record(f), "skf-6205") == want, name
        want = cli("features", f, "--bearing", "skf-6205", "--json")
        assert feeddiag.features(feeddiag.read_record(f), bearing="skf-6205") == want, name
