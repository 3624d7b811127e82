#!/usr/bin/env bash
# lodcast render from the command line: presets and TF files, perspective and
# orthographic, the reference, --verbose, determinism, one-line errors with
# exit 2 for bad usage, usage from the option table, and --lod/--threshold/--budget.
set -u
: "${LODCAST:?}" "${LODCAST_TEST_DATA:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/render.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"
is_png() { [ "$(head -c 8 "$1" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ]; }
# one line on stderr starting with "lodcast: " and containing $2; non-zero exit, no output file
expect_error() {
  local name=$1 word=$2 out=$3
  shift 3
  "$@" >/dev/null 2>"$work/err"
  local rc=$?
  if [ "$rc" -ne 0 ] && [ "$rc" -lt 128 ] && [ "$(wc -l <"$work/err")" -eq 1 ] &&
     grep -q "^lodcast: .*$word" "$work/err" && [ ! -e "$out" ]; then ok "$name"
  else fail "$name" "exit $rc, stderr: $(cat "$work/err")"; fi
}

"$LODCAST" prep "$LODCAST_TEST_DATA/ct-head-64x64x93-i16/quarter.nhdr" -o "$work/head.lcv" --quiet >/dev/null
L="$LODCAST render $work/head.lcv --size 96x80"

$L -o "$work/a.png" >/dev/null
check "render-preset-writes-png" is_png "$work/a.png"
$L -o "$work/b.png" >/dev/null
check "render-is-deterministic" cmp -s "$work/a.png" "$work/b.png"
$L -o "$work/ortho.png" --ortho 250 --eye 100,-400,70 --target 100,100,70 --up 0,0,-1 --sampling nb --level 1 >/dev/null
check "render-ortho-nb-level1" is_png "$work/ortho.png"
$L -o "$work/ref.png" --reference --step 0.25 >/dev/null
check "render-reference" is_png "$work/ref.png"
check "kernel-close-to-reference" bash -c "'$LODCAST' diff '$work/a.png' '$work/ref.png' --json | python3 -c '
import json, sys
d = json.load(sys.stdin)
assert d[\"de76\"][\"mean\"] < 0.5, d'"
"$LODCAST" render "$work/head.lcv" -o "$work/v.png" --size 32x32 --verbose 2>"$work/verbose" >/dev/null
check "verbose-names-device" grep -q "OpenCL device: " "$work/verbose"

# A volume in view that no sample reaches (a TF transparent everywhere) renders,
# with a warning saying so; a volume that shows gives none.
printf 'return {{0, 0, 0, 0, 0}, {1, 1, 1, 1, 0}}\n' >"$work/clear.lua"
$L -o "$work/clear.png" --tf "$work/clear.lua" >/dev/null 2>"$work/clear.err"
check "no-sample-warns" grep -q "^lodcast: render: warning: [0-9]* rays cross the volume but no sample was taken" \
  "$work/clear.err"
$L -o "$work/shows.png" >/dev/null 2>"$work/shows.err"
check "a-visible-volume-does-not-warn" test ! -s "$work/shows.err"

printf 'return {\n  {0.0, 0, 0, 0, 0},\n  {0.4, 1, 0.5, 0.3, 0},\n  {0.7, 1, 1, 1, 0.8},\n}\n' >"$work/tf.lua"
$L -o "$work/tf.png" --tf "$work/tf.lua" >/dev/null
check "render-tf-file" is_png "$work/tf.png"
check "tf-file-changes-image" bash -c "! cmp -s '$work/a.png' '$work/tf.png'"

# --preintegrate: a spike 2 % of the range wide at step 2, kernel and reference
# pre-integrated within 0.5 mean dE76, the summary says so, and the image is not
# the plain one (which steps over most of the spike).
printf 'return {{0.39, 1, 0.8, 0.6, 0}, {0.4, 1, 0.8, 0.6, 1}, {0.41, 1, 0.8, 0.6, 0}}\n' >"$work/spike.lua"
$L -o "$work/pre.png" --tf "$work/spike.lua" --step 2 --preintegrate >"$work/pre.out"
$L -o "$work/pre_ref.png" --tf "$work/spike.lua" --step 2 --preintegrate --reference >/dev/null
$L -o "$work/spike_plain.png" --tf "$work/spike.lua" --step 2 >/dev/null
check "preintegrate-in-summary" grep -q ", pre-integrated" "$work/pre.out"
check "preintegrate-kernel-close-to-reference" bash -c "'$LODCAST' diff '$work/pre.png' '$work/pre_ref.png' --json | python3 -c '
import json, sys
d = json.load(sys.stdin)
assert d[\"de76\"][\"mean\"] < 0.5, d'"
check "preintegrate-changes-image" bash -c "'$LODCAST' diff '$work/pre.png' '$work/spike_plain.png' --json | python3 -c '
import json, sys
d = json.load(sys.stdin)
assert d[\"de76\"][\"mean\"] > 1, d'"

printf 'return {{0, 0, 0, 0, 2}}\n' >"$work/bad_tf.lua"
expect_error "tf-file-bad-point" "bad_tf.lua.*outside" "$work/x1.png" $L -o "$work/x1.png" --tf "$work/bad_tf.lua"
printf 'return 42\n' >"$work/num_tf.lua"
expect_error "tf-file-not-a-table" "num_tf.lua.*table" "$work/x2.png" $L -o "$work/x2.png" --tf "$work/num_tf.lua"
expect_error "tf-preset-unknown" "unknown transfer function preset" "$work/x3.png" $L -o "$work/x3.png" --tf nope
expect_error "missing-input" "absent.lcv" "$work/x4.png" "$LODCAST" render "$work/absent.lcv" -o "$work/x4.png"
expect_error "bad-sampling" "sampling" "$work/x5.png" $L -o "$work/x5.png" --sampling trilinear
expect_error "level-out-of-range" "level 6" "$work/x6.png" $L -o "$work/x6.png" --level 6
expect_error "eye-equals-target" "coincide" "$work/x7.png" $L -o "$work/x7.png" --eye 1,2,3 --target 1,2,3
expect_error "bad-size" "size" "$work/x8.png" $L -o "$work/x8.png" --size 0x10

# expect_status NAME STATUS WORD OUT command...: exit STATUS, one stderr line
# "lodcast: ..." containing WORD, nothing on stdout, no OUT left behind.
expect_status() {
  local name=$1 want=$2 word=$3 out=$4
  shift 4
  "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  if [ "$rc" -eq "$want" ] && [ "$(wc -l <"$work/err")" -eq 1 ] && grep -q "^lodcast: .*$word" "$work/err" &&
     [ ! -s "$work/out" ] && [ ! -e "$out" ]; then ok "$name"
  else fail "$name" "exit $rc (want $want), stderr: $(cat "$work/err")"; fi
}
# summary_field FILE REGEX: the first number after REGEX in a render summary line.
summary_field() { sed -n "s/.*$2 \([0-9][0-9]*\).*/\1/p" "$1"; }

# One table-driven parser: bad usage is exit 2 with one line naming the option.
expect_status "size-garbage" 2 "bad value for --size" "$work/p1.png" $L -o "$work/p1.png" --size 96x
expect_status "eye-two-numbers" 2 "bad value for --eye" "$work/p2.png" $L -o "$work/p2.png" --eye 1,2
expect_status "step-needs-value" 2 "--step needs a value" "$work/p3.png" $L -o "$work/p3.png" --step
expect_status "unknown-option" 2 "unknown option --bogus" "$work/p4.png" $L -o "$work/p4.png" --bogus
expect_status "needs-output" 2 "needs -o" - "$LODCAST" render "$work/head.lcv"
check "render-help-lists-lod" bash -c "'$LODCAST' render --help | grep -q -- '--lod fixed|tf|view|hybrid'"
check "help-render-lists-budget" bash -c "'$LODCAST' help render | grep -q -- '--budget MB'"
check "help-lists-commands" bash -c "'$LODCAST' help | grep -q '^  render FILE.lcv -o OUT.png'"

# --lod: the selection's levels reach the renderer (Lua's opts.lod from the command line).
$L -o "$work/l0.png" --level 0 >"$work/l0.out"
$L -o "$work/tf.png" --lod tf >"$work/lodtf.out"
atlas_l0=$(summary_field "$work/l0.out" atlas)
atlas_tf=$(summary_field "$work/lodtf.out" atlas)
check "lod-tf-atlas-differs-from-level0 ($atlas_tf vs $atlas_l0 bytes)" \
  test -n "$atlas_tf" -a -n "$atlas_l0" -a "$atlas_tf" != "$atlas_l0"
check "lod-summary-blocks-and-reduction" grep -qE \
  'blocks per level [0-9/]+ \([0-9]+ culled\), lod tf threshold 0.0001: [0-9]+ of [0-9]+ bytes, data reduction [0-9.]+:1$' \
  "$work/lodtf.out"
$L -o "$work/tf-default.png" --lod tf --threshold 1e-4 >/dev/null
check "lod-tf-default-threshold-is-1e-4" cmp -s "$work/tf.png" "$work/tf-default.png"
$L -o "$work/tf-coarse.png" --lod tf --threshold 1 >"$work/lodtf-coarse.out"
check "lod-higher-threshold-fewer-bytes" test "$(summary_field "$work/lodtf-coarse.out" atlas)" -lt "$atlas_tf"
$L -o "$work/fixed2.png" --lod fixed --level 2 >/dev/null
$L -o "$work/level2.png" --level 2 >/dev/null
check "lod-fixed-equals-level" cmp -s "$work/fixed2.png" "$work/level2.png"

# --budget: without --lod it is the hybrid policy, and the selection fits it.
$L -o "$work/budget.png" --budget 0.05 >"$work/budget.out"
$L -o "$work/budget-hybrid.png" --lod hybrid --budget 0.05 >/dev/null
check "budget-without-lod-is-hybrid" cmp -s "$work/budget.png" "$work/budget-hybrid.png"
check "budget-summary-says-hybrid" grep -q 'lod hybrid threshold 0.001 budget 0.05 MB: ' "$work/budget.out"
selected=$(sed -n 's/.*: \([0-9]*\) of [0-9]* bytes.*/\1/p' "$work/budget.out")
budget_bytes=52428 # 0.05 MB of 2^20 bytes, rounded down
check "budget-fits (${selected:-?} bytes)" test -n "$selected" -a "${selected:-0}" -le $budget_bytes -a "${selected:-0}" -gt 0
$L -o "$work/tf-budget.png" --lod tf --budget 0.1 >"$work/tf-budget.out"
check "budget-with-lod-tf-changes-selection" bash -c "! cmp -s '$work/tf.png' '$work/tf-budget.png'"
expect_status "budget-below-coarsest" 1 "head.lcv: budget .* below the coarsest selection" "$work/x9.png" \
  $L -o "$work/x9.png" --lod tf --budget 0.00001
expect_status "lod-unknown-policy" 2 "bad value for --lod: bogus" "$work/x10.png" $L -o "$work/x10.png" --lod bogus
expect_status "level-with-lod-tf" 2 "--level goes with --lod fixed" "$work/x11.png" $L -o "$work/x11.png" --lod tf --level 1
expect_status "threshold-with-lod-fixed" 2 "--threshold does not apply" "$work/x12.png" \
  $L -o "$work/x12.png" --lod fixed --threshold 1
expect_status "reference-with-lod" 2 "--reference" "$work/x13.png" $L -o "$work/x13.png" --reference --budget 1
expect_status "budget-zero" 2 "bad value for --budget" "$work/x14.png" $L -o "$work/x14.png" --budget 0

rm -rf "$work"
finish
