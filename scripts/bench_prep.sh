#!/usr/bin/env bash
# Benchmark of `lodcast prep` against plain `zstd -3 -T2` on the same raw voxels.
#
#   bash scripts/bench_prep.sh [LODCAST [BASELINE]]   (`make bench-prep` runs it on build/lodcast)
#
# For each case (a generated 512^3 u16 volume, and bonsai 256^3 u8) the voxels are
# written once as an uncompressed NRRD file (prep, then export level 0), so both tools
# read the same bytes from the same page-cached file. Then, alternating, BENCH_ROUNDS
# rounds (default 5) time `lodcast prep FILE.nrrd` and `zstd -3 -T2 FILE.nrrd >/dev/null`.
# A small input is run several times back to back per round (so each timed sample covers
# at least BENCH_MIN_MB, default 256 MB) and reported per run. The target is prep within
# 1.5x of zstd's time; a 1024^3 u16 prep must peak under 512 MiB RSS. With BASELINE (another
# lodcast binary, such as main's), each round also times BASELINE's prep of the same file,
# between the other two, and the output's size is given for both.
#
# This reports, it does not assert: it exits 0 when a target is missed and non-zero only
# when a command fails. Timings are medians of runs made in this same run, since the
# machine may be shared and noisy.
set -euo pipefail

lodcast=${1:-build/lodcast}
baseline=${2:-}
rounds=${BENCH_ROUNDS:-5}
min_mb=${BENCH_MIN_MB:-256}
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bonsai="$repo/tests/data/bonsai-256-u8/bonsai.nii.gz"
target_ratio=1.5
rss_limit_mib=512
big_min_free_kib=$((4 * 1024 * 1024))

die() { echo "bench-prep: $*" >&2; exit 1; }

case "$rounds" in '' | *[!0-9]* | 0) die "BENCH_ROUNDS must be a positive integer" ;; esac
case "$min_mb" in '' | *[!0-9]*) die "BENCH_MIN_MB must be a non-negative integer" ;; esac
[ -x "$lodcast" ] || die "$lodcast: not an executable (build it with make)"
lodcast=$(cd "$(dirname "$lodcast")" && pwd)/$(basename "$lodcast")
if [ -n "$baseline" ]; then
  [ -x "$baseline" ] || die "$baseline: not an executable"
  baseline=$(cd "$(dirname "$baseline")" && pwd)/$(basename "$baseline")
fi
command -v zstd >/dev/null || die "zstd not found (make deps installs it)"
[ -x /usr/bin/time ] || die "/usr/bin/time not found (Debian package 'time')"
[ -r "$bonsai" ] || die "$bonsai: missing"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/bench_prep.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
cd "$tmp"
# Every run uses this one copy, so a rebuild during the benchmark cannot mix binaries.
lodcast_src=$lodcast
cp "$lodcast_src" "$tmp/lodcast"
lodcast=$tmp/lodcast
baseline_src=$baseline
if [ -n "$baseline" ]; then
  cp "$baseline_src" "$tmp/baseline"
  baseline=$tmp/baseline
fi

free_kib() { df -Pk "$tmp" | awk 'NR == 2 { print $4 }'; }

# run_timed OUTPREFIX CMD...: runs CMD (stdout to OUTPREFIX.out), sets $secs (wall clock,
# date +%s.%N around /usr/bin/time) and $rss_kib (max RSS from /usr/bin/time). The
# command's stdout redirections must be part of CMD (use sh -c for zstd's > /dev/null).
run_timed() {
  local prefix=$1 t0 t1 rc
  shift
  t0=$(date +%s.%N)
  rc=0
  /usr/bin/time -f '%M' -o "$prefix.time" "$@" >"$prefix.out" 2>"$prefix.err" || rc=$?
  t1=$(date +%s.%N)
  if [ "$rc" -ne 0 ]; then
    echo "bench-prep: command failed (exit $rc): $*" >&2
    cat "$prefix.err" >&2
    exit 1
  fi
  secs=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.6f", b - a }')
  rss_kib=$(tail -n 1 "$prefix.time")
}

# run_reps N OUTPREFIX CMD...: N back-to-back runs; $secs is seconds per run, $rss_kib the max.
run_reps() {
  local n=$1 prefix=$2 total=0 max=0 i
  shift 2
  for ((i = 0; i < n; i++)); do
    run_timed "$prefix" "$@"
    total=$(awk -v a="$total" -v b="$secs" 'BEGIN { printf "%.6f", a + b }')
    if [ "$rss_kib" -gt "$max" ]; then max=$rss_kib; fi
  done
  secs=$(awk -v a="$total" -v n="$n" 'BEGIN { printf "%.6f", a / n }')
  rss_kib=$max
}

# stats "v1 v2 ...": prints "median min max".
stats() {
  printf '%s\n' $1 | sort -g | awk '{ v[NR] = $1 }
    END { m = NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2
          printf "%.4f %.4f %.4f\n", m, v[1], v[NR] }'
}

# Bytes of voxel data in an attached-header NRRD: the file less its header (up to the blank line).
nrrd_data_bytes() {
  local size header_end
  size=$(stat -c %s "$1")
  head -c 65536 "$1" >"$tmp/header"
  header_end=$(LC_ALL=C grep -a -b -m 1 -x '' "$tmp/header") || die "$1: no end of NRRD header found"
  header_end=${header_end%%:*}
  echo $((size - header_end - 1))
}

hr() { printf '%*s\n' 78 '' | tr ' ' '-'; }

# --- header ---------------------------------------------------------------------------
cpu=$(awk -F': *' '/^model name/ { print $2; exit }' /proc/cpuinfo 2>/dev/null || true)
zstd_version=$(zstd -V 2>&1 | sed -n 's/.* v\([0-9][0-9.]*\).*/\1/p' | head -n 1)
version=$("$lodcast" version) || die "$lodcast_src version failed"
echo "lodcast prep benchmark ($version, $(date -u '+%Y-%m-%d %H:%M UTC'))"
printf '  binary:  %s (built %s)\n' "$lodcast_src" "$(date -u -r "$lodcast_src" '+%Y-%m-%d %H:%M:%S UTC')"
tree=$(git -C "$repo" describe --always --dirty 2>/dev/null || echo "not a git checkout")
printf '  source:  %s\n' "$tree"
if [ -n "$baseline" ]; then
  printf '  baseline: %s (%s, built %s)\n' "$baseline_src" "$("$baseline" version)" \
    "$(date -u -r "$baseline_src" '+%Y-%m-%d %H:%M:%S UTC')"
fi
printf '  machine: %s cores, %s\n' "$(nproc)" "${cpu:-unknown CPU}"
printf '  zstd:    %s (reference: zstd -3 -T2 -q -c FILE > /dev/null)\n' "${zstd_version:-unknown}"
printf '  rounds:  %s, alternating prep / zstd; small inputs repeated to >= %s MB per sample\n' \
  "$rounds" "$min_mb"
printf '  load:    %s (1/5/15 min, before the run)\n' "$(cut -d' ' -f1-3 /proc/loadavg)"
printf '  temp:    %s (%s MiB free)\n' "$tmp" "$(($(free_kib) / 1024))"
[ "$(free_kib)" -ge $((1024 * 1024)) ] || die "$tmp: under 1 GiB free, not enough for the 512^3 case"

summary=()

# bench_case NAME INPUT: the comparison for one volume.
bench_case() {
  local name=$1 input=$2
  local nrrd="$tmp/$name.nrrd" lcv="$tmp/x.lcv"
  local i bytes mb reps prep_t="" zstd_t="" orig_t="" base_t="" prep_rss=0 zstd_rss=0 orig_rss=0 base_rss=0

  echo
  hr
  echo "case $name: $input"
  # Produce the raw voxels once: prep, then export level 0 (L0 equals the input for u8/u16).
  run_timed "$tmp/setup" "$lodcast" prep "$input" -o "$tmp/setup.lcv" --quiet
  run_timed "$tmp/setup" "$lodcast" export "$tmp/setup.lcv" --level 0 -o "$nrrd"
  rm -f "$tmp/setup.lcv"
  bytes=$(nrrd_data_bytes "$nrrd")
  mb=$(awk -v b="$bytes" 'BEGIN { printf "%.1f", b / 1e6 }')
  reps=$(awk -v b="$bytes" -v m="$min_mb" 'BEGIN { r = int((m * 1e6 + b - 1) / b); print r < 1 ? 1 : r }')
  cat "$nrrd" >/dev/null # into the page cache

  for ((i = 1; i <= rounds; i++)); do
    run_reps "$reps" "$tmp/prep" "$lodcast" prep "$nrrd" -o "$lcv" --quiet
    prep_t+=" $secs"
    if [ "$rss_kib" -gt "$prep_rss" ]; then prep_rss=$rss_kib; fi
    if [ -n "$baseline" ]; then
      run_reps "$reps" "$tmp/base" "$baseline" prep "$nrrd" -o "$tmp/base.lcv" --quiet
      base_t+=" $secs"
      if [ "$rss_kib" -gt "$base_rss" ]; then base_rss=$rss_kib; fi
    fi
    run_reps "$reps" "$tmp/zstd" sh -c 'exec zstd -3 -T2 -q -f -c "$1" > /dev/null' sh "$nrrd"
    zstd_t+=" $secs"
    if [ "$rss_kib" -gt "$zstd_rss" ]; then zstd_rss=$rss_kib; fi
  done
  local lcv_mb base_mb=""
  lcv_mb=$(awk -v b="$(stat -c %s "$lcv")" 'BEGIN { printf "%.1f", b / 1e6 }')
  rm -f "$lcv"
  if [ -n "$baseline" ]; then
    base_mb=$(awk -v b="$(stat -c %s "$tmp/base.lcv")" 'BEGIN { printf "%.1f", b / 1e6 }')
    rm -f "$tmp/base.lcv"
  fi
  # Prep from the original input (includes generating / gunzipping it).
  for ((i = 1; i <= rounds; i++)); do
    run_reps "$reps" "$tmp/orig" "$lodcast" prep "$input" -o "$lcv" --quiet
    orig_t+=" $secs"
    if [ "$rss_kib" -gt "$orig_rss" ]; then orig_rss=$rss_kib; fi
  done
  rm -f "$lcv"

  local ps zs os
  read -r p_med p_min p_max <<<"$(stats "$prep_t")"
  read -r z_med z_min z_max <<<"$(stats "$zstd_t")"
  read -r o_med o_min o_max <<<"$(stats "$orig_t")"
  ps=$(awk -v b="$bytes" -v t="$p_med" 'BEGIN { printf "%.1f", b / 1e6 / t }')
  zs=$(awk -v b="$bytes" -v t="$z_med" 'BEGIN { printf "%.1f", b / 1e6 / t }')
  os=$(awk -v b="$bytes" -v t="$o_med" 'BEGIN { printf "%.1f", b / 1e6 / t }')
  local ratio verdict
  ratio=$(awk -v p="$p_med" -v z="$z_med" 'BEGIN { printf "%.2f", p / z }')
  verdict=$(awk -v r="$ratio" -v t="$target_ratio" 'BEGIN { print (r <= t) ? "target met" : "target MISSED" }')

  printf '  input: %s MB of voxels (NRRD, page-cached), %d run(s) per sample, prep output %s MB\n' \
    "$mb" "$reps" "$lcv_mb"
  printf '  %-26s %9s %9s %9s %9s %10s\n' "seconds per run" median min max "MB/s" "peak RSS"
  printf '  %-26s %9.3f %9.3f %9.3f %9s %6.1f MiB\n' "lodcast prep FILE.nrrd" \
    "$p_med" "$p_min" "$p_max" "$ps" "$(awk -v k="$prep_rss" 'BEGIN { print k / 1024 }')"
  printf '  %-26s %9.3f %9.3f %9.3f %9s %6.1f MiB\n' "zstd -3 -T2 FILE.nrrd" \
    "$z_med" "$z_min" "$z_max" "$zs" "$(awk -v k="$zstd_rss" 'BEGIN { print k / 1024 }')"
  printf '  %-26s %9.3f %9.3f %9.3f %9s %6.1f MiB\n' "lodcast prep (original)" \
    "$o_med" "$o_min" "$o_max" "$os" "$(awk -v k="$orig_rss" 'BEGIN { print k / 1024 }')"
  if [ -n "$baseline" ]; then
    local b_med b_min b_max
    read -r b_med b_min b_max <<<"$(stats "$base_t")"
    printf '  %-26s %9.3f %9.3f %9.3f %9s %6.1f MiB\n' "baseline prep FILE.nrrd" "$b_med" "$b_min" "$b_max" \
      "$(awk -v b="$bytes" -v t="$b_med" 'BEGIN { printf "%.1f", b / 1e6 / t }')" \
      "$(awk -v k="$base_rss" 'BEGIN { print k / 1024 }')"
    printf '  baseline: ratio baseline/zstd %sx, prep/baseline %sx, output %s MB (prep %s MB)\n' \
      "$(awk -v p="$b_med" -v z="$z_med" 'BEGIN { printf "%.2f", p / z }')" \
      "$(awk -v p="$p_med" -v b="$b_med" 'BEGIN { printf "%.2f", p / b }')" "$base_mb" "$lcv_mb"
  fi
  printf '  ratio prep/zstd (median/median): %sx, target <= %sx: %s\n' "$ratio" "$target_ratio" "$verdict"
  printf '  (fastest/fastest, less sensitive to other load: %sx)\n' \
    "$(awk -v p="$p_min" -v z="$z_min" 'BEGIN { printf "%.2f", p / z }')"
  summary+=("$(printf '%-15s prep %8s MB/s   zstd %8s MB/s   ratio %6sx   %s' \
    "$name" "$ps" "$zs" "$ratio" "$verdict")")
  rm -f "$nrrd"
}

bench_case sphere-512-u16 gen:sphere-shells:512,512,512
bench_case bonsai-256-u8 "$bonsai"

# --- 1024^3 u16 (2 GiB) peak RSS ----------------------------------------------------------
echo
hr
big_spec=gen:sphere-shells:1024,1024,1024
echo "case sphere-1024-u16: $big_spec (memory bound check, 1 run)"
free=$(free_kib)
if [ "$free" -lt "$big_min_free_kib" ]; then
  echo "  SKIPPED: only $((free / 1024)) MiB free in $tmp, the case needs 4096 MiB"
  summary+=("$(printf '%-15s SKIPPED (under 4 GB free disk)' sphere-1024-u16)")
else
  run_timed "$tmp/big" "$lodcast" prep "$big_spec" -o "$tmp/big.lcv" --quiet
  big_bytes=$((1024 * 1024 * 1024 * 2))
  big_mib=$(awk -v k="$rss_kib" 'BEGIN { printf "%.1f", k / 1024 }')
  big_mbs=$(awk -v b="$big_bytes" -v t="$secs" 'BEGIN { printf "%.1f", b / 1e6 / t }')
  big_lcv=$(awk -v b="$(stat -c %s "$tmp/big.lcv")" 'BEGIN { printf "%.1f", b / 1e6 }')
  rm -f "$tmp/big.lcv"
  big_verdict=$(awk -v r="$big_mib" -v l="$rss_limit_mib" 'BEGIN { print (r < l) ? "limit met" : "limit MISSED" }')
  printf '  input %.1f MB generated, %.2f s, %s MB/s (incl. generation), output %s MB\n' \
    "$(awk -v b="$big_bytes" 'BEGIN { print b / 1e6 }')" "$secs" "$big_mbs" "$big_lcv"
  printf '  peak RSS %s MiB, limit < %s MiB: %s\n' "$big_mib" "$rss_limit_mib" "$big_verdict"
  summary+=("$(printf '%-15s peak RSS %7s MiB (limit %s MiB)   %8s MB/s   %s' \
    sphere-1024-u16 "$big_mib" "$rss_limit_mib" "$big_mbs" "$big_verdict")")
fi

echo
hr
echo "summary (load after the run: $(cut -d' ' -f1-3 /proc/loadavg))"
printf '  %s\n' "${summary[@]}"
