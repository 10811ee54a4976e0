#!/usr/bin/env bash
# A GLX window on the GPU machine (issue 12): Xvfb, xkbcomp, the keymaps, Mesa's DRI drivers (the
# server's own GLX) and the X client libraries pyglet loads, as Debian packages unpacked into a
# prefix of their own (never into /). They come to ~60 MB, so they travel in a call of their own:
#   here, once:            bash docs/gpu-xvfb.sh download        # -> .xvfb-debs/ (ignored by git)
#   device call 1:         bash docs/gpu-xvfb.sh unpack          # carry .xvfb-debs -> .xroot/
#   device call 2 (warm):  source .gpu-kit/setup.sh; bash docs/gpu-xvfb.sh window   # carry .gpu-kit
# An ignored folder made on the machine (.xroot) stays there while it is warm (30 s idle), so
# call 2 must follow call 1 at once. `window` runs app/bench/window_run.py with the pyglet window
# under that Xvfb and NVIDIA's GLX client library (__GLX_VENDOR_LIBRARY_NAME=nvidia); its table
# (window.md) names the device each run rendered on, which is what says whether the GPU drew it.
set -u
DEBS=${DEBS:-.xvfb-debs}
XROOT=${XROOT:-.xroot}
# the server, xkbcomp and keymaps, Mesa's DRI (swrast) and what they link, less the base system
# (libc, libstdc++, zlib, zstd, lzma, bz2, tinfo, ffi: on every machine); the X client
# libraries pyglet loads (Xi, Xinerama, Xcursor) beside those the server pulls in; x11-xkb-utils'
# other tools (xkbprint, xkbvleds: Xaw, Xt) are not needed, xkbcomp links Xlib and xkbfile only
PACKAGES="xvfb xserver-common x11-common x11-xkb-utils xkb-data libgl1-mesa-dri libglx-mesa0 libglapi-mesa
 libgl1 libglvnd0 libglx0 libllvm15 libz3-4 libxml2 libicu72 libedit2 libelf1 libsensors5 libsensors-config
 libdrm2 libdrm-common libdrm-amdgpu1 libdrm-intel1 libdrm-nouveau2 libdrm-radeon1 libpciaccess0 libexpat1
 libaudit1 libaudit-common libcap-ng0 libcap2 libbsd0 libmd0 libgcrypt20 libgpg-error0 libsystemd0 liblz4-1
 libselinux1 libpcre2-8-0 libunwind8 libpixman-1-0 libxfont2 libfontenc1 libfreetype6 libpng16-16 libbrotli1
 libx11-6 libx11-data libx11-xcb1 libxau6 libxdmcp6 libxcb1 libxcb-dri2-0 libxcb-dri3-0 libxcb-glx0
 libxcb-present0 libxcb-randr0 libxcb-shm0 libxcb-sync1 libxcb-xfixes0 libxshmfence1 libxxf86vm1 libxext6
 libxfixes3 libxrender1 libxrandr2 libxkbfile1
 libxi6 libxinerama1 libxcursor1"

case "${1:-}" in
  download)
    mkdir -p "$DEBS" && (cd "$DEBS" && apt-get download $PACKAGES) || exit 2
    grep -qx '/.xvfb-debs/' .git/info/exclude 2>/dev/null || echo '/.xvfb-debs/' >> .git/info/exclude
    grep -qx '/.xroot/' .git/info/exclude 2>/dev/null || echo '/.xroot/' >> .git/info/exclude
    du -sh "$DEBS" ;;
  unpack)
    [[ -d "$DEBS" ]] || { echo "gpu-xvfb: no $DEBS (run 'download' here and carry it)" >&2; exit 2; }
    rm -rf "$XROOT" && mkdir -p "$XROOT"
    for f in "$DEBS"/*.deb; do dpkg -x "$f" "$XROOT" || exit 2; done
    python3 -m app.bench.xvfb_prefix "$XROOT" || exit 2
    du -sh "$XROOT"
    # does the server start here? (its libraries, keymaps and GLX); the display number it took, or why not
    exec 3>"$XROOT/display.txt"
    "$XROOT/Xvfb" -displayfd 3 -screen 0 64x64x24 -nolisten tcp 2>"$XROOT/xvfb.err" & pid=$!
    sleep 5; exec 3>&-
    if [[ -s "$XROOT/display.txt" ]]; then echo "Xvfb started on :$(cat "$XROOT/display.txt")"; kill $pid
    else echo "Xvfb did not start:"; tail -20 "$XROOT/xvfb.err"; exit 2; fi
    grep -i -E "glx|dri|error" "$XROOT/xvfb.err" | head -10 ;;
  window)
    [[ -x "$XROOT/Xvfb" ]] || { echo "gpu-xvfb: no $XROOT/Xvfb (run 'unpack' in the call before, on the same warm machine)" >&2; exit 2; }
    W=${W:-/tmp/wg}; OUT=${OUT:-$W/out}; mkdir -p "$W" "$OUT"
    # GLX_VENDOR= (empty) leaves the vendor to libglvnd: Mesa's, to try this script on a desktop
    [[ -n "${GLX_VENDOR-nvidia}" ]] && export __GLX_VENDOR_LIBRARY_NAME=${GLX_VENDOR-nvidia}
    export LD_LIBRARY_PATH="$PWD/$XROOT/client-lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    { timeout "${WINDOW_S:-150}" python3 -m app.bench.window_run --xvfb "$XROOT/Xvfb" --out "$W/window-glx-8k" \
        --counts 8192 --frames "${FRAMES:-300}" --size "${SIZE:-1920x1080}"
      timeout "${WINDOW_S:-150}" python3 -m app.bench.window_run --xvfb "$XROOT/Xvfb" --out "$W/window-glx-1m" \
        --counts "${COUNT_1M:-1048576}" --frames "${FRAMES:-200}" --size "${SIZE:-1920x1080}" --set particles.radius=0.05; } > "$W/window-glx.log" 2>&1
    echo "window-glx rc=$?" >> "$W/rc.txt"
    tar czf "$OUT/window-glx.tgz" -C "$W" --exclude=out .
    tail -30 "$W/window-glx.log" ;;
  *)
    echo "usage: bash docs/gpu-xvfb.sh download|unpack|window" >&2; exit 2 ;;
esac
