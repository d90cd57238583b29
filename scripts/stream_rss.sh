#!/usr/bin/env bash
# Peak RSS and wall time of `feeddiag stream --library` over a long 10 kHz stream.
#
#   scripts/stream_rss.sh SECONDS [LOG]
#
# The stream (examples/f32le_source.rs): one simulated second of the liu2023 machine with
# a 4 mm x 0.05 mm rectangular defect at 16 rad/s, 120 Hz, 50 N, repeated with fresh
# seeded 20 dB noise each second, as raw f32le, piped straight into
#
#   feeddiag stream --library signatures/liu2023/library.jsonl --fs 10000 \
#       --speed 16 --freq 120 --force 50 > /dev/null
#
# under /usr/bin/time -v (apt-get install time). 24 h = 86400 s = 864 M samples.
# Prints the peak RSS (KiB), the wall time and the diagnoser's exit status; the full
# /usr/bin/time report goes to LOG (default target/stream_rss_SECONDS.log).
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:?usage: scripts/stream_rss.sh SECONDS [LOG]}
log=${2:-target/stream_rss_${secs}.log}
cargo build --release --quiet --bin feeddiag --example f32le_source
src=target/release/examples/f32le_source
bin=target/release/feeddiag
set +e
"$src" "$secs" | /usr/bin/time -v "$bin" stream \
    --library signatures/liu2023/library.jsonl --fs 10000 \
    --speed 16 --freq 120 --force 50 > /dev/null 2> "$log"
status=(${PIPESTATUS[@]})
set -e
rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$log")
wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$log")
echo "seconds=$secs samples=$((secs * 10000)) peak_rss_kib=$rss wall=$wall source_status=${status[0]} stream_status=${status[1]} log=$log"
[ "${status[1]}" -eq 0 ]
