"""Streaming throughput from Python: samples/s through `SignatureLibrary.streaming` in
1024-sample chunks, on the signal of the Rust bench (`cargo bench --bench stream --
library`, `benches/stream.rs`: a 4 mm x 0.05 mm rectangular defect at 16 rad/s, 120 Hz,
50 N, 5 s simulated and played twice, 20 dB noise, the shipped library).

    python python/bench/stream_bench.py [--repeats 5] [--chunk 1024]

Prints the best and median samples/s over the repeats (each a fresh stream, as the Rust
bench starts a fresh diagnoser per iteration; the matcher is built outside the timing,
as there). Compare with criterion's elements/s of `library_stream/10kHz_1s_windows_liu2023`
run back to back on the same machine.
"""

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import feeddiag

ROOT = Path(__file__).resolve().parents[2]


def signal():
    r = feeddiag.simulate(
        feeddiag.Machine.load(ROOT / "signatures/liu2023/machine.toml"),
        shape="rectangle", depth_mm=0.05, length_mm=4.0, width_mm=3.0,
        speed_rad_s=16.0, freq_hz=120.0, force_n=50.0, duration_s=5.0, settle_s=0.5,
        fs_hz=10000.0,
    )
    x = np.tile(r.samples, 2)
    rng = np.random.default_rng(1)
    rms = np.sqrt(np.mean(x**2))
    return x + rng.normal(0.0, rms / 10.0, len(x))  # 20 dB


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--chunk", type=int, default=1024)
    a = ap.parse_args()
    lib = feeddiag.SignatureLibrary.load(ROOT / "signatures/liu2023/library.jsonl")
    x = signal()
    chunks = [x[k:k + a.chunk] for k in range(0, len(x), a.chunk)]
    rates, cpu_rates = [], []
    for _ in range(a.repeats):
        s = lib.streaming(10000.0, speed_rad_s=16.0, freq_hz=120.0, force_n=50.0, quantity="displacement")
        windows = 0
        t0, c0 = time.perf_counter(), time.process_time()
        for c in chunks:
            windows += len(s.push(c))
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        assert windows == 19, windows
        rates.append(len(x) / dt)
        cpu_rates.append(len(x) / dc)
    print(f"python stream, {a.chunk}-sample chunks, {len(x)} samples, {windows} windows: "
          f"best {max(rates)/1e6:.3f} M samples/s, median {statistics.median(rates)/1e6:.3f} M samples/s "
          f"over {a.repeats} runs (per CPU second: median {statistics.median(cpu_rates)/1e6:.3f} M)")


if __name__ == "__main__":
    main()
