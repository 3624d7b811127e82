#!/usr/bin/env bash
# Orientation from the command line: `info` prints the affine, the anatomical
# space and the world box (text and JSON) of a file with rotated NRRD space
# directions; headers with bad affines (NRRD, NIfTI, MetaImage, a brick file)
# are refused with one line naming the file; `render --view` and the default
# view (anterior for a file with a known space, from -y as before otherwise).
set -u
: "${LODCAST:?}" "${LODCAST_TEST_DATA:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/orientation.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"
PY=python3
HEAD="$LODCAST_TEST_DATA/ct-head-64x64x93-i16"
# one line on stderr starting with "lodcast: " and containing each of the words; exit $2, no file $3
expect_error() {
  local name=$1 want_rc=$2 out=$3
  shift 3
  local words=()
  while [ "$1" != "--" ]; do words+=("$1"); shift; done
  shift
  "$@" >/dev/null 2>"$work/err"
  local rc=$? good=1
  for w in "${words[@]}"; do grep -q -- "$w" "$work/err" || good=0; done
  if [ "$rc" -eq "$want_rc" ] && [ "$(wc -l <"$work/err")" -eq 1 ] && grep -q "^lodcast: " "$work/err" &&
     [ "$good" -eq 1 ] && [ ! -e "$out" ]; then ok "$name"
  else fail "$name" "exit $rc (want $want_rc), stderr: $(cat "$work/err")"; fi
}

# The VTK head's slices under a header of our own: LPS, turned 90 degrees about z
# (index x runs along world +y, index y along world -x), z flipped, voxel 0 at (10, 20, 30).
head_nhdr() { # FILE "SPACE DIRECTIONS" [SPACE]
  printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 64 64 93\nspace: %s\nspace directions: %s\nspace origin: (10,20,30)\nendian: little\nencoding: raw\ndata file: %s/quarter.%%d 1 93 1\n' \
    "${3:-left-posterior-superior}" "$2" "$HEAD" >"$1"
}
head_nhdr "$work/turned.nhdr" "(0,3.2,0) (-3.2,0,0) (0,0,-1.5)"
"$LODCAST" prep "$work/turned.nhdr" -o "$work/turned.lcv" --quiet >/dev/null
"$LODCAST" info "$work/turned.lcv" >"$work/info.txt"
check "info-prints-space" grep -q "^space: *LPS$" "$work/info.txt"
check "info-prints-affine" bash -c "grep -A2 '^affine:' '$work/info.txt' | tr -s ' ' | grep -q '\[ 3.2 0 0 | 20 \]'"
check "info-prints-world-box" grep -q "^world box: *-193.2 .. 11.6 x 18.4 .. 223.2 x -108.75 .. 30.75 mm$" "$work/info.txt"
"$LODCAST" info "$work/turned.lcv" --json >"$work/info.json"
check "info-json-affine-origin-bounds" "$PY" -c "
import json, sys
d = json.load(open(sys.argv[1]))
assert d['version'] == 2 and d['space'] == 'LPS', d
assert d['affine'] == [[0, -3.2, 0], [3.2, 0, 0], [0, 0, -1.5]], d['affine']
assert d['origin'] == [10, 20, 30] and d['spacing'] == [3.2, 3.2, 1.5], d
lo, hi = d['bounds']
assert [round(v, 9) for v in lo + hi] == [-193.2, 18.4, -108.75, 11.6, 223.2, 30.75], d['bounds']" "$work/info.json"
# Analyze's left-anterior-superior is stored as RAS (x negated).
head_nhdr "$work/las.nhdr" "(3.2,0,0) (0,3.2,0) (0,0,1.5)" left-anterior-superior
"$LODCAST" prep "$work/las.nhdr" -o "$work/las.lcv" --quiet >/dev/null
check "nrrd-las-becomes-ras" "$PY" -c "
import json, sys
d = json.loads(sys.argv[1])
assert d['space'] == 'RAS' and d['affine'][0] == [-3.2, 0, 0] and d['origin'][0] == -10, d" \
  "$("$LODCAST" info "$work/las.lcv" --json)"
"$LODCAST" prep "$HEAD/quarter.nhdr" -o "$work/plain.lcv" --quiet >/dev/null
check "no-orientation-is-unknown-corner-at-0" "$PY" -c "
import json, sys
d = json.loads(sys.argv[1])
assert d['space'] == 'unknown' and d['origin'] == [1.6, 1.6, 0.75], d
assert [round(v, 9) for v in d['bounds'][0] + d['bounds'][1]] == [0, 0, 0, 204.8, 204.8, 139.5], d" \
  "$("$LODCAST" info "$work/plain.lcv" --json)"

# export keeps the placement: level 1 has twice the directions and the same box
# (but z, whose 93 voxels make 47 at level 1: 1.5 mm more at its far end).
"$LODCAST" export "$work/turned.lcv" --level 1 -o "$work/turned-l1.nrrd" >/dev/null
"$LODCAST" prep "$work/turned-l1.nrrd" -o "$work/turned-l1.lcv" --quiet >/dev/null
check "export-keeps-orientation" "$PY" -c "
import json, sys
a, b = json.load(open(sys.argv[1])), json.loads(sys.argv[2])
assert b['space'] == 'LPS' and b['affine'] == [[0, -6.4, 0], [6.4, 0, 0], [0, 0, -3]], b
lo, hi = b['bounds']
want_lo, want_hi = a['bounds']
assert all(abs(x - y) < 1e-9 for x, y in zip(lo[:2] + hi, want_lo[:2] + want_hi)), (b['bounds'], a['bounds'])
assert abs(lo[2] - (want_lo[2] - 1.5)) < 1e-9, (lo, want_lo)" "$work/info.json" "$("$LODCAST" info "$work/turned-l1.lcv" --json)"
check "export-without-orientation-keeps-spacings" bash -c "'$LODCAST' export '$work/plain.lcv' --level 1 -o '$work/plain-l1.nrrd' >/dev/null &&
  grep -a -q '^spacings: 6.4 6.4 3$' '$work/plain-l1.nrrd' && ! grep -a -q '^space' '$work/plain-l1.nrrd'"

# ---- bad affines: one line naming the file, exit 1, nothing written
head_nhdr "$work/singular.nhdr" "(3.2,0,0) (6.4,0,0) (0,0,1.5)"
expect_error nrrd-singular-directions 1 "$work/out.lcv" singular.nhdr "space directions" "linearly dependent" -- \
  "$LODCAST" prep "$work/singular.nhdr" -o "$work/out.lcv" --quiet
head_nhdr "$work/far.nhdr" "(3.2,0,0) (0,3.2,0) (0,0,1.5)"
sed -i 's/^space origin: .*/space origin: (1e300,0,0)/' "$work/far.nhdr"
expect_error nrrd-origin-out-of-range 1 "$work/out.lcv" far.nhdr "origin along x" -- \
  "$LODCAST" prep "$work/far.nhdr" -o "$work/out.lcv" --quiet
# NIfTI: 4x4x4 int16, sform_code 1 with the rows given.
nifti() { # FILE "r1 r2 r3 (12 numbers)"
  "$PY" - "$1" "$2" <<'EOF'
import struct, sys
rows = [float(v) for v in sys.argv[2].split()]
h = bytearray(352)
struct.pack_into('<i', h, 0, 348)
struct.pack_into('<8h', h, 40, 3, 4, 4, 4, 1, 1, 1, 1)
struct.pack_into('<hh', h, 70, 4, 16)
struct.pack_into('<8f', h, 76, 1, 1, 1, 1, 0, 0, 0, 0)
struct.pack_into('<f', h, 108, 352)
struct.pack_into('<hh', h, 252, 0, 1)
struct.pack_into('<12f', h, 280, *rows)
h[344:348] = b'n+1\0'
open(sys.argv[1], 'wb').write(bytes(h) + struct.pack('<64h', *range(64)))
EOF
}
nifti "$work/permuted.nii" "0 0 2 -3  1 0 0 5  0 -1 0 7"
"$LODCAST" prep "$work/permuted.nii" -o "$work/permuted.lcv" --quiet >/dev/null
check "nifti-permuted-sform-read" "$PY" -c "
import json, sys
d = json.loads(sys.argv[1])
assert d['space'] == 'RAS' and d['affine'] == [[0, 0, 2], [1, 0, 0], [0, -1, 0]], d
assert d['origin'] == [-3, 5, 7] and d['spacing'] == [1, 1, 2], d" "$("$LODCAST" info "$work/permuted.lcv" --json)"
nifti "$work/flat.nii" "1 0 1 0  0 1 0 0  0 0 0 0"
expect_error nifti-singular-sform 1 "$work/out.lcv" flat.nii sform "linearly dependent" -- \
  "$LODCAST" prep "$work/flat.nii" -o "$work/out.lcv" --quiet
nifti "$work/zero.nii" "0 0 0 0  0 1 0 0  0 0 1 0"
expect_error nifti-zero-column 1 "$work/out.lcv" zero.nii sform "length of the direction along x is 0" -- \
  "$LODCAST" prep "$work/zero.nii" -o "$work/out.lcv" --quiet
mha() { # FILE "TransformMatrix values"
  { printf 'ObjectType = Image\nNDims = 3\nTransformMatrix = %s\nOffset = 1 2 3\nElementSpacing = 1 1 2\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n' "$2"
    head -c 64 /dev/zero; } >"$1"
}
mha "$work/turned.mha" "0 1 0 -1 0 0 0 0 1"
"$LODCAST" prep "$work/turned.mha" -o "$work/turned-mha.lcv" --quiet >/dev/null
check "metaimage-transform-matrix-read" "$PY" -c "
import json, sys
d = json.loads(sys.argv[1])
assert d['space'] == 'LPS' and d['affine'] == [[0, -1, 0], [1, 0, 0], [0, 0, 2]], d
assert d['origin'] == [1, 2, 3], d" "$("$LODCAST" info "$work/turned-mha.lcv" --json)"
mha "$work/singular.mha" "1 0 0 1 0 0 0 0 1"
expect_error metaimage-singular-matrix 1 "$work/out.lcv" singular.mha TransformMatrix "linearly dependent" -- \
  "$LODCAST" prep "$work/singular.mha" -o "$work/out.lcv" --quiet
mha "$work/short.mha" "1 0 0 0 1 0 0 0"
expect_error metaimage-matrix-needs-9 1 "$work/out.lcv" short.mha "TransformMatrix needs 9 values" -- \
  "$LODCAST" prep "$work/short.mha" -o "$work/out.lcv" --quiet

# A brick file whose affine was damaged (header CRC fixed, so only the affine checks catch it).
patch_affine() { # NAME FORMAT OFFSET VALUES...
  "$PY" - "$work/turned.lcv" "$work/$1.lcv" "${@:2}" <<'EOF'
import struct, sys, zlib
b = bytearray(open(sys.argv[1], 'rb').read())
struct.pack_into(sys.argv[3], b, int(sys.argv[4]), *[float(v) if 'd' in sys.argv[3] else int(v) for v in sys.argv[5:]])
n = struct.unpack_from('<I', b, 12)[0] - 4
struct.pack_into('<I', b, n, zlib.crc32(bytes(b[:n])))
open(sys.argv[2], 'wb').write(b)
EOF
}
# docs/FORMAT.md: the affine's rows at 256 (f64[9]), the origin at 328, the space at 352
patch_affine dependent '<6d' 256 0 0 0 3.2 3.2 0  # columns x and y both (0, 3.2, 0)
expect_error lcv-affine-singular 1 - dependent.lcv "affine in header" -- "$LODCAST" info "$work/dependent.lcv"
patch_affine stretched '<d' 264 -6.4             # column y twice as long as its spacing
expect_error lcv-affine-not-spacing 1 - stretched.lcv "axis y's step is 6.4" -- "$LODCAST" info "$work/stretched.lcv"
patch_affine nan '<d' 336 nan
expect_error lcv-origin-nan 1 - nan.lcv "origin along y" -- "$LODCAST" info "$work/nan.lcv"
patch_affine space '<I' 352 9
expect_error lcv-unknown-space 1 - space.lcv "unknown anatomical space 9" -- "$LODCAST" info "$work/space.lcv"

# ---- render: --view and the default view
R="$LODCAST render --size 64x64"
$R "$work/turned.lcv" -o "$work/default.png" >/dev/null
$R "$work/turned.lcv" -o "$work/anterior.png" --view anterior >/dev/null
$R "$work/turned.lcv" -o "$work/posterior.png" --view posterior >/dev/null
check "default-view-is-anterior-when-space-known" cmp -s "$work/default.png" "$work/anterior.png"
check "posterior-differs" bash -c "! cmp -s '$work/anterior.png' '$work/posterior.png'"
# anterior in LPS is -y: the eye on -y of the world centre, superior (+z) up
read -r cx cy cz <<<"$("$PY" -c "
import json, sys
lo, hi = json.load(open(sys.argv[1]))['bounds']
print(' '.join('%.17g' % (0.5 * (a + b)) for a, b in zip(lo, hi)))" "$work/info.json")"
$R "$work/turned.lcv" -o "$work/explicit.png" --target "$cx,$cy,$cz" --eye "$cx,-1000,$cz" --up 0,0,1 >/dev/null
$R "$work/turned.lcv" -o "$work/moved.png" --view anterior --eye "$cx,-1000,$cz" >/dev/null
check "view-eye-overrides" cmp -s "$work/explicit.png" "$work/moved.png"
# Without a known space the default is as before: from -y, the bounding sphere in a 30 degree view.
$R "$work/plain.lcv" -o "$work/plain-default.png" >/dev/null
eye_y=$("$PY" -c "import math; print('%.17g' % (102.4 - math.sqrt(2 * 102.4 ** 2 + 69.75 ** 2) / math.sin(30 * 3.14159265358979323846 / 360.0)))")
$R "$work/plain.lcv" -o "$work/plain-explicit.png" --target 102.4,102.4,69.75 --eye "102.4,$eye_y,69.75" --up 0,0,1 >/dev/null
check "default-view-unknown-space-as-before" cmp -s "$work/plain-default.png" "$work/plain-explicit.png"
$R "$work/plain.lcv" -o "$work/plain-left.png" --view left >/dev/null
check "view-on-unknown-space" bash -c "! cmp -s '$work/plain-default.png' '$work/plain-left.png'"
expect_error render-bad-view 2 "$work/bad.png" "--view" "anterior|posterior" -- \
  $R "$work/turned.lcv" -o "$work/bad.png" --view front

finish
