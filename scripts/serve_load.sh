#!/usr/bin/env bash
# Load test of `feeddiag serve` (issue 15): 32 sensors at 10 kHz replayed in real time for
# 60 s onto a real mosquitto on loopback, with the bearing diagnosis and with the shipped
# library; prints windows received, drops, the delay from the publication of a window's
# last sample to the window's arrival at a subscriber (p50/p90/p99/max), and the service's
# CPU and peak RSS. Needs mosquitto (apt-get install mosquitto mosquitto-clients openssl).
#
#   scripts/serve_load.sh [SENSORS [SECONDS]]
set -euo pipefail
cd "$(dirname "$0")/.."
sensors=${1:-32}
seconds=${2:-60}
CARGO_PROFILE_RELEASE_INCREMENTAL=true cargo build --release --quiet --bin feeddiag --example serve_load
for method in bearing library; do
    FEEDDIAG=target/release/feeddiag target/release/examples/serve_load \
        --sensors "$sensors" --seconds "$seconds" --fs 10000 --block 1000 --method "$method"
done
