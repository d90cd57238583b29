#!/usr/bin/env bash
# The reports of docs/reports/ and their screenshots (README, "Diagnosis reports"):
#   bash scripts/reports.sh [DATA_DIR]      # DATA_DIR: the real recordings, default ../shared/data
# Needs Debian's chromium for the screenshots (apt-get install chromium); without it the
# HTML reports are still made.
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-${FEEDDIAG_DATA:-../shared/data}}"
out=docs/reports
mkdir -p "$out"
cargo build --release --quiet
fd=./target/release/feeddiag

# The shipped example against the shipped library.
$fd diagnose signatures/liu2023/examples/half-sine_4.3mm.mcap \
    --library signatures/liu2023/library.jsonl --report "$out/example.html"
# CWRU 130 (outer race, 0.007 in, 0 hp) with the drive-end bearing: the report names the
# file and its SHA-256, it does not embed it.
if [ -f "$data/cwru/130.mat" ]; then
    $fd diagnose "$data/cwru/130.mat" --bearing skf-6205 --report "$out/cwru130.html"
else
    echo "skipped CWRU 130: $data/cwru/130.mat is absent (give the data folder as the argument)" >&2
fi
# A small evaluation (60 defect + 60 healthy cases, seed 11).
$fd eval --library signatures/liu2023/library.jsonl --cases 60 --healthy 60 --seed 11 \
    --report "$out/eval.html"

if command -v chromium >/dev/null; then
    for f in "$out"/*.html; do
        png="${f%.html}.png"
        chromium --headless --no-sandbox --disable-gpu --hide-scrollbars \
            --host-resolver-rules="MAP * ~NOTFOUND" \
            --window-size=1200,2400 --screenshot="$png" "file://$(realpath "$f")" 2>/dev/null
        echo "$png"
    done
else
    echo "no chromium: screenshots not made (apt-get install chromium)" >&2
fi
ls -l "$out"
