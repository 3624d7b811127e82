#!/usr/bin/env bash
# Bad input and bad usage: every case must end with ONE clear error line on
# stderr ("lodcast: ..." naming the offending file or option and the problem),
# a non-zero exit that is not a crash, and no output file (nor a temporary
# OUT.tmp.XXXXXX, nor a file of the old fixed names OUT.tmp, OUT.tmp.data) left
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
#   write ("-" when it writes none); neither it nor any OUTPUT_FILE.tmp* may
#   exist afterwards.
expect_error() {
  local name=$1 out=$2 words=$3
  shift 3
  [ "${1:-}" = "--" ] && shift
  local err="$T/log/$name.stderr" why=()
  if [ "$out" != "-" ]; then rm -f "$out" "$out".tmp*; fi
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
    for f in "$out" "$out".tmp*; do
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
NAMED=--bins expect_error cli-bins-4 "$T/out/a.lcv" 'must be in|in 8\.\.256' -- \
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

# (b) A byte flipped in the block table (it starts at byte 384), and one in the header.
lcv_variant table
fixture lcv-table xor_byte "$T/table.lcv" 1000
NAMED=table.lcv expect_error lcv-table-checksum - 'checksum' -- "$LC" info "$T/table.lcv"
NAMED=table.lcv expect_error lcv-table-checksum-export "$T/out/table.nrrd" 'checksum' -- \
  "$LC" export "$T/table.lcv" --level 0 -o "$T/out/table.nrrd"
lcv_variant header
fixture lcv-header xor_byte "$T/header.lcv" 100
NAMED=header.lcv expect_error lcv-header-checksum - 'checksum' -- "$LC" info "$T/header.lcv"

# Header sizes changed with the header CRC-32 recomputed, so only the size checks can catch them.
# lcv_patch_header NAME OFFSET FORMAT VALUES...: pack_into the header, then fix its CRC (the header's last 4 bytes).
lcv_patch_header() {
  lcv_variant "$1"
  "$PY" - "$T/$1.lcv" "${@:2}" <<'EOF'
import struct, sys, zlib
path, off, fmt = sys.argv[1], int(sys.argv[2]), sys.argv[3]
b = bytearray(open(path, "rb").read())
struct.pack_into(fmt, b, off, *[int(v) for v in sys.argv[4:]])
n = struct.unpack_from("<I", b, 12)[0] - 4  # the CRC: the header's last 4 bytes
struct.pack_into("<I", b, n, zlib.crc32(bytes(b[:n])))
open(path, "wb").write(b)
EOF
}
fixture lcv-dims lcv_patch_header dims-overflow 16 '<3I' 1000000 1000000 1000000
NAMED=dims-overflow.lcv expect_error lcv-header-dims-exceed-limit - 'overflow|exceed' -- \
  "$LC" info "$T/dims-overflow.lcv"
fixture lcv-tablesize lcv_patch_header table-size 136 '<Q' 18446744073709551000
NAMED=table-size.lcv expect_error lcv-header-table-size-inconsistent - 'inconsistent' -- \
  "$LC" info "$T/table-size.lcv"

# (c) Truncated: 100 bytes short (info and export), and cut inside the 384-byte header.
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

# ---------------------------------------------------------------- hostile headers
# Headers built to break the readers (issue 10): teem once crashed or aborted on
# several; every one must end in one message, like the cases above.

H=$T/hostile
mkdir -p "$H"
head -c 16 /dev/zero >"$H/x1.raw"
head -c 16 /dev/zero >"$H/x2.raw"
head -c 64 /dev/zero >"$H/x.raw"
# pattern_nhdr NAME VALUE: a detached 4x4x2 u8 header whose data file line is VALUE.
pattern_nhdr() {
  printf 'NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 2\nencoding: raw\ndata file: %s\n' "$2" >"$H/$1.nhdr"
}
# A %s after the %d made teem's sprintf read pointers that are not there (a segfault).
pattern_nhdr pattern-s 'x%d%s%s%s.raw 1 2 1'
NAMED=pattern-s.nhdr expect_error nrrd-data-file-pattern-with-s "$T/out/a.lcv" 'exactly one integer conversion' -- \
  "$LC" prep "$H/pattern-s.nhdr" -o "$T/out/a.lcv" --quiet
pattern_nhdr pattern-n 'x%n%d.raw 1 2 1'
NAMED=pattern-n.nhdr expect_error nrrd-data-file-pattern-with-n "$T/out/a.lcv" 'exactly one integer conversion' -- \
  "$LC" prep "$H/pattern-n.nhdr" -o "$T/out/a.lcv" --quiet
pattern_nhdr pattern-dd 'x%d%d.raw 1 2 1'
NAMED=pattern-dd.nhdr expect_error nrrd-data-file-pattern-two-conversions "$T/out/a.lcv" 'exactly one integer conversion' -- \
  "$LC" prep "$H/pattern-dd.nhdr" -o "$T/out/a.lcv" --quiet
pattern_nhdr pattern-wide 'x%0999999d.raw 1 2 1'
NAMED=pattern-wide.nhdr expect_error nrrd-data-file-pattern-width "$T/out/a.lcv" 'exactly one integer conversion' -- \
  "$LC" prep "$H/pattern-wide.nhdr" -o "$T/out/a.lcv" --quiet
pattern_nhdr pattern-numbers 'x%d.raw 2147483000 2147483647 600'
NAMED=pattern-numbers.nhdr expect_error nrrd-data-file-numbers-out-of-range "$T/out/a.lcv" 'outside' -- \
  "$LC" prep "$H/pattern-numbers.nhdr" -o "$T/out/a.lcv" --quiet
pattern_nhdr pattern-many 'x%d.raw -1000000000 1000000000 1'
NAMED=pattern-many.nhdr expect_error nrrd-data-file-too-many-files "$T/out/a.lcv" 'more than' -- \
  "$LC" prep "$H/pattern-many.nhdr" -o "$T/out/a.lcv" --quiet
# The same header with a good pattern reads (x1.raw, x2.raw), and so does %% in a name.
pattern_nhdr pattern-good 'x%d.raw 1 2 1'
check nrrd-data-file-pattern-good "$LC" prep "$H/pattern-good.nhdr" -o "$T/out/pattern-good.lcv" --quiet
# (teem takes a name with only "%%" in it as it stands.)
cp "$H/x.raw" "$H/100%%.raw"
printf 'NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: 100%%%%.raw\n' >"$H/percent.nhdr"
check nrrd-data-file-name-with-percent "$LC" prep "$H/percent.nhdr" -o "$T/out/percent.lcv" --quiet

# Lines over ~1,000 bytes that teem parses made it abort (glibc's buffer overflow check).
# long_line_nrrd NAME LINE: an attached 4x4x4 u8 NRRD with LINE added to its header.
long_line_nrrd() {
  "$PY" - "$H/$1.nrrd" "$2" <<'EOF'
import sys
head = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n" + sys.argv[2] + "\n\n"
open(sys.argv[1], "wb").write(head.encode() + bytes(64))
EOF
}
pad=$(printf '%01200d' 0 | tr 0 ' ')
long_line_nrrd long-sizes "sizes: 4 4 4$pad"
long_line_nrrd long-spacings "spacings: 1 1 1$(printf ' 1%.0s' $(seq 600))"
long_line_nrrd long-kinds "kinds: domain domain $(printf 'a%.0s' $(seq 1200))"
long_line_nrrd long-datafile "data file: $(printf 'a%.0s' $(seq 1200)).raw"
long_line_nrrd long-unknown "$(printf 'z%.0s' $(seq 1200)): 1"
for f in sizes spacings kinds datafile unknown; do
  NAMED=long-$f.nrrd expect_error "nrrd-long-$f-line" "$T/out/a.lcv" 'bytes long' -- \
    "$LC" prep "$H/long-$f.nrrd" -o "$T/out/a.lcv" --quiet
done
# The free-text lines teem only stores may be long.
long_line_nrrd long-content "content: $(printf 'c%.0s' $(seq 5000))"
check nrrd-long-content-line-reads "$LC" prep "$H/long-content.nrrd" -o "$T/out/long-content.lcv" --quiet
long_line_nrrd long-comment "#$(printf 'c%.0s' $(seq 5000))"
check nrrd-long-comment-line-reads "$LC" prep "$H/long-comment.nrrd" -o "$T/out/long-comment.lcv" --quiet
long_line_nrrd long-keyvalue "note:=$(printf 'c%.0s' $(seq 5000))"
check nrrd-long-keyvalue-line-reads "$LC" prep "$H/long-keyvalue.nrrd" -o "$T/out/long-keyvalue.lcv" --quiet
# A file name after "data file: LIST" is parsed (and quoted in teem's messages).
printf 'NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: LIST\n#%s\n' \
  "$(printf 'a%.0s' $(seq 1200))" >"$H/long-list.nhdr"
NAMED=long-list.nhdr expect_error nrrd-long-list-file-name "$T/out/a.lcv" 'bytes long' -- \
  "$LC" prep "$H/long-list.nhdr" -o "$T/out/a.lcv" --quiet
# Not a NRRD at all (teem would read a PNM or a VTK file under a .nrrd name).
printf 'P5\n4 4\n255\n' >"$H/pnm.nrrd"
head -c 16 /dev/zero >>"$H/pnm.nrrd"
NAMED=pnm.nrrd expect_error nrrd-magic-missing "$T/out/a.lcv" 'not a NRRD file' -- \
  "$LC" prep "$H/pnm.nrrd" -o "$T/out/a.lcv" --quiet

# Spacing: 0, negative, too small, a space direction of norm 0 or one whose norm overflows.
long_line_nrrd spacing-zero "spacings: 1 0 1"
long_line_nrrd spacing-negative "spacings: 1 -1 1"
long_line_nrrd spacing-tiny "spacings: 1 1e-12 1"
long_line_nrrd spacing-huge "spacings: 1 1e400 1"
long_line_nrrd direction-zero "$(printf 'space dimension: 3\nspace directions: (1,0,0) (0,0,0) (0,0,1)')"
long_line_nrrd direction-overflow "$(printf 'space dimension: 3\nspace directions: (1e200,1e200,0) (0,1,0) (0,0,1)')"
for f in spacing-zero spacing-negative spacing-tiny spacing-huge direction-zero direction-overflow; do
  NAMED=$f.nrrd expect_error "nrrd-$f" "$T/out/a.lcv" 'spacing|space direction' -- \
    "$LC" prep "$H/$f.nrrd" -o "$T/out/a.lcv" --quiet
done
# NaN is how NRRD writes "no spacing": it reads as 1.
long_line_nrrd spacing-nan "spacings: nan nan nan"
check nrrd-spacing-nan-reads-as-1 "$LC" prep "$H/spacing-nan.nrrd" -o "$T/out/spacing-nan.lcv" --quiet

for v in '1 0 1' '1 -2 1' '1 nan 1' '1 1e400 1' '1 inf 1'; do
  name=mha-spacing-$(printf '%s' "$v" | tr ' .' '_p')
  printf 'ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementSpacing = %s\nElementType = MET_UCHAR\nElementDataFile = x.raw\n' \
    "$v" >"$H/$name.mhd"
  NAMED=$name.mhd expect_error "$name" "$T/out/a.lcv" 'ElementSpacing along y' -- \
    "$LC" prep "$H/$name.mhd" -o "$T/out/a.lcv" --quiet
done

# An error path of collect_parts (teem itself catches a line skip past the end).
gzip -c "$H/x.raw" >"$H/x.raw.gz"
printf 'NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\nbyte skip: -1\ndata file: x.raw.gz\n' >"$H/byteskip.nhdr"
NAMED=x.raw.gz expect_error nrrd-byte-skip-gzip "$T/out/a.lcv" 'byte skip -1' -- \
  "$LC" prep "$H/byteskip.nhdr" -o "$T/out/a.lcv" --quiet

# info --json writes JSON (no inf or nan) even for a header value that is not finite.
lcv_variant value-inf
fixture lcv-value-inf "$PY" - "$T/value-inf.lcv" <<'EOF'
import struct, sys, zlib
b = bytearray(open(sys.argv[1], "rb").read())
struct.pack_into("<d", b, 96, float("inf"))  # value_max
n = struct.unpack_from("<I", b, 12)[0] - 4  # the CRC: the header's last 4 bytes
struct.pack_into("<I", b, n, zlib.crc32(bytes(b[:n])))
open(sys.argv[1], "wb").write(b)
EOF
# strict_json FILE: the file is one JSON object with no NaN or Infinity in it.
strict_json() {
  "$PY" - "$1" <<'EOF'
import json, sys
def refuse(name):
    raise ValueError("not JSON: " + name)
json.loads(open(sys.argv[1]).read(), parse_constant=refuse)
EOF
}
# (Should lc_brick_open come to refuse such a header, a one-line refusal passes too.)
"$LC" info "$T/value-inf.lcv" --json >"$T/log/value-inf.json" 2>"$T/log/value-inf.stderr"
rc=$?
if [ "$rc" -eq 0 ]; then
  check lcv-info-json-not-finite-is-json strict_json "$T/log/value-inf.json"
elif [ "$rc" -lt 128 ] && [ "$(wc -l <"$T/log/value-inf.stderr")" -eq 1 ]; then
  ok lcv-info-json-not-finite-is-json
else
  fail lcv-info-json-not-finite-is-json "exit $rc: $(head -c 200 "$T/log/value-inf.stderr")"
fi
"$LC" info "$X" --json >"$T/log/x.json"
check lcv-info-json-is-json strict_json "$T/log/x.json"

finish
