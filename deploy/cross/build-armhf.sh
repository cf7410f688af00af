#!/usr/bin/env bash
# The Bebop 2 cross-build in one command: sysroot, configure, build the onboard set, run the
# cores' unit tests under qemu-arm, bundle. Step by step in deploy/cross/README.md.
set -euo pipefail

usage() {
  cat <<'TXT'
Usage: deploy/cross/build-armhf.sh [--no-tests] [--help]

1. deploy/cross/make-sysroot.sh      Debian 12 armhf sysroot in build-armhf-sysroot/
2. cmake + ninja in build-armhf/     the onboard set (FLOWINDI_ONBOARD_ONLY) for armhf
3. ctest under qemu-arm              the cores' unit tests (skipped with --no-tests)
4. deploy/cross/bundle.sh            build-armhf/flowindi-armhf{,.tar.gz} for the vehicle

Needs deploy/bootstrap.sh --with-cross. FLOWINDI_JOBS sets the build parallelism.
Exit status: 0 done, 1 a step failed, 2 bad usage.
TXT
}
run_tests=1
for arg in "$@"; do
  case "$arg" in
    --no-tests) run_tests=0 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "build-armhf: unknown option '$arg'" >&2; usage >&2; exit 2 ;;
  esac
done

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
sysroot="${FLOWINDI_ARMHF_SYSROOT:-$root/build-armhf-sysroot}"
build="${FLOWINDI_ARMHF_BUILD_DIR:-$root/build-armhf}"
jobs="${FLOWINDI_JOBS:-$(nproc)}"
# The cores' unit tests. Left to the host build: tests that start child processes (qemu-user
# has no binfmt here to run them) and tests that talk DDS between participants (qemu-user 7.2
# does not emulate setsockopt IP_MULTICAST_IF, so SPDP multicast discovery fails).
core_tests='^(hal_(failsafe|pprzlink|command_arbiter|cameras|px4_msgs)|controller_[a-z0-9_]+|estimator_[a-z0-9_]+|vision_[a-z0-9_]+|runtime_(topics|qos|clock|config|logging|msgs))_test$'
# (the components' *_config_test run their node binary as a child process)
not_core_tests='^(controller|estimator|vision)_config_test$'

echo "== 1/4 sysroot"
"$root/deploy/cross/make-sysroot.sh" "$sysroot"

echo "== 2/4 configure and build in $build"
cmake -S "$root" -B "$build" -G Ninja \
  -DCMAKE_TOOLCHAIN_FILE="$root/deploy/cross/armhf-toolchain.cmake" \
  -DFLOWINDI_ARMHF_SYSROOT="$sysroot" \
  -DFLOWINDI_ONBOARD_ONLY=ON -DFLOWINDI_BUILD_BENCHMARKS=OFF -DCMAKE_BUILD_TYPE=Release >/dev/null
all_targets="$(ninja -C "$build" -t targets all | cut -d: -f1)"
targets=(flowindi_share)
for b in flowindi_hal flowindi_container flowindi_vision flowindi_estimator flowindi_controller flowindi_health; do
  grep -qx "$b" <<<"$all_targets" && targets+=("$b")
done
if [[ "$run_tests" == 1 ]]; then
  while read -r t; do targets+=("$t"); done < <(grep -E "$core_tests" <<<"$all_targets" |
    grep -vE "$not_core_tests" | sort -u)
fi
ninja -C "$build" -j "$jobs" "${targets[@]}"

if [[ "$run_tests" == 1 ]]; then
  echo "== 3/4 unit tests under qemu-arm"
  (cd "$build" && ctest --output-on-failure -R "$core_tests" -E "$not_core_tests" --timeout 900)
fi

echo "== 4/4 bundle"
"$root/deploy/cross/bundle.sh" "$build" "$sysroot" "$build/flowindi-armhf"
