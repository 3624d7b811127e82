#!/usr/bin/env bash
# Runs every test suite (the C unit-test binaries in BUILD/tests, the shell
# suites in tests/cli and the Lua suites in tests/lua) and adds up their "N passed, N failed" lines. A suite that
# crashes or prints no such line counts as one failure. LODCAST_SUITES, when
# set, names the suites to run (file names, space-separated: test_cache, test_api.lua).
set -u
build=${1:-build}
export LODCAST="$PWD/$build/lodcast"
export LODCAST_DATA="$PWD"
export LODCAST_TEST_DATA="$PWD/tests/data"
export LODCAST_TMP=$(mktemp -d)
passed=0
failed=0
# The scratch folder is kept when a test fails, for the images it wrote.
trap '[ "$failed" -eq 0 ] && rm -rf "$LODCAST_TMP" || echo "test files kept in $LODCAST_TMP"' EXIT

for suite in "$build"/tests/test_* tests/cli/test_*.sh tests/lua/test_*.lua; do
  [ -e "$suite" ] || continue
  name=$(basename "$suite")
  if [ -n "${LODCAST_SUITES:-}" ]; then
    case " $LODCAST_SUITES " in *" $name "*) ;; *) continue ;; esac
  fi
  case "$suite" in
    *.sh) out=$(bash "$suite" 2>"$LODCAST_TMP/stderr"); rc=$? ;;
    *.lua) out=$("$LODCAST" "$suite" 2>"$LODCAST_TMP/stderr"); rc=$? ;;
    *) out=$("$suite" 2>"$LODCAST_TMP/stderr"); rc=$? ;;
  esac
  line=$(printf '%s\n' "$out" | grep -E '^[0-9]+ passed, [0-9]+ failed$' | tail -n 1)
  if [ -z "$line" ]; then
    echo "$name: CRASHED or printed no result (exit $rc)"
    cat "$LODCAST_TMP/stderr"
    failed=$((failed + 1))
    continue
  fi
  p=${line%% passed*}
  f=${line#*passed, }
  f=${f%% failed*}
  passed=$((passed + p))
  failed=$((failed + f))
  if [ "$f" -gt 0 ] || [ "$rc" -ne 0 ]; then
    echo "$name: $line (exit $rc)"
    printf '%s\n' "$out" | grep '^FAIL' || true
    cat "$LODCAST_TMP/stderr"
    [ "$f" -eq 0 ] && failed=$((failed + 1))
  else
    echo "$name: $line"
  fi
done
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
