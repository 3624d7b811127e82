#!/usr/bin/env bash
# lodcast diff: statistics of identical and different images, --json that parses,
# --heatmap that writes a PNG, --fail-above DE [--p99] as a gate (exit 3 over
# the limit), and one-line errors with a non-zero exit for sizes that differ,
# missing or bad files and bad usage.
#
# Environment (set by tests/run.sh): LODCAST (the binary), LODCAST_TMP (scratch).
# Prints `ok NAME` / `FAIL NAME: why` per case, then `N passed, N failed`; exits
# non-zero if any case failed. Test PNGs are written by python3 (zlib + struct).
set -u
: "${LODCAST:?set LODCAST to the lodcast binary}"
: "${LODCAST_TMP:?set LODCAST_TMP to a scratch dir}"
LC=$LODCAST
T=$(mktemp -d "$LODCAST_TMP/diff.XXXXXX")
PY=$(python3 -c 'import sys; print(sys.executable)') || PY=python3
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"

# make_png PATH W H KIND: an 8-bit RGB PNG; KIND gradient, noisy (gradient plus
# deterministic noise) or alpha (RGBA gradient, half transparent).
make_png() {
  "$PY" - "$@" <<'EOF'
import random, struct, sys, zlib
path, w, h, kind = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
rnd = random.Random(7)
def chunk(t, d):
    return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
rows = []
for y in range(h):
    row = bytearray([0])
    for x in range(w):
        px = [x * 255 // max(w - 1, 1), y * 255 // max(h - 1, 1), 128]
        if kind == "noisy":
            px = [min(255, max(0, v + rnd.randint(-12, 12))) for v in px]
        if kind == "alpha":
            px.append(128)
        row += bytes(px)
    rows.append(bytes(row))
ct = 6 if kind == "alpha" else 2
ihdr = struct.pack(">IIBBBBB", w, h, 8, ct, 0, 0, 0)
data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"".join(rows))) + chunk(b"IEND", b"")
open(path, "wb").write(data)
EOF
}

# run NAME command...: runs it, keeping stdout, stderr and the exit status.
run() {
  local name=$1
  shift
  "$@" >"$T/$name.out" 2>"$T/$name.err"
  echo $? >"$T/$name.rc"
}
rc_of() { cat "$T/$1.rc"; }

# expect_error NAME STATUS NAMED -- command...: exit STATUS, exactly one stderr line
# starting "lodcast: " that contains NAMED, nothing on stdout.
expect_error() {
  local name=$1 want=$2 named=$3
  shift 4
  run "$name" "$@"
  local rc why=()
  rc=$(rc_of "$name")
  [ "$rc" -eq "$want" ] || why+=("exit $rc, not $want")
  [ "$(wc -l <"$T/$name.err")" -eq 1 ] || why+=("stderr has $(wc -l <"$T/$name.err") lines")
  grep -q '^lodcast: ' "$T/$name.err" || why+=("no 'lodcast: ' prefix")
  grep -qF -- "$named" "$T/$name.err" || why+=("message does not name '$named'")
  [ -s "$T/$name.out" ] && why+=("wrote to stdout")
  if [ "${#why[@]}" -eq 0 ]; then ok "$name"
  else fail "$name" "$(printf '%s; ' "${why[@]}")$(head -c 200 "$T/$name.err")"; fi
}

make_png "$T/a.png" 64 48 gradient
make_png "$T/a2.png" 64 48 gradient
make_png "$T/b.png" 64 48 noisy
make_png "$T/alpha.png" 64 48 alpha
make_png "$T/small.png" 32 32 gradient
printf 'not a png\n' >"$T/text.png"
head -c 300 "$T/b.png" >"$T/cut.png"

# Identical images: every mean is 0 and PSNR is infinite.
run same "$LC" diff "$T/a.png" "$T/a2.png"
if [ "$(rc_of same)" -eq 0 ] && grep -qE '^dE76 +mean +0\.0000 ' "$T/same.out" &&
  grep -qE '^dE2000 +mean +0\.0000 ' "$T/same.out" && grep -qE '^psnr +inf$' "$T/same.out"; then
  ok identical-mean-zero
else fail identical-mean-zero "exit $(rc_of same): $(tr '\n' '|' <"$T/same.out")"; fi

# Alpha is ignored: the RGBA copy of the gradient matches it.
run alpha "$LC" diff "$T/a.png" "$T/alpha.png" --json
if [ "$(rc_of alpha)" -eq 0 ] && "$PY" -c '
import json, sys
d = json.load(open(sys.argv[1]))
sys.exit(0 if d["de76"]["max"] == 0 and d["psnr"] is None else 1)' "$T/alpha.out"; then
  ok alpha-ignored
else fail alpha-ignored "$(cat "$T/alpha.out" "$T/alpha.err")"; fi

# --json is one object with the documented keys and sane values.
run json "$LC" diff "$T/a.png" "$T/b.png" --json
if [ "$(rc_of json)" -eq 0 ] && "$PY" -c '
import json, math, sys
d = json.load(open(sys.argv[1]))
assert d["width"] == 64 and d["height"] == 48, d
for k in ("de76", "de2000"):
    s = d[k]
    assert set(s) == {"mean", "p99", "max"}, s
    assert 0 < s["mean"] <= s["p99"] <= s["max"], s
assert d["rmse"] > 0 and math.isclose(d["psnr"], 20 * math.log10(255 / d["rmse"]), rel_tol=1e-6), d
' "$T/json.out" 2>"$T/json.py.err"; then
  ok json-parses
else fail json-parses "$(cat "$T/json.out" "$T/json.err" "$T/json.py.err" | tail -n 3)"; fi

# Text and JSON report the same numbers.
run text "$LC" diff "$T/a.png" "$T/b.png"
mean_text=$(awk '$1 == "dE76" { print $3 }' "$T/text.out")
mean_json=$("$PY" -c 'import json,sys; print("%.4f" % json.load(open(sys.argv[1]))["de76"]["mean"])' "$T/json.out" 2>/dev/null)
if [ -n "$mean_text" ] && [ "$mean_text" = "$mean_json" ] && grep -qE '^psnr +[0-9.]+ dB$' "$T/text.out"; then
  ok text-matches-json
else fail text-matches-json "text '$mean_text' vs json '$mean_json'"; fi

# --heatmap writes a PNG wider than the images (the legend), and leaves no .tmp.
rm -f "$T/heat.png"
run heat "$LC" diff "$T/a.png" "$T/b.png" --heatmap "$T/heat.png" --max 5
if [ "$(rc_of heat)" -eq 0 ] && [ -s "$T/heat.png" ] && [ -z "$(find "$T" -maxdepth 1 -name 'heat.png.tmp*')" ] && "$PY" -c '
import struct, sys
b = open(sys.argv[1], "rb").read()
assert b[:8] == b"\x89PNG\r\n\x1a\n" and b[12:16] == b"IHDR"
w, h = struct.unpack(">II", b[16:24])
assert w > 64 and h >= 48, (w, h)
' "$T/heat.png"; then
  ok heatmap-writes-png
else fail heatmap-writes-png "exit $(rc_of heat): $(cat "$T/heat.err")"; fi
# ... which lodcast itself reads back, and twice gives the same bytes.
run heat2 "$LC" diff "$T/a.png" "$T/b.png" --heatmap "$T/heat2.png" --max 5
if cmp -s "$T/heat.png" "$T/heat2.png" && "$LC" diff "$T/heat.png" "$T/heat2.png" >/dev/null 2>&1; then
  ok heatmap-deterministic
else fail heatmap-deterministic "two runs differ or the heat map does not load"; fi

# --fail-above: exit 3 when the mean (--p99: the 99th percentile) CIE76 Delta E
# is above DE, the statistics still on stdout and one line on stderr naming both
# files; 0 at or below it. Limits are set around the pair's own figures.
read -r de_mean de_p99 < <("$PY" -c 'import json,sys; d = json.load(open(sys.argv[1]))["de76"]; print(d["mean"], d["p99"])' "$T/json.out")
between=$("$PY" -c "print(($de_mean + $de_p99) / 2)")
below=$("$PY" -c "print($de_mean * 0.9)")
above=$("$PY" -c "print($de_mean * 1.1)")
run gate-same "$LC" diff "$T/a.png" "$T/a2.png" --fail-above 0
[ "$(rc_of gate-same)" -eq 0 ] && [ ! -s "$T/gate-same.err" ] && ok fail-above-identical-passes ||
  fail fail-above-identical-passes "exit $(rc_of gate-same): $(cat "$T/gate-same.err")"
run gate-over "$LC" diff "$T/a.png" "$T/b.png" --fail-above "$below"
if [ "$(rc_of gate-over)" -eq 3 ] && [ "$(wc -l <"$T/gate-over.err")" -eq 1 ] &&
  grep -q "^lodcast: diff: .*a.png and .*b.png differ: dE76 mean .* is above " "$T/gate-over.err" &&
  grep -qE '^dE76 +mean' "$T/gate-over.out"; then
  ok fail-above-mean-exits-3
else fail fail-above-mean-exits-3 "exit $(rc_of gate-over): $(cat "$T/gate-over.err")"; fi
run gate-under "$LC" diff "$T/a.png" "$T/b.png" --fail-above "$above"
[ "$(rc_of gate-under)" -eq 0 ] && [ ! -s "$T/gate-under.err" ] && ok fail-above-mean-under-passes ||
  fail fail-above-mean-under-passes "exit $(rc_of gate-under) at $above (mean $de_mean)"
# between the mean and the p99: the mean passes, the p99 does not
run gate-mid "$LC" diff "$T/a.png" "$T/b.png" --fail-above "$between"
run gate-p99 "$LC" diff "$T/a.png" "$T/b.png" --fail-above "$between" --p99 --json
if [ "$(rc_of gate-mid)" -eq 0 ] && [ "$(rc_of gate-p99)" -eq 3 ] && grep -q 'dE76 p99' "$T/gate-p99.err" &&
  "$PY" -c 'import json,sys; json.load(open(sys.argv[1]))' "$T/gate-p99.out"; then
  ok fail-above-p99
else fail fail-above-p99 "mean gate exit $(rc_of gate-mid), p99 gate exit $(rc_of gate-p99) at $between"; fi
# a file that cannot be read is still 1, not 3
expect_error fail-above-missing-file 1 "nope.png" -- "$LC" diff "$T/a.png" "$T/nope.png" --fail-above 1

# Failures of the world: exit 1, one line naming the file.
expect_error size-mismatch 1 "small.png" -- "$LC" diff "$T/a.png" "$T/small.png"
grep -q '64x48' "$T/size-mismatch.err" && grep -q '32x32' "$T/size-mismatch.err" &&
  ok size-mismatch-names-sizes || fail size-mismatch-names-sizes "$(cat "$T/size-mismatch.err")"
expect_error missing-file 1 "nope.png" -- "$LC" diff "$T/a.png" "$T/nope.png"
expect_error not-a-png 1 "text.png" -- "$LC" diff "$T/text.png" "$T/a.png"
expect_error truncated-png 1 "cut.png" -- "$LC" diff "$T/a.png" "$T/cut.png"
rm -f "$T/heat-mismatch.png"
expect_error heatmap-size-mismatch 1 "small.png" -- "$LC" diff "$T/a.png" "$T/small.png" --heatmap "$T/heat-mismatch.png"
[ ! -e "$T/heat-mismatch.png" ] && ok no-heatmap-on-failure || fail no-heatmap-on-failure "heat map written"
expect_error heatmap-unwritable 1 "no/such/dir" -- "$LC" diff "$T/a.png" "$T/b.png" --heatmap "$T/no/such/dir/h.png"

# Bad usage: exit 2.
expect_error one-image 2 "diff" -- "$LC" diff "$T/a.png"
expect_error unknown-option 2 "--bogus" -- "$LC" diff "$T/a.png" "$T/b.png" --bogus
expect_error bad-max 2 "--max" -- "$LC" diff "$T/a.png" "$T/b.png" --max -3
expect_error max-needs-value 2 "--max" -- "$LC" diff "$T/a.png" "$T/b.png" --max
expect_error p99-needs-fail-above 2 "--fail-above" -- "$LC" diff "$T/a.png" "$T/b.png" --p99
expect_error fail-above-negative 2 "--fail-above" -- "$LC" diff "$T/a.png" "$T/b.png" --fail-above -1
expect_error three-images 2 "a2.png" -- "$LC" diff "$T/a.png" "$T/b.png" "$T/a2.png"

rm -rf "$T"
finish
