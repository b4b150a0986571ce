#!/usr/bin/env bash
# Peak memory (maximum resident set size, /usr/bin/time -v) of `gesture-cli generate` and
# `gesture-cli features` on one hour of real speech: a ../shared/data recording repeated to 3600 s,
# at its own rate (16 kHz ZEGGS, resampled to the model's 44.1 kHz) and at 44.1 kHz (Trinity).
#   benches/peak_memory.sh [SECONDS]      (default 3600; needs the release build and .venv)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-3600}"
cli="${GESTURE_CLI:-target/release/gesture-cli}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
.venv/bin/python - "$seconds" "$work" <<'PY'
import sys
import numpy as np
import soundfile as sf
seconds, work = float(sys.argv[1]), sys.argv[2]
for name, src in [("zeggs16k", "../shared/data/paired/zeggs/067_Speech_2_x_1_0.wav"),
                  ("trinity44k", "../shared/data/speech/trinity/audio3_20sec.wav")]:
    x, fs = sf.read(src, dtype="int16", always_2d=True)
    n = int(seconds * fs)
    sf.write(f"{work}/{name}.wav", np.resize(x[:, 0], n), fs, subtype="PCM_16")
PY
printf '%-12s %-10s %10s %12s\n' input command wall_s peak_MiB
for name in zeggs16k trinity44k; do
    for cmd in generate features; do
        extra=(-o "$work/out.bvh")
        [ "$cmd" = features ] && extra=(--preset mfcc+prosody -o "$work/out.npy")
        /usr/bin/time -v "$cli" "$cmd" "$work/$name.wav" "${extra[@]}" --force \
            2>"$work/time.txt" >/dev/null || { cat "$work/time.txt"; exit 1; }
        kb=$(grep 'Maximum resident set size' "$work/time.txt" | grep -o '[0-9]*$')
        wall=$(grep 'Elapsed (wall clock)' "$work/time.txt" | awk '{print $NF}')
        printf '%-12s %-10s %10s %12d\n' "$name" "$cmd" "$wall" "$((kb / 1024))"
    done
done
