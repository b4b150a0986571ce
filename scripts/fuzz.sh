#!/usr/bin/env bash
# Runs every cargo-fuzz target for a fixed time and prints executions and crashes per target.
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]      (default 600 s, all targets)
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`). New corpus entries go
# to target/fuzz-corpus/, so the committed seeds in fuzz/corpus/ stay as they are; crashing
# inputs land in fuzz/artifacts/TARGET/ (copy each into fuzz/regressions/ and fix it).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-600}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(bvh audio manifest eval)
fi
printf '%-10s %12s %10s %8s\n' target executions exec/s crashes
for t in "${targets[@]}"; do
    work="target/fuzz-corpus/$t"
    mkdir -p "$work" "fuzz/artifacts/$t"
    log="target/fuzz-$t.log"
    before=$(find "fuzz/artifacts/$t" -type f | wc -l)
    (cd fuzz && cargo +nightly fuzz run -O "$t" "../$work" "corpus/$t" -- \
        -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=2048 \
        -timeout=10) >"$log" 2>&1 || true
    after=$(find "fuzz/artifacts/$t" -type f | wc -l)
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
    printf '%-10s %12s %10s %8s\n' "$t" "${execs:-0}" "${rate:-0}" "$((after - before))"
done
