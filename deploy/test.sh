#!/usr/bin/env bash
# Builds FlowINDI and runs every test (unit, integration, multi-host) with ctest.
# Extra arguments go to ctest, e.g. `deploy/test.sh -L controller`.
set -euo pipefail
if [[ "${1:-}" == "--help" || "${1:-}" == "-h" ]]; then
  cat <<'TXT'
Usage: deploy/test.sh [ctest arguments...]

Installs what is missing (deploy/bootstrap.sh), builds in ./build (FLOWINDI_BUILD_DIR) and
runs ctest on all tests, or on those the arguments select (-L <label>, -R <regex>).
Labels: runtime controller simulation vision estimator ground_station hal campaign integration
hil security.
TXT
  exit 0
fi
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
flowindi_build
echo "== testing"
cd "$FLOWINDI_BUILD_DIR"
ctest --output-on-failure -j "$FLOWINDI_JOBS" --timeout 1500 "$@"
