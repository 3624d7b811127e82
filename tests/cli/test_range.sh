#!/usr/bin/env bash
# prep --range: a clamp (values or percentiles) keeps the stored codes for the
# useful values when an outlier (1e30 in a 0..1 field) would take them all;
# the clamp and its counts are in the header, shown by info, info --json and
# prep's summary; percentiles are exact; integer data stays exact; bad ranges
# are usage errors naming --range; the Lua preprocess takes range= too.
set -u
: "${LODCAST:?}" "${LODCAST_TEST_DATA:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/range.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"
PY=$(python3 -c 'import sys; print(sys.executable)') || PY=python3

# A 32^3 f32 field of 32768 distinct values i / 32767 in 0..1, its last voxel
# (value 1) replaced by 1e30; and 4000 f32 values -1000..999.5 shuffled; and
# 32^3 i16 values -2000..2000 in a pattern.
"$PY" - "$work" <<'EOF'
import random, struct, sys
w = sys.argv[1]
v = [i / 32767 for i in range(32 ** 3)]
v[-1] = 1e30
open(w + "/outlier.raw", "wb").write(struct.pack("<%df" % len(v), *v))
s = [i / 2 - 1000 for i in range(4000)]
random.Random(7).shuffle(s)
open(w + "/signed.raw", "wb").write(struct.pack("<%df" % len(s), *s))
n = [(i * 37) % 4001 - 2000 for i in range(32 ** 3)]
open(w + "/ints.raw", "wb").write(struct.pack("<%dh" % len(n), *n))
EOF
F32="--dims 32,32,32 --type f32 --quiet"

# stored_codes FILE.lcv: distinct stored values among the field's first
# 32767 voxels (all but the outlier), from export at L0.
stored_codes() {
  "$LODCAST" export "$1" --level 0 -o "$work/e.nrrd" >/dev/null &&
    "$PY" -c "
import struct, sys
d = open('$work/e.nrrd', 'rb').read().split(b'\n\n', 1)[1]
print(len(set(struct.unpack('<%dH' % (len(d) // 2), d)[:32767])))"
}
json() { "$LODCAST" info "$1" --json; }

# Without --range the 1e30 takes the whole u16 scale: every useful value is code 0.
"$LODCAST" prep "$work/outlier.raw" $F32 -o "$work/full.lcv" > "$work/full.out"
full_codes=$(stored_codes "$work/full.lcv")
check "no-range-collapses (${full_codes} codes for 32767 values)" test "$full_codes" -le 2
check "no-range-info-has-no-clamp" bash -c "! '$LODCAST' info '$work/full.lcv' | grep -q '^clamp:'"
check "no-range-json-clamp-null" "$PY" -c "
import json, sys; d = json.loads(sys.argv[1]); assert d['clamp'] is None, d" "$(json "$work/full.lcv")"
check "no-range-summary-has-no-clamp" bash -c "! grep -q clamped '$work/full.out'"
# A file without --range has the header's spare bytes (172..251) zero, as before.
check "no-range-header-spare-zero" "$PY" -c "
d = open('$work/full.lcv', 'rb').read(256); assert d[172:252] == bytes(80)"

# --range 0,1: the outlier is clamped to 1, the useful values keep full u16 resolution.
"$LODCAST" prep "$work/outlier.raw" $F32 -o "$work/clamp.lcv" --range 0,1 > "$work/clamp.out"
clamp_codes=$(stored_codes "$work/clamp.lcv")
check "range-values-full-resolution (${clamp_codes} codes)" test "$clamp_codes" -eq 32767
check "range-values-json" "$PY" -c "
import json, sys
d = json.loads(sys.argv[1]); c = d['clamp']
assert d['range'] == [0, 1] and abs(d['quant_step'] - 1 / 65535) < 1e-12 and d['stored_range'] == [0, 65535], d
assert c['by'] == 'values' and c['asked'] == [0, 1] and c['range'] == [0, 1], c
assert c['below'] == 0 and c['above'] == 1 and c['input_range'][1] > 9.9e29, c" "$(json "$work/clamp.lcv")"
check "range-values-info-text" bash -c "'$LODCAST' info '$work/clamp.lcv' |
  grep -qx 'clamp:        0 .. 1 (--range 0,1) of input 0 .. 1.00000002e+30: 0 voxels below, 1 above'"
check "range-values-summary" grep -q 'quantisation step 1.52590219e-05, clamped to 0 .. 1 (--range 0,1: 0 below, 1 above)' \
  "$work/clamp.out"
check "range-outlier-stored-at-top" "$PY" -c "
import struct
d = open('$work/e.nrrd', 'rb').read().split(b'\n\n', 1)[1]
assert struct.unpack('<H', d[-2:])[0] == 65535"

# --range p0,p99.9: the 99.9th percentile is the value of rank floor(0.999 * 32767) = 32734, exactly.
"$LODCAST" prep "$work/outlier.raw" $F32 -o "$work/pct.lcv" --range p0,p99.9 > "$work/pct.out"
pct_codes=$(stored_codes "$work/pct.lcv")
check "range-percentiles-full-resolution (${pct_codes} codes)" test "$pct_codes" -ge 32700
check "range-percentiles-exact" "$PY" -c "
import json, struct, sys
d = json.loads(sys.argv[1]); c = d['clamp']
hi = struct.unpack('<f', struct.pack('<f', 32734 / 32767))[0]
assert c['by'] == 'percentiles' and c['range'] == [0, hi] and d['range'] == [0, hi], c
assert c['below'] == 0 and c['above'] == 33, c" "$(json "$work/pct.lcv")"
check "range-percentiles-summary" grep -q 'clamped to 0 .. 0.99899286 (--range p0,p99.9: 0 below, 33 above)' "$work/pct.out"

# Percentiles of negative and positive floats, in any order: sorted[floor(p / 100 * (n - 1))].
"$LODCAST" prep "$work/signed.raw" --dims 20,20,10 --type f32 --quiet -o "$work/signed.lcv" --range p12.5,p75 >/dev/null
check "range-percentiles-signed" "$PY" -c "
import json, sys
s = sorted(i / 2 - 1000 for i in range(4000))
c = json.loads(sys.argv[1])['clamp']
want = [s[int(12.5 / 100 * 3999)], s[int(75 / 100 * 3999)]]
assert c['range'] == want, (c, want)
assert c['below'] == int(12.5 / 100 * 3999) and c['above'] == 3999 - int(75 / 100 * 3999), c" "$(json "$work/signed.lcv")"

# Integer data whose clamped range fits stays exact (step 1); values outside are clamped and counted.
"$LODCAST" prep "$work/ints.raw" --dims 32,32,32 --type i16 --quiet -o "$work/ints.lcv" --range -1000,1000.5 > "$work/ints.out"
check "range-integers-exact" grep -q 'quantisation step 1 (exact), clamped to -1000 .. 1000.5' "$work/ints.out"
"$LODCAST" export "$work/ints.lcv" --level 0 -o "$work/ints.nrrd" >/dev/null
check "range-integers-clamped-values" "$PY" -c "
import json, struct, sys
n = [(i * 37) % 4001 - 2000 for i in range(32 ** 3)]
d = json.loads(sys.argv[1]); c = d['clamp']
assert d['range'] == [-1000, 1000] and d['quant_step'] == 1 and d['quant_offset'] == -1000, d
assert c['below'] == sum(v < -1000 for v in n) and c['above'] == sum(v > 1000 for v in n), c
raw = open('$work/ints.nrrd', 'rb').read().split(b'\n\n', 1)[1]
got = [s - 1000 for s in struct.unpack('<%dH' % len(n), raw)]
assert got == [min(max(v, -1000), 1000) for v in n]" "$(json "$work/ints.lcv")"

# u8 input that a clamp cuts is no longer copied as it is: values clamp to 10..200, stored as themselves.
"$PY" -c "open('$work/bytes.raw', 'wb').write(bytes(i % 256 for i in range(4096)))"
"$LODCAST" prep "$work/bytes.raw" --dims 16,16,16 --type u8 --quiet -o "$work/bytes.lcv" --range 10,200 > "$work/bytes.out"
"$LODCAST" export "$work/bytes.lcv" --level 0 -o "$work/bytes.nrrd" >/dev/null
check "range-u8-clamped" "$PY" -c "
import json, sys
c = json.loads(sys.argv[1])['clamp']
assert c['below'] == 16 * 10 and c['above'] == 16 * 55, c
raw = open('$work/bytes.nrrd', 'rb').read().split(b'\\n\\n', 1)[1]
assert list(raw) == [min(max(i % 256, 10), 200) for i in range(4096)]" "$(json "$work/bytes.lcv")"
check "range-u8-exact" grep -q 'quantisation step 1 (exact), clamped to 10 .. 200 (--range 10,200: 160 below, 880 above)' \
  "$work/bytes.out"

# A negative NIfTI scl_slope reverses the order of values: the percentiles are
# still of the values (value = -2 * raw + 5 for raw i16 0..999).
"$PY" -c "
import struct
h = bytearray(352)
struct.pack_into('<i', h, 0, 348)
struct.pack_into('<8h', h, 40, 3, 10, 10, 10, 1, 1, 1, 1)
struct.pack_into('<hh', h, 70, 4, 16)
struct.pack_into('<8f', h, 76, 1, 1, 1, 1, 0, 0, 0, 0)
struct.pack_into('<fff', h, 108, 352, -2, 5)
h[344:348] = b'n+1\\0'
open('$work/neg.nii', 'wb').write(bytes(h) + struct.pack('<1000h', *range(1000)))"
"$LODCAST" prep "$work/neg.nii" --quiet -o "$work/neg.lcv" --range p10,p90 >/dev/null
check "range-percentiles-negative-slope" "$PY" -c "
import json, sys
s = sorted(-2 * r + 5 for r in range(1000))
c = json.loads(sys.argv[1])['clamp']
assert c['range'] == [s[int(0.1 * 999)], s[int(0.9 * 999)]], c
assert c['below'] == int(0.1 * 999) and c['above'] == 999 - int(0.9 * 999), c" "$(json "$work/neg.lcv")"

# A damaged clamp in the header (unknown kind, CRC fixed) does not open.
"$PY" -c "
import struct, zlib
d = bytearray(open('$work/clamp.lcv', 'rb').read())
d[172:176] = struct.pack('<I', 7)
n = struct.unpack_from('<I', d, 12)[0] - 4  # the CRC: the header's last 4 bytes
d[n:n + 4] = struct.pack('<I', zlib.crc32(bytes(d[:n])))
open('$work/bad.lcv', 'wb').write(d)"
check "range-bad-header-refused" bash -c "! '$LODCAST' info '$work/bad.lcv' >/dev/null 2>&1 &&
  '$LODCAST' info '$work/bad.lcv' 2>&1 | grep -q 'value clamp (--range) in header is invalid'"

# Bad ranges: usage errors (exit 2) naming --range, no output.
bad_range() {
  local name=$1 spec=$2 text=$3
  "$LODCAST" prep "$work/outlier.raw" $F32 -o "$work/bad-out.lcv" --range "$spec" >"$work/out" 2>"$work/err"
  local rc=$?
  if [ "$rc" -eq 2 ] && grep -qF -- "--range $text" "$work/err" && [ ! -e "$work/bad-out.lcv" ] && [ ! -s "$work/out" ]
  then ok "$name"; else fail "$name" "exit $rc, stderr: $(cat "$work/err")"; fi
}
bad_range bad-lo-above-hi 1,0 "1,0: LO must be below HI"
bad_range bad-lo-equals-hi 0.5,0.5 "0.5,0.5: LO must be below HI"
bad_range bad-infinite 0,1e999 "0,1e999: both ends must be finite"
bad_range bad-inf-word 0,inf "0,inf: expected LO,HI"
bad_range bad-hex 0,0x10 "0,0x10: expected LO,HI"
bad_range bad-one-number 5 "5: expected LO,HI"
bad_range bad-three-numbers 1,2,3 "1,2,3: expected LO,HI"
bad_range bad-percentile-negative p-1,p50 "p-1,p50: percentiles must be in 0..100"
bad_range bad-percentile-over-100 p50,p100.5 "p50,p100.5: percentiles must be in 0..100"
bad_range bad-percentile-order p60,p40 "p60,p40: LO must be below HI"
bad_range bad-mixed 0,p50 "0,p50: both ends are values or both percentiles"

# Lua: range = {lo, hi} and range = "pA,pB"; bad ones are errors naming it.
cat > "$work/prep.lua" <<EOF
local ok, err = lodcast.preprocess{input = "$work/clamp-src.nrrd", output = "$work/lua-v.lcv", quiet = true, range = {0, 1}}
assert(ok, err)
ok, err = lodcast.preprocess{input = "$work/clamp-src.nrrd", output = "$work/lua-p.lcv", quiet = true, range = "p0,p99.9"}
assert(ok, err)
local v = lodcast.open("$work/lua-v.lcv")
assert(v.range[1] == 0 and v.range[2] == 1, v.range[1] .. " " .. v.range[2])
for _, bad in ipairs{{1, 0}, "p0,p101", {0}, 5} do
  local good, msg = pcall(lodcast.preprocess, {input = "$work/clamp-src.nrrd", output = "$work/lua-bad.lcv", range = bad})
  assert(not good and msg:find("range"), tostring(msg))
end
print("lua ok")
EOF
# The Lua preprocess reads files by their header: the field as an NRRD.
{ printf 'NRRD0004\ntype: float\ndimension: 3\nsizes: 32 32 32\nendian: little\nencoding: raw\n\n'
  cat "$work/outlier.raw"; } > "$work/clamp-src.nrrd"
check "lua-preprocess-range" bash -c "'$LODCAST' '$work/prep.lua' | grep -qx 'lua ok'"
check "lua-range-values-json" "$PY" -c "
import json, sys; c = json.loads(sys.argv[1])['clamp']; assert c['by'] == 'values' and c['above'] == 1, c" \
  "$(json "$work/lua-v.lcv")"
check "lua-range-percentiles-json" "$PY" -c "
import json, sys; c = json.loads(sys.argv[1])['clamp']; assert c['by'] == 'percentiles' and c['above'] == 33, c" \
  "$(json "$work/lua-p.lcv")"
check "lua-bad-range-no-output" test ! -e "$work/lua-bad.lcv"

echo "stored codes for the 32767 useful values: full ${full_codes}, --range 0,1 ${clamp_codes}, --range p0,p99.9 ${pct_codes}" >&2
rm -rf "$work"
finish
