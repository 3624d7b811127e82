#!/usr/bin/env bash
# lodcast tfplot (a TF over the volume's histogram, as a PNG) and lodcast info
# --histogram: a valid PNG of the asked size, deterministic, different for a
# different TF; TF files and presets as render takes them; bad input refused
# with one line naming the problem, nothing written, no temporary left; the
# printed histogram adds up to the voxel count.
set -u
: "${LODCAST:?}" "${LODCAST_TEST_DATA:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/tfplot.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"
is_png() { [ "$(head -c 8 "$1" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ]; }
# WxH from the PNG's IHDR chunk
png_size() { printf '%dx%d' "0x$(od -An -tx1 -j16 -N4 "$1" | tr -d ' \n')" "0x$(od -An -tx1 -j20 -N4 "$1" | tr -d ' \n')"; }
no_temporaries() { [ -z "$(find "$work" -name '*.tmp.*')" ]; }
# expect_error NAME STATUS TEXT OUT CMD...: exit STATUS, one stderr line "lodcast: tfplot: ..." with TEXT
# (grep -E), nothing on stdout, no OUT, no temporary
expect_error() {
  local name=$1 want=$2 text=$3 out=$4
  shift 4
  "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  if [ "$rc" -eq "$want" ] && [ "$(wc -l <"$work/err")" -eq 1 ] && grep -q "^lodcast: tfplot: " "$work/err" &&
     grep -qE -- "$text" "$work/err" && [ ! -s "$work/out" ] && [ ! -e "$out" ] && no_temporaries; then ok "$name"
  else fail "$name" "exit $rc (want $want), stderr: $(cat "$work/err")"; fi
}

"$LODCAST" prep "$LODCAST_TEST_DATA/ct-abdomen-122x101x112-i32/example_ct.nii.gz" -o "$work/ct.lcv" --quiet >/dev/null
"$LODCAST" prep "$LODCAST_TEST_DATA/ct-head-64x64x93-i16/quarter.nhdr" -o "$work/head.lcv" --quiet >/dev/null
P="$LODCAST tfplot $work/ct.lcv"

$P --tf ct-bone --size 400x220 -o "$work/bone.png" >"$work/out"
check "tfplot-writes-a-png" is_png "$work/bone.png"
check "tfplot-asked-size" [ "$(png_size "$work/bone.png")" = 400x220 ]
check "tfplot-prints-one-line" [ "$(wc -l <"$work/out")" -eq 1 ]
$P --tf ct-bone --size 400x220 -o "$work/bone2.png" >/dev/null
check "tfplot-deterministic" cmp -s "$work/bone.png" "$work/bone2.png"
$P --tf ct-skin --size 400x220 -o "$work/skin.png" >/dev/null
check "tfplot-differs-by-tf" bash -c "! cmp -s '$work/bone.png' '$work/skin.png'"
$P -o "$work/default.png" >/dev/null
check "tfplot-default-size" [ "$(png_size "$work/default.png")" = 640x360 ]
$P --tf ct-lung --range -1100,0 --bins 8 -o "$work/lung.png" >/dev/null
check "tfplot-range-and-bins" [ "$(png_size "$work/lung.png")" = 640x360 ]
printf 'return lodcast.tf.window{center = 300, width = 200, colormap = "viridis", opacity = 0.5}\n' >"$work/window.lua"
$P --tf "$work/window.lua" -o "$work/window.png" >/dev/null
check "tfplot-tf-file-with-window" is_png "$work/window.png"
"$LODCAST" tfplot "$work/head.lcv" --tf auto-bone -o "$work/auto.png" >/dev/null
check "tfplot-percentile-preset" is_png "$work/auto.png"

printf 'return {{0, 0, 0, 0, 0}\n' >"$work/broken.lua"
printf 'return {{0, 2, 0, 0, 0}}\n' >"$work/bad-colour.lua"
expect_error tfplot-missing-file 1 "missing.lcv" "$work/x.png" $LODCAST tfplot "$work/missing.lcv" -o "$work/x.png"
expect_error tfplot-not-a-brick-file 1 "broken.lua" "$work/x.png" $LODCAST tfplot "$work/broken.lua" -o "$work/x.png"
expect_error tfplot-tf-file-syntax 1 "broken\.lua:[0-9]+:" "$work/x.png" $P --tf "$work/broken.lua" -o "$work/x.png"
expect_error tfplot-tf-file-bad-colour 1 "bad-colour\.lua.*outside \[0, 1\]" "$work/x.png" \
  $P --tf "$work/bad-colour.lua" -o "$work/x.png"
expect_error tfplot-tf-file-missing 1 "nope\.lua" "$work/x.png" $P --tf "$work/nope.lua" -o "$work/x.png"
expect_error tfplot-unknown-preset 2 "unknown transfer function preset 'ct-liver'" "$work/x.png" \
  $P --tf ct-liver -o "$work/x.png"
expect_error tfplot-hu-preset-on-data-without-units 2 "head\.lcv is not a CT in HU" "$work/x.png" \
  $LODCAST tfplot "$work/head.lcv" --tf ct-lung -o "$work/x.png"
expect_error tfplot-too-small 2 "width 240" "$work/x.png" $P --size 100x100 -o "$work/x.png"
expect_error tfplot-bad-range 2 "--range 5,1" "$work/x.png" $P --range 5,1 -o "$work/x.png"
expect_error tfplot-range-not-numbers 2 "--range a,b" "$work/x.png" $P --range a,b -o "$work/x.png"
expect_error tfplot-too-many-bins 2 "64 bins.*32 per block" "$work/x.png" $P --bins 64 -o "$work/x.png"
expect_error tfplot-needs-output 2 "-o" "$work/x.png" $P
expect_error tfplot-output-in-missing-folder 1 "no-such-dir" "$work/no-such-dir/x.png" \
  $P -o "$work/no-such-dir/x.png"
cp "$work/ct.lcv" "$work/keep.lcv"
expect_error tfplot-output-is-the-input 1 "keep\.lcv" "$work/none" $LODCAST tfplot "$work/keep.lcv" -o "$work/keep.lcv"
check "tfplot-input-untouched" cmp -s "$work/ct.lcv" "$work/keep.lcv"
# an older plot at the output stays as it was when the new one fails
cp "$work/bone.png" "$work/old.png"
$P --tf "$work/broken.lua" -o "$work/old.png" >/dev/null 2>&1
check "tfplot-failure-keeps-older-file" cmp -s "$work/bone.png" "$work/old.png"

# info --histogram: rows and percentiles as text, every voxel counted in the JSON
"$LODCAST" info "$work/ct.lcv" --histogram >"$work/hist.txt"
check "info-histogram-32-rows" [ "$(grep -cE '^ +-?[0-9.e+]+ +-?[0-9.e+]+ +[0-9]+ +[0-9.]+%' "$work/hist.txt")" -eq 32 ]
check "info-histogram-units-and-percentiles" grep -q "units: HU" "$work/hist.txt"
check "info-histogram-percentiles" grep -qE '^percentiles: +p0.1 ' "$work/hist.txt"
"$LODCAST" info "$work/ct.lcv" --histogram --bins 8 --json >"$work/hist.json"
check "info-histogram-json-adds-up" python3 -c '
import json, sys
h = json.load(open(sys.argv[1]))
assert h["bins"] == 8 and len(h["counts"]) == 8 and len(h["edges"]) == 9, h
assert sum(h["counts"]) == h["voxels"] == 122 * 101 * 112, (sum(h["counts"]), h["voxels"])
assert h["edges"][0] == -1207 and h["units"] == "HU"
p = h["percentiles"]
assert p["1"] <= p["50"] <= p["99"], p
' "$work/hist.json"
"$LODCAST" info "$work/ct.lcv" --bins 8 >/dev/null 2>"$work/err"
check "info-bins-without-histogram" [ $? -eq 2 ]
"$LODCAST" info "$work/ct.lcv" --histogram --bins 64 >"$work/out" 2>"$work/err"
rc=$?
refused_bins() { [ "$rc" -eq 1 ] && [ ! -s "$work/out" ] && grep -q "ct.lcv: a histogram of 64 bins" "$work/err"; }
check "info-histogram-too-many-bins" refused_bins
"$LODCAST" info "$work/ct.lcv" >"$work/info.txt"
check "info-prints-units" grep -q '^units: *HU$' "$work/info.txt"

rm -rf "$work"
finish
