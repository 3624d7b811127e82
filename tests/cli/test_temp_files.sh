#!/usr/bin/env bash
# Temporary files at the extremes (issue 10): two preps to one output at once,
# symlinks planted at the old fixed temporary names (OUT.tmp, OUT.tmp.data),
# output paths near PATH_MAX, an output that is the input, SIGTERM/SIGINT in
# the middle of a prep, and SIGKILL while one replaces an existing output.
# Every run either succeeds with a whole file or fails with one clear line;
# none leaves a OUT.tmp* file (but the SIGKILLed one) or touches another file.
set -u
: "${LODCAST:?}" "${LODCAST_TMP:?}"
LC=$LODCAST
T=$(mktemp -d "$LODCAST_TMP/temp_files.XXXXXX")
PY=$(python3 -c 'import sys; print(sys.executable)') || PY=python3
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"

# leftovers OUT: the temporaries of OUT still in its directory, one per line.
leftovers() { find "$(dirname "$1")" -maxdepth 1 -name "$(basename "$1").tmp*" 2>/dev/null; }

# clean_failure NAME RC STDERR: exit 1 (not 0, not a crash) and one "lodcast: " line.
clean_failure() {
  local why=""
  [ "$2" -eq 1 ] || why="exit $2"
  [ "$(wc -l <"$3")" -eq 1 ] && grep -q '^lodcast: ' "$3" || why="$why; stderr: $(head -c 300 "$3")"
  if [ -z "$why" ]; then ok "$1"; else fail "$1" "$why"; fi
}

prep() { "$LC" prep "$@" --quiet --threads 1 >/dev/null; }

# planted NAME FILE LINK...: FILE was written and is no symlink, each LINK is
# still a symlink, and their target still says "precious".
planted() {
  local name=$1 file=$2 why="" l
  shift 2
  [ "$(head -c 16 "$T/victim" | tr -d '\0')" = precious ] || why="the links' target was overwritten"
  for l in "$@"; do [ -L "$l" ] || why="$why; $(basename "$l") is no longer a symlink"; done
  { [ -s "$file" ] && [ ! -L "$file" ]; } || why="$why; $(basename "$file") is not a plain file"
  if [ -z "$why" ]; then ok "$name"; else fail "$name" "${why#; }"; fi
}

# Two preps of different volumes to one output at once, five times: each exits
# 0 or fails cleanly, and the file left is exactly what one that exited 0 wrote.
prep gen:noise:128,128,128:1 -o "$T/ref1.lcv" && prep gen:noise:128,128,128:2 -o "$T/ref2.lcv"
check "fixture-references" test -s "$T/ref1.lcv" -a -s "$T/ref2.lcv"
for trial in 1 2 3 4 5; do
  out=$T/both.lcv
  rm -f "$out"
  prep gen:noise:128,128,128:1 -o "$out" 2>"$T/a.err" &
  a=$!
  prep gen:noise:128,128,128:2 -o "$out" 2>"$T/b.err" &
  b=$!
  wait $a; ra=$?
  wait $b; rb=$?
  why=""
  for r in "$ra:a" "$rb:b"; do
    rc=${r%:*}
    if [ "$rc" -ne 0 ] && { [ "$rc" -ne 1 ] || [ "$(wc -l <"$T/${r#*:}.err")" -ne 1 ]; }; then
      why="$why; prep ${r#*:} did not fail cleanly (exit $rc: $(head -c 200 "$T/${r#*:}.err"))"
    fi
  done
  if { [ "$ra" -eq 0 ] && cmp -s "$out" "$T/ref1.lcv"; } || { [ "$rb" -eq 0 ] && cmp -s "$out" "$T/ref2.lcv"; }; then
    "$LC" info "$out" >/dev/null 2>&1 || why="$why; info refuses the file"
  else
    why="$why; exits $ra $rb but the file is neither's whole output"
  fi
  [ -z "$(leftovers "$out")" ] || why="$why; left $(leftovers "$out" | tr '\n' ' ')"
  if [ -z "$why" ]; then ok "concurrent-preps-$trial (exits $ra $rb)"; else fail "concurrent-preps-$trial" "${why#; }"; fi
done

# Symlinks at the old temporary names are not followed: their target stays.
echo precious >"$T/victim"
out=$T/planted.lcv
ln -s "$T/victim" "$out.tmp"
ln -s "$T/victim" "$out.tmp.data"
prep gen:noise:24,24,24 -o "$out" 2>"$T/planted.err"
planted "planted-symlink-prep" "$out" "$out.tmp" "$out.tmp.data"
if "$LC" info "$out" >/dev/null 2>&1; then ok "planted-symlink-prep-file-opens"
else fail "planted-symlink-prep-file-opens" "info refuses $(basename "$out")"; fi
ln -s "$T/victim" "$T/planted.nrrd.tmp"
"$LC" export "$out" --level 0 -o "$T/planted.nrrd" 2>"$T/planted-export.err"
planted "planted-symlink-export" "$T/planted.nrrd" "$T/planted.nrrd.tmp"
"$PY" - "$T/a.png" <<'EOF'
import struct, sys, zlib
def chunk(t, d): return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
rows = b"".join(b"\0" + bytes([40, 80, 120]) * 8 for _ in range(8))
open(sys.argv[1], "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 8, 8, 8, 2, 0, 0, 0))
                              + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))
EOF
ln -s "$T/victim" "$T/heat.png.tmp"
"$LC" diff "$T/a.png" "$T/a.png" --heatmap "$T/heat.png" >/dev/null 2>"$T/heat.err"
planted "planted-symlink-png" "$T/heat.png" "$T/heat.png.tmp"

# The file gets 0666 less the umask, as before (not a temporary's 0600).
(umask 027 && prep gen:noise:8,8,8 -o "$T/mode.lcv")
check "umask-permissions" test "$(stat -c %a "$T/mode.lcv")" = 640

# Output paths near PATH_MAX (4096 with the NUL): 4094 characters work; longer
# paths, and a last component too long for its temporary's suffix, fail cleanly.
# The folders take all but about 150 characters, whatever $T's length, so the
# file's own name (with .tmp.XXXXXX) stays within NAME_MAX.
deep=$T
while [ $((${#deep} + 201)) -le 3944 ]; do deep=$deep/$(printf 'd%.0s' $(seq 200)); done
rest=$((3944 - ${#deep} - 1))
if [ "$rest" -gt 0 ]; then deep=$deep/$(printf 'd%.0s' $(seq "$rest")); fi
mkdir -p "$deep"
long=$deep/$(printf 'x%.0s' $(seq $((4094 - ${#deep} - 5)))).lcv
prep gen:noise:16,16,16 -o "$long" 2>"$T/long.err"
rc=$?
if [ "$rc" -eq 0 ] && [ "${#long}" -eq 4094 ] && "$LC" info "$long" >/dev/null 2>&1 && [ -z "$(leftovers "$long")" ]; then
  ok "path-of-4094-characters"
else fail "path-of-4094-characters" "exit $rc: $(head -c 200 "$T/long.err")"; fi
if "$LC" export "$long" --level 1 -o "$deep/l1.nrrd" 2>"$T/long-export.err" && [ -s "$deep/l1.nrrd" ]; then
  ok "export-from-a-long-path"
else fail "export-from-a-long-path" "$(head -c 200 "$T/long-export.err")"; fi
prep gen:noise:16,16,16 -o "$long.more/x.lcv" 2>"$T/longer.err"
clean_failure "path-past-path-max" $? "$T/longer.err"
name=$(printf 'n%.0s' $(seq 250))
prep gen:noise:16,16,16 -o "$T/$name" 2>"$T/name.err"
clean_failure "name-too-long-for-its-temporary" $? "$T/name.err"
check "name-too-long-leaves-nothing" test ! -e "$T/$name" -a -z "$(leftovers "$T/$name")"

# An output that is the input is refused, the input untouched: the same path,
# a hard link to it, a symlink to it; for prep, export, render and diff's heat map.
prep gen:noise:16,16,16 -o "$T/in.lcv"
"$LC" export "$T/in.lcv" --level 0 -o "$T/in.nrrd"
cp "$T/in.nrrd" "$T/in.nrrd.orig"
cp "$T/in.lcv" "$T/in.lcv.orig"
ln "$T/in.nrrd" "$T/hard.nrrd"
ln -s "$T/in.lcv" "$T/soft.lcv"
for c in "prep-same-path|prep $T/in.nrrd -o $T/in.nrrd" "prep-hard-link|prep $T/in.nrrd -o $T/hard.nrrd" \
         "export-same-path|$LC export $T/in.lcv --level 0 -o $T/in.lcv" \
         "export-symlink|$LC export $T/in.lcv --level 0 -o $T/soft.lcv" \
         "render-same-path|$LC render $T/in.lcv -o $T/in.lcv --size 8x8" \
         "render-symlink|$LC render $T/in.lcv -o $T/soft.lcv --size 8x8" \
         "diff-heatmap-a|$LC diff $T/in.nrrd $T/in.lcv --heatmap $T/in.nrrd" \
         "diff-heatmap-b|$LC diff $T/in.lcv $T/in.nrrd --heatmap $T/in.nrrd"; do
  label=${c%%|*}
  ${c#*|} >/dev/null 2>"$T/self.err"
  rc=$?
  if [ "$rc" -eq 1 ] && [ "$(wc -l <"$T/self.err")" -eq 1 ] && grep -q 'would replace the input' "$T/self.err" \
    && cmp -s "$T/in.nrrd" "$T/in.nrrd.orig" && cmp -s "$T/in.lcv" "$T/in.lcv.orig"; then
    ok "output-is-input-$label"
  else fail "output-is-input-$label" "exit $rc: $(head -c 200 "$T/self.err")"; fi
done

# SIGTERM, and SIGINT (not ignored: a background job's SIGINT is, so it is
# reset before the exec), once the temporary exists: the signal ends prep (exit
# 128 + signal) and no temporary, nor output, is left.
for sig in TERM INT; do
  out=$T/signalled-$sig.lcv
  "$PY" -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])' \
    "$LC" prep gen:noise:256,256,256 -o "$out" --quiet --threads 1 >/dev/null 2>&1 &
  pid=$!
  for _ in $(seq 600); do [ -n "$(leftovers "$out")" ] && break; sleep 0.05; done
  seen=$(leftovers "$out" | wc -l)
  kill -s "$sig" "$pid"
  wait "$pid"
  rc=$?
  want=$((128 + $(kill -l "$sig")))
  if [ "$seen" -ge 1 ] && [ "$rc" -eq "$want" ] && [ ! -e "$out" ] && [ -z "$(leftovers "$out")" ]; then
    ok "sig$sig-removes-temporaries"
  else fail "sig$sig-removes-temporaries" "temporaries seen $seen, exit $rc (want $want), left: $(leftovers "$out" | tr '\n' ' ')"; fi
done

# SIGKILL (which no handler sees) while prep replaces an existing output, once
# its temporary exists: the old file is still there, byte for byte, and opens.
# The killed run's temporary stays (nothing can remove it), under a name no
# reader takes for the output.
out=$T/replaced.lcv
prep gen:noise:24,24,24:5 -o "$out" && cp "$out" "$T/replaced.orig"
"$LC" prep gen:noise:256,256,256 -o "$out" --quiet --threads 1 >/dev/null 2>&1 &
pid=$!
for _ in $(seq 600); do [ -n "$(leftovers "$out")" ] && break; sleep 0.05; done
seen=$(leftovers "$out" | wc -l)
sleep 0.2
kill -s KILL "$pid"
wait "$pid"
rc=$?
if [ "$seen" -ge 1 ] && [ "$rc" -eq 137 ] && cmp -s "$out" "$T/replaced.orig" && "$LC" info "$out" >/dev/null 2>&1; then
  ok "sigkill-leaves-the-old-output-intact"
else fail "sigkill-leaves-the-old-output-intact" "temporaries seen $seen, exit $rc (want 137), $(cmp "$out" "$T/replaced.orig" 2>&1)"; fi
leftovers "$out" | xargs -r rm -f

rm -rf "$T"
finish
