"""Diagnose a CWRU recording with feeddiag and plot its envelope spectrum.

    python python/examples/cwru_envelope.py [FILE.mat] [--plot env.png]

FILE defaults to 130.mat (a 0.007 in outer-race fault at 6 o'clock, 12 kHz, drive end)
in ../shared/data/cwru beside the repository (or $FEEDDIAG_DATA/cwru). The bearing is the
drive end's SKF 6205; the shaft speed is the file's own (its XNNNRPM variable). With
matplotlib installed it draws the squared envelope spectrum of the record with the fault
harmonics marked (`features(..., spectra=True)`), else it prints the evidence only.
"""

import argparse
import os
import sys
from pathlib import Path

import numpy as np

import feeddiag

ROOT = Path(__file__).resolve().parents[2]


def default_file():
    data = Path(os.environ.get("FEEDDIAG_DATA", ROOT.parent / "shared" / "data"))
    return data / "cwru" / "130.mat"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", type=Path, default=default_file())
    ap.add_argument("--bearing", default="skf-6205")
    ap.add_argument("--plot", type=Path, default=Path("cwru_envelope.png"))
    a = ap.parse_args()
    if not a.file.exists():
        sys.exit(f"{a.file}: not found (the CWRU files live in ../shared/data/cwru; set FEEDDIAG_DATA)")

    rec = feeddiag.read_record(a.file)  # channel DE, 12 kHz inferred (with a warning), RPM from the file
    print(rec)
    d = feeddiag.diagnose_bearing(rec, a.bearing)
    print(f"{a.file.name}: {d['fault']} (confidence {d['confidence']:.2f}, {len(d['windows'])} windows, severity {d['severity']['level']})")
    for e in d["evidence"]:
        if e["present"]:
            lines = ", ".join(f"{h['order']}x{h['peak_hz']:.1f} Hz {h['db_above_floor']:+.1f} dB" for h in e["harmonics"])
            print(f"  {e['series']:<5} {e['spectrum']:<27} {lines}")
    for w in d["warnings"]:
        print(f"  warning: {w}")

    f = feeddiag.features(rec, bearing=a.bearing, band="full", prewhiten=True, spectra=True)
    env = f["spectra"]["envelope_spectrum"]
    values = np.asarray(env["values"])
    freqs = np.arange(len(values)) * env["resolution_hz"]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot (pip install matplotlib)")
        return
    fig, ax = plt.subplots(figsize=(9, 4))
    keep = freqs <= 600
    ax.plot(freqs[keep], values[keep], lw=0.8, color="k")
    colours = {"bpfo_hz": "tab:red", "bpfi_hz": "tab:blue", "bsf_hz": "tab:green", "ftf_hz": "tab:purple"}
    for key, c in colours.items():
        f0 = f["fault_frequencies_hz"].get(key) if isinstance(f["fault_frequencies_hz"], dict) else None
        if not f0:
            continue
        for h in range(1, 4):
            ax.axvline(h * f0, color=c, ls="--", lw=0.7, label=key.replace("_hz", "").upper() if h == 1 else None)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("squared envelope (pre-whitened)")
    ax.set_title(f"{a.file.name} ({rec.channel}, {a.bearing}): {d['fault']}")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(a.plot, dpi=120)
    print(f"envelope spectrum -> {a.plot}")


if __name__ == "__main__":
    main()
