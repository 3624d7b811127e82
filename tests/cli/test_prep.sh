#!/usr/bin/env bash
# lodcast prep / info / export / install from the command line: bounded memory,
# atomic output, progress bar, JSON info, export at every level, make install.
set -u
: "${LODCAST:?}" "${LODCAST_TEST_DATA:?}" "${LODCAST_TMP:?}"
work=$(mktemp -d "$LODCAST_TMP/prep.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"

head_nhdr=$LODCAST_TEST_DATA/ct-head-64x64x93-i16/quarter.nhdr

# Peak RSS (MiB) from prep's own summary line.
prep_rss() { "$LODCAST" prep "$1" -o "$2" --quiet --threads 2 | sed -n 's/.*peak RSS \([0-9.]*\) MiB.*/\1/p'; }

# Memory grows with Nx*Ny*B, not with Nz: 16x more slices cost (almost) no more memory.
short=$(prep_rss gen:noise:256,256,64 "$work/short.lcv")
tall=$(prep_rss gen:noise:256,256,1024 "$work/tall.lcv")
check "rss-independent-of-nz (${short} MiB at z=64, ${tall} MiB at z=1024)" \
  awk -v a="$short" -v b="$tall" 'BEGIN { exit !(a > 0 && b < a + 2) }'
rm -f "$work"/short.lcv "$work"/tall.lcv

# An interrupted run leaves nothing that opens: kill prep mid-way.
"$LODCAST" prep gen:noise:512,512,512 -o "$work/killed.lcv" --quiet --threads 1 &
pid=$!
sleep 1
kill -9 "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
check "killed-prep-leaves-no-output" test ! -e "$work/killed.lcv"
# SIGKILL leaves the temporary (no handler runs), but not one that opens.
opens=""
for t in "$work"/killed.lcv.tmp*; do
  [ -e "$t" ] && "$LODCAST" info "$t" >/dev/null 2>&1 && opens="$opens $t"
done
if [ -n "$opens" ]; then fail "killed-prep-temp-does-not-open" "the temporary file opens as a brick file:$opens"
else ok "killed-prep-temp-does-not-open"; fi

# Progress bar only on a terminal, and --quiet silences it.
if command -v script >/dev/null; then
  script -qec "$LODCAST prep $head_nhdr -o $work/tty.lcv" /dev/null > "$work/tty.out" 2>&1
  check "progress-bar-on-tty" grep -q 'prep  100% \[#*\] .*MB/s  ETA' "$work/tty.out"
  script -qec "$LODCAST prep $head_nhdr -o $work/tty.lcv --quiet" /dev/null > "$work/quiet.out" 2>&1
  check "quiet-silences-bar" bash -c "! grep -q 'ETA' '$work/quiet.out'"
else
  fail "progress-bar-on-tty" "script(1) is missing"
fi
"$LODCAST" prep "$head_nhdr" -o "$work/pipe.lcv" 2> "$work/pipe.err" >/dev/null
check "no-bar-when-not-a-tty" test ! -s "$work/pipe.err"

# info --json is valid JSON with the header's facts; --block shows one block.
"$LODCAST" info "$work/pipe.lcv" --json > "$work/info.json"
check "info-json" python3 -c "
import json, sys
d = json.load(open('$work/info.json'))
assert d['dims'] == [64, 64, 93] and d['block'] == 16 and d['levels'] == 5, d
assert d['grid'] == [4, 4, 6] and d['blocks'] == 96 and d['input_type'] == 'i16', d
assert d['range'] == [0, 3926] and d['quant_step'] == 1, d
assert len(d['level_bytes']) == 5 and d['compression_ratio'] > 1, d
"
"$LODCAST" info "$work/pipe.lcv" --block 95 --json > "$work/block.json"
check "info-block-json" python3 -c "
import json
d = json.load(open('$work/block.json'))
assert d['grid'] == [3, 3, 5] and d['extent'] == [16, 16, 13], d
assert sum(d['histogram']) == 16 * 16 * 13 and d['rms'][0] == 0 and len(d['rms']) == 5, d
"
check "info-text" bash -c "'$LODCAST' info '$work/pipe.lcv' | grep -q 'quantisation: value = 0 + 1 \* stored (step 1, exact)'"

# export at every level: sizes ceil(N / 2^L), spacing times 2^L; L0 equals the input.
for level in 0 1 2 3 4; do
  "$LODCAST" export "$work/pipe.lcv" --level $level -o "$work/l$level.nrrd"
done
check "export-level-sizes" python3 -c "
import math, os
for L in range(5):
    head = open('$work/l%d.nrrd' % L, 'rb').read(600).split(b'\n\n')[0].decode()
    sizes = [int(v) for v in head.split('sizes: ')[1].split('\n')[0].split()]
    want = [math.ceil(n / 2 ** L) for n in (64, 64, 93)]
    assert sizes == want, (L, sizes, want)
    sp = float(head.split('spacings: ')[1].split()[2])
    assert abs(sp - 1.5 * 2 ** L) < 1e-9, (L, sp)
    body = os.path.getsize('$work/l%d.nrrd' % L) - len(head) - 2
    assert body == want[0] * want[1] * want[2] * 2, (L, body)
"
check "export-l0-equals-input" python3 -c "
import struct
d = open('$work/l0.nrrd', 'rb').read()
body = d[d.index(b'\n\n') + 2:]
src = b''.join(open('$LODCAST_TEST_DATA/ct-head-64x64x93-i16/quarter.%d' % i, 'rb').read() for i in range(1, 94))
assert body == src, 'L0 differs from the 93 input slices'
"
# A re-prep of the export reads back as the same brick file contents.
"$LODCAST" prep "$work/l0.nrrd" -o "$work/again.lcv" --quiet >/dev/null
check "export-reprep-same-levels" cmp -s <(tail -c +1 "$work/l1.nrrd" | sed '1,/^$/d') \
  <("$LODCAST" export "$work/again.lcv" --level 1 -o "$work/again1.nrrd" && sed '1,/^$/d' "$work/again1.nrrd")

# make install: the installed binary finds the kernels and Lua library under PREFIX.
prefix="$work/prefix"
build=$(realpath --relative-to="$PWD" "$(dirname "$LODCAST")")
if make -s install PREFIX="$prefix" BUILD="$build" >/dev/null 2>&1; then
  out=$(cd / && env -u LODCAST_DATA "$prefix/bin/lodcast" paths)
  check "install-paths" test "$out" = "kernels: $(realpath "$prefix")/share/lodcast/kernels
lua: $(realpath "$prefix")/share/lodcast/lua"
else
  fail "install" "make install PREFIX=$prefix failed"
fi

rm -rf "$work"
finish
