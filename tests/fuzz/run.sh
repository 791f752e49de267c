#!/usr/bin/env bash
# Fuzzes every cargo-fuzz target of tests/fuzz for a bounded time (what CI calls).
#
#   tests/fuzz/run.sh                     # each target for $FUZZ_SECONDS (default 30) s
#   FUZZ_SECONDS=600 tests/fuzz/run.sh reply_parser
#
# Installs cargo-fuzz if it is missing. The toolchain is stable, so RUSTC_BOOTSTRAP=1 lets
# cargo-fuzz use the sanitizer flags. Each target starts from its kept crash inputs
# (tests/fuzz/regressions/<target>/) and seed corpus (tests/fuzz/corpus/<target>/); new
# corpus entries go to a temporary directory, so the committed seeds stay as they are.
# Prints one line per target with its executions and seconds; exits non-zero if any target
# finds a crash (the input is in tests/fuzz/artifacts/<target>/: keep it as a regression,
# see tests/fuzz/regressions/README.md).
set -euo pipefail
cd "$(dirname "$0")/../.."

seconds="${FUZZ_SECONDS:-30}"
if [ "$#" -gt 0 ]; then
  targets=("$@")
else
  targets=(reply_parser command_parser config_loader rig_config recording_reader)
fi

if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi
export RUSTC_BOOTSTRAP=1

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

if ! cargo fuzz build --fuzz-dir tests/fuzz >"$work/build.log" 2>&1; then
  cat "$work/build.log"
  echo "fuzz: the targets do not build" >&2
  exit 1
fi

status=0
for t in "${targets[@]}"; do
  mkdir -p "$work/corpus-$t"
  inputs=("$work/corpus-$t" "tests/fuzz/corpus/$t")
  if [ -d "tests/fuzz/regressions/$t" ]; then
    inputs+=("tests/fuzz/regressions/$t")
  fi
  log="$work/$t.log"
  limits=()
  case "$t" in
    # The recording reader allocates at most one frame (640×480 YUYV, 614 kB) beyond the file
    # it reads (a few kB here): any single allocation over 64 MB is an unbounded one.
    recording_reader) limits=(-malloc_limit_mb=64) ;;
  esac
  if cargo fuzz run --fuzz-dir tests/fuzz "$t" "${inputs[@]}" -- \
      -max_total_time="$seconds" -timeout=10 -print_final_stats=1 "${limits[@]}" >"$log" 2>&1; then
    result=ok
  else
    result=FAILED
    status=1
  fi
  execs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -n 1 || true)"
  if [ -z "$execs" ]; then
    # No final stats (the run stopped at a crash): the last status line's unit count.
    execs="$(grep -o '^#[0-9]*' "$log" | tr -d '#' | tail -n 1 || true)"
  fi
  secs="$(grep -o 'Done [0-9]* runs in [0-9]* second' "$log" | grep -o 'in [0-9]*' | grep -o '[0-9]*' | tail -n 1 || true)"
  printf 'fuzz %-15s %-6s executions=%s seconds=%s\n' "$t" "$result" "${execs:-?}" "${secs:-?}"
  if [ "$result" != ok ]; then
    echo "---- $t: end of the libFuzzer log"
    tail -n 60 "$log"
    echo "----"
  fi
done
exit "$status"
