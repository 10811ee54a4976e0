#!/usr/bin/env bash
# The GPU machine's run behind a shipped device profile and the "frame a user gets" targets (issue 30),
# through `device` from the checkout root:
#   source .gpu-kit/setup.sh; bash docs/gpu-auto.sh
# 1. psmlab calibrate (timed: its target is 60 s) -> $OUT/profile.toml, also where auto reads it;
# 2. psmlab bench --suite frame with that profile in place: the demo rows (every path auto) with
#    their outer frame time beside the sum of the scopes, and the particle paths;
# 3. the headless window's frame rate at 8K particles (the UI drawn, auto paths);
# 4. any extra probe scripts in PROBES (e.g. outer-timing checks), each given its output file.
# Everything lands in $OUT (the device's) or $W/out.
set -u
W=${W:-/tmp/w}
OUT=${OUT:-$W/out}
mkdir -p "$W" "$OUT"
export XDG_CONFIG_HOME=${XDG_CONFIG_HOME:-$W/xdg}
export PYTHONUNBUFFERED=1
{ date -u; nvidia-smi -L 2>&1; } > "$OUT/machine.txt"
BENCH_ARGS=${BENCH_ARGS:---frames 30 --warmup 5}
if [[ -z "${NO_CALIBRATE:-}" ]]; then  # NO_CALIBRATE=1: a profile already in $XDG_CONFIG_HOME
  t0=$(date +%s)
  timeout ${CALIBRATE_S:-150} python3 -m app calibrate ${CALIBRATE_ARGS:-} > "$OUT/calibrate.log" 2>&1
  echo "calibrate rc=$? wall_s=$(( $(date +%s) - t0 ))" >> "$OUT/rc.txt"
fi
cp "$XDG_CONFIG_HOME"/psmlab/profiles/*.toml "$OUT/" 2>/dev/null
timeout ${FRAME_S:-200} python3 -m app bench --suite frame $BENCH_ARGS --no-plots \
  --out "$OUT/bench-frame" > "$OUT/bench-frame.log" 2>&1
echo "frame rc=$?" >> "$OUT/rc.txt"
timeout ${WINDOW_S:-60} python3 -m app.bench.window_run --window headless --out "$OUT/window-8k" --counts 8192 \
  --frames 300 > "$OUT/window.log" 2>&1
echo "window rc=$?" >> "$OUT/rc.txt"
for p in ${PROBES:-}; do
  timeout ${PROBE_S:-90} python3 "$p" "$OUT/$(basename "$p" .py).json" > "$OUT/$(basename "$p" .py).log" 2>&1
  echo "$p rc=$?" >> "$OUT/rc.txt"
done
cat "$OUT/rc.txt"
