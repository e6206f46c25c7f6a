#!/usr/bin/env bash
# Fuzzes scenario parsing and a short simulation (fuzz/fuzz_targets/scenario.rs) for a bounded
# time, then copies any crashing input into fuzz/regressions/, which the normal test suite runs.
# Usage: scripts/fuzz.sh [SECONDS]   (default 600)
# cargo-fuzz needs nightly flags; on this stable toolchain RUSTC_BOOTSTRAP=1 enables them.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --version 0.13.2 --locked
mkdir -p fuzz/corpus/scenario
cd fuzz
status=0
RUSTC_BOOTSTRAP=1 cargo fuzz run scenario corpus/scenario seeds -- \
  -max_total_time="$seconds" -timeout=20 -rss_limit_mb=4096 -print_final_stats=1 || status=$?
shopt -s nullglob
for crash in artifacts/scenario/crash-* artifacts/scenario/timeout-* artifacts/scenario/oom-*; do
  cp "$crash" "regressions/$(basename "$crash").toml"
  echo "kept $crash as fuzz/regressions/$(basename "$crash").toml"
done
exit $status
