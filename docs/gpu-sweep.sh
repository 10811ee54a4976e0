#!/usr/bin/env bash
# The GPU machine's sweep behind docs/benchmarks.md, run through `device` from the checkout root:
#   source .gpu-kit/setup.sh; BUDGET_S=560 bash docs/gpu-sweep.sh
# Each `psmlab bench` suite gets a time share of BUDGET_S (seconds) so that whatever ran comes
# back even when the machine's per-command limit cuts the sweep short; the results documents
# (results.json, the .md tables, the logs) are tarred into $OUT/bench.tgz. With a baseline tree in
# BASELINE (a `git archive` of an earlier commit), its psm and ssao suites run after main's, in the
# same call on the same card, so the two can be set side by side. Split over two calls on a warm
# machine: SUITES="psm:150 particles:90 ssao:150 frame:90" EXTRAS=0 BASE_SUITES="" first, then
# SUITES="screen:60 cpu:60" W=/tmp/w2 (its window run, the 16M check and the baseline). Then, on
# any machine, `psmlab bench --merge W/after-*/results.json --out DIR` makes one document of the
# "after" suites, its targets judged over all of them.
set -u
BUDGET_S=${BUDGET_S:-540}
SUITES=${SUITES:-"psm:90 particles:70 ssao:90 frame:60 screen:40 cpu:40"}
BASE_SUITES=${BASE_SUITES-"psm:50 ssao:50"}  # empty: no baseline suites
BASELINE=${BASELINE:-.bench-before}
BENCH_ARGS=${BENCH_ARGS:-"--frames 30 --warmup 5"}
W=${W:-/tmp/w}
OUT=${OUT:-$W/out}
mkdir -p "$W" "$OUT"
start=$(date +%s)
left() { echo $(( BUDGET_S - ($(date +%s) - start) )); }
share() {  # the smaller of a suite's share and what is left, keeping 20 s for the tar
  local s=$1 l; l=$(( $(left) - 20 )); (( s < l )) && echo "$s" || echo "$l"; }
{ date -u; nvidia-smi -L 2>&1; nvidia-smi --query-gpu=name,clocks.sm,clocks.mem,power.limit --format=csv 2>&1
  # what a GLX window on the GPU would need: NVIDIA's GLX client library and its X server side
  echo "NVIDIA GLX/X driver files:"; ls -l /usr/lib/x86_64-linux-gnu/libGLX_nvidia* /usr/lib/xorg/modules/extensions/*nvidia* \
    /usr/lib/xorg/modules/drivers/nvidia_drv.so /usr/lib/x86_64-linux-gnu/nvidia/xorg 2>&1
  echo "GL limits (app/gpu/limits.py):"; timeout 30 python3 -m app.gpu.limits 2>&1; } > "$W/machine.txt"

run_suites() {  # $1 = label, $2 = tree (PYTHONPATH root), $3 = suites with shares, $4 = more bench arguments
  local label=$1 tree=$2 name t
  for s in $3; do
    name=${s%%:*}; t=$(share "${s##*:}")
    if (( t < 15 )); then echo "skipped: $label $name (no time left)" >> "$W/skipped.txt"; continue; fi
    ( cd "$tree" && PYTHONPATH="$PWD:/tmp/site" timeout "$t" python3 -m app bench --suite "$name" \
        $BENCH_ARGS ${4:-} --no-plots --out "$W/$label-$name" ) \
        > "$W/$label-$name.log" 2>&1
    echo "$label $name: rc=$? in ${t}s share" >> "$W/rc.txt"
  done
}

if [[ -z "${WINDOW_ONLY:-}" ]]; then
  # --no-fit: the texture-cache model is fitted by `psmlab bench --merge` on the machine that
  # digests the results, not in the ssao suite's share of GPU time (the baseline tree predates it)
  run_suites after "$PWD" "$SUITES" --no-fit
  if [[ "${EXTRAS:-1}" == 1 ]]; then  # EXTRAS=0: the bench suites only (a sweep split over two calls)
  # the window's frame rate: the viewer and UI in an offscreen EGL framebuffer (the GLX window under a
  # carried Xvfb is docs/gpu-xvfb.sh, two calls of its own)
  t=$(share ${WINDOW_S:-50}); (( t >= 20 )) && { timeout "$t" bash -c "python3 -m app.bench.window_run --window headless \
      --out $W/window-8k --counts 8192 --frames 300 && python3 -m app.bench.window_run --window headless \
      --out $W/window-1m --counts 1048576 --frames 200 --set particles.radius=0.05" > "$W/window.log" 2>&1
      echo "window rc=$?" >> "$W/rc.txt"; }
  # the 16M refusal: a clear message and exit code 2 before any allocation
  t=$(share 20); (( t >= 10 )) && { timeout "$t" python3 -m app capture --size 320x180 \
      --set particles.count=16000000 --out "$W/cap16m.png" > "$W/cap16m.log" 2>&1; echo "cap16m rc=$?" >> "$W/rc.txt"; }
  fi
  [[ -d "$BASELINE" ]] && run_suites before "$PWD/$BASELINE" "$BASE_SUITES"
fi
find "$W" -name '*.csv' -delete
tar czf "$OUT/bench.tgz" -C "$W" --exclude=out .
echo "sweep done in $(( $(date +%s) - start )) s"; cat "$W/rc.txt" 2>/dev/null
