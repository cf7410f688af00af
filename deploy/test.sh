#!/usr/bin/env bash
# Builds FlowINDI and runs every test (unit, integration, multi-host) with ctest.
# Extra arguments go to ctest, e.g. `deploy/test.sh -L controller`.
set -euo pipefail
usage() {
  cat <<'TXT'
Usage: deploy/test.sh [--sanitize address|thread] [ctest arguments...]

Installs what is missing (deploy/bootstrap.sh), builds in ./build (FLOWINDI_BUILD_DIR) and
runs ctest on all tests, or on those the arguments select (-L <label>, -R <regex>).
Labels: runtime controller simulation vision estimator ground_station hal campaign integration
hil faults fuzz security.

  --sanitize address  build in ./build-address with AddressSanitizer + UndefinedBehaviorSanitizer
                      and run the tests (without benchmarks); any report fails its test
  --sanitize thread   the same with ThreadSanitizer, in ./build-thread
TXT
}
sanitize=""
if [[ "${1:-}" == "--help" || "${1:-}" == "-h" ]]; then usage; exit 0; fi
if [[ "${1:-}" == "--sanitize" ]]; then
  sanitize="${2:-}"
  if [[ "$sanitize" != address && "$sanitize" != thread ]]; then
    echo "test.sh: --sanitize takes address or thread, got '${sanitize}'" >&2; usage >&2; exit 2
  fi
  shift 2
fi
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
if [[ -z "$sanitize" ]]; then
  flowindi_build
else
  FLOWINDI_BUILD_DIR="${FLOWINDI_SANITIZE_BUILD_DIR:-$FLOWINDI_ROOT/build-$sanitize}"
  flowindi_build -DFLOWINDI_SANITIZE="$sanitize" -DFLOWINDI_BUILD_BENCHMARKS=OFF
  source "$FLOWINDI_ROOT/deploy/sanitizers/env.sh"
fi
echo "== testing"
cd "$FLOWINDI_BUILD_DIR"
ctest --output-on-failure -j "$FLOWINDI_JOBS" --timeout 1500 "$@"
