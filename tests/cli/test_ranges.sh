#!/usr/bin/env bash
# Numbers at the extremes on the command line, every numeric option of every
# command: a value too large for its type is out of range (never wrapped into
# range: 2^32 + 1 is not 1), and every out-of-range value is bad usage (exit 2)
# with one line naming the option and stating the range the engine enforces
# (lc_render_check_options, lc_camera_check, lc_prep_check_options), with no
# output file left behind. --level's top depends on the file: exit 1, naming it.
set -u
: "${LODCAST:?}" "${LODCAST_TEST_DATA:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/ranges.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"

# expect_range NAME STATUS TEXT OUT command...: exit STATUS, exactly one stderr
# line "lodcast: ..." containing TEXT (fixed string), nothing on stdout, no OUT.
expect_range() {
  local name=$1 want=$2 text=$3 out=$4
  shift 4
  "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  if [ "$rc" -eq "$want" ] && [ "$(wc -l <"$work/err")" -eq 1 ] && grep -q '^lodcast: ' "$work/err" &&
     grep -qF -- "$text" "$work/err" && [ ! -s "$work/out" ] && [ ! -e "$out" ]; then ok "$name"
  else fail "$name" "exit $rc (want $want), stderr: $(cat "$work/err")"; fi
}

"$LODCAST" prep "$LODCAST_TEST_DATA/ct-head-64x64x93-i16/quarter.nhdr" -o "$work/head.lcv" --quiet >/dev/null
"$LODCAST" render "$work/head.lcv" -o "$work/a.png" --size 8x8 --reference >/dev/null
o=$work/x.png
R="$LODCAST render $work/head.lcv -o $o --reference"

# render: --size wraps nowhere (the issue: 4294967297x1 rendered 1x1)
expect_range size-2^32+1 2 "bad value for --size: 4294967297x1 (WxH, whole numbers in 1..8192)" "$o" $R --size 4294967297x1
expect_range size-h-2^32+1 2 "whole numbers in 1..8192" "$o" $R --size 1x4294967297
expect_range size-2^64+1 2 "whole numbers in 1..8192" "$o" $R --size 18446744073709551617x1
expect_range size-8193 2 "whole numbers in 1..8192" "$o" $R --size 8193x1
# render: the engine's ranges, stated
expect_range fov-180 2 "bad value for --fov: 180 (a number in (0, 180))" "$o" $R --fov 180
expect_range fov-0 2 "(a number in (0, 180))" "$o" $R --fov 0
expect_range fov-hex 2 "bad value for --fov: 0x10" "$o" $R --fov 0x10
expect_range step-0 2 "bad value for --step: 0 (a number in 0.001..1000)" "$o" $R --step 0
expect_range step-1001 2 "(a number in 0.001..1000)" "$o" $R --step 1001
expect_range ert-0 2 "bad value for --ert: 0 (a number in (0, 1])" "$o" $R --ert 0
expect_range ert-1.5 2 "(a number in (0, 1])" "$o" $R --ert 1.5
expect_range ortho-0 2 "bad value for --ortho: 0 (a number > 0)" "$o" $R --ortho 0
expect_range ortho-inf 2 "bad value for --ortho: 1e999 (a number > 0)" "$o" $R --ortho 1e999
expect_range level-7 2 "bad value for --level: 7 (a whole number in 0..6)" "$o" "$LODCAST" render "$work/head.lcv" -o "$o" --level 7
expect_range level-2^32 2 "(a whole number in 0..6)" "$o" "$LODCAST" render "$work/head.lcv" -o "$o" --level 4294967296
expect_range level-past-file 1 "--level 5: $work/head.lcv has levels 0..4" "$o" \
  "$LODCAST" render "$work/head.lcv" -o "$o" --level 5
expect_range level-past-file-lod-fixed 1 "--level 5: $work/head.lcv has levels 0..4" "$o" \
  "$LODCAST" render "$work/head.lcv" -o "$o" --level 5 --lod fixed
expect_range level-with-reference 2 "--reference draws every block at L0: no --level" "$o" $R --level 1
expect_range threshold-negative 2 "bad value for --threshold: -1 (a number >= 0)" "$o" \
  "$LODCAST" render "$work/head.lcv" -o "$o" --lod tf --threshold -1
expect_range budget-0 2 "bad value for --budget: 0 (a number > 0)" "$o" "$LODCAST" render "$work/head.lcv" -o "$o" --budget 0
expect_range background-1.5 2 "bad value for --background: 1.5,0,0 (r,g,b, numbers in 0..1)" "$o" $R --background 1.5,0,0
expect_range eye-inf 2 "bad value for --eye: 1e999,0,0 (x,y,z, numbers)" "$o" $R --eye 1e999,0,0
# prep: the engine's ranges (lc_prep_check_options), stated
P="$LODCAST prep $LODCAST_TEST_DATA/ct-head-64x64x93-i16/quarter.nhdr -o $work/p.lcv --quiet"
expect_range prep-block-2^32+16 2 "bad value for --block: 4294967312 (a whole number in 8..64)" "$work/p.lcv" $P --block 4294967312
expect_range prep-block-12 2 "--block 12: must be 8, 16, 32 or 64" "$work/p.lcv" $P --block 12
expect_range prep-bins-0 2 "bad value for --bins: 0 (a whole number in 8..256)" "$work/p.lcv" $P --bins 0
expect_range prep-bins-2^32+32 2 "(a whole number in 8..256)" "$work/p.lcv" $P --bins 4294967328
expect_range prep-zstd-0 2 "bad value for --zstd: 0 (a whole number in 1..19)" "$work/p.lcv" $P --zstd 0
expect_range prep-zstd-100 2 "(a whole number in 1..19)" "$work/p.lcv" $P --zstd 100
expect_range prep-threads-300 2 "bad value for --threads: 300 (a whole number in 1..256)" "$work/p.lcv" $P --threads 300
expect_range prep-dims-2^32+1 2 "bad value for --dims: 4294967297,1,1 (X,Y,Z, whole numbers in 1..1048576)" \
  "$work/p.lcv" "$LODCAST" prep "$work/a.png" -o "$work/p.lcv" --dims 4294967297,1,1 --type u8 --quiet
expect_range prep-spacing-0 2 "bad value for --spacing: 0,1,1 (a,b,c, numbers in (0, 1000000000])" \
  "$work/p.lcv" "$LODCAST" prep "$work/a.png" -o "$work/p.lcv" --dims 1,1,1 --type u8 --spacing 0,1,1 --quiet
expect_range prep-offset-2^64 2 "bad value for --offset: 18446744073709551616 (a whole number >= 0)" \
  "$work/p.lcv" "$LODCAST" prep "$work/a.png" -o "$work/p.lcv" --dims 1,1,1 --type u8 --offset 18446744073709551616 --quiet
# info, export, diff
expect_range info-block-2^32 2 "bad value for --block: 4294967296 (a whole number in 0..4294967295)" - \
  "$LODCAST" info "$work/head.lcv" --block 4294967296
expect_range info-block-past-file 1 "--block 96: $work/head.lcv has blocks 0..95" - "$LODCAST" info "$work/head.lcv" --block 96
expect_range export-level-2^32 2 "bad value for --level: 4294967296 (a whole number in 0..6)" "$work/e.nrrd" \
  "$LODCAST" export "$work/head.lcv" --level 4294967296 -o "$work/e.nrrd"
expect_range export-level-past-file 1 "--level 5: $work/head.lcv has levels 0..4" "$work/e.nrrd" \
  "$LODCAST" export "$work/head.lcv" --level 5 -o "$work/e.nrrd"
expect_range diff-max-0 2 "bad value for --max: 0 (a number > 0)" "$work/h.png" \
  "$LODCAST" diff "$work/a.png" "$work/a.png" --heatmap "$work/h.png" --max 0
expect_range diff-max-hex 2 "bad value for --max: 0x10" "$work/h.png" \
  "$LODCAST" diff "$work/a.png" "$work/a.png" --heatmap "$work/h.png" --max 0x10

# The ends of the ranges themselves are fine.
$R --size 8x1 --fov 179.9 --step 1000 --ert 1 >/dev/null
check "render-at-range-ends" test -s "$o"
rm -f "$o"
"$LODCAST" render "$work/head.lcv" -o "$o" --size 8x8 --level 4 --ortho 1e-3 --ert 1e-9 >/dev/null
check "render-top-level-tiny-ortho" test -s "$o"

rm -rf "$work"
finish
