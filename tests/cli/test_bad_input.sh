#!/usr/bin/env bash
# Bad input and bad usage: every case must end with ONE clear error line on
# stderr ("lodcast: ..." naming the offending file or option and the problem),
# a non-zero exit that is not a crash, and no output file (nor OUT.tmp) left
# behind.
#
# Environment (set by tests/run.sh): LODCAST (the binary), LODCAST_TEST_DATA
# (tests/data), LODCAST_TMP (scratch). Prints `ok NAME` / `FAIL NAME: why` per
# case, then `N passed, N failed`; exits non-zero if any case failed.
# Corrupt inputs are built in the scratch dir from copies of the real test
# volumes, with python3 (standard library only) for byte patching.
set -u

: "${LODCAST:?set LODCAST to the lodcast binary}"
: "${LODCAST_TEST_DATA:?set LODCAST_TEST_DATA to tests/data}"
: "${LODCAST_TMP:?set LODCAST_TMP to a scratch dir}"
LC=$LODCAST
D=$LODCAST_TEST_DATA
T=$LODCAST_TMP/bad_input
# The interpreter itself, not a version-manager shim (those cost ~0.5 s a call).
PY=$(python3 -c 'import sys; print(sys.executable)') || PY=python3
rm -rf "$T"
mkdir -p "$T/out" "$T/log"

# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"

# expect_error NAME OUTPUT_FILE WORD_REGEX -- command...
#   NAMED (given in the call's environment: NAMED=x expect_error ...) is the
#   text the message must contain: the offending file (a path substring) or,
#   for usage errors, the offending option. WORD_REGEX (grep -E, any case) is
#   the word for the problem. OUTPUT_FILE is the file the command was asked to
#   write ("-" when it writes none); it and OUTPUT_FILE.tmp must not exist
#   afterwards.
expect_error() {
  local name=$1 out=$2 words=$3
  shift 3
  [ "${1:-}" = "--" ] && shift
  local err="$T/log/$name.stderr" why=()
  if [ "$out" != "-" ]; then rm -f "$out" "$out.tmp"; fi
  timeout 120 "$@" >"$T/log/$name.stdout" 2>"$err"
  local rc=$?
  if [ "$rc" -eq 0 ]; then why+=("exit status 0")
  elif [ "$rc" -eq 124 ]; then why+=("timed out")
  elif [ "$rc" -ge 128 ]; then why+=("crashed (exit $rc, signal $((rc - 128)))")
  fi
  local nlines first
  nlines=$(wc -l <"$err")
  first=$(head -n 1 "$err")
  if [ "$nlines" -ne 1 ] || [ "$first" != "$(cat "$err")" ]; then
    why+=("stderr has $nlines lines, not exactly one")
  fi
  case "$first" in lodcast:\ *) ;; *) why+=("message does not start with 'lodcast: '") ;; esac
  if [ -z "${NAMED:-}" ]; then why+=("test bug: NAMED not set")
  elif ! grep -qF -- "$NAMED" <<<"$first"; then why+=("message does not name '$NAMED'")
  fi
  # The word must be in the message proper, not in a path (fixture names like
  # corrupt.mha would match by themselves): drop the scratch dir and NAMED first.
  local msg=${first//"$T"/}
  [ -n "${NAMED:-}" ] && msg=${msg//"$NAMED"/}
  grep -qEi -- "$words" <<<"$msg" || why+=("message lacks /$words/")
  if [ "$out" != "-" ]; then
    local f
    for f in "$out" "$out.tmp"; do
      [ -e "$f" ] && why+=("left $f behind")
    done
  fi
  if [ "${#why[@]}" -eq 0 ]; then
    ok "$name"
  else
    { echo "--- $name: $*"; echo "exit $rc, stderr:"; cat "$err"; } >&2
    local joined
    joined=$(printf '%s; ' "${why[@]}")
    fail "$name" "${joined%; }"
  fi
}

# fixture NAME command...: a setup step that must succeed; counted as a failure if not.
fixture() {
  local name=$1
  shift
  if ! "$@" >"$T/log/fixture-$name.out" 2>&1; then
    fail "fixture-$name" "setup failed: $(head -n 3 "$T/log/fixture-$name.out" | tr '\n' ' ')"
  fi
}

# copy DIR SRC...: copies test files into a fresh scratch dir, writable.
copy() {
  local dir=$1
  shift
  mkdir -p "$dir" && cp "$@" "$dir/" && chmod -R u+w "$dir"
}

# cut_file SRC DST BYTES: the first BYTES bytes of SRC (negative: all but the last -BYTES).
cut_file() { head -c "$3" "$1" >"$2"; }
# half SRC: half of SRC's size in bytes.
half() { echo $(($(stat -c %s "$1") / 2)); }
# gunzip_to SRC DST
gunzip_to() { gunzip -c "$1" >"$2"; }

# xor_byte FILE OFFSET: flips the low bit of one byte (negative OFFSET counts from the end).
xor_byte() {
  "$PY" - "$1" "$2" <<'EOF'
import sys
path, off = sys.argv[1], int(sys.argv[2])
b = bytearray(open(path, "rb").read())
b[off] ^= 0x01
open(path, "wb").write(b)
EOF
}

# float_nrrd FILE N [INDEX VALUE]: attached little-endian float NRRD, sizes 4 4 4,
# followed by N floats (i * 0.5), with VALUE (nan, inf) at INDEX.
float_nrrd() {
  "$PY" - "$@" <<'EOF'
import struct, sys
path, n = sys.argv[1], int(sys.argv[2])
vals = [i * 0.5 for i in range(n)]
if len(sys.argv) > 3:
    vals[int(sys.argv[3])] = float(sys.argv[4])
head = b"NRRD0004\ntype: float\ndimension: 3\nsizes: 4 4 4\nencoding: raw\nendian: little\n\n"
open(path, "wb").write(head + struct.pack("<%df" % n, *vals))
EOF
}

# nrrd_header FILE TYPE SIZES: attached NRRD header plus 512 zero bytes.
nrrd_header() {
  printf 'NRRD0004\ntype: %s\ndimension: 3\nsizes: %s\nencoding: raw\nendian: little\n\n' "$2" "$3" >"$1"
  head -c 512 /dev/zero >>"$1"
}

# nifti_patch SRC DST OFFSET FORMAT VALUES...: copy of SRC with struct.pack_into(FORMAT) at OFFSET.
nifti_patch() {
  "$PY" - "$@" <<'EOF'
import struct, sys
src, dst, off, fmt = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
b = bytearray(open(src, "rb").read())
struct.pack_into(fmt, b, off, *[int(v) for v in sys.argv[5:]])
open(dst, "wb").write(b)
EOF
}

# replace SRC DST OLD NEW: copy of SRC with the first OLD (bytes) replaced by NEW.
replace() {
  "$PY" - "$@" <<'EOF'
import sys
src, dst, old, new = sys.argv[1], sys.argv[2], sys.argv[3].encode(), sys.argv[4].encode()
b = open(src, "rb").read()
if old not in b:
    sys.exit("%r not in %s" % (old, src))
open(dst, "wb").write(b.replace(old, new, 1))
EOF
}

# ---------------------------------------------------------------- NRRD

# Detached raw data 1000 bytes shorter / longer than the header's sizes.
copy "$T/tooth-short" "$D"/tooth-103x94x161-u16be/tooth.{nhdr,raw}
fixture tooth-short truncate -s -1000 "$T/tooth-short/tooth.raw"
NAMED=tooth.raw expect_error nrrd-detached-raw-truncated "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/tooth-short/tooth.nhdr" -o "$T/out/a.lcv" --quiet

copy "$T/tooth-long" "$D"/tooth-103x94x161-u16be/tooth.{nhdr,raw}
fixture tooth-long truncate -s +1000 "$T/tooth-long/tooth.raw"
NAMED=tooth.raw expect_error nrrd-detached-raw-longer-than-header "$T/out/a.lcv" 'expected' -- \
  "$LC" prep "$T/tooth-long/tooth.nhdr" -o "$T/out/a.lcv" --quiet

# Missing detached data: the single raw file, and one of the 93 slice files.
copy "$T/tooth-nodata" "$D"/tooth-103x94x161-u16be/tooth.nhdr
NAMED=tooth.raw expect_error nrrd-detached-data-file-missing "$T/out/a.lcv" "missing|cannot open|couldn't open" -- \
  "$LC" prep "$T/tooth-nodata/tooth.nhdr" -o "$T/out/a.lcv" --quiet

copy "$T/head-noslice" "$D"/ct-head-64x64x93-i16/quarter.*
rm -f "$T/head-noslice/quarter.50"
NAMED=quarter.50 expect_error nrrd-detached-slice-file-missing "$T/out/a.lcv" "missing|cannot open|couldn't open" -- \
  "$LC" prep "$T/head-noslice/quarter.nhdr" -o "$T/out/a.lcv" --quiet

# Gzip detached data cut in half.
copy "$T/aneurism-short" "$D"/aneurism-256-u8/aneurism.{nhdr,raw.gz}
fixture aneurism-short truncate -s "$(half "$D/aneurism-256-u8/aneurism.raw.gz")" \
  "$T/aneurism-short/aneurism.raw.gz"
NAMED=aneurism.raw.gz expect_error nrrd-gzip-data-truncated "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/aneurism-short/aneurism.nhdr" -o "$T/out/a.lcv" --quiet

# Attached float data: 4x4x4 = 64 floats announced, 50 or 80 present.
fixture float-short float_nrrd "$T/float-short.nrrd" 50
NAMED=float-short.nrrd expect_error nrrd-attached-data-truncated "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/float-short.nrrd" -o "$T/out/a.lcv" --quiet
fixture float-long float_nrrd "$T/float-long.nrrd" 80
NAMED=float-long.nrrd expect_error nrrd-attached-data-longer-than-header "$T/out/a.lcv" 'expected' -- \
  "$LC" prep "$T/float-long.nrrd" -o "$T/out/a.lcv" --quiet

# Sizes whose product overflows 64 bits, exceeds the voxel limit, or one axis over the limit.
nrrd_header "$T/sizes-overflow.nrrd" short "4000000 4000000 4000000"
NAMED=sizes-overflow.nrrd expect_error nrrd-sizes-product-overflows "$T/out/a.lcv" 'overflow|exceed|too large' -- \
  "$LC" prep "$T/sizes-overflow.nrrd" -o "$T/out/a.lcv" --quiet
nrrd_header "$T/sizes-limit.nrrd" short "1000000 1000000 1000000"
NAMED=sizes-limit.nrrd expect_error nrrd-sizes-exceed-voxel-limit "$T/out/a.lcv" 'overflow|exceed|too large' -- \
  "$LC" prep "$T/sizes-limit.nrrd" -o "$T/out/a.lcv" --quiet
nrrd_header "$T/axis-limit.nrrd" short "4000000 1 1"
NAMED=axis-limit.nrrd expect_error nrrd-axis-over-limit "$T/out/a.lcv" 'outside|exceed|too large' -- \
  "$LC" prep "$T/axis-limit.nrrd" -o "$T/out/a.lcv" --quiet

# Voxel types lodcast does not read.
nrrd_header "$T/type-double.nrrd" double "4 4 4"
NAMED=type-double.nrrd expect_error nrrd-type-double "$T/out/a.lcv" "type 'double'" -- \
  "$LC" prep "$T/type-double.nrrd" -o "$T/out/a.lcv" --quiet
nrrd_header "$T/type-int64.nrrd" int64 "4 4 4"
NAMED=type-int64.nrrd expect_error nrrd-type-int64 "$T/out/a.lcv" 'type' -- \
  "$LC" prep "$T/type-int64.nrrd" -o "$T/out/a.lcv" --quiet

# Float data with a NaN / an infinity: the message names the voxel (x, y, z).
# Index 57 = 1 + 4*2 + 16*3 -> (1, 2, 3); index 35 = 3 + 4*0 + 16*2 -> (3, 0, 2).
fixture float-nan float_nrrd "$T/float-nan.nrrd" 64 57 nan
NAMED=float-nan.nrrd expect_error nrrd-float-nan "$T/out/a.lcv" 'voxel \(1, 2, 3\) is NaN' -- \
  "$LC" prep "$T/float-nan.nrrd" -o "$T/out/a.lcv" --quiet
fixture float-inf float_nrrd "$T/float-inf.nrrd" 64 35 inf
NAMED=float-inf.nrrd expect_error nrrd-float-infinite "$T/out/a.lcv" 'voxel \(3, 0, 2\) is infinite' -- \
  "$LC" prep "$T/float-inf.nrrd" -o "$T/out/a.lcv" --quiet

# ---------------------------------------------------------------- NIfTI
# Header fields (NIfTI-1, little-endian): dim[1..3] int16 at byte 42, datatype int16 at 70.

ENGINE=$T/engine.nii
fixture engine-gunzip gunzip_to "$D/engine-256x256x128-u8/engine.nii.gz" "$ENGINE"

fixture nifti-f64 nifti_patch "$ENGINE" "$T/dt-float64.nii" 70 '<h' 64
NAMED=dt-float64.nii expect_error nifti-datatype-float64 "$T/out/a.lcv" 'datatype 64' -- \
  "$LC" prep "$T/dt-float64.nii" -o "$T/out/a.lcv" --quiet
fixture nifti-i64 nifti_patch "$ENGINE" "$T/dt-int64.nii" 70 '<h' 1024
NAMED=dt-int64.nii expect_error nifti-datatype-int64 "$T/out/a.lcv" 'datatype 1024' -- \
  "$LC" prep "$T/dt-int64.nii" -o "$T/out/a.lcv" --quiet

ENGINE_GZ=$D/engine-256x256x128-u8/engine.nii.gz
fixture nifti-gz-half cut_file "$ENGINE_GZ" "$T/half.nii.gz" "$(half "$ENGINE_GZ")"
NAMED=half.nii.gz expect_error nifti-gz-truncated "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/half.nii.gz" -o "$T/out/a.lcv" --quiet
fixture nifti-half cut_file "$ENGINE" "$T/half.nii" 4000000
NAMED=half.nii expect_error nifti-raw-truncated "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/half.nii" -o "$T/out/a.lcv" --quiet
fixture nifti-stub cut_file "$ENGINE" "$T/stub.nii" 100
NAMED=stub.nii expect_error nifti-header-truncated "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/stub.nii" -o "$T/out/a.lcv" --quiet

fixture nifti-bigdims nifti_patch "$ENGINE" "$T/dims-overflow.nii" 42 '<3h' 32767 32767 32767
NAMED=dims-overflow.nii expect_error nifti-dims-exceed-limit "$T/out/a.lcv" 'overflow|exceed' -- \
  "$LC" prep "$T/dims-overflow.nii" -o "$T/out/a.lcv" --quiet
fixture nifti-moredims nifti_patch "$ENGINE" "$T/dims-more.nii" 42 '<3h' 256 256 129
NAMED=dims-more.nii expect_error nifti-dims-more-than-data "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/dims-more.nii" -o "$T/out/a.lcv" --quiet

# ---------------------------------------------------------------- MetaImage

MHA=$D/ct-chest-256x256x133-u8/LIDC2.mha
# One byte flipped in the middle of the zlib stream (the data starts after "ElementDataFile = LOCAL\n").
fixture mha-corrupt "$PY" - "$MHA" "$T/corrupt.mha" <<'EOF'
import sys
b = bytearray(open(sys.argv[1], "rb").read())
start = b.index(b"ElementDataFile = LOCAL\n") + len(b"ElementDataFile = LOCAL\n")
b[(start + len(b)) // 2] ^= 0x5A
open(sys.argv[2], "wb").write(b)
EOF
NAMED=corrupt.mha expect_error mha-zlib-corrupt "$T/out/a.lcv" 'corrupt' -- \
  "$LC" prep "$T/corrupt.mha" -o "$T/out/a.lcv" --quiet
fixture mha-half cut_file "$MHA" "$T/half.mha" "$(half "$MHA")"
NAMED=half.mha expect_error mha-truncated "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/half.mha" -o "$T/out/a.lcv" --quiet
fixture mha-more replace "$MHA" "$T/dims-more.mha" 'DimSize = 256 256 133' 'DimSize = 256 256 134'
NAMED=dims-more.mha expect_error mha-dimsize-more-than-data "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/dims-more.mha" -o "$T/out/a.lcv" --quiet
fixture mha-less replace "$MHA" "$T/dims-less.mha" 'DimSize = 256 256 133' 'DimSize = 256 256 132'
NAMED=dims-less.mha expect_error mha-dimsize-less-than-data "$T/out/a.lcv" 'more decompressed data' -- \
  "$LC" prep "$T/dims-less.mha" -o "$T/out/a.lcv" --quiet
fixture mha-huge replace "$MHA" "$T/dims-overflow.mha" 'DimSize = 256 256 133' 'DimSize = 1000000 1000000 1000000'
NAMED=dims-overflow.mha expect_error mha-dimsize-exceed-limit "$T/out/a.lcv" 'overflow|exceed' -- \
  "$LC" prep "$T/dims-overflow.mha" -o "$T/out/a.lcv" --quiet
fixture mha-double replace "$MHA" "$T/type-double.mha" 'ElementType = MET_UCHAR' 'ElementType = MET_DOUBLE'
NAMED=type-double.mha expect_error mha-type-double "$T/out/a.lcv" 'ElementType' -- \
  "$LC" prep "$T/type-double.mha" -o "$T/out/a.lcv" --quiet
printf 'ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = absent.raw\n' \
  >"$T/nodata.mhd"
NAMED=absent.raw expect_error mhd-data-file-missing "$T/out/a.lcv" 'missing|cannot open' -- \
  "$LC" prep "$T/nodata.mhd" -o "$T/out/a.lcv" --quiet

# ---------------------------------------------------------------- headerless raw

head -c 1000 /dev/zero >"$T/small.raw"
NAMED=small.raw expect_error raw-smaller-than-dims "$T/out/a.lcv" 'truncated' -- \
  "$LC" prep "$T/small.raw" --dims 10,10,10 --type u16 -o "$T/out/a.lcv" --quiet
NAMED=absent.raw expect_error raw-file-missing "$T/out/a.lcv" 'missing|cannot open' -- \
  "$LC" prep "$T/absent.raw" --dims 4,4,4 --type u8 -o "$T/out/a.lcv" --quiet

# ---------------------------------------------------------------- command line

GOOD=$D/tooth-103x94x161-u16be/tooth.nhdr
NAMED=--frobnicate expect_error cli-unknown-option "$T/out/a.lcv" 'unknown|bad option' -- \
  "$LC" prep --frobnicate "$GOOD" -o "$T/out/a.lcv" --quiet
NAMED=--frobnicate expect_error cli-unknown-option-last "$T/out/a.lcv" 'unknown|bad option' -- \
  "$LC" prep "$GOOD" -o "$T/out/a.lcv" --quiet --frobnicate
NAMED=--block expect_error cli-block-12 "$T/out/a.lcv" '8, 16, 32 or 64' -- \
  "$LC" prep "$GOOD" -o "$T/out/a.lcv" --block 12 --quiet
NAMED=--bins expect_error cli-bins-4 "$T/out/a.lcv" 'must be in' -- \
  "$LC" prep "$GOOD" -o "$T/out/a.lcv" --bins 4 --quiet
NAMED=--type expect_error cli-raw-dims-without-type "$T/out/a.lcv" 'needs' -- \
  "$LC" prep "$T/small.raw" --dims 10,10,10 -o "$T/out/a.lcv" --quiet
NAMED=f64 expect_error cli-raw-unknown-type "$T/out/a.lcv" 'bad option|unknown|type' -- \
  "$LC" prep "$T/small.raw" --dims 10,10,10 --type f64 -o "$T/out/a.lcv" --quiet

# ---------------------------------------------------------------- .lcv brick files

X=$T/x.lcv
fixture lcv-prep "$LC" prep "$D/ct-head-64x64x93-i16/quarter.nhdr" -o "$X" --quiet
fixture lcv-info "$LC" info "$X"

# lcv_variant NAME: a copy of x.lcv at $T/NAME.lcv.
lcv_variant() { cp "$X" "$T/$1.lcv"; }

# (a) A byte flipped inside the last block's level-0 zstd frame (found through the
# block table), near the end of the file; export --level 0 must fail and leave no NRRD.
# And the very last byte (the content checksum of the last level-4 frame) with --level 4.
lcv_variant frame
fixture lcv-frame "$PY" - "$T/frame.lcv" <<'EOF'
import struct, sys
path = sys.argv[1]
b = bytearray(open(path, "rb").read())
levels, bins = struct.unpack_from("<II", b, 40)
nblocks = struct.unpack_from("<I", b, 60)[0]
table_off, _, data_off, _ = struct.unpack_from("<4Q", b, 128)
last = table_off + (24 + 16 * levels + 4 * bins) * (nblocks - 1)
offset, csize = struct.unpack_from("<QI", b, last + 24)  # level 0 frame
b[data_off + offset + csize // 2] ^= 0x01
open(path, "wb").write(b)
EOF
NAMED=frame.lcv expect_error lcv-zstd-frame-corrupt "$T/out/frame.nrrd" 'checksum|corrupt' -- \
  "$LC" export "$T/frame.lcv" --level 0 -o "$T/out/frame.nrrd"
lcv_variant frame-checksum
fixture lcv-frame-checksum xor_byte "$T/frame-checksum.lcv" -1
NAMED=frame-checksum.lcv expect_error lcv-zstd-frame-checksum "$T/out/frame-checksum.nrrd" 'checksum|corrupt' -- \
  "$LC" export "$T/frame-checksum.lcv" --level 4 -o "$T/out/frame-checksum.nrrd"

# (b) A byte flipped in the block table (it starts at byte 256), and one in the header.
lcv_variant table
fixture lcv-table xor_byte "$T/table.lcv" 1000
NAMED=table.lcv expect_error lcv-table-checksum - 'checksum' -- "$LC" info "$T/table.lcv"
NAMED=table.lcv expect_error lcv-table-checksum-export "$T/out/table.nrrd" 'checksum' -- \
  "$LC" export "$T/table.lcv" --level 0 -o "$T/out/table.nrrd"
lcv_variant header
fixture lcv-header xor_byte "$T/header.lcv" 100
NAMED=header.lcv expect_error lcv-header-checksum - 'checksum' -- "$LC" info "$T/header.lcv"

# Header sizes changed with the header CRC-32 recomputed, so only the size checks can catch them.
# lcv_patch_header NAME OFFSET FORMAT VALUES...: pack_into the header, then fix its CRC (last 4 of 256 bytes).
lcv_patch_header() {
  lcv_variant "$1"
  "$PY" - "$T/$1.lcv" "${@:2}" <<'EOF'
import struct, sys, zlib
path, off, fmt = sys.argv[1], int(sys.argv[2]), sys.argv[3]
b = bytearray(open(path, "rb").read())
struct.pack_into(fmt, b, off, *[int(v) for v in sys.argv[4:]])
struct.pack_into("<I", b, 252, zlib.crc32(bytes(b[:252])))
open(path, "wb").write(b)
EOF
}
fixture lcv-dims lcv_patch_header dims-overflow 16 '<3I' 1000000 1000000 1000000
NAMED=dims-overflow.lcv expect_error lcv-header-dims-exceed-limit - 'overflow|exceed' -- \
  "$LC" info "$T/dims-overflow.lcv"
fixture lcv-tablesize lcv_patch_header table-size 136 '<Q' 18446744073709551000
NAMED=table-size.lcv expect_error lcv-header-table-size-inconsistent - 'inconsistent' -- \
  "$LC" info "$T/table-size.lcv"

# (c) Truncated: 100 bytes short (info and export), and cut inside the 256-byte header.
fixture lcv-short cut_file "$X" "$T/short.lcv" -100
NAMED=short.lcv expect_error lcv-truncated - 'truncated' -- "$LC" info "$T/short.lcv"
NAMED=short.lcv expect_error lcv-truncated-export "$T/out/short.nrrd" 'truncated' -- \
  "$LC" export "$T/short.lcv" --level 0 -o "$T/out/short.nrrd"
fixture lcv-stub cut_file "$X" "$T/stub.lcv" 100
NAMED=stub.lcv expect_error lcv-truncated-header - 'truncated|shorter' -- "$LC" info "$T/stub.lcv"

# (d) Not a brick file at all; and a missing one.
for _ in $(seq 20); do echo "this is not a lodcast brick file"; done >"$T/text.lcv"
NAMED=text.lcv expect_error lcv-not-a-brick-file - 'not a lodcast brick file|magic' -- "$LC" info "$T/text.lcv"
NAMED=absent.lcv expect_error lcv-missing - 'cannot open|missing' -- "$LC" info "$T/absent.lcv"

# A level the file does not have.
NAMED=x.lcv expect_error lcv-export-level-out-of-range "$T/out/level.nrrd" 'levels' -- \
  "$LC" export "$X" --level 6 -o "$T/out/level.nrrd"

# The option parser of info and export: a bad value, a missing required option, an extra file.
NAMED=--block expect_error cli-info-block-not-a-number - 'bad value' -- "$LC" info "$X" --block 1x
NAMED=--level expect_error cli-export-needs-level "$T/out/nolevel.nrrd" 'needs' -- \
  "$LC" export "$X" -o "$T/out/nolevel.nrrd"
NAMED=extra.lcv expect_error cli-info-one-file - 'unexpected' -- "$LC" info "$X" "$T/extra.lcv"

finish
