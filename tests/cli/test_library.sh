#!/usr/bin/env bash
# The engine as a C library: make install puts lodcast.h, liblodcast.a and
# lodcast.pc under PREFIX; samples/embed.c builds against that copy alone and
# renders the same pixels as `lodcast render` does for the same frame.
set -u
: "${LODCAST:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/library.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"
build=$(realpath --relative-to="$PWD" "$(dirname "$LODCAST")")
prefix="$work/prefix"

if make -s install PREFIX="$prefix" BUILD="$build" >/dev/null 2>"$work/err"; then ok "install"
else fail "install" "$(cat "$work/err")"; fi
check "installed-header" test -f "$prefix/include/lodcast.h"
check "installed-library" test -f "$prefix/lib/liblodcast.a"
export PKG_CONFIG_PATH="$prefix/lib/pkgconfig"
kernels=$(pkg-config --variable=kerneldir lodcast)
check "pkg-config-kerneldir" test -f "$kernels/raycast.cl"

# Only the installed copy: no -Isrc, the program's own folder as working directory;
# the build's own flags (a sanitizer build's library needs its runtime).
cp samples/embed.c "$work/embed.c"
# shellcheck disable=SC2086 # the flags are words
if (cd "$work" && cc -std=c11 -Wall -Wextra -Werror ${LODCAST_BUILD_FLAGS:-} embed.c -o embed \
      $(pkg-config --cflags --libs --static lodcast)) \
  2>"$work/err"; then ok "embed-builds"
else fail "embed-builds" "$(cat "$work/err")"; fi
check "embed-runs" "$work/embed" "$work/ml.lcv" "$work/embed.png" "$kernels"

"$LODCAST" render "$work/ml.lcv" -o "$work/cli.png" --size 64x64 --tf ct-bone --eye 24,-80,24 --target 24,24,24 \
  --up 0,0,1 --fov 40 >/dev/null 2>"$work/err"
check "cli-renders-the-same-frame" test -f "$work/cli.png"
check "embed-equals-cli" cmp -s "$work/embed.png" "$work/cli.png"
# ...and the frame shows something: a quarter of its pixels or more are lit.
cat >"$work/lit.lua" <<'LUA'
local img = assert(require("lodcast").image.load(arg[1]))
local lit = 0
for y = 0, img.height - 1 do
  for x = 0, img.width - 1 do
    local r, g, b = img:pixel(x, y)
    if r + g + b > 30 then lit = lit + 1 end
  end
end
print(lit)
LUA
lit=$("$LODCAST" "$work/lit.lua" "$work/embed.png" 2>/dev/null || echo 0)
check "embed-image-not-empty" test "$lit" -ge 1024
finish
