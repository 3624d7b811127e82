#!/usr/bin/env bash
# TF files (render --tf FILE.lua) are data, loaded in a sandbox: what reaches
# files, processes, modules or stdout fails naming what is not allowed; an
# endless loop, a huge table or a finalizer stops within a bounded time with
# one clear line; precompiled chunks are refused. A normal TF file (using math,
# string and table, and lodcast.tf's helpers) and every preset still render.
# Scripts are not sandboxed.
set -u
: "${LODCAST:?}" "${LODCAST_TEST_DATA:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/tf_file.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"

"$LODCAST" prep "$LODCAST_TEST_DATA/ct-head-64x64x93-i16/quarter.nhdr" -o "$work/head.lcv" --quiet >/dev/null
R="$LODCAST render $work/head.lcv --size 16x16 --reference"

# expect_tf_error NAME TEXT: `render --tf NAME.lua` (the file written before)
# exits 1 within 30 s with one stderr line "lodcast: render: ..." naming the file
# and containing TEXT (grep -E); nothing on stdout, no image, no side effect file.
expect_tf_error() {
  local name=$1 text=$2 out="$work/$1.png"
  local start=$SECONDS
  timeout 30 $R -o "$out" --tf "$work/$name.lua" >"$work/out" 2>"$work/err"
  local rc=$? took=$((SECONDS - start))
  if [ "$rc" -eq 1 ] && [ "$(wc -l <"$work/err")" -eq 1 ] && grep -q "^lodcast: render: .*$name.lua" "$work/err" &&
     grep -qE -- "$text" "$work/err" && [ ! -s "$work/out" ] && [ ! -e "$out" ] && [ ! -e "$work/touched" ]; then
    ok "tf-$name"
  else fail "tf-$name" "exit $rc after ${took}s, stderr: $(cat "$work/err")"; fi
}
not_allowed() { printf '%s\nreturn {{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}}\n' "$2" >"$work/$1.lua"; expect_tf_error "$1" "$3 is not allowed in a TF file"; }

not_allowed io-open "local f = io.open('$work/touched', 'w')" 'io\.open'
not_allowed io-write "io.write('x')" 'io\.write'
not_allowed os-execute "os.execute('touch $work/touched')" 'os\.execute'
not_allowed os-remove "os.remove('$work/head.lcv')" 'os\.remove'
not_allowed require "require('lodcast')" 'require'
not_allowed dofile "dofile('$work/other.lua')" 'dofile'
not_allowed loadfile "loadfile('$work/other.lua')" 'loadfile'
not_allowed package "package.loadlib('libc.so.6', 'system')" 'package\.loadlib'
not_allowed debug "debug.sethook()" 'debug\.sethook'
not_allowed print "print('hello')" 'print'
not_allowed gc "setmetatable({}, {__gc = function() while true do end end}) collectgarbage()" '__gc'
not_allowed pattern "local s = ('a'):rep(40) s:find(('a*'):rep(40) .. 'b')" 'string\.find'
not_allowed load-binary "load(string.dump(function() end), 'x', 'b')" 'load of binary chunks'
[ -e "$work/head.lcv" ] && ok "os-remove-removed-nothing" || fail "os-remove-removed-nothing" "head.lcv is gone"

# Runaway files stop with a clear message, in bounded time.
printf 'while true do end\n' >"$work/loop.lua"
expect_tf_error loop 'runs past [0-9]+ instructions'
printf 'while true do pcall(function() while true do end end) end\n' >"$work/pcall-loop.lua"
expect_tf_error pcall-loop 'runs past [0-9]+ instructions'
printf 'return setmetatable({}, {__len = function() while true do end end})\n' >"$work/len-loop.lua"
expect_tf_error len-loop 'runs past [0-9]+ instructions'
printf 'local t = {}\nfor i = 1, 1e9 do t[i] = i end\n' >"$work/huge.lua"
expect_tf_error huge 'needs more than [0-9]+ MiB'
printf 'local s = ("x"):rep(1e9)\n' >"$work/huge-string.lua"
expect_tf_error huge-string 'needs more than [0-9]+ MiB'
printf 'error({})\n' >"$work/error-table.lua"
expect_tf_error error-table 'error object is a table value'
printf 'return {{0, 0, 0, 0, 0}\n' >"$work/syntax.lua"
expect_tf_error syntax "syntax\.lua:[0-9]+: .*expected"
# A precompiled chunk (written by a script, which may use io) is refused.
printf 'local f = assert(io.open(arg[1], "wb"))\nf:write(string.dump(function() return {{0, 0, 0, 0, 0}} end))\nf:close()\n' \
  >"$work/dump.lua"
"$LODCAST" "$work/dump.lua" "$work/binary.lua"
expect_tf_error binary 'binary chunk'

# A normal TF file may compute its points with math, string and table (and load text).
cat >"$work/computed.lua" <<'TF'
local points = {}
for i = 0, 10 do
  local v = i / 10
  table.insert(points, {v, math.sqrt(v), 0.5, 1 - v, math.min(1, v * v)})
end
assert(string.format("%d", #points) == "11")
return load("return ...", "=points", "t")(points)
TF
$R -o "$work/computed.png" --tf "$work/computed.lua" >/dev/null
check "tf-computed-renders" test -s "$work/computed.png"
printf 'return {raw = true, {0, 0, 0, 0, 0}, {300, 1, 0.5, 0.3, 0}, {1200, 1, 1, 1, 0.8}}\n' >"$work/raw.lua"
$R -o "$work/raw.png" --tf "$work/raw.lua" >/dev/null
check "tf-raw-renders" test -s "$work/raw.png"
# TF files may use lodcast.tf (the constructor, presets, window, colour maps), and
# nothing else of lodcast; their points are in the data's units unless raw= says.
"$LODCAST" prep "$LODCAST_TEST_DATA/ct-abdomen-122x101x112-i32/example_ct.nii.gz" -o "$work/ct.lcv" --quiet >/dev/null
C="$LODCAST render $work/ct.lcv --size 24x24 --reference"
tf_file() { printf '%s\n' "$2" >"$work/$1.lua"; }
tf_file window 'return lodcast.tf.window{center = 300, width = 200, colormap = "viridis", opacity = 0.6}'
tf_file window-raw 'return lodcast.tf.window{center = 300, width = 200, colormap = "viridis", opacity = 0.6, raw = true}'
tf_file window-normalised 'return lodcast.tf.window{center = 300, width = 200, colormap = "viridis", opacity = 0.6, raw = false}'
for name in window window-raw window-normalised; do $C -o "$work/$name.png" --tf "$work/$name.lua" >/dev/null; done
check "tf-file-window-renders" test -s "$work/window.png"
check "tf-file-window-in-hu-on-a-ct-in-hu" cmp -s "$work/window.png" "$work/window-raw.png"
check "tf-file-window-raw-false-differs" bash -c "! cmp -s '$work/window.png' '$work/window-normalised.png'"
tf_file preset-hu 'return lodcast.tf.preset("ct-bone", "HU")'
$C -o "$work/preset-hu.png" --tf "$work/preset-hu.lua" >/dev/null
$C -o "$work/preset-cli.png" --tf ct-bone >/dev/null
check "tf-file-hu-preset-is-the-cli-preset" cmp -s "$work/preset-hu.png" "$work/preset-cli.png"
tf_file colormap 'local m = lodcast.tf.colormaps["cool-warm"]
assert(#m == 256 and lodcast.tf.windows.lung.center == -600)
return {raw = true, {200, m[1][1], m[1][2], m[1][3], 0}, {400, m[256][1], m[256][2], m[256][3], 0.5}}'
$C -o "$work/colormap.png" --tf "$work/colormap.lua" >/dev/null
check "tf-file-colormaps-and-windows" test -s "$work/colormap.png"
tf_file only-tf 'assert(lodcast.open == nil and lodcast.renderer == nil and lodcast.preprocess == nil and lodcast.files == nil)
return lodcast.tf{{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}}'
$R -o "$work/only-tf.png" --tf "$work/only-tf.lua" >/dev/null
check "tf-file-lodcast-holds-only-tf" test -s "$work/only-tf.png"
tf_file head-default 'return {{0.2, 0, 0, 0, 0}, {0.6, 1, 0.8, 0.6, 0.5}}'
tf_file head-normalised 'return {raw = false, {0.2, 0, 0, 0, 0}, {0.6, 1, 0.8, 0.6, 0.5}}'
$R -o "$work/head-default.png" --tf "$work/head-default.lua" >/dev/null
$R -o "$work/head-normalised.png" --tf "$work/head-normalised.lua" >/dev/null
check "tf-file-fractions-by-default-without-units" cmp -s "$work/head-default.png" "$work/head-normalised.png"
not_allowed window-then-io "local w = lodcast.tf.window{center = 0, width = 1}
io.open('$work/touched', 'w')" 'io\.open'
not_allowed helpers-then-require "local m = lodcast.tf.colormaps
require('lodcast.files')" 'require'
tf_file window-bad 'return lodcast.tf.window{center = 0, width = -1}'
expect_tf_error window-bad 'width must be positive'

for preset in ct-skin ct-bone ct-skin-bone mri auto-skin auto-bone auto-skin-bone auto-mri; do
  rm -f "$work/p.png"
  $R -o "$work/p.png" --tf "$preset" >/dev/null
  check "preset-$preset-renders" test -s "$work/p.png"
done

# Scripts are programs, not sandboxed: the full standard library.
printf 'local f = assert(io.open(arg[1], "w"))\nf:write(os.getenv("HOME") and "yes" or "no")\nf:close()\nrequire("lodcast")\n' \
  >"$work/script.lua"
"$LODCAST" "$work/script.lua" "$work/script.out"
check "scripts-have-io-os-require" test -s "$work/script.out"

rm -rf "$work"
finish
