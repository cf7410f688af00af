#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz with clang (ASan + UBSan) in ./build-fuzz and runs
# each from its committed seed corpus for a bounded time. A crash fails the run; its input is
# left in build-fuzz/artifacts/<target>/ (add it to tests/fuzz/regressions/<target>/, fix, and
# the regular build replays it from then on).
set -euo pipefail
usage() {
  cat <<'TXT'
Usage: deploy/fuzz.sh [--seconds N | --runs N] [--seed N] [--jobs N] [target...]

Targets: pprzlink px4_msgs config flog idl_schema cdr console (default: all).
  --seconds N  fuzz each target for N seconds (default 60: the CI step)
  --runs N     fuzz each target for N executions instead (the long runs: --runs 10000000)
  --seed N     libFuzzer's random seed (default 1). With --runs, a fixed seed makes the run
               repeatable: CI fuzzes `--runs 400000` with the default seed, so a red CI run is
               the code's doing, not the draw's. --seed 0 draws a new seed (long runs: new paths)
  --jobs N     parallel fuzzing processes per target (libFuzzer -fork=N; default 1)
New inputs found go to build-fuzz/corpus/<target>/ (not into the committed seeds). Per target
the executions and the corpus size are printed, and summarised in build-fuzz/fuzz_summary.txt.
TXT
}
all_targets=(pprzlink px4_msgs config flog idl_schema cdr console)
seconds=60
runs=""
seed=1
jobs=1
targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --seconds) seconds="${2:?--seconds needs a value}"; shift 2 ;;
    --runs) runs="${2:?--runs needs a value}"; shift 2 ;;
    --seed) seed="${2:?--seed needs a value}"; shift 2 ;;
    --jobs) jobs="${2:?--jobs needs a value}"; shift 2 ;;
    -*) echo "fuzz.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
    *)
      if [[ ! " ${all_targets[*]} " =~ " $1 " ]]; then
        echo "fuzz.sh: unknown target '$1'" >&2; usage >&2; exit 2
      fi
      targets+=("$1"); shift ;;
  esac
done
[[ ${#targets[@]} -gt 0 ]] || targets=("${all_targets[@]}")

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FLOWINDI_FUZZ_BUILD_DIR:-$root/build-fuzz}"
"$root/deploy/bootstrap.sh"
echo "== configuring the fuzz build in $build"
CC=clang CXX=clang++ cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DFLOWINDI_FUZZ=ON -DFLOWINDI_BUILD_TESTS=OFF -DFLOWINDI_BUILD_BENCHMARKS=OFF >/dev/null
echo "== building the fuzz targets"
cmake --build "$build" --target flowindi_fuzzers -j "${FLOWINDI_JOBS:-$(nproc)}"

limit=(-max_total_time="$seconds")
[[ -z "$runs" ]] || limit=(-runs="$runs")
limit+=(-seed="$seed")
summary="$build/fuzz_summary.txt"
: > "$summary"
failed=0
for t in "${targets[@]}"; do
  work="$build/corpus/$t"
  artifacts="$build/artifacts/$t"
  mkdir -p "$work" "$artifacts"
  inputs=("$work" "$root/tests/fuzz/corpus/$t")
  [[ -d "$root/tests/fuzz/regressions/$t" ]] && inputs+=("$root/tests/fuzz/regressions/$t")
  log="$build/fuzz_$t.log"
  if [[ -n "$runs" ]]; then bound="$runs runs"; else bound="$seconds s"; fi
  echo "== fuzzing $t ($bound, seed $seed)"
  # Leaks are reported by the sanitizer builds' tests; here a crash or a UB report is the finding.
  parallel=()
  [[ "$jobs" == 1 ]] || parallel=(-fork="$jobs")
  if ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1 \
      "$build/bin/fuzz_$t" "${limit[@]}" "${parallel[@]}" -rss_limit_mb=2048 -max_len=65536 \
      -timeout=10 -print_final_stats=1 -artifact_prefix="$artifacts/" "${inputs[@]}" \
      >"$log" 2>&1; then
    status=ok
  else
    status=FAILED
    failed=1
    grep -E "ERROR|SUMMARY|artifact" "$log" | head -5 >&2 || true
  fi
  # The executions: libFuzzer's final statistics, or with -fork the last status line's count.
  execs=$(awk '/stat::number_of_executed_units/ {n = $2} /^#[0-9]+/ {c = substr($1, 2)}
               END {print (n != "" ? n : c + 0)}' "$log")
  echo "$t $status executions=$execs corpus=$(ls "$work" | wc -l) log=$log" | tee -a "$summary"
done
exit "$failed"
