#!/usr/bin/env bash
# Batch progress (lodcast.progress, src/lua_progress.c): nothing on stderr when
# it is not a terminal; under a terminal (util-linux `script`) the bar shows
# "LABEL ... i/n frames ... ETA"; `lodcast --quiet`, $LODCAST_QUIET and
# lodcast.quiet = true silence it, and `lodcast --quiet prep` prep's bars. Then samples/flythrough.lua both ways: a
# bar and no per-frame lines on a terminal, per-frame lines and an empty stderr
# elsewhere, and an MP4 with its frames (ffprobe).
#
# Environment (set by tests/run.sh): LODCAST (the binary), LODCAST_TMP (scratch).
# Prints `ok NAME` / `FAIL NAME: why` per case, then `N passed, N failed`.
set -u
: "${LODCAST:?set LODCAST to the lodcast binary}"
: "${LODCAST_TMP:?set LODCAST_TMP to a scratch dir}"
LC=$LODCAST
T=$(mktemp -d "$LODCAST_TMP/progress.XXXXXX")
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"

# on_terminal OUT command...: runs it with stdout and stderr on a pseudo-terminal,
# what the terminal showed into OUT; returns the command's status.
on_terminal() {
  local out=$1
  shift
  script -qec "$(printf '%q ' "$@")" /dev/null </dev/null >"$out" 2>&1
}

cat >"$T/batch.lua" <<'EOF'
local bar = lodcast.progress(5, "batch")
for _ = 1, 5 do bar:step() end
bar:done()
print("shown=" .. tostring(bar.shown) .. " quiet=" .. tostring(lodcast.quiet) .. " count=" .. bar.count)
EOF
cat >"$T/self_quiet.lua" <<'EOF'
lodcast.quiet = true
local bar <close> = lodcast.progress(3, "batch")
for _ = 1, 3 do bar:step() end
print("shown=" .. tostring(bar.shown))
EOF
cat >"$T/misuse.lua" <<'EOF'
local ok, err = pcall(lodcast.progress, 0)
assert(not ok and err:find("at least 1"), err)
local bar = lodcast.progress(2)
bar:step(5)
assert(bar.count == 2, "a step past the end stops at n")
bar:done()
bar:done()
ok, err = pcall(bar.step, bar)
assert(not ok and err:find("finished"), err)
print("misuse ok")
EOF

"$LC" "$T/batch.lua" >"$T/pipe.out" 2>"$T/pipe.err"
rc=$?
if [ "$rc" -eq 0 ] && [ ! -s "$T/pipe.err" ] && grep -q '^shown=false quiet=false count=5$' "$T/pipe.out"; then
  ok not-a-terminal-silent
else fail not-a-terminal-silent "exit $rc, stderr: $(head -c 200 "$T/pipe.err"), out: $(cat "$T/pipe.out")"; fi

on_terminal "$T/tty.out" "$LC" "$T/batch.lua"
rc=$?
if [ "$rc" -eq 0 ] && grep -q 'batch 100% \[#*\] 5/5 frames .*ETA 0:00' "$T/tty.out" &&
  grep -q 'shown=true quiet=false count=5' "$T/tty.out"; then
  ok terminal-shows-bar
else fail terminal-shows-bar "exit $rc: $(tr '\r' '|' <"$T/tty.out" | head -c 300)"; fi

on_terminal "$T/quiet.out" "$LC" --quiet "$T/batch.lua"
rc=$?
if [ "$rc" -eq 0 ] && ! grep -q 'frames' "$T/quiet.out" && grep -q 'shown=false quiet=true count=5' "$T/quiet.out"; then
  ok quiet-flag-silences
else fail quiet-flag-silences "exit $rc: $(tr '\r' '|' <"$T/quiet.out" | head -c 300)"; fi

on_terminal "$T/env.out" env LODCAST_QUIET=1 "$LC" "$T/batch.lua"
rc=$?
if [ "$rc" -eq 0 ] && ! grep -q 'frames' "$T/env.out" && grep -q 'quiet=true' "$T/env.out"; then
  ok quiet-environment-silences
else fail quiet-environment-silences "exit $rc: $(tr '\r' '|' <"$T/env.out" | head -c 300)"; fi

on_terminal "$T/self.out" "$LC" "$T/self_quiet.lua"
rc=$?
if [ "$rc" -eq 0 ] && ! grep -q 'frames' "$T/self.out" && grep -q 'shown=false' "$T/self.out"; then
  ok script-sets-quiet
else fail script-sets-quiet "exit $rc: $(tr '\r' '|' <"$T/self.out" | head -c 300)"; fi

out=$("$LC" "$T/misuse.lua" 2>&1)
[ "$out" = "misuse ok" ] && ok misuse-is-an-error || fail misuse-is-an-error "$out"

# --quiet before any command: prep's bars go too.
head="${LODCAST_TEST_DATA:-tests/data}/ct-head-64x64x93-i16/quarter.nhdr"
on_terminal "$T/prep.out" "$LC" prep "$head" -o "$T/head.lcv"
rc1=$?
on_terminal "$T/prepq.out" "$LC" --quiet prep "$head" -o "$T/headq.lcv"
rc2=$?
if [ "$rc1" -eq 0 ] && [ "$rc2" -eq 0 ] && grep -q 'prep  *100% \[' "$T/prep.out" && ! grep -q '%.*\[' "$T/prepq.out" &&
  [ -s "$T/headq.lcv" ]; then
  ok quiet-flag-before-a-command
else fail quiet-flag-before-a-command "exit $rc1/$rc2: $(tr '\r' '|' <"$T/prepq.out" | head -c 300)"; fi

# The fly-through sample, 3 frames: the bar on a terminal, lines elsewhere.
frames_of() { ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 "$1"; }
on_terminal "$T/fly.out" "$LC" samples/flythrough.lua "$T/fly" 3
rc=$?
if [ "$rc" -eq 0 ] && grep -q 'flythrough 100% \[#*\] 3/3 frames' "$T/fly.out" && ! grep -q '^frame 1/3' "$T/fly.out" &&
  [ "$(frames_of "$T/fly/flythrough.mp4")" = 3 ]; then
  ok flythrough-bar-on-terminal
else fail flythrough-bar-on-terminal "exit $rc: $(tr '\r' '|' <"$T/fly.out" | tail -c 300)"; fi

rm -f "$T/fly/flythrough.mp4"
"$LC" samples/flythrough.lua "$T/fly" 3 >"$T/fly.pipe" 2>"$T/fly.err"
rc=$?
if [ "$rc" -eq 0 ] && [ ! -s "$T/fly.err" ] && grep -q '^frame 3/3 ' "$T/fly.pipe" &&
  [ "$(frames_of "$T/fly/flythrough.mp4")" = 3 ]; then
  ok flythrough-lines-elsewhere
else fail flythrough-lines-elsewhere "exit $rc, stderr: $(head -c 200 "$T/fly.err")"; fi

rm -rf "$T"
finish
