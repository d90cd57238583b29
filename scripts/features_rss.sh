#!/usr/bin/env bash
# Peak RSS of `feeddiag features` on a record of N samples (default 10 M): a 16-bit PCM
# WAV of a tone in noise at 10 kHz, written by the Python standard library, then
# `/usr/bin/time -v feeddiag features FILE --json` (add flags after the count, e.g.
# `scripts/features_rss.sh 10000000 --bearing skf-6205 --rpm 1797 --spectra`).
set -euo pipefail
cd "$(dirname "$0")/.."
n="${1:-10000000}"
shift || true
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
python3 - "$n" "$dir/long.wav" <<'PY'
import math, random, struct, sys
n, path, fs = int(sys.argv[1]), sys.argv[2], 10000
rng = random.Random(3)
with open(path, "wb") as f:
    f.write(b"RIFF" + struct.pack("<I", 36 + 2 * n) + b"WAVEfmt ")
    f.write(struct.pack("<IHHIIHH", 16, 1, 1, fs, 2 * fs, 2, 16))
    f.write(b"data" + struct.pack("<I", 2 * n))
    block = 1 << 16
    for start in range(0, n, block):
        k = min(block, n - start)
        xs = (0.25 * math.sin(2 * math.pi * 57 * (start + i) / fs) + 0.1 * rng.gauss(0, 1)
              for i in range(k))
        f.write(struct.pack("<%dh" % k, *(max(-32768, min(32767, round(x * 32767))) for x in xs)))
PY
cargo build --release --quiet
/usr/bin/time -v target/release/feeddiag features "$dir/long.wav" --json "$@" 2> "$dir/time" \
    | python3 -c "import json,sys; d=json.load(sys.stdin); print(d['samples'], 'samples,', d['analysis'])"
grep -E "Maximum resident|Elapsed" "$dir/time"
